"""Where the pipe's kernel meets the generic integrators: cached numba entry points, one
registry of methods, and a facade that owns their workspaces and slots.

The integrators take the kernel as an argument and so cannot be cached by themselves
(integrate.base); these wrappers name rhs.pipe_rhs as a global, so their compiled code, with
the integrators inlined for this kernel, is cached on disk and a new process (or pool
worker) loads it instead of compiling. `warm_up()` compiles or loads all of them once.

The entry points are written out per method rather than made by a factory: a cached
function that closes over a dispatcher misses numba's cache in every new process (the
dispatcher pickles differently), which would recompile the integrators in each worker.
Callers use `settle` and `sample` and never touch a method's state arrays.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from .integrate import base, dop853, dopri5, explicit, radau5, sections
from .rhs import pipe_jacobian, pipe_rhs
from .sources import kernels_fingerprint


def _fingerprint() -> int:
    """Hash of the sources compiled into the entry points (sources.fingerprint): numba keys a
    cached function by its own bytecode and closure variables only, not by the functions it
    calls, so it would load a stale kernel after rhs.py or an integrator changed; the entry
    points (and the workspaces, which read the methods' sizes) close over this number, so
    any change to those sources misses the cache and recompiles."""
    return kernels_fingerprint()


# Radau IIA with the pipe's own Jacobian (rhs.pipe_jacobian: one kernel call, not 2N)
RADAU_STEP, RADAU_SOLVE, RADAU_RUN_SECTIONS = radau5.make_method(radau5.analytic(pipe_jacobian))

# A cached entry point must not close over another dispatcher (it would miss numba's cache in
# every new process): the entry points call module-level functions and close over an int.


@njit(cache=True)
def _workspace(n, ws_rows, rc_rows, ctrl_size, facold_slot):
    """A method's stage storage, dense-output coefficients and controller state, its sizes
    given by the caller (a cached function that read them from the method's module would not
    see them change: numba does not follow its globals into the cache key)."""
    ws = np.zeros((ws_rows, n))
    rc = np.zeros((rc_rows, n))
    ctrl = np.zeros(ctrl_size)
    ctrl[facold_slot] = 1e-4
    return ws, rc, ctrl


def _bind(fingerprint: int):
    @njit(cache=True)
    def rhs_value(t, y, args):
        """f(t, y) as a new array (NaN where the kernel fails)."""
        _ = fingerprint
        dy = np.empty_like(y)
        if not pipe_rhs(t, y, args, dy):
            dy[:] = np.nan
        return dy

    @njit(cache=True)
    def rhs_jacobian(t, y, args):
        """The Jacobian of the kernel at (t, y) (rhs.pipe_jacobian; NaN where it fails)."""
        _ = fingerprint
        J = np.empty((y.size, y.size))
        if not pipe_jacobian(t, y, args, np.empty_like(y), J):
            J[:] = np.nan
        return J

    @njit(cache=True)
    def solve(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        """dopri5.solve for the pipe kernel: states at t_eval into Y."""
        _ = fingerprint
        ws, rc, ctrl = _workspace(y0.size, dopri5.WS_ROWS, dopri5.RC_ROWS, dopri5.CTRL_SIZE,
                                  dopri5.S_FACOLD)  # fmt: skip
        return dopri5.solve(
            pipe_rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc,
            ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def solve853(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        """dop853.solve for the pipe kernel: states at t_eval into Y."""
        _ = fingerprint
        ws, rc, ctrl = _workspace(y0.size, dop853.WS_ROWS, dop853.RC_ROWS, dop853.CTRL_SIZE,
                                  dop853.S_FACOLD)  # fmt: skip
        return dop853.solve(
            pipe_rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc,
            ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def run_sections(
        args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out, samples, rec, rec_t,
    ):  # fmt: skip
        """dopri5.run_sections for the pipe kernel."""
        _ = fingerprint
        coef = np.zeros(5)
        return dopri5.run_sections(
            pipe_rhs, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol,
            min_cycles, decay_amp, still_tol, y_sec, out, coef, samples, rec, rec_t,
        )  # fmt: skip

    @njit(cache=True)
    def run_sections853(
        args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out, samples, rec, rec_t,
    ):  # fmt: skip
        """dop853.run_sections for the pipe kernel."""
        _ = fingerprint
        coef = np.zeros(dop853.COEF_SIZE)
        return dop853.run_sections(
            pipe_rhs, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol,
            min_cycles, decay_amp, still_tol, y_sec, out, coef, samples, rec, rec_t,
        )  # fmt: skip

    @njit(cache=True)
    def solve_radau5(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        """radau5's solve for the pipe kernel and its Jacobian: states at t_eval into Y."""
        _ = fingerprint
        ws, rc, ctrl = radau5.new_workspace(y0.size, y0.size // 2)  # see radau5_workspace
        return RADAU_SOLVE(
            pipe_rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc,
            ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def run_sections_radau5(
        args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out, samples, rec, rec_t,
    ):  # fmt: skip
        """radau5's run_sections for the pipe kernel and its Jacobian."""
        _ = fingerprint
        coef = np.zeros(radau5.COEF_SIZE)
        return RADAU_RUN_SECTIONS(
            pipe_rhs, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol,
            min_cycles, decay_amp, still_tol, y_sec, out, coef, samples, rec, rec_t,
        )  # fmt: skip

    return (
        rhs_value, rhs_jacobian, solve, solve853, run_sections, run_sections853, solve_radau5,
        run_sections_radau5,
    )  # fmt: skip


def radau5_workspace(n: int):
    """radau5's workspace for the pipe kernel: f[:N] = y[N:] exactly (y = [p, p']), so the
    top half of its Jacobian is [0, I]."""
    return radau5.workspace(n, n // 2)


(
    rhs_value, rhs_jacobian, solve, solve853, run_sections, run_sections853, solve_radau5,
    run_sections_radau5,
) = _bind(_fingerprint())  # fmt: skip


@dataclass(frozen=True)
class Method:
    """A method bound to the kernel: its module (tableau, slots), its workspace for the
    kernel (n -> (ws, rc, ctrl)) and its two cached entry points."""

    name: str
    module: object
    solve: object
    run_sections: object
    workspace: object
    implicit: bool = False


METHODS = {
    "dopri5": Method("dopri5", dopri5, solve, run_sections, dopri5.workspace),
    "dop853": Method("dop853", dop853, solve853, run_sections853, dop853.workspace),
    "radau5": Method(
        "radau5", radau5, solve_radau5, run_sections_radau5, radau5_workspace, implicit=True
    ),
}
IMPLICIT = "radau5"  # the method of integrator 'radau' and of the stiffness hand-over of 'auto'


def explicit_method(integrator: str, rtol: float) -> str:
    """The explicit method of a run: the one named, or for 'auto' DOP853 at tolerances of
    1e-7 and below, where its 8th order takes about half the evaluations of DOPRI5, and
    DOPRI5 above (Hairer, Norsett, Wanner I, Sec. II.10)."""
    if integrator in METHODS and not METHODS[integrator].implicit:
        return integrator
    return "dop853" if rtol <= 1e-7 else "dopri5"


@dataclass
class SettleRun:
    """What a run to a settled state leaves: the status code (integrate.base, sections), the
    final time and state, the section event table, and the settled cycle where there is one
    (`out` = [multiplicity, period, change now, change before, t of y_sec])."""

    status: int
    t: float
    y: np.ndarray
    y_sec: np.ndarray
    ev: np.ndarray
    nev: int
    out: np.ndarray
    steps: int = 0
    rejected: int = 0
    evaluations: int = 0
    integrator: str = ""
    stiff_switch: bool = False
    method: str = ""  # the METHODS entry that ended the run (sampling continues on it)
    problem: object = None  # scipy's implicit path (integrator 'scipy_radau'), for sampling
    # radau5's record of its last steps (explicit.run_sections): their dense output, (t_old,
    # h) and how many (more than the buffer holds: it overflowed)
    rec: np.ndarray | None = None
    rec_t: np.ndarray | None = None
    rec_count: int = 0


SAMPLE_BLOCK = 512  # uniform samples of the section functional handed to a watch at once
RECORD_STEPS = 2048  # steps of a cycle radau5's run keeps the dense output of (last_cycle)
_NO_RECORD = (np.zeros((0, 1, 1)), np.zeros((0, 2)))  # the explicit methods record nothing


def _drive(m, args, y, ws, rc, ctrl, rs, c, run, t_max, rtol, atol, h_max, opts, deadline,
           hand_over, watch=None):  # fmt: skip
    """Call m.run_sections chunk by chunk until it stops; a stiffness flag ends the run only
    when hand_over (else it is cleared and the method goes on). A watch (see settle) starts
    the uniform sampling of c . y once the run passes watch.start, is handed each full block
    of samples, and ends the run (sections.CLASSIFIED) when it has recognised the motion."""
    status = sections.RUNNING
    samples = np.zeros(SAMPLE_BLOCK)
    record = (run.rec, run.rec_t) if m.implicit and run.rec is not None else _NO_RECORD
    chunk = opts.chunk if watch is None else min(opts.chunk, 2000)
    R = explicit
    while status == sections.RUNNING:
        status = m.run_sections(
            args, y, ws, rc, ctrl, rs, c, run.ev, t_max, rtol, atol, h_max, chunk,
            opts.tol, opts.min_cycles, opts.decay_amp, opts.still_tol, run.y_sec, run.out,
            samples, *record,
        )  # fmt: skip
        if status == sections.RUNNING and watch is not None:
            if rs[R.R_SDT] == 0.0 and rs[R.R_T] >= watch.start:
                dt = watch.spacing(run.ev, int(rs[R.R_NEV]))
                if dt > 0.0:
                    rs[R.R_SDT], rs[R.R_SNEXT], rs[R.R_SCOUNT] = dt, rs[R.R_T], 0.0
            elif rs[R.R_SDT] > 0.0 and rs[R.R_SCOUNT] >= samples.size:
                t0 = rs[R.R_SNEXT] - samples.size * rs[R.R_SDT]
                if watch.take(t0, rs[R.R_SDT], samples.copy(), run.ev, int(rs[R.R_NEV]), y):
                    status = sections.CLASSIFIED
                rs[R.R_SCOUNT] = 0.0
        if status == sections.RUNNING and time.perf_counter() > deadline:
            status = base.TIME_LIMIT
        if status == base.STIFF and not hand_over:
            ctrl[m.module.S_STIFF] = 0.0
            ctrl[m.module.S_IASTI] = 0.0
            status = sections.RUNNING
    if watch is not None and rs[R.R_SDT] > 0.0 and status in (base.STIFF, sections.TIME_UP):
        n = int(rs[R.R_SCOUNT])  # the samples of an unfinished block
        t0 = rs[R.R_SNEXT] - n * rs[R.R_SDT]
        watch.take(t0, rs[R.R_SDT], samples[:n].copy(), run.ev, int(rs[R.R_NEV]), y,
                   final=status == sections.TIME_UP)  # fmt: skip
        rs[R.R_SCOUNT] = 0.0
    run.steps = int(rs[m.module.R_STEPS])
    run.rejected += int(ctrl[m.module.S_NREJ])
    run.evaluations += int(ctrl[m.module.S_NEVAL])
    run.t = float(rs[m.module.R_T])
    run.nev = int(rs[m.module.R_NEV])
    run.rec_count = int(rs[explicit.R_RCOUNT])
    run.method = m.name
    return status


def settle(args, y0, c, integrator, rtol, atol, t_max, opts, h_max=0.5, watch=None) -> SettleRun:
    """Integrate y' = f(y) from y0 until the Poincare section of c . y settles, the motion
    decays, t_max passes or the wall limit of `opts` (SettleOptions) is reached.

    'radau' runs the implicit method (radau5) throughout; 'auto' hands over to it when the
    explicit method detects stiffness, continuing from the explicit driver's state (time,
    step, event table, running minimum); 'scipy_radau' is scipy's Radau driven from Python
    (integrate.radau, kept as a cross-check).

    watch (optional) recognises a motion that does not settle: it has `start` (the tau from
    which to sample c . y uniformly), `spacing(ev, nev)` (the sample spacing, from the
    events so far) and `take(t0, dt, samples, ev, nev, y, final=False)`, which returns True
    to stop the run; the samples leave the steps, and so every settled result, unchanged."""
    n2 = y0.size
    y = y0.copy()
    deadline = time.perf_counter() + opts.wall_limit
    if watch is not None:
        watch.deadline = deadline  # its own work (a Lyapunov exponent) stops there too
    run = SettleRun(sections.RUNNING, 0.0, y, np.zeros(n2), np.zeros((4096, 3)), 0, np.zeros(5))
    name = explicit_method(integrator, rtol)
    status = sections.RUNNING
    rs = explicit.driver_state()
    if integrator not in ("radau", "scipy_radau"):
        m = METHODS[name]
        ws, rc, ctrl = m.workspace(n2)
        run.integrator = name
        status = _drive(m, args, y, ws, rc, ctrl, rs, c, run, t_max, rtol, atol, h_max, opts,
                        deadline, integrator == "auto", watch)  # fmt: skip
        if status == base.STIFF:
            run.stiff_switch = True
    if integrator == "radau" or run.stiff_switch:
        m = METHODS[IMPLICIT]
        ws_i, rc_i, ctrl_i = m.workspace(n2)
        run.rec, run.rec_t = np.empty((RECORD_STEPS,) + rc_i.shape), np.empty((RECORD_STEPS, 2))
        if run.stiff_switch:  # rs goes on as it is; f(t, y) is the explicit method's K1
            ws_i[m.module.K1] = ws[METHODS[name].module.K1]
        run.integrator = f"{name}+radau" if run.stiff_switch else "radau"
        status = _drive(m, args, y, ws_i, rc_i, ctrl_i, rs, c, run, t_max, rtol, atol, h_max,
                        opts, deadline, False, watch)  # fmt: skip
    if integrator == "scipy_radau":
        from .integrate import radau

        problem = radau.KernelProblem(rhs_value, rhs_jacobian, args)
        run.problem = problem
        run.integrator = "scipy_radau"
        status, t, y, run.nev, ye, steps = radau.run_sections(
            problem, run.t, y, c, run.ev, run.nev, t_max, rtol, atol, opts.tol, opts.min_cycles,
            opts.decay_amp, opts.still_tol, deadline, run.out,
        )  # fmt: skip
        run.t = float(t)
        run.steps += steps
        run.evaluations += problem.nfev
        if ye is not None:
            run.y_sec = ye
    run.status, run.y = status, y
    return run


def last_cycle(run: SettleRun, times) -> np.ndarray | None:
    """States at `times` within the settled cycle that ended run (out[1] before its last
    section to that section) from radau5's record of its steps, which costs no integration;
    None where the run has no whole record of it (another method, the stiffness hand-over
    within the cycle, a cycle of more than RECORD_STEPS steps)."""
    k = run.rec_count
    if run.rec is None or run.method != IMPLICIT or not 0 < k <= RECORD_STEPS:
        return None
    if run.rec_t[0, 0] > times[0] + 1e-12 * abs(times[0]):
        return None
    Y = np.zeros((times.size, run.y.size))
    return Y if radau5.dense_at(run.rec, run.rec_t, k, times, Y) else None


def sample(run: SettleRun, args, y0, times, integrator, rtol, atol):
    """States at `times` (the first is y0's) on the path the run took (the method that ended
    it); None if it fails."""
    if run.problem is not None:
        from .integrate import radau

        return radau.sample(run.problem, y0, times, rtol, atol)
    Y = np.zeros((times.size, y0.size))
    solve_fn = METHODS[run.method or explicit_method(integrator, rtol)].solve
    st = solve_fn(args, times[0], y0, times, rtol, atol, 0.5, 10**7, Y, np.zeros(5))
    return Y if st == base.OK else None


def warm_up() -> None:
    """Compile (or load from numba's cache) every entry point on a tiny problem."""
    from .galerkin import PipeModel
    from .params import Field, Numerics, Pattern, Pipe

    model = PipeModel(Pipe(), Field(), Pattern(), Numerics(modes=1))
    args = model.rhs_args(1.0)
    y = np.zeros(2)
    rhs_value(0.0, y, args)
    rhs_jacobian(0.0, y, args)
    Y = np.zeros((2, 2))
    for m in METHODS.values():
        m.solve(args, 0.0, y, np.array([0.0, 1e-3]), 1e-6, 1e-9, 0.1, 10, Y, np.zeros(5))
        ws, rc, ctrl = m.workspace(2)
        m.run_sections(
            args, y.copy(), ws, rc, ctrl, m.module.driver_state(), np.zeros(2), np.zeros((8, 3)),
            1e-3, 1e-6, 1e-9, 0.1, 1, 1e-6, 6, 1e-4, 1e-10, np.zeros(2), np.zeros(5),
            np.zeros(1), np.zeros((1,) + rc.shape), np.zeros((1, 2)),
        )  # fmt: skip
    radau5.dense_at(np.zeros((1, radau5.RC_ROWS, 2)), np.ones((1, 2)), 1, np.zeros(1), Y[:1])
