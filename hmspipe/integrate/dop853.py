"""Dormand-Prince 8(5,3) in numba: FSAL, lazy 7th-order dense output, stiffness test.

After Hairer, Norsett and Wanner, Solving ODEs I (2nd ed.), Sec. II.5 (the 12-stage method of
order 8 by Dormand and Prince, its 5th- and 3rd-order error estimators and its continuous
extension) and Sec. II.6 (dense output), and the code DOP853:

- error: the combined estimate err5^2 / sqrt(err5^2 + 0.01 err3^2) of DOP853 (as scipy's
  `_estimate_error_norm`), RMS norm scaled by atol + rtol max(|y|, |y_new|);
- step size: DOP853's defaults, safe = 0.9, 0.333 <= h_new / h <= 6, exponent 1/8 and
  beta = 0 (no PI term; `BETA` is kept in the formula as in dopri5), and after a rejection
  the next step does not grow;
- stiffness: h |lambda| estimated from the 12th stage and f(t_new, y_new) above 6.1 on 15
  accepted steps sets S_STIFF (6 non-stiff steps in between reset the count). DOP853 tests
  every 1000th step only (NSTIFF); here, as in dopri5, every accepted step is tested;
- dense output: the 7th-order extension `contd8` needs 3 more evaluations of f per step.
  They are lazy: `step` keeps y_old, the stages and f(t_new, y_new) in ws, and
  `prepare_dense` computes the extra stages and rc only for the steps it is called on.

The coefficients are those of scipy (`scipy.integrate._ivp.dop853_coefficients`, the
constants of DOP853), turned into module-level floats that numba freezes as constants.
The public API mirrors dopri5, so that a caller can bind either module. The stage
combinations are explicit loops in small cached functions, and the inlined `step` and
`prepare_dense` call the kernel from one site in a loop over the stages: 16 inlined copies of
a large kernel would make every entry point slow to compile.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..scipy_core import dop853_coefficients
from . import explicit
from .base import (
    ACCEPT,
    OK,
    RETRY,
    STEP_UNDERFLOW,
    all_finite,
    control,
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

_co = dop853_coefficients()
_USED = set()


def _a(i: int, j: int) -> float:
    """a_ij of the Butcher tableau, 1-based stage numbers as in DOP853 (stage 13 = y_new)."""
    _USED.add((i - 1, j - 1))
    return float(_co.A[i - 1, j - 1])


def _d(r: int, j: int) -> float:
    """Coefficient of stage j in row r (4..7) of the dense output (1-based as in DOP853)."""
    return float(_co.D[r - 4, j - 1])


NODES = np.array([float(_co.C[i]) for i in range(16)])  # c_s of stage s at index s - 1
A21 = _a(2, 1)
A31, A32 = _a(3, 1), _a(3, 2)
A41, A43 = _a(4, 1), _a(4, 3)
A51, A53, A54 = _a(5, 1), _a(5, 3), _a(5, 4)
A61, A64, A65 = _a(6, 1), _a(6, 4), _a(6, 5)
A71, A74, A75, A76 = _a(7, 1), _a(7, 4), _a(7, 5), _a(7, 6)
A81, A84, A85, A86, A87 = _a(8, 1), _a(8, 4), _a(8, 5), _a(8, 6), _a(8, 7)
A91, A94, A95, A96, A97, A98 = (_a(9, j) for j in (1, 4, 5, 6, 7, 8))
A101, A104, A105, A106, A107, A108, A109 = (_a(10, j) for j in (1, 4, 5, 6, 7, 8, 9))
A111, A114, A115, A116, A117, A118, A119, A1110 = (_a(11, j) for j in (1, 4, 5, 6, 7, 8, 9, 10))
A121, A124, A125, A126, A127, A128, A129, A1210, A1211 = (
    _a(12, j) for j in (1, 4, 5, 6, 7, 8, 9, 10, 11)
)
B1, B6, B7, B8, B9, B10, B11, B12 = (_a(13, j) for j in (1, 6, 7, 8, 9, 10, 11, 12))
A141, A147, A148, A149, A1410, A1411, A1412, A1413 = (
    _a(14, j) for j in (1, 7, 8, 9, 10, 11, 12, 13)
)
A151, A156, A157, A158, A1511, A1512, A1513, A1514 = (
    _a(15, j) for j in (1, 6, 7, 8, 11, 12, 13, 14)
)
A161, A166, A167, A168, A169, A1613, A1614, A1615 = (_a(16, j) for j in (1, 6, 7, 8, 9, 13, 14, 15))
# 5th-order error estimator (ER = E5 of scipy) and the 3rd-order weights BHH (E3 = B - BHH)
ER1, ER6, ER7, ER8, ER9, ER10, ER11, ER12 = (float(_co.E5[j]) for j in (0, 5, 6, 7, 8, 9, 10, 11))
BHH1, BHH2, BHH3 = (float(_co.B[j] - _co.E3[j]) for j in (0, 8, 11))
_DJ = (1, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16)
D41, D46, D47, D48, D49, D410, D411, D412, D413, D414, D415, D416 = (_d(4, j) for j in _DJ)
D51, D56, D57, D58, D59, D510, D511, D512, D513, D514, D515, D516 = (_d(5, j) for j in _DJ)
D61, D66, D67, D68, D69, D610, D611, D612, D613, D614, D615, D616 = (_d(6, j) for j in _DJ)
D71, D76, D77, D78, D79, D710, D711, D712, D713, D714, D715, D716 = (_d(7, j) for j in _DJ)


def _check_tableau() -> None:
    """The stage loops below skip the zero entries: make sure scipy's tableau agrees."""
    A = _co.A
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            if (i, j) not in _USED and A[i, j] != 0.0:
                raise AssertionError(f"DOP853 coefficient A[{i}, {j}] is not in the stage loops")
    e5 = set(np.nonzero(_co.E5)[0])
    e3 = set(np.nonzero(_co.E3 - np.append(_co.B, 0.0))[0])
    d = set(np.nonzero(np.any(_co.D != 0.0, axis=0))[0])
    if e5 - {0, 5, 6, 7, 8, 9, 10, 11} or e3 - {0, 8, 11} or d - {j - 1 for j in _DJ}:
        raise AssertionError("DOP853 error or dense-output weights outside the stage loops")
    if not (_co.C[11] == 1.0 and _co.C[12] == 1.0):
        raise AssertionError("DOP853 stages 12 and 13 are not at t + h")


_check_tableau()

SAFE, FAC_MIN, FAC_MAX, BETA = 0.9, 0.333, 6.0, 0.0
EXPO1 = 1.0 / 8.0 - BETA * 0.2
CONTROLLER = (SAFE, FAC_MIN, FAC_MAX, BETA, EXPO1)
STIFF_LIMIT = 6.1  # counts in base.stiffness_test

# rows of the workspace: K1 = f(t, y) of the current state (FSAL); K2..K13 stages of the
# last step (K13 = f(t_new, y_new)); K14..K16 the extra dense-output stages; K1OLD and YOLD
# k1 and y at the start of the last step; Y1, YSTI (input of stage 12), YNEW scratch
(
    K1, K2, K3, K4, K5, K6, K7, K8, K9, K10, K11, K12, K13, K14, K15, K16,
    K1OLD, YOLD, Y1, YSTI, YNEW,
) = range(21)  # fmt: skip
WS_ROWS = 21
RC_ROWS = 8
# entries of the controller state: those of dopri5, then S_DENSE (rc holds the last step)
S_FACOLD, S_REJECTED, S_NEVAL, S_NREJ, S_IASTI, S_NONSTI, S_STIFF, S_DENSE = range(8)
CTRL_SIZE = 8
COEF_SIZE = 8  # length of the coef scratch of dense_functional / run_sections


def workspace(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage storage (WS_ROWS, n), dense-output coefficients (RC_ROWS, n) and controller
    state (CTRL_SIZE,)."""
    ctrl = np.zeros(CTRL_SIZE)
    ctrl[S_FACOLD] = 1e-4
    return np.zeros((WS_ROWS, n)), np.zeros((RC_ROWS, n)), ctrl


@njit(cache=True)
def _stage_input(ws, y, h, s, out):
    """out = y + h sum_j a_sj k_j, the argument of stage s (2..12) of the step from y."""
    n = y.size
    k1, k2, k3, k4, k5, k6 = ws[K1], ws[K2], ws[K3], ws[K4], ws[K5], ws[K6]
    k7, k8, k9, k10, k11 = ws[K7], ws[K8], ws[K9], ws[K10], ws[K11]
    if s == 2:
        for i in range(n):
            out[i] = y[i] + h * A21 * k1[i]
    elif s == 3:
        for i in range(n):
            out[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
    elif s == 4:
        for i in range(n):
            out[i] = y[i] + h * (A41 * k1[i] + A43 * k3[i])
    elif s == 5:
        for i in range(n):
            out[i] = y[i] + h * (A51 * k1[i] + A53 * k3[i] + A54 * k4[i])
    elif s == 6:
        for i in range(n):
            out[i] = y[i] + h * (A61 * k1[i] + A64 * k4[i] + A65 * k5[i])
    elif s == 7:
        for i in range(n):
            out[i] = y[i] + h * (A71 * k1[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i])
    elif s == 8:
        for i in range(n):
            out[i] = y[i] + h * (
                A81 * k1[i] + A84 * k4[i] + A85 * k5[i] + A86 * k6[i] + A87 * k7[i]
            )
    elif s == 9:
        for i in range(n):
            out[i] = y[i] + h * (
                A91 * k1[i] + A94 * k4[i] + A95 * k5[i] + A96 * k6[i] + A97 * k7[i] + A98 * k8[i]
            )
    elif s == 10:
        for i in range(n):
            out[i] = y[i] + h * (
                A101 * k1[i]
                + A104 * k4[i]
                + A105 * k5[i]
                + A106 * k6[i]
                + A107 * k7[i]
                + A108 * k8[i]
                + A109 * k9[i]
            )
    elif s == 11:
        for i in range(n):
            out[i] = y[i] + h * (
                A111 * k1[i]
                + A114 * k4[i]
                + A115 * k5[i]
                + A116 * k6[i]
                + A117 * k7[i]
                + A118 * k8[i]
                + A119 * k9[i]
                + A1110 * k10[i]
            )
    else:
        for i in range(n):
            out[i] = y[i] + h * (
                A121 * k1[i]
                + A124 * k4[i]
                + A125 * k5[i]
                + A126 * k6[i]
                + A127 * k7[i]
                + A128 * k8[i]
                + A129 * k9[i]
                + A1210 * k10[i]
                + A1211 * k11[i]
            )


@njit(cache=True)
def _solution_and_error(ws, y, h, rtol, atol):
    """ws[YNEW] = the 8th-order solution and the combined 5th/3rd-order error estimate of
    DOP853 (RMS norm scaled by atol + rtol max(|y|, |y_new|)); inf if y_new is not finite."""
    n = y.size
    k1, k6, k7, k8, k9 = ws[K1], ws[K6], ws[K7], ws[K8], ws[K9]
    k10, k11, k12, ynew = ws[K10], ws[K11], ws[K12], ws[YNEW]
    finite = True
    err5 = 0.0
    err3 = 0.0
    for i in range(n):
        bsum = (
            B1 * k1[i]
            + B6 * k6[i]
            + B7 * k7[i]
            + B8 * k8[i]
            + B9 * k9[i]
            + B10 * k10[i]
            + B11 * k11[i]
            + B12 * k12[i]
        )
        ynew[i] = y[i] + h * bsum
        if not np.isfinite(ynew[i]):
            finite = False
        sk = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        e3 = (bsum - BHH1 * k1[i] - BHH2 * k9[i] - BHH3 * k12[i]) / sk
        e5 = (
            ER1 * k1[i]
            + ER6 * k6[i]
            + ER7 * k7[i]
            + ER8 * k8[i]
            + ER9 * k9[i]
            + ER10 * k10[i]
            + ER11 * k11[i]
            + ER12 * k12[i]
        ) / sk
        err3 += e3 * e3
        err5 += e5 * e5
    if not finite:
        return np.inf
    if err5 == 0.0 and err3 == 0.0:
        return 0.0
    return abs(h) * err5 / np.sqrt((err5 + 0.01 * err3) * n)


@njit(cache=True)
def _accept(ws, y, h, ctrl):
    """Stiffness test of the accepted step (stage 12 and the new point are both at t + h),
    then keep y and k1 of the step for the dense output and advance y, ws[K1] (FSAL)."""
    n = y.size
    k1, k12, k13, ysti, ynew = ws[K1], ws[K12], ws[K13], ws[YSTI], ws[YNEW]
    stiffness_test(h, k13, k12, ynew, ysti, ctrl, STIFF_LIMIT, S_IASTI)
    k1old, yold = ws[K1OLD], ws[YOLD]
    for i in range(n):
        k1old[i] = k1[i]
        yold[i] = y[i]
        k1[i] = k13[i]
        y[i] = ynew[i]


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def step(rhs, args, t, y, h, h_max, h_min, rtol, atol, ws, rc, ctrl):
    """Take one accepted step from (t, y) with trial size h (ws[K1] = f(t, y) on entry).

    On return y and ws[K1] hold the new state and its derivative (FSAL), ws keeps what
    prepare_dense needs (rc is not touched), and the result is (status, h_used, h_next). A
    stage where the kernel fails (or the error is not finite) rejects the step with h / 10:
    RHS_FAILED (or NONFINITE) only once h is down to 10 h_min.
    """
    ctrl[S_DENSE] = 0.0
    while True:
        if h < h_min:
            return STEP_UNDERFLOW, h, h
        # stages 2..12 (one call site of the kernel keeps the inlined code small)
        ok = True
        for s in range(2, 13):
            yin = ws[YSTI] if s == 12 else ws[Y1]
            _stage_input(ws, y, h, s, yin)
            if not rhs(t + NODES[s - 1] * h, yin, args, ws[K1 + s - 1]):
                ok = False
                break
        ctrl[S_NEVAL] += 11.0
        e = _solution_and_error(ws, y, h, rtol, atol) if ok else np.inf
        if e <= 1.0:
            # f at the new point: FSAL, the stiffness test and the dense output need it
            ok = rhs(t + h, ws[YNEW], args, ws[K13])
            ctrl[S_NEVAL] += 1.0
            if not (ok and all_finite(ws[K13])):
                e = np.inf
        code, h, h_new = control(e, h, h_min, ok, ctrl, CONTROLLER)
        if code == ACCEPT:
            break
        if code != RETRY:
            return code, h, h
    _accept(ws, y, h, ctrl)
    ctrl[S_FACOLD] = max(e, 1e-4)
    if ctrl[S_REJECTED] > 0.0:
        h_new = min(h_new, h)
    ctrl[S_REJECTED] = 0.0
    return OK, h, min(h_new, h_max)


@njit(cache=True)
def _dense_stage_input(ws, h, s, out):
    """out = y_old + h sum_j a_sj k_j, the argument of the extra stage s (14..16)."""
    y0, k1, k6, k7, k8 = ws[YOLD], ws[K1OLD], ws[K6], ws[K7], ws[K8]
    k9, k10, k11, k12, k13, k14, k15 = ws[K9], ws[K10], ws[K11], ws[K12], ws[K13], ws[K14], ws[K15]
    n = y0.size
    if s == 14:
        for i in range(n):
            out[i] = y0[i] + h * (
                A141 * k1[i]
                + A147 * k7[i]
                + A148 * k8[i]
                + A149 * k9[i]
                + A1410 * k10[i]
                + A1411 * k11[i]
                + A1412 * k12[i]
                + A1413 * k13[i]
            )
    elif s == 15:
        for i in range(n):
            out[i] = y0[i] + h * (
                A151 * k1[i]
                + A156 * k6[i]
                + A157 * k7[i]
                + A158 * k8[i]
                + A1511 * k11[i]
                + A1512 * k12[i]
                + A1513 * k13[i]
                + A1514 * k14[i]
            )
    else:
        for i in range(n):
            out[i] = y0[i] + h * (
                A161 * k1[i]
                + A166 * k6[i]
                + A167 * k7[i]
                + A168 * k8[i]
                + A169 * k9[i]
                + A1613 * k13[i]
                + A1614 * k14[i]
                + A1615 * k15[i]
            )


@njit(cache=True)
def _dense_coefficients(ws, h, y_new, rc):
    """The 8 rows of contd8 from the 16 stages of the last step."""
    y0, k1, k6, k7, k8 = ws[YOLD], ws[K1OLD], ws[K6], ws[K7], ws[K8]
    k9, k10, k11, k12, k13 = ws[K9], ws[K10], ws[K11], ws[K12], ws[K13]
    k14, k15, k16 = ws[K14], ws[K15], ws[K16]
    for i in range(y_new.size):
        ydiff = y_new[i] - y0[i]
        bspl = h * k1[i] - ydiff
        rc[0, i] = y0[i]
        rc[1, i] = ydiff
        rc[2, i] = bspl
        rc[3, i] = ydiff - h * k13[i] - bspl
        rc[4, i] = h * (
            D41 * k1[i]
            + D46 * k6[i]
            + D47 * k7[i]
            + D48 * k8[i]
            + D49 * k9[i]
            + D410 * k10[i]
            + D411 * k11[i]
            + D412 * k12[i]
            + D413 * k13[i]
            + D414 * k14[i]
            + D415 * k15[i]
            + D416 * k16[i]
        )
        rc[5, i] = h * (
            D51 * k1[i]
            + D56 * k6[i]
            + D57 * k7[i]
            + D58 * k8[i]
            + D59 * k9[i]
            + D510 * k10[i]
            + D511 * k11[i]
            + D512 * k12[i]
            + D513 * k13[i]
            + D514 * k14[i]
            + D515 * k15[i]
            + D516 * k16[i]
        )
        rc[6, i] = h * (
            D61 * k1[i]
            + D66 * k6[i]
            + D67 * k7[i]
            + D68 * k8[i]
            + D69 * k9[i]
            + D610 * k10[i]
            + D611 * k11[i]
            + D612 * k12[i]
            + D613 * k13[i]
            + D614 * k14[i]
            + D615 * k15[i]
            + D616 * k16[i]
        )
        rc[7, i] = h * (
            D71 * k1[i]
            + D76 * k6[i]
            + D77 * k7[i]
            + D78 * k8[i]
            + D79 * k9[i]
            + D710 * k10[i]
            + D711 * k11[i]
            + D712 * k12[i]
            + D713 * k13[i]
            + D714 * k14[i]
            + D715 * k15[i]
            + D716 * k16[i]
        )


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def prepare_dense(rhs, args, t_old, h, y_new, ws, rc, ctrl):
    """Dense-output coefficients rc of the last accepted step (from t_old, size h, to y_new):
    3 more evaluations of f (counted in ctrl[S_NEVAL]), then `contd8`'s 8 rows. Call it only
    right after `step`; a second call for the same step does nothing. False if f fails."""
    if ctrl[S_DENSE] > 0.0:
        return True
    for s in range(14, 17):
        _dense_stage_input(ws, h, s, ws[Y1])
        if not rhs(t_old + NODES[s - 1] * h, ws[Y1], args, ws[K1 + s - 1]):
            return False
    ctrl[S_NEVAL] += 3.0
    _dense_coefficients(ws, h, y_new, rc)
    ctrl[S_DENSE] = 1.0
    return True


@njit(cache=True)
def dense(rc, theta, out):
    """State at t_old + theta h from the coefficients of the last step (contd8)."""
    s1 = 1.0 - theta
    for i in range(out.size):
        p = rc[6, i] + theta * rc[7, i]
        p = rc[5, i] + s1 * p
        p = rc[4, i] + theta * p
        p = rc[3, i] + s1 * p
        p = rc[2, i] + theta * p
        p = rc[1, i] + s1 * p
        out[i] = rc[0, i] + theta * p


@njit(cache=True)
def dense_functional(rc, c, coef):
    """Coefficients E_k = c . rc[k] (k < COEF_SIZE) of a linear functional c . y along the
    step."""
    for k in range(COEF_SIZE):
        acc = 0.0
        for i in range(c.size):
            acc += c[i] * rc[k, i]
        coef[k] = acc


@njit(cache=True)
def functional_value(coef, theta):
    """c . y(theta) and its derivative d/dtheta (in units of the step) from dense_functional."""
    s = theta
    s1 = 1.0 - theta
    # nested form p = E0 + s (E1 + s1 (E2 + s (E3 + s1 (E4 + s (E5 + s1 (E6 + s E7)))))),
    # evaluated from the inside with its derivative (ds1/ds = -1)
    q6 = coef[6] + s * coef[7]
    d6 = coef[7]
    q5 = coef[5] + s1 * q6
    d5 = -q6 + s1 * d6
    q4 = coef[4] + s * q5
    d4 = q5 + s * d5
    q3 = coef[3] + s1 * q4
    d3 = -q4 + s1 * d4
    q2 = coef[2] + s * q3
    d2 = q3 + s * d3
    q1 = coef[1] + s1 * q2
    d1 = -q2 + s1 * d2
    return coef[0] + s * q1, q1 + s * d1


locate_extremum = explicit.make_locate_extremum(functional_value)
solve, run_sections = explicit.make_drivers(
    step, prepare_dense, dense, dense_functional, functional_value, 8, (K1, Y1, K2),
    (S_NEVAL, S_NREJ, S_STIFF),
)  # fmt: skip
