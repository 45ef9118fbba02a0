"""Poincare-section bookkeeping shared by every integrator: extrema of a linear functional
e(t) = c . y(t) located on the continuous output, and the settling rule for limit cycles.

The section is the set of local maxima of e (de/dt = 0 from above), which needs no guess of
the oscillation's centre (it works for the deflected cycles of an inclined field too). A cycle
of multiplicity m (period doubling) is settled when, for all of its m phases, the maximum,
the minimum and the period change by less than tol between successive cycles.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# columns of the event table
EV_T, EV_MAX, EV_MIN = 0, 1, 2
MAX_MULTIPLICITY = 32  # cycles with up to this many maxima of the tip rotation per period

RUNNING, PERIODIC, DECAYED, TIME_UP = 10, 11, 12, 13
CLASSIFIED = 14  # a motion that does not settle, recognised by the caller's watch


@njit(cache=True)
def cycle_change(ev, k, m):
    """Relative change of (max, min, period) between the cycle ending at event k and the one
    before it, for multiplicity m; needs k >= 2m. Max and min are measured against the
    half-amplitude of the whole cycle (its m maxima and minima), not against their distance
    from zero: a small motion about a deflected state (an offset of 178 deg) must repeat to
    tol of its own size. Not against the event's own rise either: a cycle with a shallow
    bump (a maximum 0.26 deg above the minimum before it, as the uniform pipe's at P = 40,
    U = 12.125) would have its integration noise magnified 500 times and never settle."""
    hi, lo = ev[k, EV_MAX], ev[k, EV_MIN]
    for j in range(k - m + 1, k):
        hi = max(hi, ev[j, EV_MAX])
        lo = min(lo, ev[j, EV_MIN])
    amp = max(0.5 * (hi - lo), 1e-300)
    da = max(abs(ev[k, EV_MAX] - ev[k - m, EV_MAX]), abs(ev[k, EV_MIN] - ev[k - m, EV_MIN]))
    T1 = ev[k, EV_T] - ev[k - m, EV_T]
    T0 = ev[k - m, EV_T] - ev[k - 2 * m, EV_T]
    return max(da / amp, abs(T1 - T0) / max(T1, 1e-300))


@njit(cache=True)
def _near_shorter_cycle(ev, k, m, bound):
    """Some proper divisor d of m has a cycle change below bound."""
    for d in range(1, m):
        if m % d == 0 and cycle_change(ev, k, d) < bound:
            return True
    return False


@njit(cache=True)
def check_events(ev, nev, tol, min_cycles, decay_amp, out):
    """After a new event (row nev - 1): PERIODIC, DECAYED or RUNNING.

    out receives [multiplicity, period, change now, change one cycle before].
    """
    k = nev - 1
    # decay: amplitude in the linear range and shrinking over 5 successive cycles
    if nev >= 6:
        shrinking = True
        for i in range(5):
            a1 = ev[k - i, EV_MAX] - ev[k - i, EV_MIN]
            a0 = ev[k - i - 1, EV_MAX] - ev[k - i - 1, EV_MIN]
            if not (a1 < a0 * (1.0 - 1e-9)):
                shrinking = False
                break
        if shrinking and 0.5 * (ev[k, EV_MAX] - ev[k, EV_MIN]) < decay_amp:
            return DECAYED
    if nev < min_cycles:
        return RUNNING
    for m in range(1, MAX_MULTIPLICITY + 1):
        if k - 2 * m - (m - 1) - m < 0:
            break
        worst = 0.0
        before = 0.0
        for i in range(m):
            worst = max(worst, cycle_change(ev, k - i, m))
            before = max(before, cycle_change(ev, k - i - m, m))
        if m > 1 and _near_shorter_cycle(ev, k, m, 1e3 * tol):
            # the test for a divisor d of m only just failed: the motion is still closing in
            # on a cycle of d maxima, and m matching first is no evidence of a longer cycle
            # (a transient that turns by about d / m of a revolution per cycle, as near a
            # torus bifurcation with multipliers at ~1/3 of the circle, matches every m/d
            # cycles before it matches every cycle)
            continue
        if worst < tol and before < tol:
            out[0] = m
            out[1] = ev[k, EV_T] - ev[k - m, EV_T]
            out[2] = worst
            out[3] = before
            return PERIODIC
    return RUNNING


def settle_estimate(change_now: float, change_before: float) -> float:
    """Distance to the limit cycle from geometric convergence: d rho / (1 - rho)."""
    if not (np.isfinite(change_now) and change_now > 0):
        return 0.0
    rho = change_now / change_before if change_before > 0 else 1.0
    if rho >= 0.95 or not np.isfinite(rho):
        return change_now * 20.0
    return change_now * rho / (1.0 - rho)
