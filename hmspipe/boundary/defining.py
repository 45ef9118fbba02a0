"""The defining systems of the boundaries on the pencil: the Hopf and fold curves' (Newton
with an arclength condition or at fixed q, the tangent), the Bogdanov-Takens point's, and the
eigenvalues off the curve that its test functions read."""

from __future__ import annotations

import math

import numpy as np

from .base import HOPF_CURVE, CurvePoint
from .pencil import Borders, Pencil, bordered

TOL = 1e-11  # Newton's tolerance on g (relative to the size of Q)


class Defining:
    """The minimally extended system of one curve kind: z = (U, q, omega) for Hopf (two real
    equations), (U, q) for a fold (one)."""

    def __init__(self, pencil: Pencil, kind: str):
        self.p, self.kind = pencil, kind
        self.borders: Borders | None = None

    def _parts(self, z):
        U, q = z[0], z[1]
        om = 1j * z[2] if self.kind == HOPF_CURVE else 0.0
        return U, q, om

    def residual_and_jacobian(self, z, dq: bool = True):
        """F (g's real and imaginary parts, or its real part), its Jacobian in z (dq False:
        its q column may be zero, for Newton at fixed q), and the size of Q (Newton's
        scale). Each derivative g_p = -w^H Q_p v is a combination of the ten bilinear forms
        w^H X v of Pencil.stacked, taken in one product."""
        U, q, om = self._parts(z)
        X = self.p.stacked(q, dq)
        Qm = np.tensordot(np.array([om * om, om * U, om, 1.0, U * U]), X[:5], axes=(0, 0))
        if self.borders is None:
            self.borders = Borders.at(Qm)
        g, v, w = bordered(Qm, self.borders)
        aM, aG, aD, _, aKU, bM, bG, bD, bK0, bKU = (X @ v) @ w.conj()
        cols = [
            -(om * aG + 2.0 * U * aKU),
            -(om * om * bM + om * (U * bG + bD) + bK0 + U * U * bKU),
        ]
        if self.kind == HOPF_CURVE:
            cols.append(-1j * (2.0 * om * aM + U * aG + aD))
            F = np.array([g.real, g.imag])
            J = np.array([[c.real for c in cols], [c.imag for c in cols]])
        else:
            F = np.array([g.real])
            J = np.array([[c.real for c in cols]])
        return F, J, np.linalg.norm(Qm, 1)

    def refresh_borders(self, z) -> None:
        U, q, om = self._parts(z)
        self.borders = Borders.at(self.p.Q(om, U, q))


def null_vector(J: np.ndarray) -> np.ndarray:
    """The unit null vector of a (k x (k + 1)) Jacobian."""
    _, _, vh = np.linalg.svd(J)
    t = vh[-1]
    return t / np.linalg.norm(t)


def newton(dfn: Defining, z0: np.ndarray, t: np.ndarray | None, ref=None, S=None,
            it_max=12):  # fmt: skip
    """Newton on F(z) = 0 with the arclength condition t . (z - ref) / S = 0, or with q
    fixed (t None). Returns z or None."""
    z = z0.astype(float).copy()
    S = np.ones(z.size) if S is None else S
    dq = t is not None
    for _ in range(it_max):
        F, J, scale = dfn.residual_and_jacobian(z, dq)
        if t is None:  # q fixed
            A = np.vstack([J, np.eye(z.size)[1]])
            rhs = np.concatenate([F, [0.0]])
        else:
            A = np.vstack([J, t / S])
            rhs = np.concatenate([F, [t @ ((z - ref) / S)]])
        try:
            dz = np.linalg.solve(A, -rhs)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(dz)):
            return None
        z = z + dz
        if np.linalg.norm(dz / S) <= 1e-12 * (1.0 + np.linalg.norm(z / S)):
            F, _, scale = dfn.residual_and_jacobian(z, dq)
            return z if np.max(np.abs(F)) <= 1e3 * TOL * scale else None
    F, _, scale = dfn.residual_and_jacobian(z, dq)
    return z if np.max(np.abs(F)) <= 1e3 * TOL * scale else None


def tangent(dfn: Defining, z, S, along=None) -> np.ndarray:
    """The unit tangent in the scaled variables z / S, oriented along `along`."""
    _, J, _ = dfn.residual_and_jacobian(z)
    t = null_vector(J * S[None, :])
    return -t if along is not None and t @ along < 0 else t


def other_eigenvalues(pencil: Pencil, kind: str, z) -> np.ndarray:
    """The eigenvalues at z but the critical ones: the pair +-i omega (Hopf) or the one
    nearest 0 (fold)."""
    ev = pencil.eigenvalues(z[0], z[1])
    for target in (1j * z[2], -1j * z[2]) if kind == HOPF_CURVE else (0.0,):
        ev = np.delete(ev, int(np.argmin(np.abs(ev - target))))
    return ev


def others_at(pencil: Pencil, kind: str, z) -> tuple[int, float]:
    """The count of the other eigenvalues with Re > 0, and their largest real part."""
    ev = other_eigenvalues(pencil, kind, z)
    re = ev.real
    return int(np.sum(re > 1e-9 * (1.0 + np.abs(ev)))), float(np.max(re)) if re.size else -math.inf


def other_is_real(pencil: Pencil, kind: str, z) -> bool:
    """Whether the other eigenvalue nearest the imaginary axis at z is real: its imaginary
    part round-off, or the eigenvalue itself near 0 (at a Bogdanov-Takens point on a fold
    curve the second zero makes a Jordan block, whose computed eigenvalues split by about
    sqrt(round-off, or of the distance to the point where it is located) into a pair with
    a small imaginary part)."""
    ev = other_eigenvalues(pencil, kind, z)
    near = ev[int(np.argmin(np.abs(ev.real)))]
    scale = 1.0 + float(np.max(np.abs(ev)))
    return abs(near.imag) <= 1e-6 * (1.0 + abs(near)) or abs(near) <= 1e-4 * math.sqrt(scale)


def growth_slope(pencil: Pencil, kind: str, p: CurvePoint) -> float:
    """dRe(Omega)/dU of the critical eigenvalue at a curve point: -w^H Q_U v / w^H Q_O v with
    v, w the right and left null vectors of Q (eigenvalue perturbation of the pencil)."""
    om = 1j * p.omega if kind == HOPF_CURVE else 0.0
    Qm = pencil.Q(om, p.U, p.q)
    _, v, w = bordered(Qm, Borders.at(Qm))
    M, G, D, _, KU = pencil.matrices(p.q)
    num = w.conj() @ (om * G + 2.0 * p.U * KU) @ v
    den = w.conj() @ (2.0 * om * M + (p.U * G + D)) @ v
    return float((-num / den).real)


def bogdanov_takens(pencil: Pencil, U: float, q: float, it_max: int = 30):
    """(U, q) of the Bogdanov-Takens point near (U, q), or None: the pencil singular at
    Omega = 0 (g = 0, the fold curve) with a double zero, the Jordan chain's condition
    h = w^H Q_Omega(0) v = w^H (U G1 + D) v = 0 (v, w the right and left null vectors of
    the bordered system; h scaled by |v| |w| |U G1 + D|). Newton in (U, q) with central
    differences. The Hopf system cannot locate the point itself: at omega = 0 its Im part
    vanishes identically, so the fold curve is a solution set of it too, and the Hopf
    curve meets it at the Bogdanov-Takens point, a singular point of that system."""
    br = Borders.at(pencil.Q(0.0, U, q))

    def F(z):
        g, v, w = bordered(pencil.Q(0.0, z[0], z[1]), br)
        M, G, D, _, _ = pencil.matrices(z[1])
        A = z[0] * G + D
        h = (w.conj() @ A @ v) / (np.linalg.norm(w) * np.linalg.norm(v) * np.linalg.norm(A))
        return np.array([g.real, h.real])

    z = np.array([U, q], dtype=float)
    steps = 1e-7 * np.maximum(1.0, np.abs(z))
    for _ in range(it_max):
        f0 = F(z)
        J = np.empty((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = steps[j]
            J[:, j] = (F(z + e) - F(z - e)) / (2.0 * steps[j])
        try:
            dz = np.linalg.solve(J, -f0)
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        if np.all(np.abs(dz) <= 1e-12 * np.maximum(1.0, np.abs(z))):
            return float(z[0]), float(z[1])
    return None


def secant(fn, a: float, b: float, fa: float, fb: float, tol=1e-13, it_max=60) -> float:
    """A zero of fn in [a, b] (fa fb < 0) by the Illinois method."""
    side = 0
    for _ in range(it_max):
        c = (a * fb - b * fa) / (fb - fa)
        fc = fn(c)
        if abs(fc) == 0.0 or abs(b - a) <= tol * (1.0 + abs(c)):
            return c
        if fc * fb < 0:
            a, fa = b, fb
            side = 0
        else:
            fa *= 0.5 if side == -1 else 1.0
            side = -1
        b, fb = c, fc
    return b
