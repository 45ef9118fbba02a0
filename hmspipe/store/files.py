"""Store files: labels, provenance, checksums, atomic writes and the one reader.

Every variable carries `units` and `long_name` (from hmspipe.schema); every file carries what
made it: the kind of result, the inputs, and provenance (package, git commit and dirty flag
where the package runs from a checkout, numpy, scipy, numba, h5py and xarray versions, host,
and the fingerprint of the compiled kernels). The data of every array variable is written
with an HDF5 Fletcher-32 checksum, and HDF5's own metadata checksums are on (the 'latest'
file format), so that a damaged file is refused when it is opened instead of read as numbers.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import socket
import subprocess
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import xarray as xr

from .. import schema
from ..errors import StoreError

ENGINE = "h5netcdf"
SERIES_DIMS = {o.name: o.dims for o in schema.OUTPUTS if o.dims}
KINDS = ("sweep", "stability_map", "eigenvalue_loci", "steady_state", "branches")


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


def publish(tmp: str | os.PathLike, path: Path) -> None:
    """Move a finished temporary file into place, with the permissions a plain open() would
    have given it (mkstemp makes files private)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


def temporary_beside(path: Path) -> str:
    """A new temporary file in path's folder (same file system: os.replace is atomic)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise StoreError(f"{path}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    return tmp


def checksummed(ds: xr.Dataset) -> dict:
    """Encoding that puts a Fletcher-32 checksum on every numeric array of ds."""
    return {name: {"fletcher32": True} for name, v in ds.variables.items()
            if v.ndim > 0 and v.dtype.kind in "fiub"}  # fmt: skip


@contextmanager
def written_whole(path: Path, what: str = ""):
    """A temporary file beside path to write into: published to path when the block ends
    (os.replace: path is written whole or not at all), removed if it fails; an OSError is one
    StoreError line naming path ("cannot write{what}")."""
    tmp = temporary_beside(path)
    try:
        yield tmp
        publish(tmp, path)
    except OSError as exc:
        raise StoreError(f"{path}: cannot write{what} ({exc.strerror or exc})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_dataset(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write ds to path atomically (temporary file in the same folder, then os.replace)."""
    path = Path(path)
    with written_whole(path) as tmp:
        ds.to_netcdf(tmp, engine=ENGINE, invalid_netcdf=False, encoding=checksummed(ds))
    return path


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
    try:
        with xr.open_dataset(path, engine=ENGINE, phony_dims="sort") as lazy:
            ds = lazy.load()
    except Exception as exc:  # h5py/h5netcdf raise many types for a bad file
        text = str(exc).lower()
        why = "damaged (a checksum does not match)" if "filter" in text or "checksum" in text \
            else f"not a readable HDF5/netCDF file ({type(exc).__name__})"  # fmt: skip
        raise StoreError(f"{path}: {why}") from None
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


def with_pattern_labels(ds: xr.Dataset) -> xr.Dataset:
    """A second index along n, `pattern`, whose labels ds.sel accepts: 'uniform' for n = inf,
    '1 - s^5' for n = 5 (ds.sel(pattern='uniform'); the n coordinate stays numeric)."""
    if "n" not in ds.dims or "pattern" in ds.coords:
        return ds
    labels = [schema.UNIFORM if np.isinf(v) else f"1 - s^{v:g}" for v in ds["n"].values]
    ds = ds.assign_coords(pattern=("n", labels))
    ds["pattern"].attrs.update(long_name="polarity pattern lam(s) (uniform: lam = 1)", units="")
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
