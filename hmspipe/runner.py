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
import signal
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import schema, signals
from .config import Scene, case_objects
from .errors import HmspipeError
from .signals import Terminated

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
        def text(v):
            if isinstance(v, str):
                return v
            return "uniform" if v == math.inf else f"{v:g}"

        parts = [f"{k}={text(v)}" for k, v in self.values.items()]
        if self.direction:
            parts.append(f"direction={self.direction}")
        return ", ".join(parts)


def case_at(scene: Scene, flat: int) -> Case:
    """The case of a flat index (C order of the dimensions: axes, then direction)."""
    shape = scene.shape
    idx = np.unravel_index(flat, shape) if shape else ()
    names = list(scene.axes)
    values = {k: scene.axes[k][int(i)] for k, i in zip(names, idx[: len(names)], strict=True)}
    direction = scene.directions[int(idx[-1])] if scene.directions else ""
    return Case(flat, tuple(int(i) for i in idx), values, direction)


def cases(scene: Scene):
    """Every case of the scene, in C order of its dimensions (made as they are needed)."""
    return (case_at(scene, flat) for flat in range(scene.n_cases))


def tasks(scene: Scene, todo):
    """Group cases into tasks: a few cases together (more where each is cheap: a scene
    without U), or lines along U for continuation (each line one task, run in order)."""
    direction = scene.config["continuation"]["direction"]
    if scene.stability_only or direction == "none":
        size = LINEAR_BATCH if scene.stability_only else STEADY_BATCH
        batch: list[Case] = []
        for c in todo:
            batch.append(c)
            if len(batch) == size:
                yield batch
                batch = []
        if batch:
            yield batch
        return
    lines: dict = {}
    for c in todo:
        key = tuple((k, v) for k, v in c.values.items() if k != "U") + (c.direction,)
        lines.setdefault(key, []).append(c)
    for line in lines.values():
        down = (line[0].direction or direction) == "down"
        yield sorted(line, key=lambda c: c.values["U"], reverse=down)


LINEAR_BATCH = 16  # U_cr searches per task (each takes milliseconds)
STEADY_BATCH = 4  # steady states per task: a task costs about 2 ms of transfer in a pool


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
    ls = LinearStability(pipe, field, pattern, numerics)
    if config["numerics"]["target"] is not None:
        return ls.converged(config["numerics"]["target"], U_max=U_max or u_max, dU=dU)
    if truncation is None:
        truncation = config["numerics"]["truncation"]
    return ls.critical_flow_velocity(U_max=U_max or u_max, dU=dU, truncation=truncation)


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


def steady_result(config: dict, values: dict, groups=(), initial=None, progress=None):
    """The steady state of one case (steady.SteadyState) from `initial` (the scene's
    initial.state, a warm start along U, or None for the first-mode start)."""
    from .steady import simulate

    pipe, field, pattern, numerics, settle = case_objects(config, values)
    wanted = tuple(g for g in groups if g in schema.SERIES_GROUPS)
    return simulate(pipe, field, pattern, numerics, U=values["U"], initial=initial,
                    outputs=wanted, settle=settle, truncation=config["numerics"]["truncation"],
                    target=config["numerics"]["target"], progress=progress)  # fmt: skip


def continuation_result(config: dict, values: dict, U_range: tuple[float, float],
                        progress=None):  # fmt: skip
    """The branches of one pipe over U_range by continuation (orbits.Branches)."""
    from .orbits import continue_branch

    pipe, field, pattern, numerics, _ = case_objects(config, values)
    return continue_branch(pipe, field, pattern, numerics, U_range=U_range, progress=progress)


def n_multipliers(scene: Scene) -> int:
    """Floquet multipliers per point of a branch: 2N for the largest N of the scene."""
    return 2 * max(int(m) for m in scene.axes.get("modes", [scene.config["numerics"]["modes"]]))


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


def _die_with_parent() -> None:
    """Ask the kernel to kill this process when its parent dies (Linux), and watch for it
    elsewhere, so that a killed sweep leaves no worker running (or holding its stdout)."""
    parent = os.getppid()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before the request took
        os._exit(1)

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _init_worker():
    """A pool worker: one thread of everything (a forked worker inherits the parent's BLAS
    pool, and two workers with two BLAS threads each on two cores spin against each other),
    Ctrl-C left to the parent (which stops the pool), and dead with its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent()
    os.environ["NUMBA_NUM_THREADS"] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def _init_steady_worker():
    _init_worker()
    from . import kernels

    kernels.warm_up()


def _lost_work_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean a worker died under a task (not that the task failed)."""
    out: list[type[BaseException]] = [BrokenProcessPool]
    if "distributed" in sys.modules:
        from distributed import KilledWorker
        from distributed.comm.core import CommClosedError

        out += [KilledWorker, CommClosedError]
    return tuple(out)


CONNECT_TIMEOUT = 10.0  # seconds for a Dask scheduler to answer
SCHEMES = ("tcp", "tls", "ws", "wss")


class ExecutorError(HmspipeError):
    """An executor that cannot be reached or started: nothing was computed."""

    exit_code = 2


class ExecutorLost(HmspipeError):
    """The executor went away during the run (a Dask scheduler lost): the finished cases
    are kept, --resume runs the others. `summary` is the run's summary."""

    exit_code = 3
    summary: dict | None = None


def scheduler_address(text: str) -> str:
    """A Dask scheduler address, checked: SCHEME://HOST:PORT (SCHEME tcp, tls, ws or wss;
    HOST:PORT alone is tcp), or ExecutorError with one line saying why not."""
    raw = str(text).strip()
    if not raw:
        raise ExecutorError("--scheduler: give the scheduler's address, tcp://HOST:PORT")
    scheme, sep, rest = raw.partition("://")
    if not sep:
        scheme, rest = "tcp", raw
    if scheme == "inproc":
        raise ExecutorError(f"--scheduler {raw}: an inproc address lives inside one process; "
                            "give tcp://HOST:PORT")  # fmt: skip
    if scheme not in SCHEMES:
        raise ExecutorError(f"--scheduler {raw}: unknown protocol {scheme!r} (one of "
                            f"{', '.join(SCHEMES)}: tcp://HOST:PORT)")  # fmt: skip
    if rest.startswith("["):
        host, _, port = rest[1:].partition("]")
        port = port[1:] if port.startswith(":") else ""
    else:
        host, _, port = rest.rpartition(":")
    if not host or ":" in host and not rest.startswith("[") or not port.isdigit() \
            or not 1 <= int(port) <= 65535:  # fmt: skip
        raise ExecutorError(f"--scheduler {raw}: not an address (tcp://HOST:PORT; an IPv6 host "
                            "in brackets, tcp://[::1]:8786)")  # fmt: skip
    return f"{scheme}://{rest}"


class Pool:
    """Where tasks run: the calling process (one worker), a local process pool, or a Dask
    cluster. A local pool broken by a lost worker is replaced by a new one (`renew`)."""

    def __init__(self, workers: int = 1, scheduler: str | None = None, steady: bool = True):
        self.workers, self.scheduler, self.steady = workers, scheduler, steady
        self.serial = workers <= 1 and scheduler is None
        self.executor = None
        self._client = None
        self.address = None
        if scheduler is not None:
            self._connect(scheduler)

    def _connect(self, address: str) -> None:
        """A client of the Dask scheduler at address, within CONNECT_TIMEOUT (the client's
        own timeout does not hold against a port that accepts and never answers, such as a
        web server's: the connection is made in a daemon thread that is abandoned)."""
        address = scheduler_address(address)
        import logging

        try:
            from distributed import Client
        except ImportError:
            raise ExecutorError("--scheduler needs Dask: pip install 'hmspipe[dask]'") from None
        # the client's own logs (a closed comm, its reconnection attempts, with tracebacks):
        # what matters to the run, it says itself, in one line
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        out: dict = {}

        def connect():
            try:
                # not the default client: one abandoned half-way must not become what dask
                # (and xarray's writes) use next in this process
                out["client"] = Client(address, timeout=f"{CONNECT_TIMEOUT}s",
                                       set_as_default=False)  # fmt: skip
            except BaseException as exc:  # noqa: BLE001  (reported below)
                out["error"] = exc

        thread = threading.Thread(target=connect, daemon=True, name="hmspipe-connect")
        thread.start()
        thread.join(CONNECT_TIMEOUT + 1.0)
        if "client" not in out:
            exc = out.get("error")
            why = f"({type(exc).__name__})" if exc is not None else \
                f"within {CONNECT_TIMEOUT:g} s"  # fmt: skip
            raise ExecutorError(f"--scheduler {address}: no Dask scheduler answers {why}")
        self._client = out["client"]
        self.address = address
        self.executor = self._client.get_executor()
        self.slots = max(1, sum(self._client.nthreads().values()))

    def scheduler_lost(self, wait: float = 10.0) -> bool:
        """A Dask client that has lost its scheduler (and has not got it back within wait
        seconds): its futures were cancelled, not failed."""
        if self._client is None:
            return False
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            status = self._client.status
            if status == "running":
                return False
            if status in ("closed", "closing"):
                return True
            time.sleep(0.2)
        return True

    def start(self):
        if self.executor is None and not self.serial:
            for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                        "MKL_NUM_THREADS"):  # fmt: skip
                os.environ[var] = "1"  # for spawned workers, read before they import numpy
            method = START_METHOD if START_METHOD in multiprocessing.get_all_start_methods() \
                else "spawn"  # fmt: skip
            self.executor = cf.ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context(method),
                initializer=_init_steady_worker if self.steady else _init_worker,
            )
            self.slots = self.workers
        return self.executor

    def submit(self, fn, *args):
        """Submit to the executor; a local pool whose processes cannot be started (a process
        limit, no memory) is one ExecutorError line instead of a traceback per worker."""
        try:
            return self.executor.submit(fn, *args)
        except (OSError, RuntimeError) as exc:
            if self._client is not None or isinstance(exc, BrokenProcessPool):
                raise
            self.stop(kill=True)
            raise ExecutorError(
                f"--workers {self.workers}: cannot start the worker processes "
                f"({getattr(exc, 'strerror', None) or exc}); try fewer"
            ) from None

    def renew(self) -> None:
        """Replace a local pool that a lost worker broke (Dask replaces its own workers)."""
        if self._client is None:
            self.stop(kill=True)
            self.start()

    def stop(self, kill: bool = False) -> None:
        ex, self.executor = self.executor, None
        if ex is None or self._client is not None:
            self.executor = ex
            return
        processes = list(getattr(ex, "_processes", {}).values()) if kill else []
        ex.shutdown(wait=not kill, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.kill()

    def close(self, kill: bool = False) -> None:
        self.stop(kill=kill)
        if self._client is not None:
            self._client.close()
            self._client = None
            self.executor = None


def make_executor(workers: int, scheduler: str | None, steady: bool = True):
    """(executor, closer) for callers that want a plain concurrent.futures.Executor."""
    pool = Pool(workers, scheduler, steady)
    if pool.serial:
        return _Serial(), lambda: None
    return pool.start(), pool.close


class _Serial(cf.Executor):
    """Runs each task in the calling process when submitted (one worker, no pool)."""

    def submit(self, fn, /, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001  (handed to the caller through the future)
            fut.set_exception(exc)
        return fut


class Progress:
    """A bar with rate and ETA on a terminal, plain lines otherwise; a line per failure."""

    def __init__(self, total: int, done: int, stream=None, quiet: bool = False):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.printed = -1  # the count of the last line printed (off a terminal)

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
        elif (final or now - self.last > 10.0 or self.done == self.total) \
                and self.printed != self.done:  # fmt: skip
            print(f"{self.done}/{self.total} cases, {rate:.2f} cases/s, ETA {eta_s}",
                  file=self.stream, flush=True)  # fmt: skip
            self.last, self.printed = now, self.done


# ------------------------------------------------------------------------ the pipeline


class Sink(Protocol):
    """Where records go (hmspipe.store.SweepSink writes them; a MemorySink keeps them)."""

    def done(self, flat: int) -> bool: ...

    def n_done(self) -> int: ...

    def add(self, record: dict) -> None: ...

    def flush(self) -> None: ...

    def finish(self) -> dict: ...


MAX_ATTEMPTS = 4  # a task whose worker dies is run again, up to this many times in all


def _failed(task, exc) -> list[dict]:
    reason = f"worker error: {exc!r}"[:300]
    return [{"flat": c.flat, "series": {}, "summary": {"status": "failed", "reason": reason}}
            for c in task]  # fmt: skip


def run(
    scene: Scene,
    sink: Sink,
    workers: int = 1,
    scheduler: str | None = None,
    quiet: bool = False,
    stream=None,
    write_every: float = 2.0,
    pool: Pool | None = None,
) -> dict:
    """Run the cases of a scene the sink does not hold yet; returns a summary (the sink's
    counts, wall time, how many were computed now, how many were lost). KeyboardInterrupt
    (Ctrl-C or SIGTERM) carries the summary; the finished cases are in the sink.

    A task whose worker died (a killed pool process, a lost Dask worker) is run again, up
    to MAX_ATTEMPTS times; it is never recorded as failed for that. At most a few tasks per
    worker are in flight, so that memory does not grow with the scene."""
    t0 = time.perf_counter()
    steady = not scene.stability_only
    pool = pool or Pool(workers, scheduler, steady=steady)
    total = scene.n_cases
    n_todo = total - sink.n_done()
    todo = (c for c in cases(scene) if not sink.done(c.flat))
    if steady and n_todo:
        from .kernels import warm_up

        warm_up()  # compile or load the numba cache here, once, before any worker starts
    progress = Progress(total, total - n_todo, stream=stream, quiet=quiet)
    state = {"last": -math.inf, "cost": 0.0}  # the first case is in the file at once

    def take(records):
        for rec in records:
            sink.add(rec)
            progress.case(case_at(scene, rec["flat"]).label(), rec["summary"])
        now = time.perf_counter()
        if now - state["last"] > max(write_every, 10 * state["cost"]):
            sink.flush()
            state["cost"] = time.perf_counter() - now
            state["last"] = time.perf_counter()
        signals.check()  # after the records are kept

    interrupted, terminated, lost, stopped = False, False, [], None
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {}
    was_raising = signals._STATE["raising"]
    if main_thread:
        previous = {sig: signal.getsignal(sig) for sig in signals.EXIT}
        signals.install()
        signals.raising(True)
    try:
        signals.check()  # a signal that came before the run
        queue = iter(tasks(scene, todo))
        if pool.serial:
            for task in queue:
                take(run_task(scene.config, task, scene.outputs, scene.stability_only))
        else:
            lost = _run_pooled(scene, pool, queue, take)
    except KeyboardInterrupt as exc:
        interrupted, terminated = True, isinstance(exc, Terminated)
        signals.clear()  # handled: raised again below, with the summary
    except HmspipeError as exc:  # the executor or the sink stopped taking cases
        stopped = exc
    finally:
        if main_thread:
            signals.raising(was_raising)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        pool.close(kill=interrupted or stopped is not None)
    sink.flush()
    progress.show(final=True)
    summary = sink.finish()
    summary.update(cases=total, computed=getattr(sink, "computed", n_todo),
                   interrupted=interrupted, lost=len(lost),
                   target=scene.config["numerics"]["target"],
                   wall_s=time.perf_counter() - t0)  # fmt: skip
    if interrupted:
        raise (Terminated if terminated else KeyboardInterrupt)(summary)
    if stopped is not None:
        stopped.summary = summary
        raise stopped
    return summary


def _run_pooled(scene: Scene, pool: Pool, queue, take) -> list:
    """Keep a few tasks per worker in flight; rerun those whose worker died."""
    lost_errors = _lost_work_errors()
    attempts: dict[int, int] = {}
    retry: list = []
    lost: list = []
    running: dict = {}
    pool.start()
    window = 3 * pool.slots
    exhausted = broken = False
    while True:
        while not broken and len(running) < window and (retry or not exhausted):
            task = retry.pop() if retry else next(queue, None)
            if task is None:
                exhausted = True
                break
            fut = pool.submit(run_task, scene.config, task, scene.outputs,
                              scene.stability_only)  # fmt: skip
            running[fut] = task
        if not running:
            if broken:  # every task of the broken pool has come back: start a new one
                pool.renew()
                pool.start()
                broken = False
                continue
            return lost
        done, _ = cf.wait(running, timeout=0.5, return_when=cf.FIRST_COMPLETED)
        if not done:
            signals.check()
        for fut in done:
            task = running.pop(fut)
            try:
                records = fut.result()
            except cf.CancelledError:  # only a lost Dask scheduler cancels: nothing failed
                if pool.scheduler_lost():
                    raise ExecutorLost(f"--scheduler {pool.address}: the Dask scheduler was "
                                       "lost; the finished cases are kept; --resume runs the "
                                       "others") from None  # fmt: skip
                retry.append(task)  # it came back (a restarted scheduler): submit again
                continue
            except lost_errors as exc:
                broken |= isinstance(exc, BrokenProcessPool)
                key = task[0].flat
                attempts[key] = attempts.get(key, 1) + 1
                (retry if attempts[key] <= MAX_ATTEMPTS else lost).append(task)
                continue
            except Exception as exc:  # noqa: BLE001  (the task raised: record it, go on)
                records = _failed(task, exc)
            take(records)
