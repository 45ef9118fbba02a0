"""Galerkin discretization of Eq. (17): constant matrices and the linear operator.

The forms are those of docs/MODEL.md (Secs. 3-4), derived from the PDE (17) itself rather than
copied from the paper's Eqs. (21), (22), (25), which carry sign and index typos (listed in
docs/MODEL.md, Sec. 5). Stiffness and damping are in the weak form int J phi_i' phi_j' and
alpha int phi_i' phi_j' (theta_s(1) = 0 is natural).
This module knows nothing of time integration.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .basis import QuadratureGrid, make_basis
from .params import Field, Material, Numerics, Pattern, Pipe, material

PANEL_ORDER = 16
# grids up to this size are one Gauss-Legendre panel (spectral in s, and for the analytic
# integrands of the kernel more accurate per point than composite panels)
SINGLE_PANEL_MAX = 64
# up to this many grid points the kernel integrates with one dense (Q, Q) product
FULL_CUMULATIVE_MAX = 128


def default_quadrature(modes: int, basis: str = "cantilever") -> int:
    """Grid points along s for N modes of `basis`, to a multiple of 4 on one panel: 3N + 12
    for the cantilever functions, 3N / 2 + 16 for Legendre's; above SINGLE_PANEL_MAX, whole
    16-point panels with at least 4N + 16 points.

    The cantilever functions oscillate like sin(l_N s), l_N ~ (N - 1/2) pi: at 3N + 12 M(p)
    and f(p) reach round-off (1e-13 relative) for post-flutter shapes up to 120 deg of tip
    rotation and N <= 16. The Legendre polynomials of degree < N are resolved by about
    half as many Gauss points (the integrands are polynomials times cos and sin of theta):
    at 3N / 2 + 16 smooth shapes reach round-off and rough ones (240 deg of tip rotation,
    coefficients decaying like 0.9^k) 2e-11, up to N = 32, where the cantilever rule's
    panels from N = 18 on stop at 1e-9; each point less is a cheaper kernel (the
    cumulative integrals cost Q^2), and a converged run climbs N on this basis
    (tests/test_dynamics.py checks both rules against a grid 8 times finer;
    scripts/quadrature_accuracy.py prints the table).
    """
    if basis == "legendre":
        single = 4 * -(-(3 * modes // 2 + 16) // 4)
        if single <= SINGLE_PANEL_MAX:
            return single
    single = 4 * -(-(3 * modes + 12) // 4)
    if single <= SINGLE_PANEL_MAX:
        return single
    return PANEL_ORDER * -(-(4 * modes + 16) // PANEL_ORDER)


def panel_order(points: int) -> int:
    """Gauss points per panel for a grid of `points` nodes."""
    return points if points <= SINGLE_PANEL_MAX else PANEL_ORDER


@dataclass(frozen=True)
class LinearMatrices:
    """Matrices of Eq. (24) with the U and P dependence factored out:

    Mbar p'' + (U G1 + D) p' + (K + K_gamma + U^2 K_U1 + P K_m1) p = 0.
    """

    Mbar: np.ndarray
    G1: np.ndarray
    D: np.ndarray
    K: np.ndarray
    K_gamma: np.ndarray
    K_U1: np.ndarray
    K_m1: np.ndarray

    def stiffness(self, U: float, P: float) -> np.ndarray:
        return self.K + self.K_gamma + U * U * self.K_U1 + P * self.K_m1

    def damping(self, U: float) -> np.ndarray:
        return U * self.G1 + self.D


class _NumpyForms:
    """The nonlinear problem of a PipeModel in numpy (theta, M(p), f(p), the energy): the
    reference that the numba kernel, fed by PipeModel.rhs_args, is checked against."""

    def theta(self, p) -> np.ndarray:
        """theta(s_k) on the grid for coefficients p (..., N)."""
        return np.asarray(p) @ self.values.phi

    def mass_matrix(self, p) -> np.ndarray:
        """M(p) = int mu (C_i C_j + S_i S_j) (docs/MODEL.md, Sec. 3.4), in numpy: a check on
        the kernel."""
        th = self.theta(p)
        C = self.grid.cumulative_integral(self.values.phi * np.cos(th))
        S = self.grid.cumulative_integral(self.values.phi * np.sin(th))
        wmu = self.grid.w * self.mat.mu
        return (C * wmu) @ C.T + (S * wmu) @ S.T

    def force(self, p, U: float) -> np.ndarray:
        """f(p) = int phi_i [gamma T sin th + U^2 sin(th(1) - th) + P lam sin(th - angle)]."""
        th = self.theta(p)
        th1 = float(np.asarray(p) @ self.tip.phi[:, 0])
        dens = (
            self.pipe.gamma * self.mat.T * np.sin(th)
            + U * U * np.sin(th1 - th)
            + self.field.P * self.mat.lam * np.sin(th - self.field.angle)
        )
        return (self.values.phi * self.grid.w) @ dens

    def energy(self, y) -> float:
        """E = 1/2 p'M p' + 1/2 p K p + gamma int T (1 - cos th) + P int lam (1 - cos(th - a)),
        a the field's inclination: conserved for U = 0 and alpha = 0 (docs/MODEL.md, Sec. 6.3;
        the torque P lam sin(th - a) is the gradient of the last term)."""
        n = self.modes
        p, pd = np.asarray(y[:n]), np.asarray(y[n:])
        th = self.theta(p)
        pot = self.grid.integrate(
            self.pipe.gamma * self.mat.T * (1.0 - np.cos(th))
            + self.field.P * self.mat.lam * (1.0 - np.cos(th - self.field.angle))
        )
        return float(0.5 * pd @ self.mass_matrix(p) @ pd + 0.5 * p @ self.linear.K @ p + pot)


class PipeModel(_NumpyForms):
    """A discretized pipe: basis and material sampled on a quadrature grid (its numpy forms of
    the nonlinear problem in _NumpyForms)."""

    def __init__(self, pipe: Pipe, field: Field, pattern: Pattern, numerics: Numerics):
        self.pipe, self.field, self.pattern, self.numerics = pipe, field, pattern, numerics
        self.basis = make_basis(numerics.basis, numerics.modes, numerics.roots)
        q = numerics.quadrature or default_quadrature(numerics.modes, numerics.basis)
        self.grid = QuadratureGrid.make(q, panel_order(q))
        self.values = self.basis(self.grid.s)
        self.tip = self.basis(np.array([1.0]))
        self.mat: Material = material(pipe, pattern, self.grid.s)

    @property
    def modes(self) -> int:
        return self.numerics.modes

    @cached_property
    def linear(self) -> LinearMatrices:
        """Eqs. (24)-(25), corrected (docs/MODEL.md, Sec. 4.1)."""
        return self.linear_of(self.mat)

    def linear_of(self, m: Material, material_only: bool = False) -> LinearMatrices:
        """The matrices of Eq. (24) for the material laws m sampled on this grid: Mbar, K,
        K_gamma and K_m1 are linear in m's mu, J, T and lam, so that m's derivative in a
        parameter of the pattern gives theirs (material_only: the parts that do not depend
        on the material, G1, D and K_U1, are then zero)."""
        v, w = self.values, self.grid.w
        phi, dphi, Phi = v.phi, v.dphi, v.Phi

        def gram(a, b, weight):
            return (a * (w * weight)) @ b.T

        one = np.ones_like(w)
        beta = self.pipe.beta
        zero = np.zeros((self.modes, self.modes))
        return LinearMatrices(
            Mbar=gram(Phi, Phi, m.mu),
            G1=zero if material_only else 2.0 * np.sqrt(beta) * gram(Phi, phi, one),
            D=zero if material_only else self.pipe.alpha * gram(dphi, dphi, one),
            K=gram(dphi, dphi, m.J),
            K_gamma=self.pipe.gamma * gram(phi, phi, m.T),
            K_U1=zero
            if material_only
            else np.outer(phi @ w, self.tip.phi[:, 0]) - gram(phi, phi, one),
            K_m1=gram(phi, phi, m.lam),
        )

    # --- the nonlinear problem (Eq. 21 in the form of docs/MODEL.md, Sec. 3.4) ---------

    def rhs_args(self, U: float, material: Material | None = None, P: float | None = None
                 ) -> tuple:  # fmt: skip
        """The argument tuple of rhs.pipe_rhs for flow velocity U (fresh scratch arrays), for
        this model's material laws or for `material` sampled on the same grid, and its field
        or the field P (the arguments are linear in mu, T, lam, J and P: hmspipe.design moves
        them along a derivative)."""
        n, g, v = self.modes, self.grid, self.values
        m = self.mat if material is None else material
        P = self.field.P if P is None else float(P)
        ang = self.field.angle
        A = self.pipe.gamma * m.T + P * m.lam * np.cos(ang)
        B = -P * m.lam * np.sin(ang)
        lin = self.linear if material is None else self.linear_of(material)
        from .basis import panel_rule

        wref = panel_rule(g.order)[1]
        scal = np.array([U * U, 2.0 * U * np.sqrt(self.pipe.beta)])
        full = g.size <= FULL_CUMULATIVE_MAX
        return (
            np.ascontiguousarray(v.phi),
            g.w.copy(),
            g.w * m.mu,
            np.ascontiguousarray(v.phi * g.w),
            self._cumulative_matrix_T if full else np.zeros((0, 0)),
            np.ascontiguousarray(g.cumulative.T),
            np.ascontiguousarray(wref),
            0.5 * np.diff(g.edges),
            np.ascontiguousarray(A),
            np.ascontiguousarray(B),
            self.tip.phi[:, 0].copy(),
            np.ascontiguousarray(lin.K),
            np.ascontiguousarray(lin.D),
            scal,
            np.zeros((8, max(g.size, g.order))),
            np.zeros((2 * n + 2, g.size)),
            np.zeros((2 * n + 2, g.size)),
            np.zeros((2 * n + 4, g.size)),
            np.zeros((2 * n + 2, 2 * n + 4)),
            np.zeros((n, n + 3)),
        )

    @cached_property
    def _cumulative_matrix_T(self) -> np.ndarray:
        """(Q, Q) matrix T with (F T)[:, k] = int_0^{s_k} F: the grid's cumulative integration
        as one matrix product (the kernel's choice for grids up to FULL_CUMULATIVE_MAX)."""
        return np.ascontiguousarray(self.grid.cumulative_integral(np.eye(self.grid.size)))
