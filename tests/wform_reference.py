"""Independent reference: linear stability of a hanging cantilevered pipe in the w-form.

This module is deliberately self-contained (numpy and scipy only) and shares no code with
``hmspipe``. It discretizes the classical transverse-displacement equation

    (J w'')'' + alpha wdot'''' + U^2 w'' + 2 U sqrt(beta) wdot'
        - gamma (T w')' - P (lam w')' + mu wddot = 0,

    w(0) = w'(0) = 0,   w''(1) = 0,   J(1) w'''(1) + alpha wdot'''(1) - P lam(1) w'(1) = 0,

on s in [0, 1], with (J w'')'' = J w'''' + 2 J' w''' + J'' w'', (T w')' = -mu w' + T w'' and
(lam w')' = lam' w' + lam w''.

Material laws (docs/MODEL.md, Sec. 1.3): phi = phi0 lam(s), E(phi) = exp(2.5 phi / (1 - 1.35 phi)),
rho(phi) = r (1 - phi) + phi with r = rho_m / rho_e, J = E(phi) / E(phi0),
Gam = rho(phi) / rho(phi0), mu = beta + (1 - beta) Gam, T(s) = int_s^1 mu. J', J'' and T are
evaluated in closed form (T is exact because rho is linear in phi and int_s^1 t^n dt is known).

Polarity patterns: ``n=None`` (or ``'uniform'`` or ``inf``) gives lam = 1, hence J = Gam = mu = 1
and T = 1 - s. A number ``n`` gives lam = 1 - s**n. Spectral convergence needs lam smooth on
[0, 1], i.e. an integer n >= 1. A non-integer n >= 2 is accepted (lam'' is bounded) but then the
convergence is only algebraic; a non-integer n < 2 is rejected (lam'' or lam' is singular at 0).
A ``numpy.polynomial.Polynomial`` in s gives that lam (its derivatives and int_s^1 lam exact).

Discretization: Chebyshev collocation in integral form (Greengard, SIAM J. Numer. Anal. 28,
1991). The unknowns are the Chebyshev coefficients (degree n_cheb in x = 2 s - 1) of the fourth
derivative u = w'''' and two constants c, d, with w = I^4 u + c s^2 + d s^3, where I is exact
Chebyshev-coefficient integration from s = 0. So w(0) = w'(0) = 0 hold identically and w and
its derivatives are exact polynomials. The equation is collocated at the n_cheb + 1 Chebyshev
points of the first kind (all interior) and the two tip conditions close the system. Every
operator is bounded (no O(n_cheb^8) fourth-derivative matrix): the low eigenvalues are accurate
to ~1e-13 and converge spectrally, and no spurious (infinite or unstable) eigenvalues appear.
(Collocation with a differentiation matrix D^4 loses 1e-8..1e-6 in the first mode to rounding
at n_cheb = 40..80; a collocation row at the clamp has no inertia and gives a spurious pair.)

With w = W(s) exp(Omega tau) the problem is the quadratic eigenproblem
(Omega^2 M + Omega C + K) xi = 0. The Omega-free tip moment w''(1) = 0 is eliminated by an
orthonormal null-space basis; for alpha = 0 the tip shear row is Omega-free as well and is
eliminated the same way. For alpha > 0 the tip shear row carries Omega through alpha w'''(1)
but no Omega^2, which gives exactly one infinite eigenvalue. The eigenvalues are computed from
the reversed problem in nu = 1 / Omega, (nu^2 K + nu C + M) xi = 0, through the companion matrix
of K^-1 M and K^-1 C (accurate for the small |Omega| that matter); the infinite Omega is the
zero nu, dropped as the eigenvalue of smallest |nu|. Re(Omega) > 0 means instability.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import null_space

__all__ = ["critical_flow_velocity", "eigenvalues"]

_N_MODES = 8  # modes (eigenvalue pairs) inspected by the stability test
_STAB_TOL = 1e-9  # Re(Omega) <= _STAB_TOL * max(1, |Omega|) counts as stable


def _cheb_tools(n: int):
    """Collocation points and maps from the Chebyshev coefficients of u to values of I^k u.

    u is a polynomial of degree n in x = 2 s - 1 with Chebyshev coefficients a_0..a_n. The
    collocation points are the n + 1 Chebyshev points of the first kind, all interior (a row at
    the clamp, where w = w' = 0, would carry no inertia and create infinite eigenvalues).
    Returns ``(s, vals, tip)``: ``vals[k]`` (k = 0..4) is the (n+1) x (n+1) matrix giving the
    values at the points of the k-fold integral of u from s = 0 (exact: I^k u has degree n + k
    and is evaluated without truncation), ``tip[k]`` the row giving its value at s = 1.
    """
    theta = np.pi * (2.0 * np.arange(n + 1) + 1.0) / (2.0 * (n + 1))
    s = 0.5 * (1.0 + np.cos(theta))

    def integrate(deg: int) -> np.ndarray:
        """(deg+2) x (deg+1) map of the coefficients of f to those of int_{-1}^x f dx / 2."""
        q = np.zeros((deg + 2, deg + 1))
        for k in range(1, deg + 2):
            q[k, k - 1] += (2.0 if k == 1 else 1.0) / (2.0 * k)
            if k + 1 <= deg:
                q[k, k + 1] -= 1.0 / (2.0 * k)
        q[0, :] = -((-1.0) ** np.arange(1, deg + 2)) @ q[1:, :]  # F(-1) = 0
        return 0.5 * q  # ds = dx / 2

    coef = np.eye(n + 1)
    vals, tip = {}, {}
    for k in range(5):
        if k > 0:
            coef = integrate(n + k - 1) @ coef
        vals[k] = np.cos(np.outer(theta, np.arange(n + k + 1))) @ coef  # T_j(cos t) = cos(j t)
        tip[k] = coef.sum(axis=0)  # T_j(1) = 1
    return s, vals, tip


def _parse_n(n):
    """Return None for the uniform pattern, a numpy Polynomial in s for a polynomial pattern,
    else the exponent of lam = 1 - s**n as a float."""
    if isinstance(n, np.polynomial.Polynomial):
        return n
    if n is None or (isinstance(n, str) and n.lower() == "uniform"):
        return None
    n = float(n)
    if math.isinf(n) and n > 0:
        return None
    if not n > 0:
        raise ValueError(f"polarity exponent n must be positive, got {n}")
    if n < 2.0 and n != 1.0:
        raise ValueError(
            f"lam = 1 - s**n with non-integer n < 2 has a singular lam'' at s = 0 (n = {n}); "
            "use an integer n >= 1, n >= 2, or the uniform pattern"
        )
    return n


def _coefficients(s, n, phi0, beta, r):
    """Coefficient profiles J, J', J'', lam, lam', mu, T at the points s."""
    n = _parse_n(n)
    one = np.ones_like(s)
    if n is None:
        zero = np.zeros_like(s)
        return {"J": one, "J1": zero, "J2": zero, "lam": one, "lam1": zero, "mu": one, "T": 1.0 - s}
    if isinstance(n, np.polynomial.Polynomial):
        lam, lam1, lam2 = n(s), n.deriv(1)(s), n.deriv(2)(s)
        int_lam = n.integ()(1.0) - n.integ()(s)
    else:
        lam = 1.0 - s**n
        lam1 = -n * s ** (n - 1.0)
        lam2 = -n * (n - 1.0) * s ** (n - 2.0) if n != 1.0 else np.zeros_like(s)
        int_lam = (1.0 - s) - (1.0 - s ** (n + 1.0)) / (n + 1.0)
    phi, phi1, phi2 = phi0 * lam, phi0 * lam1, phi0 * lam2
    if np.any(phi < 0.0) or np.any(1.35 * phi >= 1.0) or 1.35 * phi0 >= 1.0:
        raise ValueError("phi = phi0 * lam leaves the range of the modulus law")
    q = 1.0 - 1.35 * phi
    e_ratio = np.exp(2.5 * phi / q - 2.5 * phi0 / (1.0 - 1.35 * phi0))  # E(phi) / E(phi0)
    g1 = 2.5 / q**2  # d/dphi of 2.5 phi / (1 - 1.35 phi)
    g2 = 6.75 / q**3  # its second derivative
    j1 = e_ratio * g1 * phi1
    j2 = e_ratio * ((g1**2 + g2) * phi1**2 + g1 * phi2)
    rho0 = r * (1.0 - phi0) + phi0
    gam = (r + (1.0 - r) * phi) / rho0
    mu = beta + (1.0 - beta) * gam
    # int_s^1 phi in closed form, then T = int_s^1 mu (rho is linear in phi).
    int_phi = phi0 * int_lam
    int_gam = (r * (1.0 - s) + (1.0 - r) * int_phi) / rho0
    tension = beta * (1.0 - s) + (1.0 - beta) * int_gam
    return {"J": e_ratio, "J1": j1, "J2": j2, "lam": lam, "lam1": lam1, "mu": mu, "T": tension}


def _tip_values(n, phi0):
    """J(1) and lam(1) of the polarity pattern."""
    n = _parse_n(n)
    if n is None:
        return 1.0, 1.0
    lam1 = float(n(1.0)) if isinstance(n, np.polynomial.Polynomial) else 0.0
    phi = phi0 * lam1
    return math.exp(2.5 * phi / (1.0 - 1.35 * phi) - 2.5 * phi0 / (1.0 - 1.35 * phi0)), lam1


class _Problem:
    """Discretized quadratic eigenproblem with K(U) = K0 + U^2 K2 and C(U) = C0 + U C1."""

    def __init__(self, beta, gamma, alpha, P, n, phi0, density_ratio, n_cheb):
        if int(n_cheb) != n_cheb or n_cheb < 8:
            raise ValueError("n_cheb must be an integer >= 8")
        if not 0.0 <= beta <= 1.0:
            raise ValueError("beta must lie in [0, 1]")
        if alpha < 0.0:
            raise ValueError("alpha must be non-negative")
        n_cheb = int(n_cheb)
        s, vals, tip = _cheb_tools(n_cheb)
        c = _coefficients(s, n, phi0, beta, density_ratio)
        j_tip, lam_tip = _tip_values(n, phi0)
        one, zero = np.ones(n_cheb + 1), np.zeros(n_cheb + 1)
        # Values at the points of the k-th derivative of w for the unknown xi = (a, c, d), with
        # a the Chebyshev coefficients of u = w'''' and w = I^4 u + c s^2 + d s^3.
        w0 = np.column_stack([vals[4], s**2, s**3])
        w1 = np.column_stack([vals[3], 2.0 * s, 3.0 * s**2])
        w2 = np.column_stack([vals[2], 2.0 * one, 6.0 * s])
        w3 = np.column_stack([vals[1], zero, 6.0 * one])
        w4 = np.column_stack([vals[0], zero, zero])

        def dg(v):
            return v[:, None]

        k0 = (
            dg(c["J"]) * w4
            + 2.0 * dg(c["J1"]) * w3
            + dg(c["J2"]) * w2
            - gamma * (dg(-c["mu"]) * w1 + dg(c["T"]) * w2)
            - P * (dg(c["lam1"]) * w1 + dg(c["lam"]) * w2)
        )
        k2 = w2
        c0 = alpha * w4
        c1 = 2.0 * math.sqrt(beta) * w1
        mass = dg(c["mu"]) * w0
        # Tip rows at s = 1: moment w''(1) = 0 and the shear condition.
        tip_w1 = np.concatenate([tip[3], [2.0, 3.0]])
        tip_w2 = np.concatenate([tip[2], [2.0, 6.0]])
        tip_w3 = np.concatenate([tip[1], [0.0, 6.0]])
        tip_shear_k = j_tip * tip_w3 - P * lam_tip * tip_w1
        tip_shear_c = alpha * tip_w3
        if alpha > 0.0:
            basis = null_space(tip_w2[None, :])
            zrow = np.zeros((1, n_cheb + 3))
            self.K = (np.vstack([k0, tip_shear_k]) @ basis, np.vstack([k2, zrow]) @ basis)
            self.C = (np.vstack([c0, tip_shear_c]) @ basis, np.vstack([c1, zrow]) @ basis)
            self.M = np.vstack([mass, zrow]) @ basis
            self.n_zero = 1  # one infinite Omega (nu = 0) from the Omega-linear tip row
        else:
            basis = null_space(np.vstack([tip_w2, tip_shear_k]))
            self.K = (k0 @ basis, k2 @ basis)
            self.C = (c0 @ basis, c1 @ basis)
            self.M = mass @ basis
            self.n_zero = 0

    def eig(self, U: float) -> np.ndarray:
        """All finite eigenvalues Omega at flow velocity U, sorted by |Omega| (then by Im)."""
        k = self.K[0] + (U * U) * self.K[1]
        c = self.C[0] + U * self.C[1]
        m = k.shape[0]
        comp = np.zeros((2 * m, 2 * m))
        comp[:m, m:] = np.eye(m)
        comp[m:, :] = -np.linalg.solve(k, np.hstack([self.M, c]))
        nu = np.linalg.eigvals(comp)
        nu = nu[np.argsort(np.abs(nu))[self.n_zero :]]
        lam = 1.0 / nu
        return lam[np.lexsort((lam.imag, np.abs(lam)))]

    def growth(self, U: float) -> tuple[float, complex]:
        """Largest Re - tol max(1, |Omega|) among the lowest modes, and that Omega."""
        lam = self.eig(U)[: 2 * _N_MODES]
        g = lam.real - _STAB_TOL * np.maximum(1.0, np.abs(lam))
        k = int(np.argmax(g))
        return float(g[k]), complex(lam[k])


def eigenvalues(
    U, beta, gamma=18.9, alpha=0.0018, P=0.0, n=None, phi0=0.2, density_ratio=0.1287, n_cheb=40
):
    """Finite eigenvalues Omega of the linearized w-form at flow velocity ``U``.

    Returns a complex array sorted by |Omega| (ties by Im, so a conjugate pair appears with the
    negative imaginary part first). The infinite eigenvalue of the alpha > 0 tip condition is
    removed. Only the lower part of the spectrum is resolved: trust roughly the lowest
    n_cheb / 3 modes and compare against a larger ``n_cheb`` when in doubt.
    """
    problem = _Problem(beta, gamma, alpha, P, n, phi0, density_ratio, n_cheb)
    return problem.eig(float(U))


def critical_flow_velocity(
    beta,
    gamma=18.9,
    alpha=0.0018,
    P=0.0,
    n=None,
    phi0=0.2,
    density_ratio=0.1287,
    n_cheb=40,
    U_max=30.0,
    dU=0.02,
):
    """Lowest U > 0 at which an eigenvalue enters Re(Omega) > 0, and its frequency.

    U is scanned on the grid 0, dU, 2 dU, ... up to ``U_max`` and the first stable-to-unstable
    step is refined by bisection to 1e-8. Only the lowest 8 modes (16 eigenvalues by |Omega|)
    are inspected, and Re(Omega) <= 1e-9 max(1, |Omega|) counts as stable (the modes are neutral
    at U = 0 when alpha = 0). Instability windows narrower than ``dU`` can be missed. Returns
    ``(U_cr, |Im(Omega)|)`` with Omega the eigenvalue of largest growth at the unstable end of
    the final bracket, or ``(nan, nan)`` if the pipe is stable up to ``U_max``.
    """
    problem = _Problem(beta, gamma, alpha, P, n, phi0, density_ratio, n_cheb)
    if problem.growth(0.0)[0] > 0.0:
        raise RuntimeError("the pipe is already unstable at U = 0")
    n_steps = int(math.ceil(U_max / dU - 1e-9))
    u_lo = 0.0
    for k in range(1, n_steps + 1):
        u_hi = min(k * dU, U_max)
        if problem.growth(u_hi)[0] > 0.0:
            break
        u_lo = u_hi
    else:
        return math.nan, math.nan
    while u_hi - u_lo > 1e-8:
        u_mid = 0.5 * (u_lo + u_hi)
        if problem.growth(u_mid)[0] > 0.0:
            u_hi = u_mid
        else:
            u_lo = u_mid
    omega = problem.growth(u_hi)[1]
    return 0.5 * (u_lo + u_hi), abs(omega.imag)
