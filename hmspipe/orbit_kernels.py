"""numba entry points of hmspipe.orbits: the flow, its variational equations and the central-
difference Jacobian of a kernel `rhs(t, y, args, dy) -> bool`, integrated by DOP853; in stiff
spaces the flow by Radau IIA (integrate.radau5) and the fundamental matrix by differentiating
each accepted Radau step (_radau_variational).

The variational system integrates Y = [y, V_0, ..., V_{k-1}] (each block of the state size n)
with

    y'   = f(y)
    V_j' = J(y) V_j                      (j < k - npar)
    V_j' = J(y) V_j + df/dU(y)           (the last npar <= 1 blocks: the parameter sensitivity)

so that with V(0) = [s I, 0] the blocks are s times the columns of the fundamental matrix
Phi(t) and of psi(t) = d y(t) / dU (df/dU is scaled by `scale` = s in the control vector).
For the pipe J(y) V_j is the product with its own Jacobian (rhs.pipe_jacobian, exact;
_pipe_variational_exact); for any other kernel it is applied by central differences along V_j,
(f(y + h V_j) - f(y - h V_j)) / 2h with h |w V_j|_inf = fd_step (1 + |w y|_inf) in the
natural units 1 / w of the components (w = System.weights: for the pipe 1 for p and
1 / omega for p', whose sizes differ by the frequency), and df/dU by
central differences between the argument tuples of U + dU and U - dU. For a second-order
system y = [q, q'] (f[:half] = y[half:2 half] exactly, the pipe's [p, p']) the top half of
J V is V[half:2 half] exactly and is set so. The caller picks s = atol / rtol: the
integrator's error test, atol + rtol |Y_i|, then holds the entries of Phi and psi to
rtol max(|Phi_ij|, 1), relative on the state and absolute on the small entries of the
fundamental matrix (which a relative test would resolve far beyond any use).

Functions that take the kernel as an argument are inlined (see integrate.base). For the pipe
the entry points name rhs.pipe_rhs as a global and are cached on disk; they close over the
fingerprint of this module's sources (sources.fingerprint), so a change to rhs.py or the
integrators misses the cache. The variational kernel of the pipe must itself be a module
global (a dispatcher in a closure misses numba's cache in every new process), hence the
`global` declaration in `_bind`. `make_kernels(rhs)` builds the same entry points for any
other kernel, uncached (compiled once per process).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import sources
from .integrate import dop853, lu, radau5
from .integrate.base import MAX_STEPS, NONFINITE, OK, RHS_FAILED, initial_step
from .kernels import RADAU_STEP
from .rhs import pipe_jacobian, pipe_rhs

# slots of the control vector `ctl` of the variational argument tuple
C_HALF, C_STEP, C_DPAR, C_NPAR, C_SCALE = range(5)
CTL_SIZE = 5


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def _variational(rhs, t, Y, vargs, dY):
    """dY of the variational system (module docstring); False if the kernel fails."""
    args, args_p, args_m, ctl, w, y, f0, fp, fm, yp, ym = vargs
    n = y.size
    half = int(ctl[C_HALF])
    step = ctl[C_STEP]
    dpar = ctl[C_DPAR]
    npar = int(ctl[C_NPAR])
    scale = ctl[C_SCALE]
    ymax = 0.0
    for i in range(n):
        y[i] = Y[i]
        ymax = max(ymax, abs(Y[i]) * w[i])
    if not rhs(t, y, args, f0):
        return False
    for i in range(n):
        dY[i] = f0[i]
    ncol = (Y.size - n) // n
    delta = step * (1.0 + ymax)
    for k in range(ncol):
        o = n + k * n
        vmax = 0.0
        for i in range(n):
            vmax = max(vmax, abs(Y[o + i]) * w[i])
        if vmax == 0.0:
            for i in range(n):
                dY[o + i] = 0.0
        else:
            h = delta / vmax
            for i in range(n):
                yp[i] = y[i] + h * Y[o + i]
                ym[i] = y[i] - h * Y[o + i]
            if not rhs(t, yp, args, fp):
                return False
            if not rhs(t, ym, args, fm):
                return False
            inv = 0.5 / h
            for i in range(n):
                dY[o + i] = (fp[i] - fm[i]) * inv
            for i in range(half):
                dY[o + i] = Y[o + half + i]
        if k >= ncol - npar and not _add_sensitivity(rhs, t, y, args_p, args_m, scale / dpar,
                                                         fp, fm, dY, o):  # fmt: skip
            return False
    return True


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def _add_sensitivity(rhs, t, y, args_p, args_m, scale, fp, fm, dY, o):
    """dY[o:o + n] += scale (f(U + dU) - f(U - dU)) / 2 (scale = s / dU): the parameter
    column's df/dU by central differences between the argument tuples. False if the kernel
    fails."""
    if not rhs(t, y, args_p, fp) or not rhs(t, y, args_m, fm):
        return False
    for i in range(y.size):
        dY[o + i] += 0.5 * scale * (fp[i] - fm[i])
    return True


@njit(cache=True)
def _pipe_variational_exact(t, Y, vargs, dY):
    """dY of the variational system of the pipe with its own Jacobian (rhs.pipe_jacobian:
    J V_j exact, one kernel call for f and J instead of 2 per column); df/dU by central
    differences as in _variational. False if the kernel fails."""
    args, args_p, args_m, ctl, w, y, f0, fp, fm, yp, ym = vargs
    n = y.size
    dpar = ctl[C_DPAR]
    npar = int(ctl[C_NPAR])
    scale = ctl[C_SCALE]
    for i in range(n):
        y[i] = Y[i]
    J = np.empty((n, n))
    if not pipe_jacobian(t, y, args, f0, J):
        return False
    for i in range(n):
        dY[i] = f0[i]
    ncol = (Y.size - n) // n
    for k in range(ncol):
        o = n + k * n
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * Y[o + j]
            dY[o + i] = acc
        if k >= ncol - npar and not _add_sensitivity(pipe_rhs, t, y, args_p, args_m,
                                                         scale / dpar, fp, fm, dY, o):  # fmt: skip
            return False
    return True


@njit(inline="always")  # takes a kernel argument (see integrate.base)
def _jacobian(rhs, t, y, args, half, step, w, J, yp, fp, fm):
    """J = df/dy by central differences along the unit vectors (h_j = step (1 + |w y|_inf) /
    w_j, the actual difference of the perturbed arguments in the quotient); rows < half are
    [0, I] exactly. False if the kernel fails."""
    n = y.size
    ymax = 0.0
    for i in range(n):
        yp[i] = y[i]
        ymax = max(ymax, abs(y[i]) * w[i])
    delta = step * (1.0 + ymax)
    ok = True
    for j in range(n):
        h = delta / w[j]
        a = y[j] + h
        b = y[j] - h
        yp[j] = a
        ok = rhs(t, yp, args, fp) and ok
        yp[j] = b
        ok = rhs(t, yp, args, fm) and ok
        yp[j] = y[j]
        inv = 1.0 / (a - b)
        for i in range(n):
            J[i, j] = (fp[i] - fm[i]) * inv
    for i in range(half):
        for j in range(n):
            J[i, j] = 1.0 if j == half + i else 0.0
    return ok


def make_radau_variational(step, jacobian, exact: bool):
    """radau_variational with the steps of `step` (a radau5.make_method step) and the stage
    Jacobians of jacobian(rhs, t, y, args, half, fd_step, w, J, yp, fp, fm) -> bool
    (_jacobian's central differences, or a kernel's own; exact: it costs one call)."""

    @njit(inline="always")  # takes a kernel argument (see integrate.base)
    def radau_variational(rhs, vargs, t0, y, t_end, rtol, atol, h_max, max_steps, S, stats):
        """y(t_end) by Radau IIA (integrate.radau5) from (t0, y), y in place, and S = [Phi, psi]
        (n x (n + npar), Phi(t0) = I and psi(t0) = 0 on entry) carried through every accepted
        step by the derivative of that step's own stage equations (internal differentiation):
        the stages Y_i = y + h sum_j a_ij f(Y_j, U) give dY = (I - h (A x I) diag(J_j))^-1
        (1 x dy + h (A x I) f_U(Y)), and the new state is the last stage (c_3 = 1). The stage
        Jacobians J_j come from `jacobian` (make_radau_variational), f_U from central
        differences between the argument tuples of U +- dU. The implicit counterpart of the
        variational system for stiff spaces (the Legendre basis at N >= 6), where DOP853's step
        is bound by stability; its cost is three Jacobians and one LU per step, of size 3n, or
        3 half for a second-order system (half = n / 2: _structured_step_derivative). stats
        as dop853.solve's, with the Jacobians' kernel calls added."""
        args, args_p, args_m, ctl, w = vargs[0], vargs[1], vargs[2], vargs[3], vargs[4]
        n = y.size
        half = int(ctl[C_HALF])
        fd_step = ctl[C_STEP]
        dpar = ctl[C_DPAR]
        npar = int(ctl[C_NPAR])
        ws, rc, ctrl = radau5.new_workspace(n, half)
        structured = half > 0 and 2 * half == n
        m = 3 * (half if structured else n)
        M = np.empty((m, m))
        X = np.empty((m, S.shape[1]) if structured else (0, 0))
        ip = np.empty(m)
        b = np.empty(m)
        Js = np.empty((3, n, n))
        fu = np.zeros((3, n))
        yo, ys, yp, fp, fm = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        if not rhs(t0, y, args, ws[radau5.K1]):
            return RHS_FAILED
        h = initial_step(rhs, args, t0, y, ws[radau5.K1], radau5.ORDER, rtol, atol, h_max,
                         ws[radau5.Y1], ws[radau5.K2])  # fmt: skip
        h_min = 1e-14 * max(1.0, abs(t_end))
        t = t0
        steps = 0
        extra = 0.0
        status = OK
        while t < t_end:
            if steps >= max_steps:
                status = MAX_STEPS
                break
            h = min(h, t_end - t)
            yo[:] = y
            status, h_used, h_next = step(rhs, args, t, y, h, h_max, h_min, rtol, atol, ws, rc,
                                          ctrl)  # fmt: skip
            if status != OK:
                break
            ok = True
            for s in range(3):
                z = ws[radau5.Z1 + s]
                for i in range(n):
                    ys[i] = yo[i] + z[i]
                ts = t + radau5.NODES[s] * h_used
                ok = jacobian(rhs, ts, ys, args, half, fd_step, w, Js[s], yp, fp, fm) and ok
                if npar > 0:
                    ok = rhs(ts, ys, args_p, fp) and rhs(ts, ys, args_m, fm) and ok
                    for i in range(n):
                        fu[s, i] = (fp[i] - fm[i]) / (2.0 * dpar)
            extra += 3.0 * ((1 if exact else 2 * n) + 2 * npar)
            if not ok:
                status = RHS_FAILED
                break
            if structured:
                ok = _structured_step_derivative(Js, fu, S, h_used, half, npar, M, ip, X)
            else:
                ok = _full_step_derivative(Js, fu, S, h_used, n, M, ip, b)
            if not ok:
                status = NONFINITE
                break
            t += h_used
            h = h_next
            steps += 1
        stats[0] = steps
        stats[1] = ctrl[radau5.S_NREJ]
        stats[2] = ctrl[radau5.S_NEVAL] + 1.0 + extra
        stats[3] = 0.0
        stats[4] = t
        return status

    return radau_variational


@njit(cache=True)
def _full_step_derivative(Js, fu, S, h, n, M, ip, b):
    """S <- dY_3 of the stage equations' derivative (radau_variational), on the full system
    (I - h (A x I) diag(J_j)) dY = 1 x S + h (A x I) f_U, one column at a time; False if
    singular."""
    for bi in range(3):
        for bj in range(3):
            a = h * radau5.A[bi, bj]
            for r in range(n):
                for c in range(n):
                    M[bi * n + r, bj * n + c] = -a * Js[bj, r, c]
                if bi == bj:
                    M[bi * n + r, bj * n + r] += 1.0
    if not lu.lu_real(M, ip):
        return False
    for k in range(S.shape[1]):
        for bi in range(3):
            for r in range(n):
                acc = S[r, k]
                if k >= n:
                    for bj in range(3):
                        acc += h * radau5.A[bi, bj] * fu[bj, r]
                b[bi * n + r] = acc
        lu.solve_real(M, ip, b)
        for r in range(n):
            S[r, k] = b[2 * n + r]
    return True


@njit(cache=True)
def _structured_step_derivative(Js, fu, S, h, m, npar, Mr, ip, X):
    """_full_step_derivative for a second-order system y = [p, v], f = [v, g(p, v)], whose
    stage Jacobians are J_j = [[0, I], [A_j, B_j]] (m = half): the stage derivatives
    [P_i; V_i] obey P_i = dp + h sum_j a_ij V_j, so eliminating P leaves the 3m equations

        V_i - h sum_k (a_ik B_k + h sum_j a_ij a_jk A_j) V_k
            = dv + h sum_j a_ij (A_j dp + dU u_j)          (u_j = dg/dU at stage j),

    solved for every column of S = [dp; dv] at once; then dy_new = [dp + h sum_k a_3k V_k,
    V_3] (c_3 = 1). An eighth of the full system's flops in the LU and about a third in
    the solves (RADAU5 reduces its Newton systems for this structure the same way). False if
    singular."""
    A = radau5.A
    ncol = S.shape[1]
    nstate = 2 * m
    for i in range(3):
        for k in range(3):
            aik = h * A[i, k]
            w0 = h * h * A[i, 0] * A[0, k]
            w1 = h * h * A[i, 1] * A[1, k]
            w2 = h * h * A[i, 2] * A[2, k]
            Bk = Js[k]
            for r in range(m):
                row = i * m + r
                for c in range(m):
                    a_part = w0 * Js[0, m + r, c] + w1 * Js[1, m + r, c] + w2 * Js[2, m + r, c]
                    Mr[row, k * m + c] = -(aik * Bk[m + r, m + c] + a_part)
                if i == k:
                    Mr[row, k * m + r] += 1.0
    if not lu.lu_real(Mr, ip):
        return False
    for i in range(3):
        h0, h1, h2 = h * A[i, 0], h * A[i, 1], h * A[i, 2]
        for r in range(m):
            row = i * m + r
            for col in range(ncol):
                X[row, col] = S[m + r, col]
            for c in range(m):
                cic = h0 * Js[0, m + r, c] + h1 * Js[1, m + r, c] + h2 * Js[2, m + r, c]
                if cic != 0.0:
                    for col in range(ncol):
                        X[row, col] += cic * S[c, col]
            if npar > 0:
                u = h0 * fu[0, m + r] + h1 * fu[1, m + r] + h2 * fu[2, m + r]
                for col in range(nstate, ncol):
                    X[row, col] += u
    lu.solve_real_columns(Mr, ip, X)
    h0, h1, h2 = h * A[2, 0], h * A[2, 1], h * A[2, 2]
    for r in range(m):
        for col in range(ncol):
            S[r, col] += h0 * X[r, col] + h1 * X[m + r, col] + h2 * X[2 * m + r, col]
            S[m + r, col] = X[2 * m + r, col]
    return True


@njit(inline="always")
def _pipe_jacobian(rhs, t, y, args, half, step, w, J, yp, fp, fm):
    """The pipe's own Jacobian (rhs.pipe_jacobian) in the form of _jacobian."""
    return pipe_jacobian(t, y, args, fp, J)


_radau_variational = make_radau_variational(radau5.step, _jacobian, False)
_pipe_radau_variational = make_radau_variational(RADAU_STEP, _pipe_jacobian, True)


@njit(cache=True)
def _workspace(n):
    ws = np.zeros((dop853.WS_ROWS, n))
    rc = np.zeros((dop853.RC_ROWS, n))
    ctrl = np.zeros(dop853.CTRL_SIZE)
    ctrl[dop853.S_FACOLD] = 1e-4
    return ws, rc, ctrl


@dataclass(frozen=True)
class Kernels:
    """The entry points for one kernel.

    rhs_value(t, y, args) -> f (NaN where the kernel fails)
    jacobian(t, y, args, half, step, w, J) -> bool           df/dy into J: central differences,
                                                              or the kernel's own (exact_jacobian)
    solve(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats) -> status
    var_solve(vargs, t0, Y0, t_eval, rtol, atol, h_max, max_steps, Y, stats) -> status
    var_rhs(t, Y, vargs, dY) -> bool                          the variational kernel

    solve and var_solve are integrate.dop853.solve (states at t_eval into the rows of Y).
    """

    rhs: object
    rhs_value: object
    jacobian: object
    solve: object
    var_solve: object
    var_rhs: object
    cached: bool
    solve_implicit: object = None
    var_solve_implicit: object = None
    exact_jacobian: bool = False  # `jacobian` is the kernel's own, not differences


def _bind(fingerprint: int) -> Kernels:
    global _pipe_variational  # a module global, so that var_solve stays cacheable

    @njit(cache=True)
    def _pipe_variational(t, Y, vargs, dY):
        _ = fingerprint
        return _pipe_variational_exact(t, Y, vargs, dY)

    @njit(cache=True)
    def jacobian(t, y, args, half, step, w, J):
        _ = fingerprint
        return pipe_jacobian(t, y, args, np.empty(y.size), J)

    @njit(cache=True)
    def solve(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        _ = fingerprint
        ws, rc, ctrl = _workspace(y0.size)
        return dop853.solve(
            pipe_rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc,
            ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def var_solve(vargs, t0, Y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        _ = fingerprint
        ws, rc, ctrl = _workspace(Y0.size)
        return dop853.solve(
            _pipe_variational, vargs, t0, Y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y,
            stats, ws, rc, ctrl,
        )  # fmt: skip

    @njit(cache=True)
    def var_solve_implicit(vargs, t0, y0, t_end, rtol, atol, h_max, max_steps, S, stats):
        _ = fingerprint
        return _pipe_radau_variational(pipe_rhs, vargs, t0, y0, t_end, rtol, atol, h_max,
                                       max_steps, S, stats)  # fmt: skip

    from .kernels import rhs_value, solve_radau5  # bound once, for the pipe

    return Kernels(pipe_rhs, rhs_value, jacobian, solve, var_solve, _pipe_variational, True,
                   solve_radau5, var_solve_implicit, exact_jacobian=True)  # fmt: skip


PIPE = _bind(sources.fingerprint(__file__))

_MADE: dict = {}


def make_kernels(rhs) -> Kernels:
    """The entry points for any numba kernel rhs(t, y, args, dy) -> bool (made once per
    kernel and process; not cached on disk). The pipe's kernel gets the cached PIPE."""
    if rhs is pipe_rhs:
        return PIPE
    made = _MADE.get(id(rhs))
    if made is not None and made.rhs is rhs:
        return made

    @njit
    def var_rhs(t, Y, vargs, dY):
        return _variational(rhs, t, Y, vargs, dY)

    @njit
    def rhs_value(t, y, args):
        dy = np.empty_like(y)
        if not rhs(t, y, args, dy):
            dy[:] = np.nan
        return dy

    @njit
    def jacobian(t, y, args, half, step, w, J):
        n = y.size
        e = np.empty(n)
        return _jacobian(rhs, t, y, args, half, step, w, J, e, np.empty(n), np.empty(n))

    @njit
    def solve(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        ws, rc, ctrl = _workspace(y0.size)
        return dop853.solve(
            rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl
        )

    @njit
    def var_solve(vargs, t0, Y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        ws, rc, ctrl = _workspace(Y0.size)
        return dop853.solve(
            var_rhs, vargs, t0, Y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws,
            rc, ctrl,
        )  # fmt: skip

    @njit
    def solve_implicit(args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats):
        ws, rc, ctrl = radau5.new_workspace(y0.size, 0)
        return radau5.solve(
            rhs, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl
        )

    @njit
    def var_solve_implicit(vargs, t0, y0, t_end, rtol, atol, h_max, max_steps, S, stats):
        return _radau_variational(rhs, vargs, t0, y0, t_end, rtol, atol, h_max, max_steps, S,
                                  stats)  # fmt: skip

    made = Kernels(rhs, rhs_value, jacobian, solve, var_solve, var_rhs, False, solve_implicit,
                   var_solve_implicit)  # fmt: skip
    _MADE[id(rhs)] = made
    return made
