"""Store files: labels, provenance and the one reader.

Every variable carries `units` and `long_name` (from hmspipe.schema); every file carries what
made it: the kind of result, the inputs, and provenance (package, git commit and dirty flag
where the package runs from a checkout, numpy, scipy, numba, h5py and xarray versions, host,
and the fingerprint of the compiled kernels). How a file is written and checked, so that a
damaged file is refused when it is opened instead of read as numbers, is store.hdf.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import socket
import subprocess
from pathlib import Path

import numpy as np
import xarray as xr

from .. import schema
from ..errors import StoreError
from .hdf import ENGINE, check_digest, check_heaps, open_read

SERIES_DIMS = {o.name: o.dims for o in schema.OUTPUTS if o.dims}
KINDS = (
    "sweep",
    "stability_map",
    "eigenvalue_loci",
    "steady_state",
    "branches",
    "boundaries",
    "design",
)


def package_version() -> str:
    from .. import __version__

    return __version__


@functools.cache
def _git() -> tuple[str, str]:
    """(commit, dirty flag) of the checkout the package runs from, or ('', '')."""
    top = Path(__file__).resolve().parents[2]
    if not (top / ".git").exists():
        return "", ""
    try:
        run = functools.partial(subprocess.run, cwd=top, capture_output=True, text=True,
                                timeout=5, check=True)  # fmt: skip
        commit = run(["git", "rev-parse", "HEAD"]).stdout.strip()
        dirty = run(["git", "status", "--porcelain", "--untracked-files=no"]).stdout.strip()
        return commit, "true" if dirty else "false"
    except (OSError, subprocess.SubprocessError):
        return "", ""


def provenance() -> dict:
    """What made a file, as string attributes."""
    from ..sources import kernels_fingerprint

    commit, dirty = _git()
    out = {
        "hmspipe_version": package_version(),
        "git_commit": commit,
        "git_dirty": dirty,
        "python_version": platform.python_version(),
        **{
            f"{name}_version": _version(name)
            for name in ("numpy", "scipy", "numba", "h5py", "xarray")
        },  # fmt: skip
        "host": socket.gethostname(),
        "kernels_fingerprint": f"{kernels_fingerprint():015x}",
    }
    return {k: v for k, v in out.items() if v != ""}


def _version(name: str) -> str:
    """A dependency's version without importing it (numba's import alone costs 0.3 s)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return ""


def labelled(ds: xr.Dataset, kind: str, inputs: dict | None = None) -> xr.Dataset:
    """Attach units, long names, the kind of result, the inputs and provenance."""
    for name in list(ds.variables):
        attrs = schema.attrs_of(name)
        if attrs is not None:
            ds[name].attrs.update(attrs)
    ds.attrs.update(
        hmspipe_kind=kind,
        inputs=json.dumps(inputs or {}, sort_keys=True, default=_jsonable),
        **provenance(),
    )
    return ds


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    return str(v)


def open_store(
    path: str | os.PathLike,
    kind: str | tuple[str, ...] | None = None,
    merge_parts: bool = True,
) -> xr.Dataset:
    """Open an hmspipe store, with a short error for a missing, damaged or foreign file.

    The data are read and their checksums verified. A sweep or map still running (or killed)
    is read together with the cases of its journal not yet in the file, unless merge_parts
    is False."""
    path = Path(path)
    if not path.is_file():
        if path.is_dir():
            raise StoreError(f"{path}: is a folder, not a store")
        raise StoreError(f"{path}: no such file")
    ds = _read(path)
    found = ds.attrs.get("hmspipe_kind")
    if found is None:
        raise StoreError(f"{path}: not an hmspipe store (no 'hmspipe_kind' attribute)")
    kinds = (kind,) if isinstance(kind, str) else kind
    if kinds and found not in kinds:
        raise StoreError(f"{path}: holds a {found!r}, expected {' or '.join(kinds)}")
    if found in ("sweep", "stability_map") and merge_parts:
        from .journal import read_journal

        ds = merge_records(ds, read_journal(path, ds.attrs.get("scene_hash")))
    return with_pattern_labels(ds)


def _read(path: Path) -> xr.Dataset:
    """Every variable of a file, read (chunk checksums verified) and its digest checked."""
    try:
        check_heaps(path)
        with xr.open_dataset(path, engine=ENGINE, phony_dims="sort") as lazy:
            ds = lazy.load()
        with open_read(path) as f:
            check_digest(f, path)
    except StoreError:
        raise
    except Exception as exc:  # h5py/h5netcdf raise many types for a bad file
        text = str(exc).lower()
        if "filter" in text or "checksum" in text:
            why = "damaged (a checksum does not match)"
        elif _has_hdf5_signature(path):
            why = f"damaged (HDF5 cannot read it: {type(exc).__name__})"
        else:
            why = "not a readable HDF5/netCDF file"
        raise StoreError(f"{path}: {why}") from None
    return ds


def _has_hdf5_signature(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def with_pattern_labels(ds: xr.Dataset) -> xr.Dataset:
    """A second index along n, `pattern`, whose labels ds.sel accepts: 'uniform' for n = inf,
    '1 - s^5' for n = 5 (ds.sel(pattern='uniform'); the n coordinate stays numeric). The
    labels are in the file (store.scenes.pattern_labels); a store of an earlier version gets
    them here."""
    if "n" not in ds.dims:
        return ds
    if "pattern" not in ds.coords:
        from ..params import Pattern

        labels = [Pattern(n=float(v)).label for v in ds["n"].values]
        ds = ds.assign_coords(pattern=("n", labels))
        ds["pattern"].attrs.update(schema.attrs_of("pattern") or {})
    if "pattern" in ds.indexes:
        return ds
    return ds.set_xindex("pattern")


def case_var(ds) -> str:
    """The text variable that is empty where a case is not computed yet."""
    return "status" if "status" in ds else "kind"


def merge_records(ds: xr.Dataset, records) -> xr.Dataset:
    """ds with the given records (journal frames) written into its cases, in memory."""
    records = list(records)
    if not records:
        return ds
    dims = list(ds[case_var(ds)].dims)
    shape = tuple(ds.sizes[d] for d in dims)
    updates = {
        k: ds[k].values.astype(object) if ds[k].dtype.kind in "UOS" else ds[k].values.copy()
        for k in ds.data_vars
        if tuple(ds[k].dims[: len(dims)]) == tuple(dims)
    }
    for rec in records:
        if not 0 <= rec["flat"] < int(np.prod(shape)):
            continue
        idx = np.unravel_index(rec["flat"], shape)
        for k, v in rec["summary"].items():
            if k in updates:
                arr = updates[k]
                if arr.dtype.kind == "O":
                    arr[idx] = "" if v is None else str(v)
                else:
                    arr[idx] = np.nan if v is None else v
        for k, v in rec["series"].items():
            if k in updates:
                updates[k][idx] = v
    for k, arr in updates.items():
        ds[k] = (ds[k].dims, arr.astype(str) if arr.dtype.kind == "O" else arr, ds[k].attrs)
    return ds


def case_dataset(result, inputs: dict | None = None) -> xr.Dataset:
    """One steady state (steady.SteadyState) as a Dataset: scalars, plus series over phase
    and s where the case computed them."""
    data = {}
    for k, v in result.summary(strict=False).items():
        if v is None:
            v = np.nan
        if isinstance(v, bool):
            v = int(v)
        data[k] = ((), v)
    coords = {}
    for k, arr in result.series.items():
        dims = SERIES_DIMS[k]
        data[k] = (dims, np.asarray(arr))
        if "phase" in dims:
            coords["phase"] = result.phase
        if "section" in dims:
            coords["section"] = np.arange(np.shape(arr)[0])
        if "s" in dims:
            coords["s"] = result.s
    return labelled(xr.Dataset(data, coords=coords), kind="steady_state", inputs=inputs)


def loci_dataset(U, Omega, inputs: dict) -> xr.Dataset:
    """Eigenvalue branches Omega (len(U), N) of the upper half plane as an eigenvalue_loci
    store (the Argand diagram, mode = 1..N)."""
    Omega = np.asarray(Omega)
    ds = xr.Dataset(
        {"Omega_real": (("U", "mode"), Omega.real), "Omega_imag": (("U", "mode"), Omega.imag)},
        coords={"U": np.asarray(U, dtype=float), "mode": np.arange(1, Omega.shape[1] + 1)},
    )
    return labelled(ds, kind="eigenvalue_loci", inputs=inputs)


def case_inputs(config: dict, values: dict) -> dict:
    """The inputs attribute of a one-case store: the parameters as run."""
    from ..config import case_objects
    from ..params import as_dict

    pipe, field, pattern, numerics, _ = case_objects(config, values)
    return as_dict(pipe, field, pattern, numerics) | {"U": values["U"]}
