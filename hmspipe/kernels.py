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

import ast
import hashlib
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from .integrate import base, dop853, dopri5, sections
from .rhs import pipe_rhs

_PACKAGE = Path(__file__).resolve().parent


def compiled_sources(module_file: str | Path = __file__) -> list[Path]:
    """This module and every module of the package it imports at its top level, followed
    transitively (read from the sources, so that no list is kept by hand)."""
    seen: dict[Path, None] = {}
    todo = [Path(module_file).resolve()]
    while todo:
        path = todo.pop()
        if path in seen or not path.is_file():
            continue
        seen[path] = None
        tree = ast.parse(path.read_text())
        for node in tree.body:
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                base_dir = path.parent
                for _ in range(node.level - 1):
                    base_dir = base_dir.parent
                parts = node.module.split(".") if node.module else []
                target = base_dir.joinpath(*parts)
                names = [a.name for a in node.names] if not parts or target.is_dir() else []
                todo.append(target.with_suffix(".py") if parts else path)
                todo.extend(target / f"{n}.py" for n in names)
                if target.is_dir():
                    todo.append(target / "__init__.py")
    return sorted(p for p in seen if _PACKAGE in p.parents or p.parent == _PACKAGE)


def _fingerprint() -> int:
    """Hash of the sources compiled into the entry points. numba keys a cached function by its
    own bytecode and closure variables only, not by the functions it calls (it would load a
    stale kernel after rhs.py or an integrator changed); the entry points close over this
    number, so any change to those sources misses the cache and recompiles."""
    h = hashlib.sha256()
    for path in compiled_sources():
        h.update(path.read_bytes())
    return int(h.hexdigest()[:15], 16)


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
        """Forward-difference Jacobian of the kernel at (t, y)."""
        _ = fingerprint
        f0 = np.empty_like(y)
        pipe_rhs(t, y, args, f0)
        J = np.empty((y.size, y.size))
        base.fd_jacobian(pipe_rhs, t, y, args, f0, J, np.empty_like(y), np.empty_like(y))
        return J

    @njit(cache=True)
    def solve(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        """dopri5.solve for the pipe kernel: states at t_eval into Y."""
        _ = fingerprint
        ws, rc, ctrl = _workspace5(y0.size)
        return dopri5.solve(
            pipe_rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc,
            ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def solve853(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        """dop853.solve for the pipe kernel: states at t_eval into Y."""
        _ = fingerprint
        ws, rc, ctrl = _workspace853(y0.size)
        return dop853.solve(
            pipe_rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc,
            ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def run_sections(
        args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out,
    ):  # fmt: skip
        """dopri5.run_sections for the pipe kernel."""
        _ = fingerprint
        coef = np.zeros(5)
        return dopri5.run_sections(
            pipe_rhs, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol,
            min_cycles, decay_amp, still_tol, y_sec, out, coef,
        )  # fmt: skip

    @njit(cache=True)
    def run_sections853(
        args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out,
    ):  # fmt: skip
        """dop853.run_sections for the pipe kernel."""
        _ = fingerprint
        coef = np.zeros(dop853.COEF_SIZE)
        return dop853.run_sections(
            pipe_rhs, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol,
            min_cycles, decay_amp, still_tol, y_sec, out, coef,
        )  # fmt: skip

    return rhs_value, rhs_jacobian, solve, solve853, run_sections, run_sections853


@njit(cache=True)
def _workspace5(n):
    ws = np.zeros((10, n))
    rc = np.zeros((5, n))
    ctrl = np.zeros(7)
    ctrl[dopri5.S_FACOLD] = 1e-4
    return ws, rc, ctrl


@njit(cache=True)
def _workspace853(n):
    ws = np.zeros((dop853.WS_ROWS, n))
    rc = np.zeros((dop853.RC_ROWS, n))
    ctrl = np.zeros(dop853.CTRL_SIZE)
    ctrl[dop853.S_FACOLD] = 1e-4
    return ws, rc, ctrl


rhs_value, rhs_jacobian, solve, solve853, run_sections, run_sections853 = _bind(_fingerprint())


@dataclass(frozen=True)
class Method:
    """An explicit method bound to the kernel: its module (tableau, workspace, slots) and its
    two cached entry points."""

    name: str
    module: object
    solve: object
    run_sections: object


METHODS = {
    "dopri5": Method("dopri5", dopri5, solve, run_sections),
    "dop853": Method("dop853", dop853, solve853, run_sections853),
}


def explicit_method(integrator: str, rtol: float) -> str:
    """The explicit method of a run: the one named, or for 'auto' (and 'radau', for its
    sampling) DOP853 at tolerances of 1e-7 and below, where its 8th order takes about half
    the evaluations of DOPRI5, and DOPRI5 above (Hairer, Norsett, Wanner I, Sec. II.10)."""
    if integrator in METHODS:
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
    problem: object = None  # the implicit path's problem, for sampling on the same path


def settle(args, y0, c, integrator, rtol, atol, t_max, opts, h_max=0.5) -> SettleRun:
    """Integrate y' = f(y) from y0 until the Poincare section of c . y settles, the motion
    decays, t_max passes or the wall limit of `opts` (SettleOptions) is reached. 'auto' hands
    over to the implicit path when the explicit method detects stiffness."""
    n2 = y0.size
    y = y0.copy()
    deadline = time.perf_counter() + opts.wall_limit
    run = SettleRun(sections.RUNNING, 0.0, y, np.zeros(n2), np.zeros((4096, 3)), 0, np.zeros(5))
    name = explicit_method(integrator, rtol)
    status = sections.RUNNING
    if integrator != "radau":
        m = METHODS[name]
        ws, rc, ctrl = m.module.workspace(n2)
        rs = m.module.driver_state()
        run.integrator = name
        while status == sections.RUNNING:
            status = m.run_sections(
                args, y, ws, rc, ctrl, rs, c, run.ev, t_max, rtol, atol, h_max, opts.chunk,
                opts.tol, opts.min_cycles, opts.decay_amp, opts.still_tol, run.y_sec, run.out,
            )  # fmt: skip
            if status == sections.RUNNING and time.perf_counter() > deadline:
                status = base.TIME_LIMIT
            if status == base.STIFF and integrator != "auto":
                ctrl[m.module.S_STIFF] = 0.0
                ctrl[m.module.S_IASTI] = 0.0
                status = sections.RUNNING
        run.steps = int(rs[m.module.R_STEPS])
        run.rejected = int(ctrl[m.module.S_NREJ])
        run.evaluations = int(ctrl[m.module.S_NEVAL])
        run.t = float(rs[m.module.R_T])
        run.nev = int(rs[m.module.R_NEV])
        if status == base.STIFF:
            run.stiff_switch = True
    if integrator == "radau" or run.stiff_switch:
        from .integrate import radau

        problem = radau.KernelProblem(rhs_value, rhs_jacobian, args)
        run.problem = problem
        run.integrator = f"{name}+radau" if run.stiff_switch else "radau"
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


def sample(run: SettleRun, args, y0, times, integrator, rtol, atol):
    """States at `times` (the first is y0's) on the path the run took; None if it fails."""
    if run.problem is not None:
        from .integrate import radau

        return radau.sample(run.problem, y0, times, rtol, atol)
    Y = np.zeros((times.size, y0.size))
    solve_fn = METHODS[explicit_method(integrator, rtol)].solve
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
        ws, rc, ctrl = m.module.workspace(2)
        m.run_sections(
            args, y.copy(), ws, rc, ctrl, m.module.driver_state(), np.zeros(2), np.zeros((8, 3)),
            1e-3, 1e-6, 1e-9, 0.1, 1, 1e-6, 6, 1e-4, 1e-10, np.zeros(2), np.zeros(5),
        )  # fmt: skip
