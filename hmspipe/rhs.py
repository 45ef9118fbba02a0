"""The nonlinear right-hand side of the Galerkin equations in numba (Eq. 21 in the form of
docs/MODEL.md, Sec. 3.4).

    M(p) p'' + q(p, p') + g(p, p') + D p' + K p + f(p) = 0

is evaluated in O(Q N^2) per call (O(Q^2 N) for the dense cumulative product of small grids):
every nested integral of Eq. (17) is a cumulative integral on the quadrature grid (C_j, S_j,
a, b of docs/MODEL.md, Sec. 2.4) with the spectral integration matrix of
basis.QuadratureGrid, and all the projections come out of one matrix product. The force
density of f is folded into two precomputed coefficient arrays, so gravity, the field and its
inclination cost nothing beyond one multiply-add per node; uniform magnetization or P = 0 add
no work at all.

The kernel has the signature `pipe_rhs(t, y, args, dy)` used by hmspipe.integrate: it knows
nothing of integrators, and they know nothing of pipes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# fastmath without reassociation: contraction into FMA and the like, but sums keep their
# order, so a result does not depend on how numpy happened to align the arrays (with
# reassociation, vectorized reductions peel by alignment and the last bits differ between
# processes: a sweep would not be reproducible across workers).
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}

# the args tuple built by galerkin.PipeModel.rhs_args (kept in one place)
_FIELDS = (
    "phi",  # (N, Q) trial functions at the nodes
    "w",  # (Q,) quadrature weights
    "wmu",  # (Q,) weights * mu
    "phiw",  # (N, Q) phi * weights
    "LT",  # (Q, Q) transposed cumulative matrix of the grid, or (0, 0) to go panel by panel
    "LcT",  # (m, m) transposed reference cumulative matrix of one panel
    "wref",  # (m,) reference Gauss weights
    "half_h",  # (npanel,) half panel lengths
    "A",  # (Q,) coefficient of sin(theta) in the force density: gamma T + P lam cos(angle)
    "B",  # (Q,) coefficient of cos(theta): -P lam sin(angle)
    "phi_tip",  # (N,) phi_j(1)
    "K",  # (N, N) stiffness int J phi_i' phi_j'
    "D",  # (N, N) damping alpha int phi_i' phi_j'
    "scal",  # (2,) U^2, 2 U sqrt(beta)
    "work",  # (8, Q) scratch: theta, theta_t, cos, sin, force density, Coriolis weight, acc x 2
    "F",  # (2N + 2, Q) scratch: integrands phi_j cos, phi_j sin, theta_t^2 cos, theta_t^2 sin
    "I",  # (2N + 2, Q) scratch: their cumulative integrals C_j, S_j, a, b
    "R",  # (2N + 4, Q) scratch: weighted right factors of the projections
    "G",  # (2N + 2, 2N + 4) scratch: I R^T
    "wmat",  # (N, N + 3) scratch: M and vectors
)


@njit(cache=True, fastmath=FASTMATH)
def _cumulative2(f, g, outf, outg, LcT, wref, half_h, accf, accg):
    """outf[k] = int_0^{s_k} f and outg[k] = int_0^{s_k} g, spectral within each
    Gauss-Legendre panel.

    LcT is the transposed panel matrix, so each update runs along a contiguous accumulator
    (accf, accg: scratch of the panel size) and vectorizes without horizontal reductions;
    two integrals at once give two independent update chains to interleave."""
    m = LcT.shape[0]
    offf = 0.0
    offg = 0.0
    for p in range(half_h.size):
        k0 = p * m
        hh = half_h[p]
        for a in range(m):
            accf[a] = 0.0
            accg[a] = 0.0
        totf = 0.0
        totg = 0.0
        for b in range(m):
            fb = f[k0 + b]
            gb = g[k0 + b]
            totf += wref[b] * fb
            totg += wref[b] * gb
            for a in range(m):
                lab = LcT[b, a]
                accf[a] += lab * fb
                accg[a] += lab * gb
        for a in range(m):
            outf[k0 + a] = offf + hh * accf[a]
            outg[k0 + a] = offg + hh * accg[a]
        offf += hh * totf
        offg += hh * totg


@njit(cache=True, fastmath=FASTMATH)
def _cumulate(F, I, LT, LcT, wref, half_h, acc1, acc2):
    """I[r] = int_0^s F[r] at the nodes for every row r of F (an even number of rows): one
    dense product F L^T where the grid has a matrix LT, else panel by panel, rows in pairs."""
    if LT.shape[0] == F.shape[1]:
        np.dot(F, LT, I)
    else:
        half = F.shape[0] // 2
        for j in range(half):
            _cumulative2(F[j], F[half + j], I[j], I[half + j], LcT, wref, half_h, acc1, acc2)


# Taylor coefficients (-1)^k / (2k+1)! and (-1)^k / (2k)!, k = 1..8
_S = (-1.6666666666666666e-01, 8.3333333333333332e-03, -1.9841269841269841e-04,
      2.7557319223985893e-06, -2.5052108385441720e-08, 1.6059043836821613e-10,
      -7.6471637318198164e-13)  # fmt: skip
_C = (-0.5, 4.1666666666666664e-02, -1.3888888888888889e-03, 2.4801587301587302e-05,
      -2.7557319223985888e-07, 2.0876756987868099e-09, -1.1470745597729725e-11,
      4.7794773323873853e-14)  # fmt: skip


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _sincos(v):
    """(sin v, cos v) to 4e-16 without a libm call, so that the loop over the grid
    vectorizes: Cody-Waite reduction by pi/2 (fdlibm's two-part pi/2), then the Taylor
    polynomials of degree 15 and 16 on [-pi/4, pi/4] (truncation below 5e-17)."""
    q = np.floor(v * 0.6366197723675814 + 0.5)
    r = (v - q * 1.5707963267341256) - q * 6.077100506506192e-11
    r2 = r * r
    sp = _S[6]
    for k in range(5, -1, -1):
        sp = _S[k] + r2 * sp
    sn = r + r * r2 * sp
    cp = _C[7]
    for k in range(6, -1, -1):
        cp = _C[k] + r2 * cp
    cs = 1.0 + r2 * cp
    quadrant = int(q) & 3
    swap = quadrant & 1
    sgn_s = 1.0 - 2.0 * ((quadrant >> 1) & 1)
    sgn_c = 1.0 - 2.0 * (((quadrant + 1) >> 1) & 1)
    if swap:
        return sgn_s * cs, sgn_c * sn
    return sgn_s * sn, sgn_c * cs


@njit(cache=True)
def _cholesky_solve(M, r, n):
    """Solve M x = r in place (r <- x) for symmetric positive definite M (overwritten)."""
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        if d <= 0.0:
            return False
        d = np.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            v = M[i, j]
            for k in range(j):
                v -= M[i, k] * M[j, k]
            M[i, j] = v / d
    for i in range(n):
        v = r[i]
        for k in range(i):
            v -= M[i, k] * r[k]
        r[i] = v / M[i, i]
    for i in range(n - 1, -1, -1):
        v = r[i]
        for k in range(i + 1, n):
            v -= M[k, i] * r[k]
        r[i] = v / M[i, i]
    return True


@njit(cache=True, fastmath=FASTMATH)
def pipe_rhs(t, y, args, dy):
    """dy = d/dtau [p, p'] of Eq. (21) (docs/MODEL.md, Sec. 3.4); returns False if M(p) is not SPD.

    Two small matrix products do the O(Q N^2) work in BLAS: the cumulative integrals
    I = F L^T of the 2N + 2 integrands, and every projection at once, G = I R^T, from which
    M_ij = G[i, j] + G[N+i, N+j], q_i = G[N+i, 2N] - G[i, 2N+1], g_i = G[i, 2N+2] + G[N+i, 2N+3].
    Both have fixed shapes per model, so their summation order (and result) is reproducible.
    """
    phi, w, wmu, phiw, LT, LcT, wref, half_h, A, B, phi_tip, K, D, scal, work, F, I, R, G, wmat = (
        args
    )
    n, q = phi.shape
    U2, cor = scal[0], scal[1]
    th = work[0]
    tht = work[1]
    co = work[2]
    si = work[3]
    dens = work[4]
    corw = work[5]
    M = wmat[:, :n]
    r = wmat[:, n]

    th1 = 0.0
    for j in range(n):
        th1 += phi_tip[j] * y[j]
    for k in range(q):
        th[k] = 0.0
        tht[k] = 0.0
    for j in range(n):
        yj = y[j]
        vj = y[n + j]
        for k in range(q):
            th[k] += phi[j, k] * yj
            tht[k] += phi[j, k] * vj
    for k in range(q):
        si[k], co[k] = _sincos(th[k])
    for j in range(n):
        for k in range(q):
            F[j, k] = phi[j, k] * co[k]
            F[n + j, k] = phi[j, k] * si[k]
    for k in range(q):
        v2 = tht[k] * tht[k]
        F[2 * n, k] = v2 * co[k]
        F[2 * n + 1, k] = v2 * si[k]
    _cumulate(F, I, LT, LcT, wref, half_h, work[6], work[7])

    # force density: gamma T sin + P lam sin(th - angle) + U^2 sin(th1 - th), folded into A, B
    c1 = np.cos(th1)
    s1 = np.sin(th1)
    for k in range(q):
        dens[k] = (A[k] - U2 * c1) * si[k] + (B[k] + U2 * s1) * co[k]
        corw[k] = cor * w[k] * tht[k]
    for j in range(2 * n + 2):
        for k in range(q):
            R[j, k] = wmu[k] * I[j, k]
    for k in range(q):
        R[2 * n + 2, k] = corw[k] * co[k]
        R[2 * n + 3, k] = corw[k] * si[k]
    np.dot(I, R.T, G)

    for i in range(n):
        for j in range(i + 1):
            v = G[i, j] + G[n + i, n + j]
            M[i, j] = v
            M[j, i] = v
        acc = G[n + i, 2 * n] - G[i, 2 * n + 1] + G[i, 2 * n + 2] + G[n + i, 2 * n + 3]
        fi = 0.0
        for k in range(q):
            fi += phiw[i, k] * dens[k]
        acc += fi
        for j in range(n):
            acc += K[i, j] * y[j] + D[i, j] * y[n + j]
        r[i] = -acc
    ok = _cholesky_solve(M, r, n)
    for j in range(n):
        dy[j] = y[n + j]
        dy[n + j] = r[j]
    return ok


@njit(cache=True, fastmath=FASTMATH)
def _cholesky_solve_columns(L, X, n):
    """X <- M^-1 X for the Cholesky factor L of M in the lower triangle (from _cholesky_solve),
    a row of X at a time so that the updates run along the columns and vectorize."""
    m = X.shape[1]
    for i in range(n):
        for k in range(i):
            lik = L[i, k]
            for c in range(m):
                X[i, c] -= lik * X[k, c]
        inv = 1.0 / L[i, i]
        for c in range(m):
            X[i, c] *= inv
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            lki = L[k, i]
            for c in range(m):
                X[i, c] -= lki * X[k, c]
        inv = 1.0 / L[i, i]
        for c in range(m):
            X[i, c] *= inv


@njit(cache=True, fastmath=FASTMATH)
def pipe_jacobian(t, y, args, dy, J):
    """dy = f(t, y) as pipe_rhs, and J = df/dy of the discrete equations, exact to round-off
    (docs/MODEL.md, Sec. 3.5); returns False if M(p) is not SPD.

    With a = p'' and E(p, p', a) = M a + q + g + D p' + K p + f = 0, the lower half of J is
    -M^-1 [dE/dp, dE/dp']. Every derivative of a cumulative integral is moved onto the tail
    integral int_s^1 of its partner (the exchange of Sec. 2.4, exact for the Gauss rule on
    the grid's interpolants), so that no N^2 family of cumulative integrals is formed: the
    cost is one cumulative pass over 2N + 4 integrands and three matrix products, O(Q N^2).
    """
    ok = pipe_rhs(t, y, args, dy)
    if not ok:
        return False
    phi, w, wmu, phiw, LT, LcT, wref, half_h, A, B, phi_tip, K, D, scal, work, F, I, R, G, wmat = (
        args
    )
    n, q = phi.shape
    U2, cor = scal[0], scal[1]
    tht, co, si = work[1], work[2], work[3]
    L = wmat[:, :n]  # its lower triangle: the Cholesky factor left by pipe_rhs

    th1 = 0.0
    for j in range(n):
        th1 += phi_tip[j] * y[j]
    c1 = np.cos(th1)
    s1 = np.sin(th1)
    # acc = sum a_j phi_j; Px = sum a_j C_j - b, Py = sum a_j S_j + a: r_tt's partners in E
    a_new = dy[n:]
    acc = np.dot(a_new, phi)
    Px = np.dot(a_new, I[:n]) - I[2 * n + 1]
    Py = np.dot(a_new, I[n : 2 * n]) + I[2 * n]

    # tails int_s^1 of mu C_j, mu S_j, mu Px, mu Py, theta_t cos, theta_t sin
    m = 2 * n + 4
    H = np.empty((m, q))
    mu = wmu / w
    for j in range(2 * n):
        for k in range(q):
            H[j, k] = mu[k] * I[j, k]
    for k in range(q):
        H[2 * n, k] = mu[k] * Px[k]
        H[2 * n + 1, k] = mu[k] * Py[k]
        H[2 * n + 2, k] = tht[k] * co[k]
        H[2 * n + 3, k] = tht[k] * si[k]
    T = np.empty((m, q))
    _cumulate(H, T, LT, LcT, wref, half_h, work[6], work[7])
    totals = np.dot(H, w)
    for r in range(m):
        for k in range(q):
            T[r, k] = totals[r] - T[r, k]

    # dE_i/dp_k = int phi_i phi_k h + int phi_k [TC_i (-u) + TS_i z - C_i cor tht sin
    #             + S_i cor tht cos] + K_ik + phi_k(1) U^2 int phi_i cos(th1 - th)
    # dE_i/dp'_k = int phi_k [-2 tht (TC_i sin - TS_i cos) + cor (C_i cos + S_i sin)] + D_ik
    wts = np.empty((8, q))  # the weights of the blocks of `right`, times the quadrature's
    hw = np.empty(q)
    tipw = np.empty(q)
    for k in range(q):
        c, s, v, wk = co[k], si[k], tht[k], w[k]
        wts[0, k] = -wk * (acc[k] * s + v * v * c)
        wts[1, k] = wk * (acc[k] * c - v * v * s)
        wts[2, k] = -wk * cor * v * s
        wts[3, k] = wk * cor * v * c
        wts[4, k] = -2.0 * wk * v * s
        wts[5, k] = 2.0 * wk * v * c
        wts[6, k] = wk * cor * c
        wts[7, k] = wk * cor * s
        hw[k] = wk * (
            -s * T[2 * n, k] + c * T[2 * n + 1, k]
            + cor * (-s * T[2 * n + 2, k] + c * T[2 * n + 3, k])
            + (A[k] - U2 * c1) * c - (B[k] + U2 * s1) * s
        )  # fmt: skip
        tipw[k] = U2 * (s1 * s + c1 * c)
    left = np.empty((n, 4 * q))
    right = np.empty((2 * n, 4 * q))
    phih = np.empty((n, q))
    for j in range(n):
        for k in range(q):
            left[j, k] = T[j, k]
            left[j, q + k] = T[n + j, k]
            left[j, 2 * q + k] = I[j, k]
            left[j, 3 * q + k] = I[n + j, k]
            pj = phi[j, k]
            phih[j, k] = pj * hw[k]
            for b in range(4):
                right[j, b * q + k] = pj * wts[b, k]
                right[n + j, b * q + k] = pj * wts[4 + b, k]
    E = np.dot(left, right.T)
    gram = np.dot(phih, phi.T)
    ftip = np.dot(phiw, tipw)
    for i in range(n):
        for j in range(n):
            E[i, j] += gram[i, j] + K[i, j] + phi_tip[j] * ftip[i]
            E[i, n + j] += D[i, j]
    _cholesky_solve_columns(L, E, n)
    for i in range(n):
        for j in range(2 * n):
            J[i, j] = 0.0
            J[n + i, j] = -E[i, j]
        J[i, n + i] = 1.0
    return True
