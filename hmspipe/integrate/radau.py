"""scipy's Radau IIA (order 5) driven by a numba kernel and its Jacobian: the cross-check of
the numba implicit path (integrate.radau5), selected as integrator 'scipy_radau'. The same
Poincare-section rule as
the explicit path (sections.check_events) decides when a cycle has settled. The drivers take
any of scipy's OdeSolver methods by name (`method`, Radau by default), so that benchmarks can
run scipy's other methods under exactly the same rule.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import integrate
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from . import sections
from .base import NONFINITE, STEP_UNDERFLOW, TIME_LIMIT

IMPLICIT = ("Radau", "BDF", "LSODA")  # scipy methods that take the Jacobian


class KernelProblem:
    """f(t, y) and df/dy in the form scipy's solvers call, from jitted `value(t, y, args)`
    and `jacobian(t, y, args)` entry points of a kernel."""

    def __init__(self, value, jacobian, args):
        self.value, self.jacobian, self.args = value, jacobian, args
        self.nfev = 0

    def f(self, t, y):
        self.nfev += 1
        return self.value(t, np.ascontiguousarray(y, dtype=float), self.args)

    def jac(self, t, y):
        self.nfev += y.size + 1
        return self.jacobian(t, np.ascontiguousarray(y, dtype=float), self.args)


def _one_blas_thread():
    """scipy's Radau factorizes with LAPACK; a multithreaded BLAS sums in another order, so
    the same case would differ in the last bits from one process to another. One BLAS thread
    makes a case reproducible whatever the executor (threadpoolctl)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def run_sections(
    problem,
    t0,
    y0,
    c,
    ev,
    nev,
    t_max,
    rtol,
    atol,
    tol,
    min_cycles,
    decay_amp,
    still_tol,
    wall_deadline,
    out,
    method="Radau",
):
    """Counterpart of the explicit run_sections for a scipy method (Radau by default);
    returns (status, t, y, nev, y_sec, steps)."""
    with _one_blas_thread():
        return _run_sections(problem, t0, y0, c, ev, nev, t_max, rtol, atol, tol, min_cycles,
                             decay_amp, still_tol, wall_deadline, out, method)  # fmt: skip


def _jacobian(problem, method) -> dict:
    return {"jac": problem.jac} if method in IMPLICIT else {}


def _run_sections(problem, t0, y0, c, ev, nev, t_max, rtol, atol, tol, min_cycles, decay_amp,
                  still_tol, wall_deadline, out, method):  # fmt: skip
    solver = getattr(integrate, method)(
        problem.f, t0, y0, t_max, rtol=rtol, atol=atol, **_jacobian(problem, method)
    )
    steps = 0
    de0 = float(c @ problem.f(t0, y0))
    run_min = np.inf
    while True:
        if time.perf_counter() > wall_deadline:
            return TIME_LIMIT, solver.t, solver.y, nev, None, steps
        if solver.status == "finished":
            return sections.TIME_UP, solver.t, solver.y, nev, None, steps
        msg = solver.step()
        if solver.status == "failed":
            code = STEP_UNDERFLOW if msg and "step size" in str(msg) else NONFINITE
            return code, solver.t, solver.y, nev, None, steps
        steps += 1
        y1 = solver.y
        if not np.all(np.isfinite(y1)):
            return NONFINITE, solver.t, y1, nev, None, steps
        f1 = getattr(solver, "f", None)  # f(t, y) at the step end, where the solver keeps it
        if f1 is None:
            f1 = problem.f(solver.t, y1)
        de1 = float(c @ f1)
        e1 = float(c @ y1)
        t_a, t_b = solver.t_old, solver.t
        if (de0 < 0.0 <= de1) or (de0 > 0.0 >= de1):
            sol = solver.dense_output()

            def slope(t, sol=sol):
                return float(c @ problem.f(t, sol(t)))

            try:
                te = brentq(slope, t_a, t_b, xtol=1e-13 * max(1.0, abs(t_b)))
            except ValueError:
                te = t_b
            ye = sol(te)
            ve = float(c @ ye)
            if de0 < 0.0:
                run_min = min(run_min, ve)
            else:
                if nev == ev.shape[0]:
                    half = nev // 2
                    ev[: nev - half] = ev[half:nev]
                    nev -= half
                ev[nev] = (te, ve, min(run_min, ve))
                nev += 1
                run_min = e1
                status = sections.check_events(ev, nev, tol, min_cycles, decay_amp, out)
                if status == sections.PERIODIC:
                    out[4] = te
                    return status, t_b, y1, nev, ye, steps
                if status == sections.DECAYED:
                    return status, t_b, y1, nev, None, steps
        run_min = min(run_min, e1)
        de0 = de1
        if np.max(np.abs(f1)) < still_tol * (1.0 + np.max(np.abs(y1))):
            return sections.DECAYED, t_b, y1, nev, None, steps


def sample(problem, y0, times, rtol, atol, method="Radau"):
    """States at the given times (first = start) by a scipy method with continuous output."""
    with _one_blas_thread():
        sol = solve_ivp(
            problem.f,
            (times[0], times[-1]),
            y0,
            method=method,
            t_eval=times,
            rtol=rtol,
            atol=atol,
            **_jacobian(problem, method),
        )
    if sol.status != 0 or sol.y.shape[1] != times.size:
        return None
    return sol.y.T
