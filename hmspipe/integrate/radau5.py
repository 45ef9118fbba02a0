"""Radau IIA of order 5 (3 stages) in numba: the implicit path for stiff cases.

After Hairer and Wanner, Solving ODEs II (2nd ed.), Sec. IV.8, and their code RADAU5, for
y' = f(t, y) (identity mass matrix, dense Jacobian, n <= ~100):

- simplified Newton iterations on the stage increments z_i = Y_i - y, transformed by the
  eigenvectors T of A^-1 so that each iteration solves one real system (gamma/h I - J) and
  one complex system ((alpha + i beta)/h I - J) of size n; small LU factorizations with
  partial pivoting (integrate/lu.py: real, and complex on split real/imaginary arrays as in
  RADAU5's DECC/SOLC), since scipy's lu_factor is not available in numba;
- Newton convergence monitored as RADAU5 does: contraction rate theta from successive
  increments, faccon = theta / (1 - theta) carried from step to step, stop when
  faccon ||dW|| <= fnewt, early exit when the rate predicts no convergence within NIT
  iterations (h reduced by RADAU5's factor), h / 2 on divergence (theta >= 0.99) or NIT
  iterations; starting values extrapolated from the last step's collocation polynomial;
- the filtered error estimate of RADAU5, err = (gamma0/h I - J)^-1 (f(y) + (d . z)/h), and
  after a rejection (or on the first step) with err >= 1 the second solve with
  f(y + err), which removes the estimate's growth at h |lambda| >> 1;
- step size: h_new = h / max(1/8, min(5, err^(1/4) / fac)), fac = min(0.9, 0.9 (1 + 2 NIT) /
  (newt + 2 NIT)), with Gustafsson's predictive controller (RADAU5's default) on accepted
  steps, no growth right after a rejection, h / 10 on a rejected first step;
- Jacobian reuse (RADAU5's THET, QUOT1, QUOT2): after an accepted step the Jacobian is kept
  when the Newton iteration contracted fast (theta <= THET); then the factorizations are
  kept too when 1 <= h_new / h <= 1.2 (h_new is set to h). A rejected step recomputes the
  Jacobian unless it was computed at this point already. THET = 0.1, RADAU5's advice for a
  costly Jacobian (a forward-difference one costs n evaluations of f) instead of its default
  0.001, which recomputes it after almost every step (on the pipe's stiff case: 1540
  Jacobians in 1677 steps, two thirds of the work; with 0.1, 209 in 1816 steps and 45 %
  fewer evaluations; 0.03 and 0.2 are slower);
- RADAU5's tolerance transformation rtol' = 0.1 rtol^(2/3), atol' = rtol' atol / rtol (the
  error estimate is O(h^4) while the method is of order 5: with the transformation the
  global error follows the given tolerance);
- dense output from the collocation polynomial (cubic in theta, exact at t + c_i h). The
  linear functional the section drivers follow (dense_functional, functional_value) adds
  a term that vanishes at both ends and makes its slope the cubic interpolant of the slopes
  at theta = 0, c1, c2, 1 (f(t_old, y_old) is known exactly): the cubic's own slope is the
  quadratic through the stage slopes, extrapolated on [0, c1] and O(h^3) only, and the
  section times (the period) would carry that error (7e-8 instead of 6e-9 on the pipe's
  stiff case at rtol 1e-8);
- the Jacobian by forward differences inside numba (`difference_jacobian`), or from a kernel
  that computes its own (`analytic`; `make_method` binds either); with the structure flag
  S_M1 = m (set by workspace(n, m1=m)) the first m components of f are taken to be y[m:2m]
  exactly, and the top m rows of J are set to [0, I] instead of differenced (second-order
  systems).

What RADAU5 has and this code leaves out: mass matrices, banded Jacobians, the reduction of
the linear algebra for the y'_i = y_{i+M2} structure (IWORK(9); only the Jacobian uses it
here), STARTN and the Hessenberg option.

Failures are status codes of integrate.base, never exceptions: a stage or end point the
kernel cannot evaluate (or a non-finite value) rejects the step with h / 10 as the explicit
methods do, RHS_FAILED (NONFINITE) only once h is down to 10 h_min; a refinement of the error
estimate that cannot be evaluated keeps the first estimate; a singular iteration matrix
halves h (NONFINITE after 5 in a row); a Jacobian that cannot be evaluated is RHS_FAILED.
S_FIXED > 0 in ctrl accepts every step whose Newton iteration converged, with a Jacobian per
step and h kept (fixed steps, for order tests).

The method API is that of dopri5 / dop853 (`workspace`, `step`, `prepare_dense`, `dense`,
`dense_functional`, `functional_value`, the slots S_NEVAL, S_NREJ, S_STIFF), so the drivers of
integrate.explicit (`make_drivers`: a misnomer here, they are the drivers of any one-step
method) serve this method too. `step` leaves f(t_new, y_new) in ws[K1] like the FSAL pairs
(one evaluation per step, which the next error estimate and the drivers use); the dense
output comes with every accepted step (it also gives the next Newton starting values), so
prepare_dense is a no-op. S_STIFF stays 0: this method never hands over.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import explicit
from .base import NONFINITE, OK, RHS_FAILED, STEP_UNDERFLOW, all_finite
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
from .lu import lu_complex, lu_real, solve_complex, solve_real


def _tableau():
    """Nodes, the transformation T (and T^-1) of A^-1 to its real Schur-like block form
    diag(gamma, [[alpha, -beta], [beta, alpha]]), and the error weights, computed from the
    Radau IIA coefficients (eigenvectors normalized by their last component)."""
    s6 = np.sqrt(6.0)
    c = np.array([(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0])
    A = np.array(
        [
            [(88.0 - 7.0 * s6) / 360.0, (296.0 - 169.0 * s6) / 1800.0, (-2.0 + 3.0 * s6) / 225.0],
            [(296.0 + 169.0 * s6) / 1800.0, (88.0 + 7.0 * s6) / 360.0, (-2.0 - 3.0 * s6) / 225.0],
            [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0],
        ]
    )
    Ai = np.linalg.inv(A)
    # eigenvalues of A^-1 in closed form (RADAU5): gamma real, alpha +- i beta
    q81, q9 = 81.0 ** (1.0 / 3.0), 9.0 ** (1.0 / 3.0)
    u1 = (6.0 + q81 - q9) / 30.0
    al = (12.0 - q81 + q9) / 60.0
    be = (q81 + q9) * np.sqrt(3.0) / 60.0
    cno = al * al + be * be
    gamma, alpha, beta = 1.0 / u1, al / cno, be / cno

    def null_vector(lam):
        """v with (A^-1 - lam) v = 0 and v[2] = 1 (from the first two rows)."""
        M = Ai.astype(complex) - lam * np.eye(3)
        v01 = np.linalg.solve(M[:2, :2], -M[:2, 2])
        return np.array([v01[0], v01[1], 1.0])

    vr = null_vector(gamma).real
    vc = null_vector(alpha - 1j * beta)
    T = np.column_stack([vr, vc.real, vc.imag])
    Ti = np.linalg.inv(T)
    lam = np.array([[gamma, 0.0, 0.0], [0.0, alpha, -beta], [0.0, beta, alpha]])
    if not np.allclose(Ti @ Ai @ T, lam, rtol=0.0, atol=1e-12):
        raise AssertionError("Radau IIA: T does not bring A^-1 to its block form")
    d = np.array([-(13.0 + 7.0 * s6) / 3.0, (-13.0 + 7.0 * s6) / 3.0, -1.0 / 3.0])
    return c, T, Ti, gamma, alpha, beta, d, A


_c, _T, _Ti, GAMMA, ALPHA, BETA, _d, A = _tableau()  # A: the Butcher matrix (orbit_kernels)
C1, C2 = float(_c[0]), float(_c[1])
C1M1, C2M1, C1MC2 = C1 - 1.0, C2 - 1.0, C1 - C2
T11, T12, T13 = (float(v) for v in _T[0])
T21, T22, T23 = (float(v) for v in _T[1])
T31, T32, T33 = (float(v) for v in _T[2])
TI11, TI12, TI13 = (float(v) for v in _Ti[0])
TI21, TI22, TI23 = (float(v) for v in _Ti[1])
TI31, TI32, TI33 = (float(v) for v in _Ti[2])
DD1, DD2, DD3 = (float(v) for v in _d)
NODES = np.array([C1, C2, 1.0])

# RADAU5's defaults (but THET)
NIT = 7  # Newton iterations per step at most
SAFE = 0.9
FACL, FACR = 5.0, 0.125  # 1/8 <= h_new / h <= 5 (RADAU5's WORK(8), WORK(9) = 0.2, 8)
QUOT1, QUOT2 = 1.0, 1.2  # keep h (and the LU) when h_new / h is in [QUOT1, QUOT2]
THET = 0.1  # keep the Jacobian when the Newton rate theta <= THET (RADAU5's default 0.001)
CFAC = SAFE * (1 + 2 * NIT)
UROUND = 2.220446049250313e-16
TOL_TRANSFORM = True  # rtol' = 0.1 rtol^(2/3) as RADAU5
ORDER = 5

# rows of the workspace (each of length n); K1 = f(t, y) of the current state; Z stage
# increments, W their transforms, F stage values / Newton right-hand sides; YS, FP scratch
# (stage input, Jacobian, new point); SC the error scale; EZ = (d . z) / h, ER the error;
# IP1, IP2 the pivots (as floats); then J, E1 = gamma/h - J, and E2 = (alpha + i beta)/h - J
# in real and imaginary parts, n rows each
K1, Z1, Z2, Z3, W1, W2, W3, F1, F2, F3, YS, FP, SC, EZ, ER, IP1, IP2 = range(17)
BASE_ROWS = 17
MJ = BASE_ROWS  # J starts here; E1, E2R, E2I follow, n rows each
Y1, K2 = YS, F1  # the scratch rows the drivers lend to initial_step

# entries of the controller state
(
    S_NEVAL, S_REJECTED, S_FIRST, S_NREJ, S_STIFF, S_NJAC, S_NDEC, S_NSOL, S_NEEDJAC,
    S_HFACT, S_THETA, S_FACCON, S_HOLD, S_HACC, S_ERRACC, S_NACCPT, S_M1, S_NSING, S_FIXED,
) = range(19)  # fmt: skip
CTRL_SIZE = 19  # S_FIXED > 0: accept every step whose Newton iteration converged, keep h
RC_ROWS = 5
COEF_SIZE = 5  # length of the coef scratch of dense_functional / run_sections
# w(theta) = (theta - c1)(theta - c2)(theta - 1) = theta^3 - E1 theta^2 + E2 theta - E3, its
# value W0 at 0 and its integral from 0 (which vanishes at 1: Radau quadrature is exact for it)
WE1, WE2, WE3 = C1 + C2 + 1.0, C1 * C2 + C1 + C2, C1 * C2
W0 = -WE3


def ws_rows(n: int) -> int:
    return BASE_ROWS + 4 * n


def workspace(n: int, m1: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage and matrix storage (ws_rows(n), n), dense-output coefficients (RC_ROWS, n) and
    controller state (CTRL_SIZE,). m1 > 0 declares f[:m1] = y[m1:2 m1] exactly (the top m1
    rows of the Jacobian are then [0, I], not differenced)."""
    return new_workspace(n, m1)


@njit(cache=True)
def new_workspace(n, m1):
    """workspace() in numba. (Allocated here, not by the caller: numba's cache of a function
    is invalidated by a change of its own file only, so sizes frozen into a cached caller in
    another module could go stale.)"""
    ctrl = np.zeros(CTRL_SIZE)
    init_ctrl(ctrl, m1)
    return np.zeros((BASE_ROWS + 4 * n, n)), np.zeros((RC_ROWS, n)), ctrl


@njit(cache=True)
def init_ctrl(ctrl, m1):
    ctrl[:] = 0.0
    ctrl[S_FIRST] = 1.0
    ctrl[S_NEEDJAC] = 1.0
    ctrl[S_FACCON] = 1.0
    ctrl[S_THETA] = THET
    ctrl[S_ERRACC] = 1e-2
    ctrl[S_M1] = m1


# ----------------------------------------------------------------------------------------
# the pieces of a step that do not call the kernel (cached on their own)


@njit(cache=True)
def _factorize(ws, h, n, ctrl):
    """E1 = gamma/h I - J and E2 = (alpha + i beta)/h I - J, factorized; False if singular."""
    J = ws[MJ : MJ + n]
    E1 = ws[MJ + n : MJ + 2 * n]
    E2R = ws[MJ + 2 * n : MJ + 3 * n]
    E2I = ws[MJ + 3 * n : MJ + 4 * n]
    fac1 = GAMMA / h
    alphn = ALPHA / h
    betan = BETA / h
    for i in range(n):
        for j in range(n):
            E1[i, j] = -J[i, j]
            E2R[i, j] = -J[i, j]
            E2I[i, j] = 0.0
        E1[i, i] += fac1
        E2R[i, i] += alphn
        E2I[i, i] = betan
    ctrl[S_NDEC] += 1.0
    ok = lu_real(E1, ws[IP1])
    return ok and lu_complex(E2R, E2I, ws[IP2])


@njit(cache=True)
def _starting_values(ws, rc, h, ctrl):
    """Z from the collocation polynomial of the last step (zero on the first one), W = T^-1 Z."""
    n = ws.shape[1]
    z1, z2, z3, w1, w2, w3 = ws[Z1], ws[Z2], ws[Z3], ws[W1], ws[W2], ws[W3]
    if ctrl[S_FIRST] > 0.0:
        for i in range(n):
            z1[i] = 0.0
            z2[i] = 0.0
            z3[i] = 0.0
            w1[i] = 0.0
            w2[i] = 0.0
            w3[i] = 0.0
        return
    c3q = h / ctrl[S_HOLD]
    c1q = C1 * c3q
    c2q = C2 * c3q
    for i in range(n):
        ak1, ak2, ak3 = rc[1, i], rc[2, i], rc[3, i]
        a = c1q * (ak1 + (c1q - C2M1) * (ak2 + (c1q - C1M1) * ak3))
        b = c2q * (ak1 + (c2q - C2M1) * (ak2 + (c2q - C1M1) * ak3))
        c = c3q * (ak1 + (c3q - C2M1) * (ak2 + (c3q - C1M1) * ak3))
        z1[i], z2[i], z3[i] = a, b, c
        w1[i] = TI11 * a + TI12 * b + TI13 * c
        w2[i] = TI21 * a + TI22 * b + TI23 * c
        w3[i] = TI31 * a + TI32 * b + TI33 * c


@njit(cache=True)
def _newton_update(ws, h, n, ctrl):
    """One simplified Newton correction from the stage values in F1..F3: the transformed
    systems are solved in place (F rows hold dW on return); returns ||dW|| scaled by SC."""
    f1, f2, f3, w1, w2, w3, sc = ws[F1], ws[F2], ws[F3], ws[W1], ws[W2], ws[W3], ws[SC]
    fac1 = GAMMA / h
    alphn = ALPHA / h
    betan = BETA / h
    for i in range(n):
        a1, a2, a3 = f1[i], f2[i], f3[i]
        g1 = TI11 * a1 + TI12 * a2 + TI13 * a3
        g2 = TI21 * a1 + TI22 * a2 + TI23 * a3
        g3 = TI31 * a1 + TI32 * a2 + TI33 * a3
        f1[i] = g1 - fac1 * w1[i]
        f2[i] = g2 - (alphn * w2[i] - betan * w3[i])
        f3[i] = g3 - (betan * w2[i] + alphn * w3[i])
    solve_real(ws[MJ + n : MJ + 2 * n], ws[IP1], f1)
    solve_complex(ws[MJ + 2 * n : MJ + 3 * n], ws[MJ + 3 * n : MJ + 4 * n], ws[IP2], f2, f3)
    ctrl[S_NSOL] += 1.0
    acc = 0.0
    for i in range(n):
        s = sc[i]
        acc += (f1[i] / s) ** 2 + (f2[i] / s) ** 2 + (f3[i] / s) ** 2
    return np.sqrt(acc / (3 * n))


@njit(cache=True)
def _apply_update(ws, n):
    """W += dW (in F1..F3), Z = T W."""
    f1, f2, f3, w1, w2, w3 = ws[F1], ws[F2], ws[F3], ws[W1], ws[W2], ws[W3]
    z1, z2, z3 = ws[Z1], ws[Z2], ws[Z3]
    for i in range(n):
        a = w1[i] + f1[i]
        b = w2[i] + f2[i]
        c = w3[i] + f3[i]
        w1[i], w2[i], w3[i] = a, b, c
        z1[i] = T11 * a + T12 * b + T13 * c
        z2[i] = T21 * a + T22 * b + T23 * c
        z3[i] = T31 * a + T32 * b + T33 * c


@njit(cache=True)
def _all_finite2(a):
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not np.isfinite(a[i, j]):
                return False
    return True


@njit(cache=True)
def _error_first(ws, h, n):
    """RADAU5's estimate: ER = (gamma/h - J)^-1 (f(y) + EZ), EZ = (d . z)/h; its norm."""
    z1, z2, z3, ez, er, k1, sc = ws[Z1], ws[Z2], ws[Z3], ws[EZ], ws[ER], ws[K1], ws[SC]
    for i in range(n):
        v = (DD1 * z1[i] + DD2 * z2[i] + DD3 * z3[i]) / h
        ez[i] = v
        er[i] = v + k1[i]
    solve_real(ws[MJ + n : MJ + 2 * n], ws[IP1], er)
    return _scaled_norm(er, sc)


@njit(cache=True)
def _error_second(ws, n):
    """The refined estimate from f(y + ER) in FP: ER = (gamma/h - J)^-1 (FP + EZ)."""
    er, ez, fp, sc = ws[ER], ws[EZ], ws[FP], ws[SC]
    for i in range(n):
        er[i] = fp[i] + ez[i]
    solve_real(ws[MJ + n : MJ + 2 * n], ws[IP1], er)
    return _scaled_norm(er, sc)


@njit(cache=True)
def _scaled_norm(v, sc):
    acc = 0.0
    for i in range(v.size):
        acc += (v[i] / sc[i]) ** 2
    e = np.sqrt(acc / v.size)
    if not np.isfinite(e):
        return np.inf
    return max(e, 1e-10)


@njit(cache=True)
def _accept(ws, rc, y, h, n):
    """Dense-output coefficients of the step from the stage increments (and f(t_old, y_old)
    in K1 for the functional's row), y <- y + z3, and f(t_new, y_new) (computed into FP)
    into K1."""
    z1, z2, z3, fp, k1 = ws[Z1], ws[Z2], ws[Z3], ws[FP], ws[K1]
    for i in range(n):
        z1i, z2i, z3i = z1[i], z2[i], z3[i]
        y[i] += z3i
        r1 = (z2i - z3i) / C2M1
        ak = (z1i - z2i) / C1MC2
        acont3 = (ak - z1i / C1) / C2
        r2 = (ak - r1) / C1M1
        r3 = r2 - acont3
        rc[0, i] = y[i]
        rc[1, i] = r1
        rc[2, i] = r2
        rc[3, i] = r3
        # d/dtheta of the collocation polynomial at theta = 0 (s = -1), against h f(t_old)
        in2 = r2 - C1 * r3
        du0 = r1 - C2 * in2 - (in2 - C2 * r3)
        rc[4, i] = (h * k1[i] - du0) / W0
        k1[i] = fp[i]


@njit(cache=True)
def _structured_rows(J, m1):
    """Top m1 rows of J = [0, I]: f[i] = y[m1 + i] exactly."""
    n = J.shape[0]
    for i in range(m1):
        for j in range(n):
            J[i, j] = 0.0
        J[i, m1 + i] = 1.0


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def difference_jacobian(rhs, args, t, y, ws, ctrl):
    """J = df/dy at (t, y) by forward differences (ws[K1] = f(t, y)); rows below S_M1 only
    when the structure is declared. False if the kernel fails at a perturbed point."""
    n = y.size
    m1 = int(ctrl[S_M1])
    J = ws[MJ : MJ + n]
    f0, yp, fp = ws[K1], ws[YS], ws[FP]
    for i in range(n):
        yp[i] = y[i]
    ok = True
    for j in range(n):
        d = 1.5e-8 * max(1.0, abs(y[j]))
        yp[j] = y[j] + d
        if not rhs(t, yp, args, fp):
            ok = False
            break
        yp[j] = y[j]
        for i in range(m1, n):
            J[i, j] = (fp[i] - f0[i]) / d
    _structured_rows(J, m1)
    ctrl[S_NJAC] += 1.0
    ctrl[S_NEVAL] += n
    return ok and _all_finite2(J)


# outcomes of the Newton iteration
N_CONVERGED, N_SLOW, N_DIVERGED, N_FAILED = 0, 1, 2, 3


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def newton(rhs, args, t, y, h, fnewt, ws, ctrl):
    """Simplified Newton iterations for the stages from the starting values in Z, W.

    Returns (outcome, iterations, h factor for N_SLOW, ok): N_CONVERGED, N_SLOW (the rate
    predicts no convergence within NIT iterations: retry with h times the factor),
    N_DIVERGED (theta >= 0.99 or NIT iterations: retry with h / 2) or N_FAILED (the kernel
    failed, ok = False, or a non-finite value). ctrl[S_THETA], ctrl[S_FACCON] are updated.
    """
    n = y.size
    faccon = max(ctrl[S_FACCON], UROUND) ** 0.8
    theta = THET
    newt = 0
    dynold = 1.0
    thqold = 1.0
    outcome = N_DIVERGED
    hhfac = 0.5
    ok = True
    ys = ws[YS]
    while newt < NIT:
        for s in range(3):
            zs = ws[Z1 + s]
            for i in range(n):
                ys[i] = y[i] + zs[i]
            if not rhs(t + NODES[s] * h, ys, args, ws[F1 + s]):
                ok = False
                break
        ctrl[S_NEVAL] += 3.0
        if not (ok and all_finite(ws[F1]) and all_finite(ws[F2]) and all_finite(ws[F3])):
            outcome = N_FAILED
            break
        dyno = _newton_update(ws, h, n, ctrl)
        if not np.isfinite(dyno):
            outcome = N_FAILED
            break
        newt += 1
        if 1 < newt < NIT:
            thq = dyno / dynold
            theta = thq if newt == 2 else np.sqrt(thq * thqold)
            thqold = thq
            if theta < 0.99:
                faccon = theta / (1.0 - theta)
                dyth = faccon * dyno * theta ** (NIT - 1 - newt) / fnewt
                if dyth >= 1.0:
                    qnewt = max(1e-4, min(20.0, dyth))
                    hhfac = 0.8 * qnewt ** (-1.0 / (4.0 + NIT - 1 - newt))
                    outcome = N_SLOW
                    break
            else:
                outcome = N_DIVERGED
                break
        dynold = max(dyno, UROUND)
        _apply_update(ws, n)
        if faccon * dyno <= fnewt:
            outcome = N_CONVERGED
            break
    ctrl[S_THETA] = theta
    ctrl[S_FACCON] = faccon
    return outcome, newt, hhfac, ok


@njit(cache=True)
def _scale(ws, y, rt, at):
    sc = ws[SC]
    for i in range(y.size):
        sc[i] = at + rt * abs(y[i])


@njit(cache=True)
def _transformed_tolerances(rtol, atol):
    if TOL_TRANSFORM:
        rt = 0.1 * rtol ** (2.0 / 3.0)
        return rt, atol * rt / rtol
    return rtol, atol


def make_step(jacobian):
    """`step` with J from jacobian(rhs, args, t, y, ws, ctrl) -> bool into ws[MJ:MJ + n]:
    difference_jacobian for any kernel, or analytic(jac) for one that has its own."""

    @njit(inline="always")  # takes a kernel argument (see integrate.base)
    def step(rhs, args, t, y, h, h_max, h_min, rtol, atol, ws, rc, ctrl):
        """Take one accepted step from (t, y) with trial size h (ws[K1] = f(t, y) on entry).

        On return y and ws[K1] hold the new state and its derivative, rc the coefficients of the
        collocation polynomial of the step, and the result is (status, h_used, h_next). A stage
        the kernel cannot evaluate (or a non-finite value) rejects the step with h / 10:
        RHS_FAILED (or NONFINITE) only once h is down to 10 h_min.
        """
        n = y.size
        rt, at = _transformed_tolerances(rtol, atol)
        fnewt = max(10.0 * UROUND / rt, min(0.03, np.sqrt(rt)))
        _scale(ws, y, rt, at)
        caljac = False  # J was computed at (t, y) during this call
        need_jac = ctrl[S_NEEDJAC] > 0.0
        err = 1.0
        quot = 1.0
        h_new = h
        while True:
            if h < h_min:
                return STEP_UNDERFLOW, h, h
            if need_jac:
                if not jacobian(rhs, args, t, y, ws, ctrl):
                    return RHS_FAILED, h, h
                need_jac = False
                caljac = True
                ctrl[S_NEEDJAC] = 0.0
                ctrl[S_HFACT] = 0.0
            if h != ctrl[S_HFACT]:
                if not _factorize(ws, h, n, ctrl):
                    ctrl[S_HFACT] = 0.0
                    ctrl[S_NSING] += 1.0
                    if ctrl[S_NSING] >= 5.0:
                        return NONFINITE, h, h
                    h *= 0.5
                    ctrl[S_REJECTED] = 1.0
                    ctrl[S_NREJ] += 1.0
                    need_jac = not caljac
                    continue
                ctrl[S_HFACT] = h
            _starting_values(ws, rc, h, ctrl)
            outcome, newt, hhfac, ok = newton(rhs, args, t, y, h, fnewt, ws, ctrl)
            if outcome == N_CONVERGED:
                err = _error_first(ws, h, n)
                if err >= 1.0 and (ctrl[S_FIRST] > 0.0 or ctrl[S_REJECTED] > 0.0):
                    ysv = ws[YS]
                    er = ws[ER]
                    for i in range(n):
                        ysv[i] = y[i] + er[i]
                    ctrl[S_NEVAL] += 1.0
                    if rhs(t, ysv, args, ws[FP]) and all_finite(ws[FP]):
                        err = _error_second(ws, n)
                if np.isfinite(err):
                    fac = min(SAFE, CFAC / (newt + 2 * NIT))
                    quot = max(FACR, min(FACL, err**0.25 / fac))
                    h_new = h / quot
                    if err < 1.0 or ctrl[S_FIXED] > 0.0:
                        # f at the new point (the next error estimate and the drivers use it)
                        ysv = ws[YS]
                        z3 = ws[Z3]
                        for i in range(n):
                            ysv[i] = y[i] + z3[i]
                        ok = rhs(t + h, ysv, args, ws[FP])
                        ctrl[S_NEVAL] += 1.0
                        if ok and all_finite(ws[FP]):
                            break
                        outcome = N_FAILED
                    else:
                        ctrl[S_REJECTED] = 1.0
                        ctrl[S_NREJ] += 1.0
                        h = h * 0.1 if ctrl[S_FIRST] > 0.0 else h_new
                        need_jac = not caljac
                        continue
                else:
                    outcome = N_FAILED
            # the step failed: Newton did not converge, or a value could not be computed
            ctrl[S_REJECTED] = 1.0
            ctrl[S_NREJ] += 1.0
            if outcome == N_FAILED:
                if h <= h_min * 10.0:
                    return (NONFINITE if ok else RHS_FAILED), h, h
                h *= 0.1
            elif outcome == N_SLOW:
                h *= hhfac
            else:
                h *= 0.5
            need_jac = not caljac

        # accepted: Gustafsson's predictive controller, dense output, advance
        naccpt = ctrl[S_NACCPT] + 1.0
        if naccpt > 1.0:
            facgus = (ctrl[S_HACC] / h) * (err * err / ctrl[S_ERRACC]) ** 0.25 / SAFE
            facgus = max(FACR, min(FACL, facgus))
            quot = max(quot, facgus)
            h_new = h / quot
        ctrl[S_NACCPT] = naccpt
        ctrl[S_HACC] = h
        ctrl[S_ERRACC] = max(1e-2, err)
        _accept(ws, rc, y, h, n)
        ctrl[S_FIRST] = 0.0
        ctrl[S_HOLD] = h
        h_new = min(h_new, h_max)
        if ctrl[S_REJECTED] > 0.0:
            h_new = min(h_new, h)
        ctrl[S_REJECTED] = 0.0
        ctrl[S_NSING] = 0.0
        if ctrl[S_FIXED] > 0.0:
            h_new = h
            ctrl[S_THETA] = 1.0  # a new Jacobian for every step
        theta = ctrl[S_THETA]
        if theta <= THET:
            qt = h_new / h
            if QUOT1 <= qt <= QUOT2:
                h_new = h  # keep the factorizations
        else:
            ctrl[S_NEEDJAC] = 1.0
        return OK, h, h_new

    return step


def analytic(jac):
    """The Jacobian of a kernel that computes its own, jac(t, y, args, f, J) -> bool (f(t, y)
    into f, df/dy into J), in the form make_step takes: one kernel call instead of n."""

    @njit(inline="always")
    def jacobian(rhs, args, t, y, ws, ctrl):
        n = y.size
        J = ws[MJ : MJ + n]
        ok = jac(t, y, args, ws[FP], J)
        ctrl[S_NJAC] += 1.0
        ctrl[S_NEVAL] += 1.0
        return ok and _all_finite2(J)

    return jacobian


@njit(inline="always")  # the shared drivers call it (integrate.explicit)
def prepare_dense(rhs, args, t_old, h, y_new, ws, rc, ctrl):
    """Nothing to do: the collocation polynomial comes with every step."""
    return True


@njit(cache=True)
def dense(rc, theta, out):
    """State at t_old + theta h from the collocation polynomial of the last step."""
    s = theta - 1.0
    for i in range(out.size):
        out[i] = rc[0, i] + s * (rc[1, i] + (s - C2M1) * (rc[2, i] + (s - C1M1) * rc[3, i]))


@njit(cache=True)
def dense_at(rec, rec_t, count, times, Y):
    """States at the increasing `times` into Y from the collocation polynomials of `count`
    recorded steps (rec, rec_t = (t_old, h) of each: run_sections' record); False where a
    time lies outside them."""
    j = 0
    for m in range(times.size):
        t = times[m]
        while j < count - 1 and t > rec_t[j, 0] + rec_t[j, 1]:
            j += 1
        theta = (t - rec_t[j, 0]) / rec_t[j, 1]
        if not (-1e-9 <= theta <= 1.0 + 1e-9):
            return False
        dense(rec[j], theta, Y[m])
    return True


@njit(cache=True)
def dense_functional(rc, c, coef):
    """Coefficients E_k = c . rc[k] of a linear functional c . y along the step."""
    for k in range(COEF_SIZE):
        acc = 0.0
        for i in range(c.size):
            acc += c[i] * rc[k, i]
        coef[k] = acc


@njit(cache=True)
def functional_value(coef, theta):
    """c . y(theta) and its derivative d/dtheta (in units of the step) from dense_functional.

    The collocation cubic plus coef[4] W(theta): the slope is then the cubic interpolant of
    the slopes f(t_old, y_old), f(Y_1), f(Y_2), f(Y_3) at theta = 0, c1, c2, 1 instead of the
    quadratic through the last three, which is extrapolated on [0, c1] and O(h^3) accurate
    only (an extremum located there would carry that error into the section's times). The
    correction vanishes at both ends, W(0) = W(1) = 0, and needs no evaluation of f.
    """
    s = theta - 1.0
    in2 = coef[2] + (s - C1M1) * coef[3]
    in1 = coef[1] + (s - C2M1) * in2
    d1 = in2 + (s - C2M1) * coef[3]
    t = theta
    w = ((t - WE1) * t + WE2) * t - WE3
    big_w = (((0.25 * t - WE1 / 3.0) * t + 0.5 * WE2) * t - WE3) * t
    return coef[0] + s * in1 + coef[4] * big_w, in1 + s * d1 + coef[4] * w


def make_method(jacobian):
    """(step, solve, run_sections) of the method with J from `jacobian` (make_step)."""
    stepper = make_step(jacobian)
    drivers = explicit.make_drivers(
        stepper, prepare_dense, dense, dense_functional, functional_value, ORDER, (K1, Y1, K2),
        (S_NEVAL, S_NREJ, S_STIFF),
    )  # fmt: skip
    return (stepper, *drivers)


locate_extremum = explicit.make_locate_extremum(functional_value)
step, solve, run_sections = make_method(difference_jacobian)
