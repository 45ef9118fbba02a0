"""Dormand-Prince 5(4) in numba: FSAL, PI step control, continuous output, stiffness test.

After Hairer, Norsett and Wanner, Solving ODEs I (2nd ed.), Sec. II.5 and the code DOPRI5:
the step-size controller is the PI controller of Gustafsson (beta = 0.04), the dense output
is the 4th-order continuous extension `contd5`, and stiffness is flagged when h |lambda|
estimated from the last two stages exceeds 3.25 on 15 accepted steps (6 non-stiff steps in
between reset the count).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import explicit
from .base import (
    ACCEPT,
    OK,
    RETRY,
    STEP_UNDERFLOW,
    control,
    error_norm,
    stiffness_test,
)
from .explicit import (  # noqa: F401  (re-exported: the driver state of run_sections)
    R_DE0,
    R_H,
    R_NEV,
    R_RUNMIN,
    R_STARTED,
    R_STEPS,
    R_T,
    driver_state,
)

C2, C3, C4, C5 = 0.2, 0.3, 0.8, 8.0 / 9.0
A21 = 0.2
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0
A64, A65 = 49.0 / 176.0, -5103.0 / 18656.0
A71, A73, A74 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0
A75, A76 = -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0
E5, E6, E7 = -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
D1, D3 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0
D4, D5 = -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0
D6, D7 = -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0

SAFE, FAC_MIN, FAC_MAX, BETA = 0.9, 0.2, 10.0, 0.04
EXPO1 = 0.2 - BETA * 0.75
CONTROLLER = (SAFE, FAC_MIN, FAC_MAX, BETA, EXPO1)
STIFF_LIMIT = 3.25  # counts in base.stiffness_test

# rows of the workspace
K1, K2, K3, K4, K5, K6, K7, Y1, YSTI, ERR = range(10)
# entries of the controller state
S_FACOLD, S_REJECTED, S_NEVAL, S_NREJ, S_IASTI, S_NONSTI, S_STIFF = range(7)
WS_ROWS, RC_ROWS, CTRL_SIZE = 10, 5, 7


def workspace(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage storage (WS_ROWS, n), dense-output coefficients (RC_ROWS, n) and controller
    state (CTRL_SIZE,)."""
    ctrl = np.zeros(CTRL_SIZE)
    ctrl[S_FACOLD] = 1e-4
    return np.zeros((WS_ROWS, n)), np.zeros((RC_ROWS, n)), ctrl


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def step(rhs, args, t, y, h, h_max, h_min, rtol, atol, ws, rc, ctrl):
    """Take one accepted step from (t, y) with trial size h (ws[K1] = f(t, y) on entry).

    On return y and ws[K1] hold the new state and its derivative (FSAL), rc the dense-output
    coefficients of the step, and the result is (status, h_used, h_next). A stage where the
    kernel fails (or the error is not finite) rejects the step with h / 10: RHS_FAILED (or
    NONFINITE) only once h is down to 10 h_min.
    """
    n = y.size
    k1, k2, k3, k4 = ws[K1], ws[K2], ws[K3], ws[K4]
    k5, k6, k7, y1, ysti, err = ws[K5], ws[K6], ws[K7], ws[Y1], ws[YSTI], ws[ERR]
    while True:
        if h < h_min:
            return STEP_UNDERFLOW, h, h
        for i in range(n):
            y1[i] = y[i] + h * A21 * k1[i]
        ok = rhs(t + C2 * h, y1, args, k2)
        for i in range(n):
            y1[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
        ok = ok and rhs(t + C3 * h, y1, args, k3)
        for i in range(n):
            y1[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        ok = ok and rhs(t + C4 * h, y1, args, k4)
        for i in range(n):
            y1[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        ok = ok and rhs(t + C5 * h, y1, args, k5)
        for i in range(n):
            ysti[i] = y[i] + h * (
                A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]
            )
        ok = ok and rhs(t + h, ysti, args, k6)
        for i in range(n):
            y1[i] = y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i])
        ok = ok and rhs(t + h, y1, args, k7)
        ctrl[S_NEVAL] += 6.0
        finite = ok
        for i in range(n):
            err[i] = h * (
                E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]
            )
            if not (np.isfinite(y1[i]) and np.isfinite(k7[i])):
                finite = False
        e = error_norm(err, y, y1, rtol, atol) if finite else np.inf
        code, h, h_new = control(e, h, h_min, ok, ctrl, CONTROLLER)
        if code == ACCEPT:
            break
        if code != RETRY:
            return code, h, h

    # accepted: stiffness test, dense output, advance (FSAL)
    stiffness_test(h, k7, k6, y1, ysti, ctrl, STIFF_LIMIT, S_IASTI)
    for i in range(n):
        ydiff = y1[i] - y[i]
        bspl = h * k1[i] - ydiff
        rc[0, i] = y[i]
        rc[1, i] = ydiff
        rc[2, i] = bspl
        rc[3, i] = ydiff - h * k7[i] - bspl
        rc[4, i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i])
        y[i] = y1[i]
        k1[i] = k7[i]
    ctrl[S_FACOLD] = max(e, 1e-4)
    if ctrl[S_REJECTED] > 0.0:
        h_new = min(h_new, h)
    ctrl[S_REJECTED] = 0.0
    return OK, h, min(h_new, h_max)


@njit(cache=True)
def dense(rc, theta, out):
    """State at t_old + theta h from the coefficients of the last step (contd5)."""
    th1 = 1.0 - theta
    for i in range(out.size):
        out[i] = rc[0, i] + theta * (
            rc[1, i] + th1 * (rc[2, i] + theta * (rc[3, i] + th1 * rc[4, i]))
        )


@njit(cache=True)
def dense_functional(rc, c, coef):
    """Coefficients E_k = c . rc[k] of a linear functional c . y along the step."""
    for k in range(5):
        acc = 0.0
        for i in range(c.size):
            acc += c[i] * rc[k, i]
        coef[k] = acc


@njit(cache=True)
def functional_value(coef, theta):
    """c . y(theta) and its derivative d/dtheta (in units of the step) from dense_functional."""
    th1 = 1.0 - theta
    inner3 = coef[3] + th1 * coef[4]
    inner2 = coef[2] + theta * inner3
    d2 = inner3 - theta * coef[4]
    inner1 = coef[1] + th1 * inner2
    d1 = -inner2 + th1 * d2
    return coef[0] + theta * inner1, inner1 + theta * d1


@njit(inline="always")  # the shared drivers call it (integrate.explicit)
def prepare_dense(rhs, args, t_old, h, y_new, ws, rc, ctrl):
    """Nothing to do: contd5's coefficients come with every step."""
    return True


locate_extremum = explicit.make_locate_extremum(functional_value)
solve, run_sections = explicit.make_drivers(
    step, prepare_dense, dense, dense_functional, functional_value, 5, (K1, Y1, K2),
    (S_NEVAL, S_NREJ, S_STIFF),
)  # fmt: skip
