"""Every loop that computes cases into a store: a scene's sweep (or map) and a scene's
continuation, the library's maps and loci. The store receives records and writes them; the
runner computes them, here and only here.
"""

from __future__ import annotations

import itertools
import math
import time
from pathlib import Path

import numpy as np
import xarray as xr

from .. import schema
from ..config import Scene, scene_from_flags
from ..errors import StoreError
from ..params import Field, Numerics, Pattern, Pipe, as_dict
from ..store import (
    Layout,
    StoreLock,
    SweepSink,
    Table,
    branches_dataset,
    check_output,
    check_size,
    check_writable,
    journaled_cases,
    loci_dataset,
    open_store,
    store_kind,
    stored_dims,
    write_dataset,
)
from .pool import Pool
from .results import continuation_result, line_stability, n_multipliers
from .run import run


def in_store_order(scene: Scene, store: Path) -> Scene:
    """The scene with its axes in the order of the store (or journal) it resumes: the same
    computation (scene_hash does not see the order of the axes) in the layout its finished
    cases are filed in. Anything else is left for the sink to refuse."""
    axes = [d for d in (stored_dims(scene, store) or []) if d != "direction"]
    if not axes or axes == list(scene.axes) or sorted(axes) != sorted(scene.axes):
        return scene
    return scene.reordered(axes)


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
    against the limits and the free disk, and the executor reached (a Dask scheduler that
    does not answer is a one-line error). A scene resumed with its axes in another order is
    run in the store's order."""
    store = Path(store)
    check_writable(store)
    if scene.config.get("method") == "continuation":
        return run_continuation(scene, store, workers, scheduler, resume, force, quiet)
    if scene.config.get("method") == "boundary":
        return run_boundary(scene, store, resume, force)
    if resume:
        scene = in_store_order(scene, store)
    layout = Layout(scene)
    done = journaled_cases(store) if resume else 0
    check_size(layout, scene.path or "the scene", max_cases,
               where=store.parent if str(store.parent) else Path("."), done=done)  # fmt: skip
    pool = Pool(workers, scheduler, steady=not scene.stability_only)
    try:
        linear = None
        if "linear_ucr" in scene.outputs and not scene.stability_only:
            linear = lambda: line_stability(scene, pool)  # noqa: E731  (if it is created)
        sink = SweepSink(scene, store, resume, force, linear=linear)
        try:
            return run(scene, sink, pool=pool, quiet=quiet, stream=stream,
                       write_every=write_every)  # fmt: skip
        finally:
            sink.close()
    finally:
        pool.close()


def run_continuation(
    scene: Scene,
    store: Path,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    quiet: bool = False,
) -> dict:
    """A scene with `method: continuation`: each line (a combination of the axes other than
    U) continued over the U axis's range (hmspipe.orbits), the lines in parallel, into one
    `branches` store, written whole at the end. A killed run leaves no store: it is run
    again; --resume of a finished store of the same scene finds it complete."""
    t0 = time.perf_counter()
    if resume and _finished(store, "branches", scene):
        return _nothing_to_do(store, t0)
    check_output(store, force)
    U = scene.axes["U"]
    axes = {k: v for k, v in scene.axes.items() if k != "U"}
    names = list(axes)
    jobs = {idx: {k: axes[k][i] for k, i in zip(names, idx, strict=True)}
            for idx in itertools.product(*(range(len(v)) for v in axes.values()))}  # fmt: skip
    pool = Pool(workers, scheduler, steady=True)
    lines = {}
    with StoreLock(store):
        try:
            span = (min(U), max(U))
            found = pool.results(
                continuation_result, [(scene.config, values, span) for values in jobs.values()]
            )
            lines = dict(zip(jobs, found, strict=True))
        finally:
            pool.close()
        inputs = Layout(scene).inputs() | {"U_range": [min(U), max(U)]}
        ds = branches_dataset(lines, axes, inputs, n_multipliers(scene))
        ds.attrs.update(Layout(scene).attrs())
        write_dataset(ds, store)
    bifs = sum(len(b.bifurcations) for b in lines.values())
    return {"store": str(store), "cases": len(lines), "computed": len(lines),
            "counts": {"branch lines": len(lines), "bifurcations": bifs}, "complete": True,
            "wall_s": time.perf_counter() - t0, "interrupted": False}  # fmt: skip


def _finished(store: Path, kind: str, scene: Scene) -> bool:
    """A store of this kind, of this very scene, written whole (a written-at-the-end kind)."""
    if not (store.exists() and store_kind(store) == kind):
        return False
    try:
        return open_store(store, kind=kind).attrs.get("scene_hash") == scene.hash()
    except StoreError:
        return False


def _nothing_to_do(store: Path, t0: float) -> dict:
    return {"store": str(store), "cases": 0, "computed": 0, "counts": {}, "complete": True,
            "wall_s": time.perf_counter() - t0, "interrupted": False}  # fmt: skip


def run_boundary(scene: Scene, store: Path, resume: bool = False, force: bool = False) -> dict:
    """A scene with `method: boundary`: the stability boundaries of the hanging state in
    (U, q) by continuation (hmspipe.boundary, converged to the scene's target), over the U
    axis's range and the range of its one other axis q, every crossing listed at q's values,
    and the folds of cycles from the generalized Hopf points, into one `boundaries` store
    with the resolved scene, written whole at the end."""
    from ..boundary import converged_boundaries
    from ..config import case_objects
    from ..store import boundaries_dataset

    t0 = time.perf_counter()
    if resume and _finished(store, "boundaries", scene):
        return _nothing_to_do(store, t0)
    check_output(store, force)
    U = [float(u) for u in scene.axes["U"]]
    (q,) = [k for k in scene.axes if k != "U"]
    at = [float(v) for v in scene.axes[q]]
    pipe, field_, pattern, numerics, _ = case_objects(scene.config, {})
    with StoreLock(store):
        b = converged_boundaries(pipe, field_, pattern, numerics, q, (min(at), max(at)),
                                 target=scene.config["numerics"]["target"],
                                 U_range=(min(U), max(U)), q_at=at, regions=True,
                                 cycle_folds=True)  # fmt: skip
        ds = boundaries_dataset(b)
        ds.attrs.update(Layout(scene).attrs())
        write_dataset(ds, store)
    special = sum(len(c.special) for c in b.curves)
    return {"store": str(store), "cases": len(b.curves), "computed": len(b.curves),
            "unit": "curves", "counts": {"boundary curves": len(b.curves),
                                          "special points": special},
            "complete": True, "wall_s": time.perf_counter() - t0,
            "interrupted": False}  # fmt: skip


def _axes_scene(axes: dict, pipe, field, pattern, numerics, truncation: bool, U_max, dU):
    """A scene without U over `axes` around the given objects (the library's entry to the
    pipeline; `hmspipe stability` builds the same from its flags)."""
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
    U_max: float = schema.U_MAX,
    dU: float = schema.DU,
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
    run(scene, table, quiet=True)
    return table.dataset()


def eigenvalue_loci(
    U,
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
) -> xr.Dataset:
    """Eigenvalue branches Omega(U) of the upper half plane (Argand diagram, mode = 1..N)."""
    from ..stability import LinearStability

    pipe, field = pipe or Pipe(), field or Field()
    pattern, numerics = pattern or Pattern(), numerics or Numerics()
    U = np.asarray(U, dtype=float)
    om = LinearStability(pipe, field, pattern, numerics).loci(U)
    inputs = as_dict(pipe, field, pattern) | {"modes": numerics.modes, "roots": numerics.roots}
    return loci_dataset(U, om, inputs)
