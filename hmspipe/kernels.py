"""The pipe's right-hand side bound to the generic integrators, as cached numba entry points.

The integrators take the kernel as an argument and so cannot be cached by themselves
(integrate.base); these wrappers name rhs.pipe_rhs as a global, so their compiled code, with
the integrators inlined for this kernel, is cached on disk and a new process (or pool
worker) loads it instead of compiling. `warm_up()` compiles or loads all of them once.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit

from . import rhs
from .integrate import base, dop853, dopri5, explicit, sections
from .rhs import pipe_rhs


def _fingerprint() -> int:
    """Hash of the sources compiled into the entry points. numba keys a cached function by its
    own bytecode and closure variables only, not by the functions it calls (it would load a
    stale kernel after rhs.py or an integrator changed); the entry points close over this
    number, so any change to those sources misses the cache and recompiles."""
    h = hashlib.sha256()
    for mod in (rhs, base, explicit, dopri5, dop853, sections):
        h.update(Path(mod.__file__).read_bytes())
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

# the explicit methods by name: (module, solve, run_sections)
EXPLICIT = {
    "dopri5": (dopri5, solve, run_sections),
    "dop853": (dop853, solve853, run_sections853),
}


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
    for module, solve_fn, sections_fn in EXPLICIT.values():
        solve_fn(args, 0.0, y, np.array([0.0, 1e-3]), 1e-6, 1e-9, 0.1, 10, Y, np.zeros(5))
        ws, rc, ctrl = module.workspace(2)
        sections_fn(
            args, y.copy(), ws, rc, ctrl, module.driver_state(), np.zeros(2), np.zeros((8, 3)),
            1e-3, 1e-6, 1e-9, 0.1, 1, 1e-6, 6, 1e-4, 1e-10, np.zeros(2), np.zeros(5),
        )  # fmt: skip
