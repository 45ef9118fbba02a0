"""The drivers every explicit Runge-Kutta method here shares: integrate to output times
(`solve`) and integrate until the Poincare section settles (`run_sections`).

A method module (dopri5, dop853) provides `step`, `prepare_dense` (a no-op where the dense
output comes with the step), `dense`, `dense_functional`, `functional_value` and its order;
`make_drivers` returns the two drivers bound to them. The drivers take the kernel as an
argument and are inlined (see integrate.base); the method's functions are closure constants,
so the entry points of the problem (hmspipe.kernels) stay cacheable.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import sections
from .base import MAX_STEPS, OK, RHS_FAILED, STIFF, initial_step

# slots of the resumable driver state of run_sections
R_T, R_H, R_NEV, R_RUNMIN, R_DE0, R_STEPS, R_STARTED = range(7)
# the uniform samples of e = c . y that run_sections takes while R_SDT > 0: their spacing,
# the time of the next one and how many the buffer holds
R_SDT, R_SNEXT, R_SCOUNT = 7, 8, 9
# the steps run_sections records (their dense output) since the step that holds the last
# section, where its record buffer has room (more than its size: it overflowed this cycle)
R_RCOUNT = 10


def driver_state() -> np.ndarray:
    return np.zeros(11)


def make_locate_extremum(functional_value):
    @njit(inline="always")
    def locate_extremum(coef, lo, hi):
        """Zero of the slope of c . y(theta) in [lo, hi] (a sign change is assumed), by
        bisection; returns (theta, value)."""
        _, s_lo = functional_value(coef, lo)
        a, b = lo, hi
        for _ in range(60):
            mid = 0.5 * (a + b)
            _, s_mid = functional_value(coef, mid)
            if (s_mid > 0.0) == (s_lo > 0.0):
                a = mid
                s_lo = s_mid
            else:
                b = mid
            if b - a < 1e-15:
                break
        th = 0.5 * (a + b)
        v, _ = functional_value(coef, th)
        return th, v

    return locate_extremum


def make_drivers(step, prepare_dense, dense, dense_functional, functional_value, order, rows,
                 slots):  # fmt: skip
    """(solve, run_sections) for a method. rows = (K1, Y1, K2): the workspace rows of f(t, y)
    and two scratch vectors; slots = (S_NEVAL, S_NREJ, S_STIFF) of its controller state."""
    solve = make_solve(step, prepare_dense, dense, order, rows, slots)
    run_sections = make_run_sections(step, prepare_dense, dense, dense_functional,
                                     functional_value, order, rows, slots)  # fmt: skip
    return solve, run_sections


def make_solve(step, prepare_dense, dense, order, rows, slots):
    """The driver to output times (solve) of make_drivers, bound to a method's functions."""
    K1, Y1, K2 = rows
    S_NEVAL, S_NREJ, S_STIFF = slots

    @njit(inline="always")  # takes a kernel argument (see integrate.base)
    def solve(rhs, args, t0, y, t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl):
        """Integrate from (t0, y) and write the state at the increasing times t_eval into Y.

        y is advanced in place; ws, rc, ctrl come from the method's workspace(). stats
        receives [accepted steps, rejected steps, evaluations, stiff flag, last t]. Returns a
        status code of base; Y rows past a failure are left untouched. Dense output is made
        only for steps with an output time inside."""
        if not rhs(t0, y, args, ws[K1]):
            return RHS_FAILED
        t = t0
        t_end = t_eval[-1]
        j = 0
        while j < t_eval.size and t_eval[j] <= t0:
            Y[j, :] = y
            j += 1
        h = initial_step(rhs, args, t, y, ws[K1], order, rtol, atol, h_max, ws[Y1], ws[K2])
        h_min = 1e-14 * max(1.0, abs(t_end))
        steps = 0
        status = OK
        while j < t_eval.size:
            if steps >= max_steps:
                status = MAX_STEPS
                break
            h = min(h, t_end - t) if t_end - t > 0 else h
            status, h_used, h_next = step(
                rhs, args, t, y, h, h_max, h_min, rtol, atol, ws, rc, ctrl
            )
            if status != OK:
                break
            t_new = t + h_used
            while j < t_eval.size and t_eval[j] <= t_new:
                if t_eval[j] == t_new:
                    Y[j, :] = y
                else:
                    if not prepare_dense(rhs, args, t, h_used, y, ws, rc, ctrl):
                        status = RHS_FAILED
                        break
                    dense(rc, (t_eval[j] - t) / h_used, Y[j])
                j += 1
            t = t_new
            h = h_next
            steps += 1
            if status != OK:
                break
        stats[0] = steps
        stats[1] = ctrl[S_NREJ]
        stats[2] = ctrl[S_NEVAL] + 1.0
        stats[3] = ctrl[S_STIFF]
        stats[4] = t
        return status

    return solve


def make_run_sections(step, prepare_dense, dense, dense_functional, functional_value, order,
                      rows, slots):  # fmt: skip
    """The driver to a settled Poincare section (run_sections) of make_drivers, bound to a
    method's functions."""
    locate_extremum = make_locate_extremum(functional_value)
    K1, Y1, K2 = rows
    S_STIFF = slots[2]

    @njit(inline="always")  # takes a kernel argument (see integrate.base)
    def run_sections(
        rhs, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol,
        min_cycles, decay_amp, still_tol, y_sec, out, coef, samples, rec, rec_t,
    ):  # fmt: skip
        """Integrate, recording the extrema of e = c . y in ev, until the settling rule of
        sections.check_events is met (PERIODIC, y_sec = state at the last maximum), the
        motion has died out (DECAYED), t_max is passed, `chunk` steps were taken (RUNNING:
        call again), or the solver stops (its status). Resumable: everything lives in y, ws,
        rc, ctrl, rs and ev; coef is scratch for dense_functional. The dense output is made
        only on the steps where de/dt = c . f changes sign, and, while rs[R_SDT] > 0, on the
        steps that hold a sample time: e is then sampled every rs[R_SDT] into `samples`, and
        the call returns RUNNING when that buffer is full (the caller empties it by setting
        rs[R_SCOUNT] = 0). Sampling reads the dense output only: the steps are the same.
        Where rec has room (rec.shape[0] > 0), each step's dense output rc goes into rec and
        (t_old, h) into rec_t, from the step that holds the last section on: at PERIODIC
        they hold the settled cycle (one period for multiplicity 1), which need not be
        integrated again to be sampled (dense_at); rs[R_RCOUNT] counts them."""
        n = y.size
        if rs[R_STARTED] == 0.0:
            if not rhs(rs[R_T], y, args, ws[K1]):
                return RHS_FAILED
            rs[R_H] = initial_step(
                rhs, args, rs[R_T], y, ws[K1], order, rtol, atol, h_max, ws[Y1], ws[K2]
            )
            rs[R_RUNMIN] = np.inf
            rs[R_STARTED] = 1.0
            de = 0.0
            for i in range(n):
                de += c[i] * ws[K1, i]
            rs[R_DE0] = de
        t = rs[R_T]
        h = rs[R_H]
        h_min = 1e-13 * max(1.0, t_max)
        nev = int(rs[R_NEV])
        for _ in range(chunk):
            if t >= t_max:
                rs[R_T], rs[R_H], rs[R_NEV] = t, h, nev
                return sections.TIME_UP
            h = min(h, t_max - t + 1e-12)
            st, hu, hn = step(rhs, args, t, y, h, h_max, h_min, rtol, atol, ws, rc, ctrl)
            if st != OK:
                rs[R_T], rs[R_H], rs[R_NEV] = t, h, nev
                return st
            rs[R_STEPS] += 1.0
            if rec.shape[0] > 0:
                if not prepare_dense(rhs, args, t, hu, y, ws, rc, ctrl):  # radau5: nothing
                    rs[R_T], rs[R_H], rs[R_NEV] = t + hu, hn, nev
                    return RHS_FAILED
                k_rec = int(rs[R_RCOUNT])
                if k_rec < rec.shape[0]:
                    rec[k_rec] = rc[: rec.shape[1]]
                    rec_t[k_rec, 0] = t
                    rec_t[k_rec, 1] = hu
                rs[R_RCOUNT] = k_rec + 1.0
            de0 = rs[R_DE0]
            de1 = 0.0
            e1 = 0.0
            vmax = 0.0
            ymax = 0.0
            for i in range(n):
                de1 += c[i] * ws[K1, i]
                e1 += c[i] * y[i]
                vmax = max(vmax, abs(ws[K1, i]))
                ymax = max(ymax, abs(y[i]))
            crossing = (de0 < 0.0 <= de1) or (de0 > 0.0 >= de1)
            if crossing and not prepare_dense(rhs, args, t, hu, y, ws, rc, ctrl):
                # y is already at t + hu: keep the driver state consistent with it
                rs[R_DE0] = de1
                rs[R_T], rs[R_H], rs[R_NEV] = t + hu, hn, nev
                return RHS_FAILED
            if de0 < 0.0 <= de1:
                dense_functional(rc, c, coef)
                th, v = locate_extremum(coef, 0.0, 1.0)
                rs[R_RUNMIN] = min(rs[R_RUNMIN], v)
            rs[R_RUNMIN] = min(rs[R_RUNMIN], e1)
            status = sections.RUNNING
            if de0 > 0.0 >= de1:
                dense_functional(rc, c, coef)
                th, v = locate_extremum(coef, 0.0, 1.0)
                if nev == ev.shape[0]:  # keep the newer half
                    half = nev // 2
                    ev[: nev - half] = ev[half:nev]
                    nev -= half
                ev[nev, sections.EV_T] = t + th * hu
                ev[nev, sections.EV_MAX] = v
                ev[nev, sections.EV_MIN] = rs[R_RUNMIN]
                nev += 1
                rs[R_RUNMIN] = e1
                status = sections.check_events(ev, nev, tol, min_cycles, decay_amp, out)
                if status == sections.PERIODIC:
                    dense(rc, th, y_sec)
                    out[4] = t + th * hu
                elif rec.shape[0] > 0:  # this step starts the record of the next cycle
                    rec[0] = rc[: rec.shape[1]]
                    rec_t[0, 0] = t
                    rec_t[0, 1] = hu
                    rs[R_RCOUNT] = 1.0
            rs[R_DE0] = de1
            if rs[R_SDT] > 0.0 and rs[R_SNEXT] <= t + hu:
                # uniform samples of e from the dense output: the steps are not touched
                if not prepare_dense(rhs, args, t, hu, y, ws, rc, ctrl):
                    rs[R_T], rs[R_H], rs[R_NEV] = t + hu, hn, nev
                    return RHS_FAILED
                dense_functional(rc, c, coef)
                while rs[R_SNEXT] <= t + hu and rs[R_SCOUNT] < samples.size:
                    v, _ = functional_value(coef, (rs[R_SNEXT] - t) / hu)
                    samples[int(rs[R_SCOUNT])] = v
                    rs[R_SCOUNT] += 1.0
                    rs[R_SNEXT] += rs[R_SDT]
            t += hu
            h = hn
            if rs[R_SDT] > 0.0 and rs[R_SCOUNT] >= samples.size and status == sections.RUNNING:
                rs[R_T], rs[R_H], rs[R_NEV] = t, h, nev
                return sections.RUNNING  # the buffer is full: the caller reads it
            if status == sections.RUNNING and vmax < still_tol * (1.0 + ymax):
                status = sections.DECAYED
            if status != sections.RUNNING:
                rs[R_T], rs[R_H], rs[R_NEV] = t, h, nev
                return status
            if ctrl[S_STIFF] > 0.0:
                rs[R_T], rs[R_H], rs[R_NEV] = t, h, nev
                return STIFF
        rs[R_T], rs[R_H], rs[R_NEV] = t, h, nev
        return sections.RUNNING

    return run_sections
