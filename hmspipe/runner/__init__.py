"""The one case pipeline: a scene's cases, as tasks, over an executor, into a sink.

Every command runs through here (after pyro2's driver): `simulate` is a scene of one case,
`stability` a scene without U (each case one U_cr), `sweep` any scene. A case is one point of
the outer product of the scene's axes; without continuation each case is a task; with
`continuation.direction` the cases of one line along U (the other axes fixed) form one task,
run in order, each starting from the previous case's settled state, so hysteresis shows, and
different lines run in parallel. Tasks go to a `concurrent.futures.Executor`: the calling
process for one worker, a local process pool, or a Dask cluster.

A finished case is a record, `{"flat": index, "summary": scalars, "series": arrays}`, handed
to a sink (hmspipe.store writes them; see `Sink`). Every loop that computes cases lives here
(`sweep`: a scene into its store, a continuation, the library's maps); the store only stores.

- cases: a scene's cases and tasks;
- results: one case, from the configuration to a result and a record (the worker's side);
- pool: the executors (the calling process, a local pool, a Dask cluster), one loop for all;
- run: the pipeline (cases -> tasks -> pool -> records -> sink) and its progress line;
- sweep: a scene into its store, continuations, the library's maps and loci.
"""

from ..lazy import lazy_names
from .cases import LINEAR_BATCH, STEADY_BATCH, Case, case_at, cases, tasks
from .pool import (
    CONNECT_TIMEOUT,
    START_METHOD,
    ExecutorError,
    ExecutorLost,
    Pool,
    scheduler_address,
)
from .results import (
    continuation_result,
    initial_state,
    line_stability,
    linear_record,
    linear_result,
    n_multipliers,
    run_task,
    steady_record,
    steady_result,
)
from .run import MAX_ATTEMPTS, Progress, Sink, Terminated, run

# sweep's names are imported when first used: it loads xarray and the store (0.3 s), which
# `simulate` and `stability` without -o never need
_SWEEP = ("eigenvalue_loci", "in_store_order", "run_continuation", "run_sweep", "stability_map")

__all__ = [
    "CONNECT_TIMEOUT", "LINEAR_BATCH", "MAX_ATTEMPTS", "START_METHOD", "STEADY_BATCH", "Case",
    "ExecutorError", "ExecutorLost", "Pool", "Progress", "Sink", "Terminated", "case_at",
    "cases", "continuation_result", "eigenvalue_loci", "in_store_order", "initial_state",
    "line_stability", "linear_record", "linear_result", "n_multipliers", "run", "run_continuation",
    "run_sweep", "run_task", "scheduler_address", "stability_map", "steady_record",
    "steady_result", "tasks",
]  # fmt: skip


__getattr__, __dir__ = lazy_names(__name__, dict.fromkeys(_SWEEP, "sweep"), globals(), __all__)
