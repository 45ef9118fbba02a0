"""Trial functions and the quadrature grid along the pipe.

The paper's trial functions (Eq. 19) are the slopes of the cantilever beam modes,
phi_n = W_n' / l_n = sin(l s) + sinh(l s) + v (cos(l s) - cosh(l s)), with
v = (cos l + cosh l) / (sin l + sinh l) and l_n the roots of 1 + cos l cosh l = 0 (Eq. 20
rounds them). phi_n(0) = 0 and phi_n'(1) = 0 for any l, since v is chosen so.

The grid is composite Gauss-Legendre: integrals over [0, 1] are exact for polynomials of
degree 2m - 1 per panel, and cumulative integrals int_0^s f (which every nested integral of
Eq. 17 becomes, see docs/MODEL.md, Sec. 2.4) use the spectral integration matrix of each panel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre

from .scipy_core import brentq

PAPER_ROOTS = (1.8751, 4.6941, 7.8547)


@lru_cache(maxsize=8)
def cantilever_roots(count: int, kind: str = "exact") -> np.ndarray:
    """The first `count` roots of 1 + cos l cosh l = 0 ('exact') or Eq. (20)'s ('paper')."""
    out = np.empty(count)
    for n in range(1, count + 1):
        guess = (2 * n - 1) * np.pi / 2
        if kind == "paper":
            out[n - 1] = PAPER_ROOTS[n - 1] if n <= 3 else guess
            continue
        lo, hi = (1.5, 2.2) if n == 1 else (guess - 0.5, guess + 0.5)
        out[n - 1] = brentq(lambda l: np.cos(l) + 1.0 / np.cosh(l), lo, hi, xtol=1e-15, rtol=1e-15)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class BasisValues:
    """Trial functions on points s: phi (N, Q), dphi = phi', d2phi = phi'', Phi = int_0^s phi."""

    phi: np.ndarray
    dphi: np.ndarray
    d2phi: np.ndarray
    Phi: np.ndarray


class CantileverBasis:
    """The paper's basis, Eq. (19), evaluated without the cancellation of sinh - v cosh.

    Writing sinh(x) - v cosh(x) = ((1 - v) e^x - (1 + v) e^-x) / 2 and carrying
    c = (1 - v) e^l in closed form keeps every term O(1) for large l.
    """

    name = "cantilever"

    def __init__(self, modes: int, roots: str = "exact"):
        self.modes = modes
        self.roots = roots
        self.l = np.array(cantilever_roots(modes, roots))
        l = self.l
        el = np.exp(-l)
        self.v = (np.cos(l) + np.cosh(l)) / (np.sin(l) + np.sinh(l))
        self.c = 2.0 * (np.sin(l) - np.cos(l) - el) / (2.0 * np.sin(l) * el + 1.0 - el * el)

    def __call__(self, s) -> BasisValues:
        s = np.asarray(s, dtype=float)[None, :]
        l, v, c = self.l[:, None], self.v[:, None], self.c[:, None]
        sn, cs = np.sin(l * s), np.cos(l * s)
        ep = 0.5 * c * np.exp(l * (s - 1.0))
        em = 0.5 * (1.0 + v) * np.exp(-l * s)
        phi = sn + v * cs + ep - em
        dphi = l * (cs - v * sn + ep + em)
        d2phi = l * l * (-sn - v * cs + ep - em)
        Phi = (-cs + v * sn + ep + em) / l
        return BasisValues(phi=phi, dphi=dphi, d2phi=d2phi, Phi=Phi)


class LegendreBasis:
    """phi_n = P_n(x) + P_(n-1)(x), x = 2s - 1, n = 1..N (Shen's one-sided basis).

    Each phi_n vanishes at the clamp, the only essential condition; theta_s(1) = 0 is natural
    in the weak form, so unlike the cantilever basis (phi_n''(1) = 0 for every n) nothing
    is imposed at the tip and the series converges spectrally where P lam(1) != 0. The
    functions span the polynomials of degree <= N that vanish at s = 0 and stay well
    conditioned (Legendre polynomials) at high N.
    """

    name = "legendre"

    def __init__(self, modes: int, roots: str = "exact"):
        self.modes = modes
        self.roots = roots  # unused: kept for a uniform interface

    def __call__(self, s) -> BasisValues:
        s = np.asarray(s, dtype=float)
        x = 2.0 * s - 1.0
        N = self.modes
        V = legendre.legvander(x, N + 1).T  # P_0 .. P_{N+1} at x
        # P'_(k+1) = P'_(k-1) + (2k + 1) P_k, and the same one order up
        dP, d2P = np.zeros((N + 1, x.size)), np.zeros((N + 1, x.size))
        if N >= 1:
            dP[1] = 1.0
        for k in range(1, N):
            dP[k + 1] = dP[k - 1] + (2 * k + 1) * V[k]
            d2P[k + 1] = d2P[k - 1] + (2 * k + 1) * dP[k]
        n = np.arange(1, N + 1)
        phi = V[n] + V[n - 1]
        dphi = 2.0 * (dP[n] + dP[n - 1])
        d2phi = 4.0 * (d2P[n] + d2P[n - 1])
        # int_-1^x P_k = (P_{k+1} - P_{k-1}) / (2k + 1), k >= 1; x + 1 for k = 0; ds = dx / 2
        integ = np.empty((N + 1, x.size))
        integ[0] = x + 1.0
        for k in range(1, N + 1):
            integ[k] = (V[k + 1] - V[k - 1]) / (2 * k + 1)
        Phi = 0.5 * (integ[n] + integ[n - 1])
        return BasisValues(phi=phi, dphi=dphi, d2phi=d2phi, Phi=Phi)


def make_basis(name: str, modes: int, roots: str = "exact"):
    if name == "cantilever":
        return CantileverBasis(modes, roots)
    if name == "legendre":
        return LegendreBasis(modes, roots)
    raise ValueError(f"unknown basis {name!r}")


@lru_cache(maxsize=32)
def panel_rule(order: int):
    """Gauss-Legendre nodes, weights on [-1, 1] and the cumulative matrix L[k, j] = int_-1^x_k l_j
    of the Lagrange polynomials l_j (exact for polynomials of degree < order)."""
    x, w = legendre.leggauss(order)
    P = np.array([legendre.legval(x, np.eye(order + 1)[m]) for m in range(order + 1)])
    # int_-1^x P_m = (P_{m+1} - P_{m-1}) / (2m + 1), m >= 1; int_-1^x P_0 = x + 1
    integ = np.empty((order, order))
    integ[0] = x + 1.0
    for m in range(1, order):
        integ[m] = (P[m + 1] - P[m - 1]) / (2 * m + 1)
    coef = (2 * np.arange(order)[:, None] + 1) / 2.0 * P[:order] * w[None, :]  # c_m = coef @ f
    L = integ.T @ coef
    return x, w, L


@dataclass(frozen=True)
class QuadratureGrid:
    """Composite Gauss-Legendre grid on [0, 1]: nodes s, weights w, and per-panel cumulative
    integration (panel length times the reference matrix `cumulative`)."""

    s: np.ndarray
    w: np.ndarray
    edges: np.ndarray
    order: int
    cumulative: np.ndarray

    @classmethod
    def make(cls, points: int, order: int | None = None) -> QuadratureGrid:
        order = min(points, 24) if order is None else order
        panels = max(1, -(-points // order))
        edges = np.linspace(0.0, 1.0, panels + 1)
        x, w, L = panel_rule(order)
        h = np.diff(edges)
        s = (edges[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)).ravel()
        ww = (0.5 * h[:, None] * w[None, :]).ravel()
        return cls(s=s, w=ww, edges=edges, order=order, cumulative=L)

    @property
    def size(self) -> int:
        return self.s.size

    def integrate(self, f) -> np.ndarray:
        """int_0^1 f along the last axis."""
        return np.asarray(f) @ self.w

    def transfer_matrices(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Matrices (V, C) with f(points) ~ V @ f(nodes) and int_0^points f ~ C @ f(nodes):
        the Legendre interpolant of each panel, evaluated and integrated in closed form."""
        points = np.asarray(points, dtype=float)
        m = self.order
        x, w, _ = panel_rule(m)
        coef = (2 * np.arange(m)[:, None] + 1) / 2.0 * legendre.legvander(x, m - 1).T * w[None, :]
        h = np.diff(self.edges)
        V = np.zeros((points.size, self.size))
        C = np.zeros((points.size, self.size))
        whole = np.zeros(self.size)  # int over whole panels
        for p in range(h.size):
            whole[p * m : (p + 1) * m] = 0.5 * h[p] * w
        for i, sp in enumerate(points):
            p = min(int(np.searchsorted(self.edges, sp, side="right")) - 1, h.size - 1)
            xi = 2.0 * (sp - self.edges[p]) / h[p] - 1.0
            cols = slice(p * m, (p + 1) * m)
            V[i, cols] = legendre.legvander(np.array([xi]), m - 1)[0] @ coef
            ints = np.empty(m)
            Pm = legendre.legvander(np.array([xi]), m)[0]
            ints[0] = xi + 1.0
            ints[1:] = (Pm[2:] - Pm[:-2]) / (2 * np.arange(1, m) + 1)
            C[i, cols] = 0.5 * h[p] * (ints @ coef)
            C[i, : p * m] = whole[: p * m]
        return V, C

    def cumulative_integral(self, f) -> np.ndarray:
        """F(s_k) = int_0^{s_k} f along the last axis (spectral within each panel)."""
        f = np.asarray(f, dtype=float)
        m = self.order
        fp = f.reshape(f.shape[:-1] + (-1, m))
        h = np.diff(self.edges)
        local = 0.5 * h[:, None] * np.einsum("kj,...pj->...pk", self.cumulative, fp)
        totals = 0.5 * h * np.einsum("j,...pj->...p", panel_rule(m)[1], fp)
        offsets = np.cumsum(totals, axis=-1) - totals
        return (local + offsets[..., None]).reshape(f.shape)


# from this N the Legendre space is stiff (damped outlier eigenvalues): at N = 6 Radau IIA
# already settles a cycle in fewer steps and no more time than DOPRI5 (which hands over
# to it by itself in half the cases tried), and continues a branch 3x faster
STIFF_LEGENDRE = 6
STIFF_CANTILEVER = 6  # and from this N the cantilever one, for orbits (its high modes)


def stiff_space(numerics) -> bool:
    """The Galerkin space has damped outlier eigenvalues that bind an explicit step (the
    Legendre basis from STIFF_LEGENDRE modes), or high modes that make an explicit monodromy
    cost more than an implicit one (the cantilever basis from STIFF_CANTILEVER modes: its
    N = 8 continuation of P = 40 over U 10 to 12 took 35 s on DOP853 and 6 s on Radau IIA,
    to the same Hopf point and points), or the implicit path was asked for."""
    legendre = numerics.basis == "legendre" and numerics.modes >= STIFF_LEGENDRE
    cantilever = numerics.basis == "cantilever" and numerics.modes >= STIFF_CANTILEVER
    return legendre or cantilever or numerics.integrator == "radau"
