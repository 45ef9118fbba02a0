"""The one case pipeline: a scene's cases, as tasks, over an executor, into a sink.

Every command runs through here (after pyro2's driver): `simulate` is a scene of one case,
`stability` a scene without U (each case one U_cr), `sweep` any scene. A case is one point of
the outer product of the scene's axes; without continuation each case is a task; with
`continuation.direction` the cases of one line along U (the other axes fixed) form one task,
run in order, each starting from the previous case's settled state, so hysteresis shows, and
different lines run in parallel. Tasks go to a `concurrent.futures.Executor`: the calling
process for one worker, a local process pool, or a Dask cluster.

A finished case is a record, `{"flat": index, "summary": scalars, "series": arrays}`, handed
to a sink (hmspipe.store writes them; see `Sink`). The runner knows nothing of files.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import math
import multiprocessing
import os
import sys
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import schema
from .config import Scene, case_objects

# Workers are forked where the platform can (Linux): they start in milliseconds with the
# kernels the parent compiled or loaded already in memory, and no numba threads exist to be
# duplicated (nothing runs parallel=True). Elsewhere they are spawned and load the cache.
START_METHOD = "fork" if sys.platform.startswith("linux") else "spawn"


@dataclass(frozen=True)
class Case:
    """One case of a scene: its flat index (C order of the dimensions) and axis values."""

    flat: int
    index: tuple
    values: dict
    direction: str = ""

    def label(self) -> str:
        parts = [f"{k}={'uniform' if v == math.inf else f'{v:g}'}" for k, v in self.values.items()]
        if self.direction:
            parts.append(f"direction={self.direction}")
        return ", ".join(parts)


def cases(scene: Scene) -> list[Case]:
    """Every case of the scene, in C order of its dimensions (axes, then direction)."""
    names = list(scene.axes)
    dirs = scene.directions or ("",)
    out = []
    ranges = [range(len(scene.axes[k])) for k in names] + [range(len(dirs))]
    for flat, idx in enumerate(itertools.product(*ranges)):
        values = {k: scene.axes[k][i] for k, i in zip(names, idx[:-1], strict=True)}
        out.append(Case(flat, idx if scene.directions else idx[:-1], values, dirs[idx[-1]]))
    return out


def tasks(scene: Scene, todo: list[Case]) -> list[list[Case]]:
    """Group cases into tasks: single cases, or lines along U for continuation."""
    direction = scene.config["continuation"]["direction"]
    if direction == "none" or scene.stability_only:
        return [[c] for c in todo]
    lines: dict = {}
    for c in todo:
        key = tuple((k, v) for k, v in c.values.items() if k != "U") + (c.direction,)
        lines.setdefault(key, []).append(c)
    out = []
    for line in lines.values():
        down = (line[0].direction or direction) == "down"
        out.append(sorted(line, key=lambda c: c.values["U"], reverse=down))
    return out


# ------------------------------------------------------------------ one case, as a record


def steady_record(flat: int, res, groups) -> dict:
    """A steady state as a record: its scalars (schema order) and the series asked for."""
    series = {}
    for o in schema.series_of(groups):
        if o.name in res.series:
            series[o.name] = np.asarray(res.series[o.name], dtype=float)
    return {"flat": flat, "summary": res.summary(strict=False), "series": series}


def linear_search(config: dict) -> tuple[float, float]:
    """U_max and dU of the U_cr scan (hmspipe stability's flags; defaults for scenes)."""
    lin = config.get("linear", {})
    return (lin.get("U_max", schema.SEARCH[0].default), lin.get("dU", schema.SEARCH[1].default))


def linear_result(config: dict, values: dict, U_max: float | None = None, truncation=None):
    """U_cr of one case (stability.StabilityResult), or None for an inclined field (the
    hanging state is then not an equilibrium)."""
    from .stability import LinearStability

    pipe, field, pattern, numerics, _ = case_objects(config, values)
    if field.angle != 0.0:
        return None
    u_max, dU = linear_search(config)
    if truncation is None:
        truncation = config["numerics"]["truncation"]
    return LinearStability(pipe, field, pattern, numerics).critical_flow_velocity(
        U_max=U_max or u_max, dU=dU, truncation=truncation
    )


def linear_record(flat: int, r) -> dict:
    if r is None:
        summary = {"kind": "n/a (inclined field)"}
    else:
        summary = {o.name: getattr(r, _LINEAR_FIELD.get(o.name, o.name)) for o in
                   schema.linear_outputs()}  # fmt: skip
    return {"flat": flat, "summary": summary, "series": {}}


_LINEAR_FIELD = {"U_cr_truncation": "truncation"}


def initial_state(config: dict) -> np.ndarray | None:
    init = config["initial"]["state"]
    return np.asarray(init, dtype=float) if init is not None else None


def steady_result(config: dict, values: dict, groups=(), initial=None):
    """The steady state of one case (steady.SteadyState) from `initial` (the scene's
    initial.state, a warm start along U, or None for the first-mode start)."""
    from .steady import simulate

    pipe, field, pattern, numerics, settle = case_objects(config, values)
    wanted = tuple(g for g in groups if g in schema.SERIES_GROUPS)
    return simulate(pipe, field, pattern, numerics, U=values["U"], initial=initial,
                    outputs=wanted, settle=settle, truncation=config["numerics"]["truncation"],
                    target=config["numerics"]["target"])  # fmt: skip


def run_task(config: dict, task: list[Case], groups: tuple, stability_only: bool) -> list[dict]:
    """Worker entry: run one task (a case, or a line along U with warm starts)."""
    if stability_only:
        return [linear_record(c.flat, linear_result(config, c.values)) for c in task]
    warm = config["continuation"]["direction"] != "none"
    state = initial_state(config)
    records = []
    for case in task:
        res = steady_result(config, case.values, groups, initial=state)
        records.append(steady_record(case.flat, res, groups))
        if warm and res.modes == case_objects(config, case.values)[3].modes:
            state = res.warm_start(config["settle"]["perturbation_deg"])
    return records


def line_stability(scene: Scene) -> dict:
    """The linear U_cr of each line along U (output linear_ucr): name -> (dims, array)."""
    names = [k for k in scene.axes if k != "U"]
    shape = tuple(len(scene.axes[k]) for k in names)
    outs = schema.linear_outputs()
    arrays = {o.name: np.full(shape, "" if o.dtype == "s" else np.nan, dtype=object if
              o.dtype == "s" else float) for o in outs}  # fmt: skip
    U_max = max(30.0, 1.5 * max(scene.axes["U"]))
    for idx in itertools.product(*(range(n) for n in shape)):
        values = {k: scene.axes[k][i] for k, i in zip(names, idx, strict=True)}
        rec = linear_record(0, linear_result(scene.config, values, U_max, truncation=True))
        for k, v in rec["summary"].items():
            arrays[k][idx] = v
    keep = ("U_cr", "frequency", "kind", "U_cr_truncation")
    return {k: (names, a.astype(str) if a.dtype == object else a) for k, a in arrays.items()
            if k in keep}  # fmt: skip


# ------------------------------------------------------------------------ executors


def _init_worker():
    """One thread of everything per worker process: a forked worker inherits the parent's
    BLAS thread pool, and two workers each running two BLAS threads on two cores spin
    against each other (threadpoolctl sets the limit in the running process)."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def _init_steady_worker():
    _init_worker()
    from . import kernels

    kernels.warm_up()


class _Serial(cf.Executor):
    """Runs each task in the calling process when submitted (one worker, no pool)."""

    def submit(self, fn, /, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001  (handed to the caller through the future)
            fut.set_exception(exc)
        return fut


def make_executor(workers: int, scheduler: str | None, steady: bool = True):
    """(executor, closer): serial for one worker, a local process pool, or Dask."""
    from .errors import StoreError

    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise StoreError("--scheduler needs Dask: pip install 'hmspipe[dask]'") from None
        client = Client(scheduler)
        return client.get_executor(), client.close
    if workers <= 1:
        return _Serial(), lambda: None
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"  # for spawned workers, read before they import numpy
    method = START_METHOD if START_METHOD in multiprocessing.get_all_start_methods() else "spawn"
    pool = cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context(method),
        initializer=_init_steady_worker if steady else _init_worker,
    )
    return pool, lambda: pool.shutdown(wait=True, cancel_futures=True)


class Progress:
    """A bar with rate and ETA on a terminal, plain lines otherwise; a line per failure."""

    def __init__(self, total: int, done: int, stream=None, quiet: bool = False):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.last = 0.0

    def case(self, label: str, summary: dict) -> None:
        self.done += 1
        if summary.get("status") == "failed" and not self.quiet:
            self._clear()
            print(f"failed: {label}: {summary.get('reason', '')}", file=self.stream)
        self.show()

    def _clear(self):
        if self.tty:
            print("\r\033[K", end="", file=self.stream)

    def show(self, final: bool = False) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        el = now - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 else 0.0
        left = self.total - self.done
        eta = left / rate if rate > 0 else math.inf
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        if self.tty:
            width = 30
            fill = int(width * self.done / max(self.total, 1))
            bar = "#" * fill + "." * (width - fill)
            print(f"\r[{bar}] {self.done}/{self.total}  {rate:.2f} cases/s  ETA {eta_s}",
                  end="\n" if final else "", file=self.stream, flush=True)  # fmt: skip
        elif final or now - self.last > 10.0 or self.done == self.total:
            print(f"{self.done}/{self.total} cases, {rate:.2f} cases/s, ETA {eta_s}",
                  file=self.stream, flush=True)  # fmt: skip
            self.last = now


# ------------------------------------------------------------------------ the pipeline


class Sink(Protocol):
    """Where records go (hmspipe.store.SweepSink writes them; a MemorySink keeps them)."""

    def done(self, flat: int) -> bool: ...

    def add(self, record: dict) -> None: ...

    def flush(self) -> None: ...

    def finish(self) -> dict: ...


def run(
    scene: Scene,
    sink: Sink,
    workers: int = 1,
    scheduler: str | None = None,
    quiet: bool = False,
    stream=None,
    write_every: float = 10.0,
) -> dict:
    """Run the cases of a scene the sink does not hold yet; returns a summary (the sink's
    counts, wall time, how many were computed now). KeyboardInterrupt carries the summary."""
    t0 = time.perf_counter()
    all_cases = cases(scene)
    todo = [c for c in all_cases if not sink.done(c.flat)]
    steady = not scene.stability_only
    if steady and todo:
        from .kernels import warm_up

        warm_up()  # compile or load the numba cache here, once, before any worker starts
    progress = Progress(len(all_cases), len(all_cases) - len(todo), stream=stream, quiet=quiet)
    last_write = time.perf_counter() if scene.stability_only else -math.inf
    write_cost = 0.0
    by_flat = {c.flat: c for c in all_cases}
    executor, close = make_executor(workers, scheduler, steady=steady)
    interrupted = False
    try:
        futures = {
            executor.submit(run_task, scene.config, task, scene.outputs, scene.stability_only): task
            for task in tasks(scene, todo)
        }
        for fut in cf.as_completed(futures):
            try:
                records = fut.result()
            except Exception as exc:  # noqa: BLE001  (a worker died: record, go on)
                records = [
                    {"flat": c.flat, "series": {},
                     "summary": {"status": "failed", "reason": f"worker error: {exc!r}"[:300]}}
                    for c in futures[fut]
                ]  # fmt: skip
            for rec in records:
                sink.add(rec)
                progress.case(by_flat[rec["flat"]].label(), rec["summary"])
            now = time.perf_counter()
            if now - last_write > max(write_every, 10 * write_cost):
                sink.flush()
                write_cost = time.perf_counter() - now
                last_write = time.perf_counter()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        close()
    sink.flush()
    progress.show(final=True)
    summary = sink.finish()
    summary.update(cases=len(all_cases), computed=len(todo), interrupted=interrupted,
                   wall_s=time.perf_counter() - t0)  # fmt: skip
    if interrupted:
        raise KeyboardInterrupt(summary)
    return summary
