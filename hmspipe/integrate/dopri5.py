"""Dormand-Prince 5(4) in numba: FSAL, PI step control, continuous output, stiffness test.

After Hairer, Norsett and Wanner, Solving ODEs I (2nd ed.), Sec. II.5 and the code DOPRI5:
the step-size controller is the PI controller of Gustafsson (beta = 0.04), the dense output
is the 4th-order continuous extension `contd5`, and stiffness is flagged when h |lambda|
estimated from the last two stages exceeds 3.25 on 15 accepted steps (6 non-stiff steps in
between reset the count).
"""

from __future__ import annotations

from fractions import Fraction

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

# The Butcher tableau of Dormand and Prince (1980) as data (exact fractions; 1-based stage
# numbers as in Hairer's DOPRI5; stage 7 is y_new, FSAL), the error weights E = b - b_hat
# and the dense-output weights D of `contd5`. The stage code below reads module-level floats
# made from them, which numba freezes as constants: data at no run-time cost.
TABLEAU = {
    "C": {2: "1/5", 3: "3/10", 4: "4/5", 5: "8/9"},
    "A": {
        (2, 1): "1/5",
        (3, 1): "3/40", (3, 2): "9/40",
        (4, 1): "44/45", (4, 2): "-56/15", (4, 3): "32/9",
        (5, 1): "19372/6561", (5, 2): "-25360/2187", (5, 3): "64448/6561", (5, 4): "-212/729",
        (6, 1): "9017/3168", (6, 2): "-355/33", (6, 3): "46732/5247", (6, 4): "49/176",
        (6, 5): "-5103/18656",
        (7, 1): "35/384", (7, 3): "500/1113", (7, 4): "125/192", (7, 5): "-2187/6784",
        (7, 6): "11/84",
    },
    "E": {1: "71/57600", 3: "-71/16695", 4: "71/1920", 5: "-17253/339200", 6: "22/525",
          7: "-1/40"},
    "D": {1: "-12715105075/11282082432", 3: "87487479700/32700410799",
          4: "-10690763975/1880347072", 5: "701980252875/199316789632",
          6: "-1453857185/822651844", 7: "69997945/29380423"},
}  # fmt: skip


def _q(text: str) -> float:
    return float(Fraction(text))


C2, C3, C4, C5 = (_q(TABLEAU["C"][i]) for i in (2, 3, 4, 5))
A21 = _q(TABLEAU["A"][2, 1])
A31, A32 = (_q(TABLEAU["A"][3, j]) for j in (1, 2))
A41, A42, A43 = (_q(TABLEAU["A"][4, j]) for j in (1, 2, 3))
A51, A52, A53, A54 = (_q(TABLEAU["A"][5, j]) for j in (1, 2, 3, 4))
A61, A62, A63, A64, A65 = (_q(TABLEAU["A"][6, j]) for j in (1, 2, 3, 4, 5))
A71, A73, A74, A75, A76 = (_q(TABLEAU["A"][7, j]) for j in (1, 3, 4, 5, 6))
E1, E3, E4, E5, E6, E7 = (_q(TABLEAU["E"][j]) for j in (1, 3, 4, 5, 6, 7))
D1, D3, D4, D5, D6, D7 = (_q(TABLEAU["D"][j]) for j in (1, 3, 4, 5, 6, 7))


def _check_tableau() -> None:
    """Order conditions the tableau must meet: row sums are the nodes, the weights of y_new
    sum to 1, the error weights to 0 (an exact-arithmetic check of the data)."""
    A, C = TABLEAU["A"], {1: "0", 6: "1", 7: "1"} | TABLEAU["C"]
    for i in range(2, 8):
        row = sum(Fraction(v) for (r, _), v in A.items() if r == i)
        if row != Fraction(C[i]):
            raise AssertionError(f"DOPRI5 row {i} does not sum to c_{i}")
    if sum(Fraction(v) for v in TABLEAU["E"].values()) != 0:
        raise AssertionError("DOPRI5 error weights do not sum to 0")


_check_tableau()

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
