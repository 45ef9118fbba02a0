"""Where tasks run: the calling process, a local process pool, or a Dask cluster.

The pool is a `concurrent.futures.Executor` with what a sweep needs around it: workers that
die with their parent and run one BLAS thread, a local pool broken by a lost worker replaced
(`renew`), a Dask scheduler reached within a deadline, and the errors that mean the executor,
not a case, failed (ExecutorError before the run, ExecutorLost during it).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool

from ..errors import HmspipeError

# Workers are forked where the platform can (Linux): they start in milliseconds with the
# kernels the parent compiled or loaded already in memory, and no numba threads exist to be
# duplicated (nothing runs parallel=True). Elsewhere they are spawned and load the cache.
START_METHOD = "fork" if sys.platform.startswith("linux") else "spawn"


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
    from .. import kernels

    kernels.warm_up()


MAX_ATTEMPTS = 4  # a task whose worker dies is run again, up to this many times in all


def lost_work_errors() -> tuple[type[BaseException], ...]:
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


def quiet_dask_logs() -> None:
    """Silence the Dask client's own logs (a closed comm, its reconnection attempts, with
    tracebacks): what matters to the run, it says itself, in one line. Dask's configuration
    gives some child loggers (distributed.client) levels and handlers of their own, so the
    parent's level alone does not hold them."""
    import logging

    for name, logger in list(logging.root.manager.loggerDict.items()):
        if name.split(".")[0] in ("distributed", "tornado") and isinstance(logger, logging.Logger):
            logger.setLevel(logging.CRITICAL)
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def _dask_client(address: str):
    """A client of the Dask scheduler at a checked address, within CONNECT_TIMEOUT (the
    client's own timeout does not hold against a port that accepts and never answers, such as
    a web server's: the connection is made in a daemon thread that is abandoned)."""

    try:
        from distributed import Client
    except ImportError:
        raise ExecutorError("--scheduler needs Dask: pip install 'hmspipe[dask]'") from None
    quiet_dask_logs()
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
    return out["client"]


def _process_pool(workers: int, steady: bool) -> cf.ProcessPoolExecutor:
    """A local pool of worker processes, forked where the platform can, each set up by
    _init_worker (and, for steady tasks, with the kernels warmed up)."""
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                "MKL_NUM_THREADS"):  # fmt: skip
        os.environ[var] = "1"  # for spawned workers, read before they import numpy
    method = START_METHOD if START_METHOD in multiprocessing.get_all_start_methods() \
        else "spawn"  # fmt: skip
    return cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context(method),
        initializer=_init_steady_worker if steady else _init_worker,
    )


class InProcess(cf.Executor):
    """The calling process as an executor: a task runs when it is submitted and comes back as
    a finished future, its result or its exception, so that one loop serves one worker and
    many. Ctrl-C and SIGTERM (not Exceptions) leave at once, as from a plain loop."""

    def submit(self, fn, /, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001  (the task's failure is its future's)
            fut.set_exception(exc)
        return fut


class Pool:
    """Where tasks run: the calling process (one worker), a local process pool, or a Dask
    cluster, each behind a concurrent.futures.Executor. A local pool broken by a lost worker
    is replaced by a new one (`renew`). `in_flight`: the tasks to keep submitted (one in the
    calling process, which runs each as it is submitted; a few per worker elsewhere)."""

    def __init__(self, workers: int = 1, scheduler: str | None = None, steady: bool = True):
        self.workers, self.scheduler, self.steady = workers, scheduler, steady
        self.serial = workers <= 1 and scheduler is None
        self.executor = None
        self._client = None
        self.address = None
        if scheduler is not None:
            self._connect(scheduler)

    def _connect(self, address: str) -> None:
        """The pool on the Dask cluster whose scheduler is at address (see _dask_client)."""
        address = scheduler_address(address)
        self._client = _dask_client(address)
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
        if self.executor is None:
            self.executor = InProcess() if self.serial else _process_pool(self.workers,
                                                                          self.steady)  # fmt: skip
            self.slots = self.workers if not self.serial else 1
        return self.executor

    @property
    def in_flight(self) -> int:
        return 1 if self.serial else 3 * self.slots

    def results(self, fn, jobs: list[tuple]) -> list:
        """fn(*job) for every job, in order, over the pool (started if it is not). Jobs
        whose worker died are run again on a renewed pool, up to MAX_ATTEMPTS times; then
        ExecutorLost (one line)."""
        lost_errors = lost_work_errors()
        out: list = [None] * len(jobs)
        todo = list(range(len(jobs)))
        for _ in range(MAX_ATTEMPTS):
            ex, running = self.start(), {}
            try:
                for i in todo:
                    running[i] = ex.submit(fn, *jobs[i])
            except BrokenProcessPool:  # a worker died before any future said so
                pass
            lost = []
            for i in todo:
                try:
                    if i not in running:
                        raise BrokenProcessPool("not submitted")
                    out[i] = running[i].result()
                except lost_errors:
                    lost.append(i)
            if not lost:
                return out
            todo = lost
            self.renew()
        raise ExecutorLost(f"{len(todo)} jobs lost their worker {MAX_ATTEMPTS} times; "
                           "nothing was written for them")  # fmt: skip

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
