"""The pipeline: the cases of a scene the sink does not hold yet, as tasks, over a pool, into
the sink, with a progress line; lost work run again, signals and stops keeping what is
finished."""

from __future__ import annotations

import concurrent.futures as cf
import math
import signal
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from typing import Protocol

from .. import signals
from ..config import Scene
from ..errors import HmspipeError
from ..signals import Terminated
from .cases import case_at, cases, tasks
from .pool import MAX_ATTEMPTS, ExecutorLost, Pool, lost_work_errors
from .results import run_task


class Sink(Protocol):
    """Where records go (hmspipe.store.SweepSink writes them; a MemorySink keeps them)."""

    def done(self, flat: int) -> bool: ...

    def n_done(self) -> int: ...

    def add(self, record: dict) -> None: ...

    def flush(self) -> None: ...

    def finish(self) -> dict: ...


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
        from ..kernels import warm_up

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
    was_raising = signals.is_raising()
    if main_thread:
        previous = {sig: signal.getsignal(sig) for sig in signals.EXIT}
        signals.install()
        signals.raising(True)
    try:
        signals.check()  # a signal that came before the run
        lost = _run_pooled(scene, pool, iter(tasks(scene, todo)), take)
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
    """Keep pool.in_flight tasks submitted; rerun those whose worker died."""
    lost_errors = lost_work_errors()
    attempts: dict[int, int] = {}
    retry: list = []
    lost: list = []
    running: dict = {}
    pool.start()
    window = pool.in_flight
    exhausted = broken = False
    while True:
        while not broken and len(running) < window and (retry or not exhausted):
            task = retry.pop() if retry else next(queue, None)
            if task is None:
                exhausted = True
                break
            try:
                fut = pool.submit(run_task, scene.config, task, scene.outputs,
                                  scene.stability_only)  # fmt: skip
            except BrokenProcessPool:  # a worker died before any future said so
                retry.append(task)
                broken = True
                break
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
