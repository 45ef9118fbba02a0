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
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

from .. import schema
from ..config import Scene, linear_search
from ..errors import StoreError
from .files import SERIES_DIMS, case_var, labelled, open_store, provenance
from .guards import shown, store_kind
from .hdf import (
    DiskFull,
    add_variable,
    check_heaps,
    free_text,
    is_disk_full,
    open_in_place,
    publish,
    seal,
    size_text,
    temporary_beside,
    unraisable_as_errors,
    verify,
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
INTEGER = {"i": "i4", "b": "i1"}  # stored types of integer and flag outputs (0 where none)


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
        self.numbers = [o.name for o in outs if o.dtype == "f"]
        self.integers = {o.name: INTEGER[o.dtype] for o in outs if o.dtype in INTEGER}
        self.texts = [o.name for o in outs if o.dtype == "s"]
        n_phase = scene.config["settle"]["n_phase"]
        self.extent = {"phase": n_phase, "s": schema.S_POINTS, "section": schema.SECTION_POINTS,
                       "crossing": schema.MAX_CROSSINGS}  # fmt: skip
        series = schema.linear_series() if scene.stability_only else schema.series_of(
            scene.outputs)  # fmt: skip
        self.series = {o.name: o.dims for o in series}
        self.count_var = "status" if "status" in self.texts else "kind"

    def coords(self) -> dict:
        sc = self.scene
        kinds = {"modes": int, "pattern": str}
        out = {k: np.asarray(v, dtype=kinds.get(k, float)) for k, v in sc.axes.items()}
        if sc.directions:
            out["direction"] = np.array(sc.directions, dtype=str)
        if any("phase" in d for d in self.series.values()):
            out["phase"] = np.arange(self.extent["phase"]) / self.extent["phase"]
        if any("s" in d for d in self.series.values()):
            out["s"] = np.linspace(0.0, 1.0, schema.S_POINTS)
        if any("section" in d for d in self.series.values()):
            out["section"] = np.arange(schema.SECTION_POINTS)
        if any("crossing" in d for d in self.series.values()):
            out["crossing"] = np.arange(schema.MAX_CROSSINGS)
        return out

    def labels(self) -> dict:
        """Coordinates beside a pattern axis (name -> (dim, values)): along n the patterns'
        labels ('uniform', '1 - s^5'), along pattern the n of those in the paper's family
        (inf: uniform; NaN: another pattern), so that a plain netCDF reader sees both."""
        return pattern_labels(self.scene.axes)

    def inputs(self) -> dict:
        c = self.scene.config
        out = dict(c["pipe"]) | dict(c["field"]) | {"n": c["pattern"]["n"]}
        out.update(dict(c["numerics"]))
        out = {k: v for k, v in out.items() if k not in self.scene.axes}
        if self.scene.stability_only:
            U_max, dU = linear_search(c)
            out |= {"U_max": U_max, "dU": dU}
        return out

    def attrs(self) -> dict:
        sc = self.scene
        return {
            "scene": sc.source,
            "config": json.dumps(sc.config, sort_keys=True, default=str),
            "scene_hash": sc.hash(),
            "case_dims": json.dumps(self.dims),
            "numerics": json.dumps(sc.config["numerics"], sort_keys=True),
            "outputs": ",".join(sc.outputs),
        }

    def series_shape(self, name: str) -> tuple[int, ...]:
        return tuple(self.extent[d] for d in self.series[name])

    def bytes_per_case(self) -> int:
        """Bytes of one case in the file (before compression)."""
        text = sum(TEXT_WIDTH.get(t, 64) for t in self.texts)
        series = sum(8 * int(np.prod(self.series_shape(k))) for k in self.series)
        return 8 * (len(self.numbers) + len(self.integers)) + text + series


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


def pattern_labels(axes: dict) -> dict:
    """See Layout.labels."""
    from ..params import Pattern

    if "n" in axes:
        pats = [Pattern(n=v) for v in axes["n"]]
        return {"pattern": ("n", np.array([p.label for p in pats], dtype=str))}
    if "pattern" in axes:
        pats = [Pattern.parse(v) for v in axes["pattern"]]
        return {"n": ("pattern", np.array([p.degree for p in pats], dtype=float))}
    return {}


class SweepFile:
    """The store file of a scene, created whole and then written in place (store.hdf)."""

    def __init__(self, path: Path, layout: Layout):
        self.path, self.layout = Path(path), layout

    def create(self, linear: dict | None = None) -> None:
        """Write the empty layout (to a temporary name, then into place)."""
        import h5netcdf

        lay = self.layout
        if not lay.dims:
            raise ValueError("a scene's store has case dimensions")
        tmp = temporary_beside(self.path)
        try:
            with unraisable_as_errors(), h5netcdf.File(tmp, "w", libver="latest") as f:
                coords = lay.coords()
                f.dimensions = {d: len(v) for d, v in coords.items()}
                for name, values in coords.items():
                    add_variable(f, name, (name,), values, attrs=schema.attrs_of(name),
                                 width=TEXT_WIDTH.get(name))  # fmt: skip
                labels = lay.labels()
                for name, (dim, values) in labels.items():
                    add_variable(f, name, (dim,), values, attrs=schema.attrs_of(name))
                dims = tuple(lay.dims)
                chunks = _chunks(lay.shape, CHUNK_CASES)
                case = {"chunks": chunks, "early": True}

                def attrs(name, vdims=dims, extra=None):  # with the labels beside its axes
                    beside = [n for n, (d, _) in labels.items() if d in vdims]
                    return (schema.attrs_of(name) or {}) | (extra or {}) | (
                        {"coordinates": " ".join(beside)} if beside else {})  # fmt: skip

                for name in lay.numbers:
                    add_variable(f, name, dims, dtype="f8", attrs=attrs(name), **case)
                for name, dtype in lay.integers.items():
                    extra = {"dtype": "bool"} if dtype == "i1" else {}
                    add_variable(f, name, dims, dtype=dtype, attrs=attrs(name, extra=extra),
                                 **case)  # fmt: skip
                for name in lay.texts:
                    add_variable(f, name, dims, dtype="S", attrs=attrs(name),
                                 width=TEXT_WIDTH.get(name, 64), **case)  # fmt: skip
                for name, extra in lay.series.items():
                    ext = lay.series_shape(name)
                    per = max(1, CHUNK_SERIES_BYTES // (8 * int(np.prod(ext))))
                    add_variable(f, name, dims + extra, dtype="f8", chunks=_chunks(lay.shape, per)
                                 + ext, attrs=attrs(name), early=True)  # fmt: skip
                for name, (vdims, arr) in (linear or {}).items():
                    add_variable(f, name, tuple(vdims), arr, attrs=attrs(name, tuple(vdims)),
                                 width=TEXT_WIDTH.get(name))  # fmt: skip
                inputs = json.dumps(lay.inputs(), sort_keys=True, default=str)
                f.attrs.update(hmspipe_kind=lay.kind, inputs=inputs, **provenance(), **lay.attrs())
            seal(Path(tmp))
            publish(tmp, self.path)
        except OSError as exc:
            if is_disk_full(exc):
                raise DiskFull(f"{shown(self.path)}: cannot create the store: the disk is full "
                               f"({free_text(self.path.parent)} free)") from None  # fmt: skip
            raise StoreError(f"{shown(self.path)}: cannot write ({exc.strerror or exc})") from None
        finally:
            Path(tmp).unlink(missing_ok=True)

    def write(self, records: list[dict]) -> None:
        """Write whole records into their slices of the file; OSError if the file cannot
        take them (a full disk included), after which the file is not touched again."""
        if not records:
            return
        lay = self.layout
        records = sorted(records, key=lambda r: r["flat"])
        flats = np.array([r["flat"] for r in records])
        mask = np.zeros(lay.shape, dtype=bool)
        mask.flat[flats] = True
        with open_in_place(self.path) as f:
            for name in lay.numbers:
                vals = np.array([_number(r["summary"].get(name)) for r in records])
                f[name][mask] = vals
            for name, dtype in lay.integers.items():
                vals = np.array([_integer(r["summary"].get(name)) for r in records], dtype=dtype)
                f[name][mask] = vals
            for name in lay.texts:
                width = TEXT_WIDTH.get(name, 64)
                vals = np.array([_text(r["summary"].get(name), width) for r in records],
                                dtype=f"S{width}")  # fmt: skip
                f[name][mask] = vals
            for name in lay.series:
                _put_series(f[name], lay.shape, [r for r in records if name in r["series"]],
                            name)  # fmt: skip

    def holds_every_case(self) -> bool:
        """Every case's text variable is written in the file itself (16 bytes a case)."""
        from .hdf import open_read

        with open_read(self.path) as f:
            return bool(np.all(f[self.layout.count_var][...] != b""))


def _put_series(dset, shape, records, name) -> None:
    """Series of records (sorted by flat index) into their slices, one write per run of
    cases that differ in the last case index only (cases finish roughly in order, so a
    flush is a few writes, not one per case)."""
    if not records:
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


def _number(v) -> float:
    if v is None:
        return np.nan
    return float(v)


def _integer(v) -> int:
    """An integer or flag output as stored: 0 where the case has none."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return 0
    return int(v)


def _text(v, width: int) -> bytes:
    return ("" if v is None else str(v)).encode()[:width]


class Table:
    """Every case of a scene in memory (NaN / 0 / "" where not computed): a sink for the
    runner when no file is wanted (maps printed by `hmspipe stability`, the library's maps)."""

    def __init__(self, scene: Scene, linear: dict | None = None):
        self.scene = scene
        self.layout = lay = Layout(scene)
        shape = self.shape = lay.shape
        self.num = {k: np.full(shape, np.nan) for k in lay.numbers}
        self.ints = {k: np.zeros(shape, dtype="i4") for k in lay.integers}
        self.txt = {k: np.full(shape, "", dtype=object) for k in lay.texts}
        self.series = {k: np.full(shape + lay.series_shape(k), np.nan) for k in lay.series}
        self.done_mask = np.zeros(shape, dtype=bool)
        self.computed = 0
        self.linear = linear or {}  # the U_cr of each line (output linear_ucr), if asked for

    def done(self, flat: int) -> bool:
        return bool(self.done_mask.flat[flat])

    def n_done(self) -> int:
        return int(self.done_mask.sum())

    def add(self, rec: dict) -> None:
        idx = np.unravel_index(rec["flat"], self.shape) if self.shape else ()
        for k, v in rec["summary"].items():
            if k in self.num:
                self.num[k][idx] = _number(v)
            elif k in self.ints:
                self.ints[k][idx] = _integer(v)
            elif k in self.txt:
                self.txt[k][idx] = "" if v is None else str(v)
        for k, v in rec["series"].items():
            if k in self.series:
                self.series[k][idx] = v
        self.done_mask[idx] = True
        self.computed += 1

    def dataset(self) -> xr.Dataset:
        lay = self.layout
        coords = lay.coords() | lay.labels()
        data = {k: (lay.dims, v) for k, v in self.num.items()}
        data.update({k: (lay.dims, v.astype(bool) if lay.integers[k] == "i1" else v)
                     for k, v in self.ints.items()})  # fmt: skip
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


def _report(texts, num: dict, linear: dict, done) -> dict:
    """Counts by status (or kind of instability) and the largest truncation estimates."""
    counts: dict = {}
    for s in texts.ravel():
        if s:
            counts[s] = counts.get(s, 0) + 1
    out = {"counts": counts, "complete": bool(np.all(done))}
    ucr, size = num.get("U_cr_truncation"), num.get("U_cr")
    if ucr is None and "U_cr_truncation" in linear:
        ucr, size = linear["U_cr_truncation"][1], linear["U_cr"][1]
    if ucr is not None:  # relative, as a target is; inf (the kind changes with N) stays inf
        t, u = np.asarray(ucr, dtype=float), np.abs(np.asarray(size, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            ucr = np.where(np.isinf(t), np.inf, t / u)
    for key, arr in (("truncation_max", num.get("truncation_error")), ("ucr_truncation_max", ucr)):
        known = arr[~np.isnan(arr)] if arr is not None else np.empty(0)
        out[key] = float(known.max()) if known.size else None
    return out


class CaseTally:
    """What a sink keeps in memory of every case, the summary's needs only: which cases are
    done, their status, the truncation estimates (and the lines' U_cr, if asked for)."""

    def __init__(self, layout: Layout):
        self.layout = layout
        shape = layout.shape
        self.done_mask = np.zeros(shape, dtype=bool)
        self.texts = np.full(shape, "", dtype=object)
        self.num = {k: np.full(shape, np.nan) for k in ("truncation_error", "U_cr_truncation",
                    "U_cr") if k in layout.numbers}  # fmt: skip
        self.linear = {}

    def load(self, ds) -> None:
        """The cases a store file holds already."""
        have = ds[case_var(ds)].values.astype(str) != ""
        self.done_mask |= have
        self.texts[have] = ds[self.layout.count_var].values.astype(str)[have]
        for k in self.num:
            if k in ds:
                self.num[k][have] = ds[k].values[have]
        for k in ("U_cr_truncation", "U_cr"):
            if k in ds and "U_cr_truncation" not in self.num:
                self.linear[k] = (ds[k].dims, ds[k].values)

    def note(self, rec: dict) -> None:
        idx = np.unravel_index(rec["flat"], self.layout.shape) if self.layout.shape else ()
        self.done_mask[idx] = True
        self.texts[idx] = str(rec["summary"].get(self.layout.count_var) or "")
        for k in self.num:
            self.num[k][idx] = _number(rec["summary"].get(k))

    def done(self, flat: int) -> bool:
        return bool(self.done_mask.flat[flat])

    def n_done(self) -> int:
        return int(self.done_mask.sum())

    def report(self) -> dict:
        return _report(self.texts, self.num, self.linear, self.done_mask)


class StoreWriter:
    """A sink's store file and journal, and the one way their writes stop: the first write
    that fails (to the file or to the journal) marks the writer broken, the file is not
    touched again, and the run stops with one line naming the store and what it needs."""

    def __init__(self, store: Path, layout: Layout, journal: Journal, n_done):
        """n_done: a function giving how many cases are finished (for the stopping line)."""
        self.store, self.layout, self.journal, self.n_done = store, layout, journal, n_done
        self.file = SweepFile(store, layout)
        self.broken = False

    def create(self, linear: dict | None, journal: bool) -> None:
        """The empty file, then (unless a journal is there to rebuild it from) the journal."""
        self.file.create(linear)
        if journal:
            self.journal.create()
            self.journal.open_for_append()

    def append(self, rec: dict) -> None:
        try:
            self.journal.append(rec)
        except OSError as exc:
            self.stop(exc, "the journal")

    def write(self, records: list[dict]) -> None:
        if self.broken or not records:
            return
        try:
            self.file.write(records)
        except OSError as exc:
            self.stop(exc, "the store file")

    def stop(self, exc: OSError, what: str):
        """A write failed: stop with one line naming the store and what it needs."""
        self.broken = True
        kept = f"the {self.n_done():,} finished cases are kept in {self.journal.path.name}"
        if is_disk_full(exc):
            from .guards import JOURNAL_BYTES

            left = math.prod(self.layout.shape) - self.n_done()

            series = sum(8 * int(np.prod(self.layout.series_shape(k))) for k in self.layout.series)
            need = left * (JOURNAL_BYTES + series + self.layout.bytes_per_case())
            raise DiskFull(
                f"{shown(self.store)}: the disk is full ({free_text(self.store.parent)} "
                f"free; the {left:,} cases left need about {size_text(need)}); "
                f"stopped, {kept}; free some space and run again with --resume"
            ) from None
        raise StoreError(f"{shown(self.store)}: cannot write {what} ({exc.strerror or exc}); "
                         f"stopped, {kept}; --resume when it can be written") from None  # fmt: skip

    def seal(self) -> None:
        """A complete store verified (every chunk read back, its checksum and digest holding,
        every case in the file itself) and made durable before its journal is removed."""
        verify(self.store)
        if not self.file.holds_every_case():
            raise StoreError(f"{shown(self.store)}: the file lacks cases its journal holds; "
                             "the journal is kept; --resume writes them")  # fmt: skip
        _fsync(self.store)
        self.journal.remove()


class SweepSink:
    """The runner's sink for a scene's store file: journal first, then the file in place.

    Holds the store's lock from creation to close(); keeps in memory only what the summary
    needs (which cases are done, their status, the truncation estimates). A write that fails
    (a full disk) stops the run with a DiskFull or StoreError naming the store; the file is
    not touched again, the journal keeps every finished case, and --resume rewrites every
    journaled case into the file (the file is only ever behind the journal)."""

    def __init__(self, scene: Scene, store: Path, resume: bool = False, force: bool = False,
                 warn=None, linear=None):  # fmt: skip
        """linear: a function giving the U_cr of each line (output linear_ucr), called when
        the store is created."""
        self.scene, self.store = scene, Path(store)
        self.linear_of = linear
        self.layout = Layout(scene)
        self.lock = StoreLock(self.store)
        self.warn = warn or (lambda text: print(text, file=sys.stderr))
        self.lock.acquire()
        self.computed = 0
        try:
            self._open(resume, force)
        except BaseException:
            self.journal.close()
            self.lock.release()
            raise
        self.pending: list[dict] = []
        self.write_log: list[tuple[int, float]] = []  # (cases, seconds) of each write
        self.journal_seconds = 0.0

    def _open(self, resume: bool, force: bool) -> None:
        """Start over (--force, or nothing there yet), or take up what an earlier run left:
        the file as it is (rebuilt from the journal if unreadable), the journal replayed."""
        store, scene, lay = self.store, self.scene, self.layout
        clean_temporaries(store)
        journal = self.journal = Journal(journal_path(store), scene.hash(), lay.dims)
        self.writer = StoreWriter(store, lay, journal, self.n_done)
        legacy = parts_dir(store)
        exists = store.exists() or journal.path.exists() or legacy.exists()
        head = _admitted_head(store, journal.path, scene, exists, resume, force)
        self.tally = CaseTally(lay)
        if force or not exists:
            _start_over(store, journal.path, legacy)
            self._create()
            return
        _check_journal_head(journal.path, head, scene)
        ds = _readable_store(store, head, lay, scene)
        if ds is None:  # a journal without a readable file: rebuild the file from it
            store.unlink(missing_ok=True)
            self._create(journal_exists=True)
        else:
            self.tally.load(ds)
        _continue_journal(journal, head, lay.dims, self.tally.note, self.writer.write, self.warn)

    def _create(self, journal_exists: bool = False) -> None:
        if self.linear_of is not None:
            self.tally.linear = self.linear_of()
        self.writer.create(self.tally.linear, journal=not journal_exists)

    def done(self, flat: int) -> bool:
        return self.tally.done(flat)

    def n_done(self) -> int:
        return self.tally.n_done()

    def add(self, rec: dict) -> None:
        if self.writer.broken:
            raise StoreError(f"{shown(self.store)}: the store stopped taking cases")
        t = time.perf_counter()
        self.writer.append(rec)
        self.journal_seconds += time.perf_counter() - t
        self.tally.note(rec)
        self.pending.append(rec)
        self.computed += 1

    def flush(self) -> None:
        if not self.pending or self.writer.broken:
            return
        t = time.perf_counter()
        self.writer.write(self.pending)
        self.write_log.append((len(self.pending), time.perf_counter() - t))
        self.pending = []

    def finish(self) -> dict:
        """The summary; a complete store is sealed, and its journal removed (StoreWriter.seal)."""
        self.flush()
        out = self.tally.report()
        if out["complete"] and not self.writer.broken:
            self.writer.seal()
        self.close()
        complete = out["complete"] and not self.writer.broken
        return out | {"store": str(self.store), "complete": complete}

    def close(self) -> None:
        self.journal.close()
        self.lock.release()


# ----------------------------------------------------------- how a sink opens its store


def _admitted_head(store: Path, journal: Path, scene: Scene, exists: bool, resume: bool,
                   force: bool) -> dict | None:  # fmt: skip
    """The header of the store's journal (None without one), once the store is one the sink
    may open: not there, or there with --resume or --force, and an hmspipe store."""
    if exists and not (resume or force):
        raise StoreError(f"{shown(store)}: exists; --resume to finish it, --force to start "
                         "over")  # fmt: skip
    head = Journal.header_of(journal) if journal.exists() else None
    ours = head is not None and head.get("scene_hash") == scene.hash()
    if store.exists() and store_kind(store) is None and not ours:
        # (with this scene's journal beside it, an unreadable store is ours, damaged by a
        # write that failed: the journal rebuilds it)
        raise StoreError(f"{shown(store)}: exists and is not an hmspipe store; hmspipe "
                         "never replaces it (choose another name)")  # fmt: skip
    return head


def _start_over(store: Path, journal: Path, legacy: Path) -> None:
    """Remove the store, its journal and the parts of earlier versions (--force)."""
    for p in (store, journal):
        p.unlink(missing_ok=True)
    shutil.rmtree(legacy, ignore_errors=True)


def _check_journal_head(journal: Path, head: dict | None, scene: Scene) -> None:
    """Refuse to take up a journal that is damaged, another scene's, or not a journal."""
    if head is not None and head.get("damaged"):
        raise StoreError(f"{shown(journal)}: the journal's header is damaged (it names "
                         "the scene); --force to start over")  # fmt: skip
    if head is not None and head.get("scene_hash") != scene.hash():
        raise StoreError(f"{shown(journal)}: journal of a different scene; --force to "
                         "start over")  # fmt: skip
    if journal.exists() and head is None:
        raise StoreError(f"{shown(journal)}: not a journal; --force to start over")


def _readable_store(store: Path, head: dict | None, lay: Layout, scene: Scene):
    """The store file to take up, or None if there is none, or if it cannot be read and a
    journal can rebuild it; refuses one holding another scene or another layout."""
    ds = None
    if store.exists():
        try:
            ds = open_store(store, kind=lay.kind, merge_parts=False)
        except StoreError:
            if head is None:
                raise
        if ds is not None and ds.attrs.get("scene_hash") != scene.hash():
            raise StoreError(f"{shown(store)}: holds a different scene; --force to overwrite "
                             "it")  # fmt: skip
        if ds is not None and list(ds[case_var(ds)].dims) != lay.dims:
            raise StoreError(
                f"{shown(store)}: holds the scene's cases in another layout "
                f"({', '.join(ds[case_var(ds)].dims)}); --force to start over"
            )
    return ds


def _continue_journal(journal: Journal, head: dict | None, dims: list, note, write,
                      warn) -> None:  # fmt: skip
    """The journal an earlier run left, open for appending once every case it holds is
    replayed into the file (a new journal if that run left none); refuses one holding the
    scene's cases in another layout."""
    if head is None:
        journal.create()
        journal.open_for_append()
        return
    if head.get("dims") is not None and list(head["dims"]) != dims:
        raise StoreError(f"{shown(journal.path)}: holds the scene's cases in another layout "
                         f"({', '.join(head['dims'])}); --force to start over")  # fmt: skip
    _replay(journal, note, write, warn)


def _replay(journal: Journal, note, write, warn) -> None:
    """Every journaled case into the file (the file may hold fewer, or hold some only in
    part where a write failed), then append after the last whole frame; damage in the
    middle of the journal is reported, and the journal rewritten without it."""
    batch: list[dict] = []
    scan = journal.scan()
    for rec in scan:
        note(rec)
        batch.append(rec)
        if len(batch) >= 4096:
            write(batch)
            batch = []
    write(batch)
    seen = journal.last_scan
    if seen.skipped:
        warn(f"{shown(journal.path)}: {len(seen.skipped)} damaged stretch(es) skipped "
             f"(from byte {seen.skipped[0]}); their cases are computed again")  # fmt: skip
        journal.rewrite()
        journal.open_for_append()
    else:
        journal.open_for_append(seen.end)


def _fsync(path: Path) -> None:
    """The file and its folder entry on disk (before the journal that backs it is removed)."""
    for target, flags in ((path, os.O_RDONLY), (path.parent, os.O_RDONLY)):
        try:
            fd = os.open(target if str(target) else ".", flags)
        except OSError:
            continue
        try:
            os.fsync(fd)
        except OSError:
            pass
        finally:
            os.close(fd)


# ------------------------------------------------------------------- what a store holds


def stored_dims(scene: Scene, store: Path) -> list | None:
    """The case dimensions, in their order, of the store (or its journal) that holds this
    scene's computation (its hash), or None."""
    head = Journal.header_of(journal_path(store))
    if head and not head.get("damaged") and head.get("scene_hash") == scene.hash():
        return head.get("dims")
    if store.exists():
        try:
            check_heaps(store)
            with xr.open_dataset(store, engine="h5netcdf", phony_dims="sort") as ds:
                if ds.attrs.get("scene_hash") == scene.hash():
                    return list(ds[case_var(ds)].dims)
        except Exception:  # noqa: BLE001  (an unreadable file: the sink says why)
            return None
    return None


def journaled_cases(store: Path) -> int:
    """Cases a store's journal holds (0 without one)."""
    head = Journal.header_of(journal_path(store))
    if not head or head.get("damaged"):
        return 0
    return sum(1 for _ in Journal(journal_path(store), "").scan())
