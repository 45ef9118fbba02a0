"""What every integrator shares: status codes and the step-size heuristics.

Integrators here solve y' = f(t, y) for a numba kernel `rhs(t, y, args, dy) -> bool` (False
means the right-hand side could not be evaluated, e.g. a singular mass matrix). They know
nothing of pipes. A failed solve is a status code in the result, never an exception, so that
a batch records it and goes on.

Functions that take the kernel as an argument are not cached by themselves: the type of a
dispatcher argument differs between processes (numba issues 6251, 6264), and a caller that
passes a dispatcher value to a function it does not inline embeds the dispatcher's address
("dynamic globals"), which makes the caller uncacheable too. So they are inlined at numba IR
level (inline="always") into small `cache=True` entry points of the problem (hmspipe.kernels),
whose cached code then calls the kernel directly.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OK = 0
STIFF = 1  # the explicit method detected stiffness (Hairer's test) and handed over
STEP_UNDERFLOW = -1
NONFINITE = -2
RHS_FAILED = -3
MAX_STEPS = -4
TIME_LIMIT = -5

STATUS_TEXT = {
    OK: "ok",
    STIFF: "stiffness detected",
    STEP_UNDERFLOW: "step size underflow",
    NONFINITE: "non-finite state (NaN or overflow)",
    RHS_FAILED: "right-hand side failed (mass matrix not positive definite)",
    MAX_STEPS: "step limit reached",
    TIME_LIMIT: "wall-time limit reached",
}


@njit(cache=True)
def error_norm(err, y0, y1, rtol, atol):
    """RMS norm of err scaled by atol + rtol max(|y0|, |y1|) (Hairer, Norsett, Wanner I.4)."""
    acc = 0.0
    n = err.size
    for i in range(n):
        sk = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        v = err[i] / sk
        acc += v * v
    return np.sqrt(acc / n)


@njit(cache=True)
def all_finite(v):
    """No NaN or inf in v (the check every method makes of a trial step)."""
    for i in range(v.size):
        if not np.isfinite(v[i]):
            return False
    return True


@njit(inline="always")  # takes a kernel argument (see module docstring)
def initial_step(rhs, args, t, y, f0, order, rtol, atol, h_max, y1, f1):
    """Hairer's starting step: h with h^order * ||f''|| about the tolerance."""
    n = y.size
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sk = atol + rtol * abs(y[i])
        d0 += (y[i] / sk) ** 2
        d1 += (f0[i] / sk) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    h = 1e-6 if (d0 < 1e-10 or d1 < 1e-10) else 0.01 * d0 / d1
    h = min(h, h_max)
    for i in range(n):
        y1[i] = y[i] + h * f0[i]
    if not rhs(t + h, y1, args, f1):
        return h * 1e-3
    d2 = 0.0
    for i in range(n):
        sk = atol + rtol * abs(y[i])
        d2 += ((f1[i] - f0[i]) / sk) ** 2
    d2 = np.sqrt(d2 / n) / h
    big = max(d1, d2)
    h1 = max(1e-6, h * 1e-3) if big <= 1e-15 else (0.01 / big) ** (1.0 / order)
    return min(100.0 * h, h1, h_max)


STIFF_COUNT, NONSTIFF_RESET = 15, 6


@njit(cache=True)
def stiffness_test(h, f_a, f_b, y_a, y_b, ctrl, limit, i_count):
    """Hairer's stiffness test of an accepted step: h |lambda| ~ h ||f_a - f_b|| / ||y_a - y_b||
    for two stages at the same time; above `limit` on STIFF_COUNT accepted steps (with fewer
    than NONSTIFF_RESET non-stiff ones in between) it sets the flag. ctrl[i_count],
    ctrl[i_count + 1] and ctrl[i_count + 2] are the stiff count, the non-stiff count and the
    flag."""
    num = 0.0
    den = 0.0
    for i in range(y_a.size):
        num += (f_a[i] - f_b[i]) ** 2
        den += (y_a[i] - y_b[i]) ** 2
    if den > 0.0:
        if h * np.sqrt(num / den) > limit:
            ctrl[i_count + 1] = 0.0
            ctrl[i_count] += 1.0
            if ctrl[i_count] >= STIFF_COUNT:
                ctrl[i_count + 2] = 1.0
        else:
            ctrl[i_count + 1] += 1.0
            if ctrl[i_count + 1] >= NONSTIFF_RESET:
                ctrl[i_count] = 0.0


ACCEPT, RETRY = 100, 101  # outcomes of control() besides a failure status


@njit(cache=True)
def control(e, h, h_min, ok, ctrl, params):
    """Step-size control of an embedded pair from the scaled error norm e of a trial step h
    (Hairer, Norsett, Wanner I, Sec. II.4, with the PI term of Gustafsson; params = (safe,
    fac_min, fac_max, beta, expo1)). Returns (ACCEPT, h, h_new), (RETRY, h_retry, h_retry)
    after a rejection, or a failure status: a non-finite e (f could not be evaluated, ok =
    False, or overflowed) cuts h by 10 until h reaches 10 h_min. ctrl slots 0, 1, 3 are the
    previous error, the just-rejected flag and the rejection count."""
    safe, fac_min, fac_max, beta, expo1 = params
    if not np.isfinite(e):
        if h <= h_min * 10.0:
            return (NONFINITE if ok else RHS_FAILED), h, h
        ctrl[1] = 1.0
        ctrl[3] += 1.0
        return RETRY, h * 0.1, h * 0.1
    fac11 = e**expo1
    fac = fac11 / ctrl[0] ** beta
    fac = max(1.0 / fac_max, min(1.0 / fac_min, fac / safe))
    if e <= 1.0:
        return ACCEPT, h, h / fac
    ctrl[1] = 1.0
    ctrl[3] += 1.0
    h = h / min(1.0 / fac_min, fac11 / safe)
    return RETRY, h, h
