"""The store of a scene: its layout, the file written in place case by case, and run_sweep.

A scene's store is created whole before the first case runs: every variable of its layout
(hmspipe.schema: the steady-state scalars, the series its outputs ask for; for a scene
without U the linear outputs), NaN or "" where not computed yet, chunked along the cases and
checksummed. Finished cases go first to the journal (journal.py), then, every couple of
seconds, into their slices of the file: a write costs O(the cases written), not O(store),
and `xarray.open_dataset` on the file sees every case finished a few seconds before.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import xarray as xr

from .. import runner, schema
from ..config import Scene
from ..errors import StoreError
from .files import (
    SERIES_DIMS,
    case_var,
    labelled,
    open_store,
    provenance,
    publish,
    temporary_beside,
)
from .journal import Journal, StoreLock, clean_temporaries, journal_path

TEXT_WIDTH = {
    "status": 16,
    "kind": 32,
    "integrator": 32,
    "reason": 256,
    "direction": 8,
    "motion": 16,
}
CHUNK_CASES = 1024  # cases per chunk of a scalar variable
CHUNK_SERIES_BYTES = 1 << 18  # bytes per chunk of a series variable


def parts_dir(store: Path) -> Path:
    """The folder of parts that earlier versions journaled a sweep into (removed by --force)."""
    return store.with_name(store.name + ".parts")


class Layout:
    """What the store of a scene holds: case dimensions, coordinates and variables."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.kind = "stability_map" if scene.stability_only else "sweep"
        self.dims = list(scene.axes) + (["direction"] if scene.directions else [])
        self.shape = scene.shape
        if scene.stability_only:
            outs = [
                o
                for o in schema.linear_outputs()
                if o.name != "U_cr_truncation" or scene.config["numerics"]["truncation"]
            ]
        else:
            outs = list(schema.steady_scalars())  # fmt: skip
        self.numbers = [o.name for o in outs if o.dtype != "s"]
        self.texts = [o.name for o in outs if o.dtype == "s"]
        n_phase = scene.config["settle"]["n_phase"]
        self.extent = {"phase": n_phase, "s": schema.S_POINTS, "section": schema.SECTION_POINTS}
        self.series = {o.name: o.dims for o in schema.series_of(scene.outputs)}
        self.count_var = "status" if "status" in self.texts else "kind"

    def coords(self) -> dict:
        sc = self.scene
        out = {k: np.asarray(v, dtype=float if k != "modes" else int) for k, v in sc.axes.items()}
        if sc.directions:
            out["direction"] = np.array(sc.directions, dtype=str)
        if any("phase" in d for d in self.series.values()):
            out["phase"] = np.arange(self.extent["phase"]) / self.extent["phase"]
        if any("s" in d for d in self.series.values()):
            out["s"] = np.linspace(0.0, 1.0, schema.S_POINTS)
        if any("section" in d for d in self.series.values()):
            out["section"] = np.arange(schema.SECTION_POINTS)
        return out

    def inputs(self) -> dict:
        c = self.scene.config
        out = dict(c["pipe"]) | dict(c["field"]) | {"n": c["pattern"]["n"]}
        out.update(dict(c["numerics"]))
        out = {k: v for k, v in out.items() if k not in self.scene.axes}
        if self.scene.stability_only:
            U_max, dU = runner.linear_search(c)
            out |= {"U_max": U_max, "dU": dU}
        return out

    def attrs(self) -> dict:
        sc = self.scene
        return {
            "scene": sc.source,
            "config": json.dumps(sc.config, sort_keys=True, default=str),
            "scene_hash": sc.hash(),
            "numerics": json.dumps(sc.config["numerics"], sort_keys=True),
            "outputs": ",".join(sc.outputs),
        }

    def series_shape(self, name: str) -> tuple[int, ...]:
        return tuple(self.extent[d] for d in self.series[name])

    def bytes_per_case(self) -> int:
        """Bytes of one case in the file (before compression)."""
        text = sum(TEXT_WIDTH.get(t, 64) for t in self.texts)
        series = sum(8 * int(np.prod(self.series_shape(k))) for k in self.series)
        return 8 * len(self.numbers) + text + series


def _chunks(shape: tuple[int, ...], per_chunk: int) -> tuple[int, ...]:
    """Chunk shape over the case dimensions holding about per_chunk cases, trailing first
    (cases finish roughly in C order, so a flush touches few chunks)."""
    out = [1] * len(shape)
    room = max(per_chunk, 1)
    for i in range(len(shape) - 1, -1, -1):
        take = min(shape[i], room)
        out[i] = max(take, 1)
        room //= max(shape[i], 1)
        if room < 1:
            break
    return tuple(out)


class SweepFile:
    """The store file of a scene, created whole and then written in place."""

    def __init__(self, path: Path, layout: Layout):
        self.path, self.layout = Path(path), layout

    def create(self, linear: dict | None = None) -> None:
        """Write the empty layout (to a temporary name, then into place)."""
        import h5netcdf

        lay = self.layout
        tmp = temporary_beside(self.path)
        try:
            with h5netcdf.File(tmp, "w", libver="latest") as f:
                coords = lay.coords()
                f.dimensions = {d: len(v) for d, v in coords.items()}
                for name, values in coords.items():
                    if values.dtype.kind == "U":
                        v = f.create_variable(name, (name,), f"S{TEXT_WIDTH.get(name, 64)}",
                                              data=np.char.encode(values))  # fmt: skip
                        v.attrs["_Encoding"] = "utf-8"
                    else:
                        v = f.create_variable(name, (name,), values.dtype, data=values)
                    v.attrs.update(schema.attrs_of(name) or {})
                dims = tuple(lay.dims)
                chunks = _chunks(lay.shape, CHUNK_CASES) if dims else None
                filters = {"fletcher32": True} if dims else {}
                for name in lay.numbers:
                    v = f.create_variable(name, dims, "f8", fillvalue=np.nan, chunks=chunks,
                                          **filters)  # fmt: skip
                    v.attrs.update(schema.attrs_of(name))
                for name in lay.texts:
                    v = f.create_variable(name, dims, f"S{TEXT_WIDTH.get(name, 64)}",
                                          chunks=chunks, compression="gzip" if dims else None,
                                          shuffle=bool(dims), **filters)  # fmt: skip
                    v.attrs.update(schema.attrs_of(name) | {"_Encoding": "utf-8"})
                for name, extra in lay.series.items():
                    ext = lay.series_shape(name)
                    per = max(1, CHUNK_SERIES_BYTES // (8 * int(np.prod(ext))))
                    v = f.create_variable(name, dims + extra, "f8", fillvalue=np.nan,
                                          chunks=_chunks(lay.shape, per) + ext,
                                          fletcher32=True)  # fmt: skip
                    v.attrs.update(schema.attrs_of(name))
                for name, (vdims, arr) in (linear or {}).items():
                    if arr.dtype.kind in "UO":
                        v = f.create_variable(name, tuple(vdims), f"S{TEXT_WIDTH.get(name, 64)}",
                                              data=np.char.encode(arr.astype(str)))  # fmt: skip
                        v.attrs["_Encoding"] = "utf-8"
                    else:
                        v = f.create_variable(name, tuple(vdims), "f8", data=arr)
                    v.attrs.update(schema.attrs_of(name))
                inputs = json.dumps(lay.inputs(), sort_keys=True, default=str)
                f.attrs.update(hmspipe_kind=lay.kind, inputs=inputs, **provenance(), **lay.attrs())
            publish(tmp, self.path)
        except OSError as exc:
            raise StoreError(f"{self.path}: cannot write ({exc.strerror or exc})") from None
        finally:
            Path(tmp).unlink(missing_ok=True)

    def write(self, records: list[dict]) -> None:
        """Write whole records into their slices of the file."""
        if not records:
            return

        lay = self.layout
        records = sorted(records, key=lambda r: r["flat"])
        flats = np.array([r["flat"] for r in records])
        mask = np.zeros(lay.shape, dtype=bool)
        mask.flat[flats] = True
        try:
            f = _open_for_writing(self.path)
            with f:
                for name in lay.numbers:
                    vals = np.array([_number(r["summary"].get(name)) for r in records])
                    _put(f[name], mask, vals)
                for name in lay.texts:
                    width = TEXT_WIDTH.get(name, 64)
                    vals = np.array([_text(r["summary"].get(name), width) for r in records],
                                    dtype=f"S{width}")  # fmt: skip
                    _put(f[name], mask, vals)
                for name in lay.series:
                    _put_series(f[name], lay.shape, [r for r in records if name in r["series"]],
                                name)  # fmt: skip
        except OSError as exc:
            raise StoreError(f"{self.path}: cannot write ({exc})") from None


def _open_for_writing(path: Path):
    """The file for in-place writes, whoever reads it: other processes' locks are ignored
    (locking=False), and a Dataset this process still has open is closed first (HDF5 does
    not open one file twice in one process with different modes)."""
    import h5py

    try:
        return h5py.File(path, "r+", locking=False)
    except OSError as exc:
        if "already open" not in str(exc):
            raise
    from xarray.backends.file_manager import FILE_CACHE

    FILE_CACHE.clear()
    return h5py.File(path, "r+", locking=False)


def _put_series(dset, shape, records, name) -> None:
    """Series of records (sorted by flat index) into their slices, one write per run of
    cases that differ in the last case index only (cases finish roughly in order, so a
    flush is a few writes, not one per case)."""
    if not records:
        return
    if not shape:
        dset[()] = records[0]["series"][name]
        return
    idx = np.array(np.unravel_index([r["flat"] for r in records], shape)).T
    start = 0
    for k in range(1, len(records) + 1):
        if k < len(records) and np.array_equal(idx[k, :-1], idx[start, :-1]):
            continue
        lead = tuple(int(i) for i in idx[start, :-1])
        last = [int(i) for i in idx[start:k, -1]]
        block = np.stack([records[j]["series"][name] for j in range(start, k)])
        dset[lead + (last,)] = block
        start = k


def _put(dset, mask, vals) -> None:
    if mask.ndim == 0:
        dset[()] = vals[0]
    else:
        dset[mask] = vals


def _number(v) -> float:
    if v is None:
        return np.nan
    return float(v)


def _text(v, width: int) -> bytes:
    return ("" if v is None else str(v)).encode()[:width]


class Table:
    """Every case of a scene in memory (NaN / "" where not computed): a sink for the runner
    when no file is wanted (maps printed by `hmspipe stability`, the library's maps)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.layout = lay = Layout(scene)
        shape = self.shape = lay.shape
        self.num = {k: np.full(shape, np.nan) for k in lay.numbers}
        self.txt = {k: np.full(shape, "", dtype=object) for k in lay.texts}
        self.series = {k: np.full(shape + lay.series_shape(k), np.nan) for k in lay.series}
        self.done_mask = np.zeros(shape, dtype=bool)
        self.linear = {}
        if "linear_ucr" in scene.outputs and not scene.stability_only:
            self.linear = runner.line_stability(scene)

    def done(self, flat: int) -> bool:
        return bool(self.done_mask.flat[flat])

    def n_done(self) -> int:
        return int(self.done_mask.sum())

    def add(self, rec: dict) -> None:
        idx = np.unravel_index(rec["flat"], self.shape) if self.shape else ()
        for k, v in rec["summary"].items():
            if k in self.num:
                self.num[k][idx] = _number(v)
            elif k in self.txt:
                self.txt[k][idx] = "" if v is None else str(v)
        for k, v in rec["series"].items():
            if k in self.series:
                self.series[k][idx] = v
        self.done_mask[idx] = True

    def dataset(self) -> xr.Dataset:
        lay = self.layout
        coords = lay.coords()
        data = {k: (lay.dims, v) for k, v in self.num.items()}
        data.update({k: (lay.dims, v.astype(str)) for k, v in self.txt.items()})
        for k, v in self.series.items():
            data[k] = (lay.dims + list(SERIES_DIMS[k]), v)
        data.update(self.linear)
        ds = labelled(xr.Dataset(data, coords=coords), kind=lay.kind, inputs=lay.inputs())
        ds.attrs.update(lay.attrs())
        return ds

    def flush(self) -> None:
        """Nothing to write (a Table in memory)."""

    def finish(self) -> dict:
        return _report(self.txt[self.layout.count_var], self.num, self.linear, self.done_mask)


def verify(path: Path, block_bytes: int = 1 << 24) -> None:
    """Read every dataset of a store in blocks (so memory stays O(block), not O(store)):
    HDF5 checks each chunk's Fletcher-32 sum on reading. StoreError if one fails."""
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            for dset in f.values():
                if not isinstance(dset, h5py.Dataset) or dset.shape == ():
                    continue
                row = max(1, int(np.prod(dset.shape[1:])) * dset.dtype.itemsize)
                step = max(1, block_bytes // row)
                for i in range(0, dset.shape[0], step):
                    dset[i : i + step]
    except OSError as exc:
        raise StoreError(f"{path}: damaged (a checksum does not match: {exc})") from None


def _report(texts, num: dict, linear: dict, done) -> dict:
    """Counts by status (or kind of instability) and the largest truncation estimates."""
    counts: dict = {}
    for s in texts.ravel():
        if s:
            counts[s] = counts.get(s, 0) + 1
    out = {"counts": counts, "complete": bool(np.all(done))}
    ucr = num.get("U_cr_truncation")
    if ucr is None and "U_cr_truncation" in linear:
        ucr = linear["U_cr_truncation"][1]
    for key, arr in (("truncation_max", num.get("truncation_error")), ("ucr_truncation_max", ucr)):
        finite = arr[np.isfinite(arr)] if arr is not None else np.empty(0)
        out[key] = float(finite.max()) if finite.size else None
    return out


class SweepSink:
    """The runner's sink for a scene's store file: journal first, then the file in place.

    Holds the store's lock from creation to close(); keeps in memory only what the summary
    needs (which cases are done, their status, the truncation estimates)."""

    def __init__(self, scene: Scene, store: Path, resume: bool = False, force: bool = False):
        self.scene, self.store = scene, Path(store)
        self.layout = Layout(scene)
        self.file = SweepFile(self.store, self.layout)
        self.lock = StoreLock(self.store)
        self.lock.acquire()
        try:
            self._open(resume, force)
        except BaseException:
            self.lock.release()
            raise
        self.pending: list[dict] = []
        self.write_log: list[tuple[int, float]] = []  # (cases, seconds) of each write
        self.journal_seconds = 0.0

    def _open(self, resume: bool, force: bool) -> None:
        store, scene, lay = self.store, self.scene, self.layout
        clean_temporaries(store)
        journal = self.journal = Journal(journal_path(store), scene.hash())
        legacy = parts_dir(store)
        exists = store.exists() or journal.path.exists() or legacy.exists()
        if exists and not (resume or force):
            raise StoreError(f"{store}: exists; --resume to finish it, --force to start over")
        shape = lay.shape
        self.done_mask = np.zeros(shape, dtype=bool)
        self.texts = np.full(shape, "", dtype=object)
        self.num = {k: np.full(shape, np.nan) for k in ("truncation_error", "U_cr_truncation")
                    if k in lay.numbers}  # fmt: skip
        self.linear = {}
        if force or not exists:
            for p in (store, journal.path):
                p.unlink(missing_ok=True)
            shutil.rmtree(legacy, ignore_errors=True)
            self._create()
            return
        head = Journal.header_of(journal.path) if journal.path.exists() else None
        if journal.path.exists() and (head is None or head.get("scene_hash") != scene.hash()):
            raise StoreError(f"{journal.path}: journal of a different scene; --force to start over")
        ds = None
        if store.exists():
            try:
                ds = open_store(store, kind=lay.kind, merge_parts=False)
            except StoreError:
                if head is None:
                    raise
            if ds is not None and ds.attrs.get("scene_hash") != scene.hash():
                raise StoreError(f"{store}: holds a different scene; --force to overwrite it")
        if ds is None:  # a journal without a readable file: rebuild the file from it
            store.unlink(missing_ok=True)
            self._create(journal_exists=True)
        else:
            self._load(ds)
        if head is None:
            journal.create()
            journal.open_for_append()
            return
        batch: list[dict] = []
        end = None
        for rec, end in journal.scan():  # noqa: B007  (end: where the whole records stop)
            if not self.done(rec["flat"]):
                self._note(rec)
                batch.append(rec)
                if len(batch) >= 4096:
                    self.file.write(batch)
                    batch = []
        self.file.write(batch)
        journal.open_for_append(end)

    def _create(self, journal_exists: bool = False) -> None:
        if "linear_ucr" in self.scene.outputs and not self.scene.stability_only:
            self.linear = runner.line_stability(self.scene)
        self.file.create(self.linear)
        if not journal_exists:
            self.journal.create()
            self.journal.open_for_append()

    def _load(self, ds) -> None:
        have = ds[case_var(ds)].values.astype(str) != ""
        self.done_mask |= have
        self.texts[have] = ds[self.layout.count_var].values.astype(str)[have]
        for k in self.num:
            if k in ds:
                self.num[k][have] = ds[k].values[have]
        if "U_cr_truncation" in ds and "U_cr_truncation" not in self.num:
            self.linear["U_cr_truncation"] = (ds["U_cr_truncation"].dims,
                                              ds["U_cr_truncation"].values)  # fmt: skip

    def _note(self, rec: dict) -> None:
        idx = np.unravel_index(rec["flat"], self.layout.shape) if self.layout.shape else ()
        self.done_mask[idx] = True
        self.texts[idx] = str(rec["summary"].get(self.layout.count_var) or "")
        for k in self.num:
            self.num[k][idx] = _number(rec["summary"].get(k))

    def done(self, flat: int) -> bool:
        return bool(self.done_mask.flat[flat])

    def n_done(self) -> int:
        return int(self.done_mask.sum())

    def add(self, rec: dict) -> None:
        t = time.perf_counter()
        self.journal.append(rec)
        self.journal_seconds += time.perf_counter() - t
        self._note(rec)
        self.pending.append(rec)

    def flush(self) -> None:
        if not self.pending:
            return
        t = time.perf_counter()
        self.file.write(self.pending)
        self.write_log.append((len(self.pending), time.perf_counter() - t))
        self.pending = []

    def finish(self) -> dict:
        self.flush()
        out = _report(self.texts, self.num, self.linear, self.done_mask)
        if out["complete"]:
            verify(self.store)  # every chunk read back: its checksum holds
            self.journal.remove()
        self.close()
        return out | {"store": str(self.store)}

    def close(self) -> None:
        self.journal.close()
        self.lock.release()


# --------------------------------------------------------------------- guards and the entry


MAX_CASES = 2_000_000
MAX_MEMORY = 2 << 30  # bytes the parent may plan to hold


def estimate(scene: Scene, in_memory: bool = False) -> dict:
    """Cases, parent memory and file size a scene needs, from its shape alone."""
    lay = Layout(scene)
    cases = math.prod(lay.shape) if lay.shape else 1
    per_case = 200 + (lay.bytes_per_case() if in_memory else 0)  # done mask, status, task
    return {"cases": cases, "memory": cases * per_case, "file": cases * lay.bytes_per_case()}


def check_size(scene: Scene, max_cases: int | None = None, in_memory: bool = False,
               where: Path | None = None) -> dict:  # fmt: skip
    """Refuse a scene too large to run before anything starts (one line naming the scene)."""
    est = estimate(scene, in_memory)
    limit = max_cases or MAX_CASES
    name = scene.path or "the scene"
    if est["cases"] > limit:
        raise StoreError(f"{name}: {est['cases']:,} cases are more than the limit of "
                         f"{limit:,} (--max-cases raises it)")  # fmt: skip
    if est["memory"] > MAX_MEMORY * max(1, limit // MAX_CASES):
        raise StoreError(f"{name}: {est['cases']:,} cases need about "
                         f"{est['memory'] / 2**30:.1f} GiB of memory to run")  # fmt: skip
    if where is not None:
        free = shutil.disk_usage(where).free
        if est["file"] > free:
            raise StoreError(f"{name}: the store needs about {est['file'] / 2**30:.1f} GiB, "
                             f"{free / 2**30:.1f} GiB are free in {where}")  # fmt: skip
    return est


def check_writable(path: Path) -> None:
    """Refuse an output that cannot be written, before anything is computed: the folder is
    made if missing and a temporary file is created in it (the only test that holds for
    read-only file systems and for root alike)."""
    import os
    import tempfile

    target = Path(path)
    if target.is_dir():
        raise StoreError(f"{path}: is a folder")
    folder = target.parent if str(target.parent) else Path(".")
    if folder.exists() and not folder.is_dir():
        raise StoreError(f"{path}: cannot write there ({folder} is a file, not a folder)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise StoreError(f"{path}: cannot write there ({exc.strerror or exc})") from None
    if target.exists() and not os.access(target, os.W_OK):
        raise StoreError(f"{path}: the file is not writable")


def run_sweep(
    scene: Scene,
    store: str | Path,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    quiet: bool = False,
    stream=None,
    write_every: float = 2.0,
    max_cases: int | None = None,
) -> dict:
    """Run (or finish) a scene into a store; returns a summary (counts by status, wall time).

    Before anything is computed or written: the target is checked writable, the scene's size
    against the limits, and the executor reached (a Dask scheduler that does not answer is
    a one-line error)."""
    store = Path(store)
    check_writable(store)
    if scene.config.get("method") == "continuation":
        return run_continuation(scene, store, workers, scheduler, resume or force, quiet)
    check_size(scene, max_cases, where=store.parent if str(store.parent) else Path("."))
    pool = runner.Pool(workers, scheduler, steady=not scene.stability_only)
    try:
        sink = SweepSink(scene, store, resume, force)
        try:
            return runner.run(scene, sink, pool=pool, quiet=quiet, stream=stream,
                              write_every=write_every)  # fmt: skip
        finally:
            sink.close()
    finally:
        pool.close()


def run_continuation(scene: Scene, store: Path, workers: int = 1, scheduler: str | None = None,
                     overwrite: bool = False, quiet: bool = False) -> dict:  # fmt: skip
    """A scene with `method: continuation`: each line (a combination of the axes other than
    U) continued over the U axis's range (hmspipe.orbits), the lines in parallel, into one
    `branches` store. A line is one task: a killed run recomputes its lines (--force)."""
    import itertools

    from .branches import branches_dataset
    from .files import write_dataset

    t0 = time.perf_counter()
    if store.exists() and not overwrite:
        raise StoreError(f"{store}: exists; --force to compute the branches again")
    U = scene.axes["U"]
    axes = {k: v for k, v in scene.axes.items() if k != "U"}
    names = list(axes)
    jobs = {idx: {k: axes[k][i] for k, i in zip(names, idx, strict=True)}
            for idx in itertools.product(*(range(len(v)) for v in axes.values()))}  # fmt: skip
    pool = runner.Pool(workers, scheduler, steady=True)
    lines = {}
    with StoreLock(store):
        try:
            if pool.serial:
                for idx, values in jobs.items():
                    lines[idx] = runner.continuation_result(scene.config, values, (min(U), max(U)))
            else:
                ex = pool.start()
                span = (min(U), max(U))
                futures = {ex.submit(runner.continuation_result, scene.config, values, span): idx
                           for idx, values in jobs.items()}  # fmt: skip
                for fut, idx in futures.items():
                    lines[idx] = fut.result()
        finally:
            pool.close()
        inputs = Layout(scene).inputs() | {"U_range": [min(U), max(U)]}
        ds = branches_dataset(lines, axes, inputs, runner.n_multipliers(scene))
        ds.attrs.update(Layout(scene).attrs())
        write_dataset(ds, store)
    bifs = sum(len(b.bifurcations) for b in lines.values())
    return {"store": str(store), "cases": len(lines), "computed": len(lines),
            "counts": {"branch lines": len(lines), "bifurcations": bifs}, "complete": True,
            "wall_s": time.perf_counter() - t0, "interrupted": False}  # fmt: skip
