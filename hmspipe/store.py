"""The results store: every file layout of hmspipe, and the journal of a sweep's parts.

Stores are labelled xarray Datasets in netCDF4-flavoured HDF5 files. Every variable carries
`units` and `long_name` (from hmspipe.schema); the file carries what made it (kind of result,
inputs, scene, resolved configuration, package version) so that it can be read back without
this package too (`xarray.open_dataset`, h5py, ncdump). Files are written whole to a
temporary name in the same folder and moved into place with os.replace, so a reader never
sees half a file.

Kinds (`hmspipe_kind`, docs/STORE.md): `sweep` (a scene over U), `stability_map` (a scene
without U: U_cr over its axes), `eigenvalue_loci`, `steady_state` (one case). A sweep writes
each finished case at once into `<store>.parts/` (the journal), and the store file is
rewritten from memory every few seconds and at the end, when the parts are removed;
`open_store` reads a store together with its parts.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from . import runner, schema
from .config import Scene, case_objects
from .errors import StoreError
from .params import Field, Numerics, Pattern, Pipe, as_dict

ENGINE = "h5netcdf"
SERIES_DIMS = {o.name: o.dims for o in schema.OUTPUTS if o.dims}


def package_version() -> str:
    from . import __version__

    return __version__


def labelled(ds: xr.Dataset, kind: str, inputs: dict | None = None) -> xr.Dataset:
    """Attach units, long names and provenance to a Dataset."""
    for name in list(ds.variables):
        attrs = schema.attrs_of(name)
        if attrs is not None:
            ds[name].attrs.update(attrs)
    ds.attrs.update(
        hmspipe_kind=kind,
        hmspipe_version=package_version(),
        inputs=json.dumps(inputs or {}, sort_keys=True, default=_jsonable),
    )
    return ds


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    return str(v)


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
        if "s" in dims:
            coords["s"] = result.s
    return labelled(xr.Dataset(data, coords=coords), kind="steady_state", inputs=inputs)


def publish(tmp: str | os.PathLike, path: Path) -> None:
    """Move a finished temporary file into place, with the permissions a plain open() would
    have given it (mkstemp makes files private)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


def write_dataset(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write ds to path atomically (temporary file in the same folder, then os.replace)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine=ENGINE, invalid_netcdf=False)
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def open_store(
    path: str | os.PathLike,
    kind: str | tuple[str, ...] | None = None,
    merge_parts: bool = True,
) -> xr.Dataset:
    """Open an hmspipe store, with a short error for a missing, corrupt or foreign file.

    A sweep store is read together with the cases its sweep finished after the last rewrite
    of the file (`<store>.parts/`, see hmspipe.sweep), unless merge_parts is False.
    """
    path = Path(path)
    if not path.is_file():
        if path.is_dir():
            raise StoreError(f"{path}: is a folder, not a store")
        raise StoreError(f"{path}: no such file")
    try:
        ds = xr.open_dataset(path, engine=ENGINE, phony_dims="sort").load()
    except Exception as exc:  # h5py/h5netcdf raise many types for a bad file
        raise StoreError(
            f"{path}: not a readable HDF5/netCDF file ({type(exc).__name__})"
        ) from None
    found = ds.attrs.get("hmspipe_kind")
    if found is None:
        raise StoreError(f"{path}: not an hmspipe store (no 'hmspipe_kind' attribute)")
    kinds = (kind,) if isinstance(kind, str) else kind
    if kinds and found not in kinds:
        raise StoreError(f"{path}: holds a {found!r}, expected {' or '.join(kinds)}")
    if found in SCENE_KINDS and merge_parts:
        ds = _merge_parts(ds, path)
    return ds


def _merge_parts(ds: xr.Dataset, path: Path) -> xr.Dataset:
    parts = parts_dir(path)
    meta = parts / "scene.json"
    if not meta.is_file():
        return ds
    try:
        if json.loads(meta.read_text()).get("scene_hash") != ds.attrs.get("scene_hash"):
            return ds
    except ValueError:
        return ds
    dims = list(ds[_case_var(ds)].dims)
    shape = tuple(ds.sizes[d] for d in dims)
    updates = {
        k: ds[k].values.astype(object) if ds[k].dtype.kind in "UO" else ds[k].values.copy()
        for k in ds.data_vars
        if tuple(ds[k].dims[: len(dims)]) == tuple(dims)
    }
    for rec in read_parts(parts):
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


# ------------------------------------------------------------------- the journal of parts

SCENE_KINDS = ("sweep", "stability_map")


def _case_var(ds) -> str:
    """The text variable that is empty where a case is not computed yet."""
    return "status" if "status" in ds else "kind"


def parts_dir(store: Path) -> Path:
    return store.with_name(store.name + ".parts")


def write_part(parts: Path, rec: dict) -> None:
    """One finished case as its own file, atomically."""
    arrays = {f"series__{k}": v for k, v in rec["series"].items()}
    summary = json.dumps(rec["summary"], default=float)
    tmp = parts / f".case-{rec['flat']:08d}.tmp.npz"
    np.savez(tmp, summary=np.array(summary), flat=np.array(rec["flat"]), **arrays)
    os.replace(tmp, parts / f"case-{rec['flat']:08d}.npz")


def read_parts(parts: Path):
    """Finished cases from a parts folder (a torn or foreign file is skipped)."""
    if not parts.is_dir():
        return
    for f in sorted(parts.glob("case-*.npz")):
        try:
            with np.load(f, allow_pickle=False) as z:
                rec = {
                    "flat": int(z["flat"]),
                    "summary": json.loads(str(z["summary"])),
                    "series": {k[8:]: z[k] for k in z.files if k.startswith("series__")},
                }
        except Exception:  # noqa: BLE001  (a half-written file from a kill)
            continue
        yield rec


# ------------------------------------------------------------------- the layout of a scene


class Table:
    """Every case of a scene in memory (NaN / "" where not computed): the store's layout.

    A dynamic scene holds the steady-state scalars of the schema and the series its outputs
    ask for; a scene without U holds the linear outputs."""

    def __init__(self, scene: Scene):
        self.scene = scene
        shape = self.shape = scene.shape
        if scene.stability_only:
            scalars = [
                o
                for o in schema.linear_outputs()
                if o.name != "U_cr_truncation" or scene.config["numerics"]["truncation"]
            ]
        else:
            scalars = [o for o in schema.steady_scalars()]  # fmt: skip
        self.num = {o.name: np.full(shape, np.nan) for o in scalars if o.dtype != "s"}
        self.txt = {o.name: np.full(shape, "", dtype=object) for o in scalars if o.dtype == "s"}
        self.done_mask = np.zeros(shape, dtype=bool)
        n_phase = scene.config["settle"]["n_phase"]
        self.series = {}
        extent = {"phase": n_phase, "s": schema.S_POINTS}
        for o in schema.series_of(scene.outputs):
            self.series[o.name] = np.full(shape + tuple(extent[d] for d in o.dims), np.nan)
        self.phase = np.arange(n_phase) / n_phase
        self.s = np.linspace(0.0, 1.0, schema.S_POINTS)
        self.linear = {}
        if "linear_ucr" in scene.outputs and not scene.stability_only:
            self.linear = runner.line_stability(scene)

    def done(self, flat: int) -> bool:
        return bool(self.done_mask.flat[flat])

    def add(self, rec: dict) -> tuple:
        idx = np.unravel_index(rec["flat"], self.shape) if self.shape else ()
        for k, v in rec["summary"].items():
            if k in self.num:
                self.num[k][idx] = np.nan if v is None else float(v)
            elif k in self.txt:
                self.txt[k][idx] = "" if v is None else str(v)
        for k, v in rec["series"].items():
            if k in self.series:
                self.series[k][idx] = v
        self.done_mask[idx] = True
        return idx

    @property
    def kind(self) -> str:
        return "stability_map" if self.scene.stability_only else "sweep"

    def dataset(self) -> xr.Dataset:
        sc = self.scene
        dims = list(sc.axes) + (["direction"] if sc.directions else [])
        coords = {
            k: np.asarray(v, dtype=float if k != "modes" else int) for k, v in sc.axes.items()
        }
        if sc.directions:
            coords["direction"] = np.array(sc.directions, dtype=str)
        data = {k: (dims, v) for k, v in self.num.items()}
        data.update({k: (dims, v.astype(str)) for k, v in self.txt.items()})
        for k, v in self.series.items():
            data[k] = (dims + list(SERIES_DIMS[k]), v)
            for d in SERIES_DIMS[k]:
                coords[d] = self.phase if d == "phase" else self.s
        data.update(self.linear)
        ds = xr.Dataset(data, coords=coords)
        inputs = _fixed_inputs(sc)
        if sc.stability_only:
            U_max, dU = runner.linear_search(sc.config)
            inputs |= {"U_max": U_max, "dU": dU}
        ds = labelled(ds, kind=self.kind, inputs=inputs)
        ds.attrs.update(
            scene=sc.source,
            config=json.dumps(sc.config, sort_keys=True, default=str),
            scene_hash=sc.hash(),
            numerics=json.dumps(sc.config["numerics"], sort_keys=True),
            outputs=",".join(sc.outputs),
        )
        return ds

    def load(self, ds) -> int:
        """Take the finished cases of an existing store; returns how many."""
        have = ds[_case_var(ds)].values.astype(str) != ""
        for k in self.num:
            if k in ds:
                self.num[k][have] = ds[k].values[have]
        for k in self.txt:
            if k in ds:
                self.txt[k][have] = ds[k].values.astype(str)[have]
        for k in self.series:
            if k in ds:
                self.series[k][have] = ds[k].values[have]
        self.done_mask |= have
        return int(have.sum())

    def report(self) -> dict:
        """Counts by status (or kind of instability) and the largest truncation estimates."""
        counts: dict = {}
        for s in self.txt[_count_var(self)].ravel():
            if s:
                counts[s] = counts.get(s, 0) + 1
        out = {"counts": counts, "complete": bool(self.done_mask.all())}
        for key, arr in (("truncation_max", self.num.get("truncation_error")),
                         ("ucr_truncation_max", self.num.get("U_cr_truncation",
                          self.linear.get("U_cr_truncation", (None, None))[1]))):  # fmt: skip
            finite = arr[np.isfinite(arr)] if arr is not None else np.empty(0)
            out[key] = float(finite.max()) if finite.size else None
        return out

    def flush(self) -> None:
        """Nothing to write (a Table in memory)."""

    def finish(self) -> dict:
        return self.report()


def _count_var(table: Table) -> str:
    return "status" if "status" in table.txt else "kind"


def _fixed_inputs(scene: Scene) -> dict:
    c = scene.config
    out = dict(c["pipe"]) | dict(c["field"]) | {"n": c["pattern"]["n"]}
    out.update({k: v for k, v in c["numerics"].items()})
    return {k: v for k, v in out.items() if k not in scene.axes}


class SweepSink(Table):
    """A Table that journals each record and rewrites the store file from memory."""

    def __init__(self, scene: Scene, store: Path, resume: bool, force: bool):
        super().__init__(scene)
        self.store = store = Path(store)
        self.parts = parts = parts_dir(store)
        exists = store.exists() or parts.exists()
        if exists and not (resume or force):
            raise StoreError(f"{store}: exists; --resume to finish it, --force to start over")
        if exists and resume:
            if store.exists():
                ds = open_store(store, kind=self.kind, merge_parts=False)
                if ds.attrs.get("scene_hash") != scene.hash():
                    raise StoreError(f"{store}: holds a different scene; --force to overwrite it")
                self.load(ds)
            elif parts.exists():
                meta = parts / "scene.json"
                if (
                    not meta.exists()
                    or json.loads(meta.read_text()).get("scene_hash") != scene.hash()
                ):
                    raise StoreError(f"{parts}: parts of a different scene; --force to start over")
            for rec in read_parts(parts):
                Table.add(self, rec)
        if force and parts.exists():
            shutil.rmtree(parts)
        parts.mkdir(parents=True, exist_ok=True)
        (parts / "scene.json").write_text(
            json.dumps({"scene_hash": scene.hash(), "path": scene.path})
        )

    def add(self, rec: dict) -> tuple:
        write_part(self.parts, rec)
        return super().add(rec)

    def flush(self) -> None:
        write_dataset(self.dataset(), self.store)

    def finish(self) -> dict:
        out = self.report()
        if out["complete"]:
            shutil.rmtree(self.parts, ignore_errors=True)
        return out | {"store": str(self.store)}


def run_sweep(
    scene: Scene,
    store: str | Path,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    quiet: bool = False,
    stream=None,
    write_every: float = 10.0,
) -> dict:
    """Run (or finish) a scene into a store; returns a summary (counts by status, wall time)."""
    sink = SweepSink(scene, Path(store), resume, force)
    return runner.run(scene, sink, workers=workers, scheduler=scheduler, quiet=quiet,
                      stream=stream, write_every=write_every)  # fmt: skip


# ------------------------------------------------------------ maps and loci from the library


def _axes_scene(axes: dict, pipe, field, pattern, numerics, truncation: bool, U_max, dU):
    """A scene without U over `axes` around the given objects (the library's entry to the
    pipeline; `hmspipe stability` builds the same from its flags)."""
    from .config import scene_from_flags

    sections = {f"pipe.{k}": v for k, v in as_dict(pipe).items()}
    sections |= {"field.P": field.P, "field.angle_deg": math.degrees(field.angle)}
    sections |= {"pattern.n": schema.UNIFORM if pattern.n is None else pattern.n}
    sections |= {f"numerics.{k}": v for k, v in as_dict(numerics).items()}
    sections["numerics.truncation"] = bool(truncation)
    sweep = {k: [schema.UNIFORM if v == math.inf else float(v) for v in vals]
             for k, vals in axes.items()}  # fmt: skip
    scene = scene_from_flags(sections, sweep, ["linear_ucr"])
    scene.config["linear"] = {"U_max": U_max, "dU": dU}
    return scene


def stability_map(
    axes: dict,
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
    U_max: float = 30.0,
    dU: float = 0.05,
    truncation: bool = False,
) -> xr.Dataset:
    """U_cr, frequency, kind and branch over the outer product of `axes` (Figs. 4 and 5), as
    a `stability_map` Dataset; n = inf stands for uniform magnetization."""
    unknown = [k for k in axes if k == "U" or k not in schema.AXES]
    if unknown:
        raise ValueError(f"cannot map over {unknown}; axes are {', '.join(schema.AXES[1:])}")
    scene = _axes_scene(axes, pipe or Pipe(), field or Field(), pattern or Pattern(),
                        numerics or Numerics(), truncation, U_max, dU)  # fmt: skip
    table = Table(scene)
    runner.run(scene, table, quiet=True)
    return table.dataset()


def eigenvalue_loci(
    U,
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
) -> xr.Dataset:
    """Eigenvalue branches Omega(U) of the upper half plane (Argand diagram, mode = 1..N)."""
    from .stability import LinearStability

    pipe, field = pipe or Pipe(), field or Field()
    pattern, numerics = pattern or Pattern(), numerics or Numerics()
    U = np.asarray(U, dtype=float)
    om = LinearStability(pipe, field, pattern, numerics).loci(U)
    ds = xr.Dataset(
        {"Omega_real": (("U", "mode"), om.real), "Omega_imag": (("U", "mode"), om.imag)},
        coords={"U": U, "mode": np.arange(1, om.shape[1] + 1)},
    )
    inputs = as_dict(pipe, field, pattern) | {"modes": numerics.modes, "roots": numerics.roots}
    return labelled(ds, kind="eigenvalue_loci", inputs=inputs)


def case_inputs(config: dict, values: dict) -> dict:
    """The inputs attribute of a one-case store: the parameters as run."""
    pipe, field, pattern, numerics, _ = case_objects(config, values)
    return as_dict(pipe, field, pattern, numerics) | {"U": values["U"]}
