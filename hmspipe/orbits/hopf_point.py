"""The Hopf point of a branch of equilibria and its criticality (the first Lyapunov
coefficient, Kuznetsov's formula)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .base import (
    DEGENERATE,
    EPS,
    SUBCRITICAL,
    SUPERCRITICAL,
    OrbitError,
    OrbitOptions,
    default_options,
)
from .equilibria import equilibrium
from .spectra import eigen
from .system import System


@dataclass
class Hopf:
    """A Hopf point: U, the frequency omega of the critical pair, its crossing slope
    dRe(lambda)/dU, the first Lyapunov coefficient l1 (Kuznetsov's normalization <q, q> = 1,
    <p, q> = 1; l1 < 0 supercritical) with the change between two difference steps, the
    equilibrium and the eigenvector q, its phase turned so that c . q is real and positive
    (then y_e + eps Re(q e^{i omega t}) starts at a maximum of c . y)."""

    U: float
    frequency: float
    slope: float
    l1: float
    l1_error: float
    criticality: str
    y: np.ndarray
    q: np.ndarray
    p: np.ndarray
    eigenvalues: np.ndarray
    section: np.ndarray = field(default=None, repr=False)

    def to_dict(self) -> dict:
        return {
            "U": self.U, "frequency": self.frequency, "criticality": self.criticality,
            "l1": self.l1, "l1_error": self.l1_error, "slope": self.slope,
            "period": 2.0 * math.pi / self.frequency,
        }  # fmt: skip

    def radius(self, U: float) -> float:
        """Normal-form radius |z| of the cycle at U: |z|^2 = -slope (U - U_H) / (omega l1)."""
        r2 = -self.slope * (U - self.U) / (self.frequency * self.l1)
        return math.sqrt(r2) if r2 > 0 else math.nan

    def guess(self, U: float | None = None, amplitude: float | None = None):
        """(y0, T, U) of the cycle near the Hopf point: y0 = y_e + 2 |z| Re(q), T = 2 pi /
        omega, either at the given U (|z| from the normal form) or for the given amplitude
        of c . y (and U from the normal form)."""
        c_q = float(np.real(self.section @ self.q))
        if amplitude is not None:
            r = amplitude / (2.0 * c_q)
            U = self.U - r * r * self.frequency * self.l1 / self.slope
        else:
            r = self.radius(U)
            if not math.isfinite(r):
                raise OrbitError(f"no cycle at U = {U} on this side of the {self.criticality} "
                                 f"Hopf point at U = {self.U}")  # fmt: skip
        return self.y + 2.0 * r * self.q.real, 2.0 * math.pi / self.frequency, float(U)


class Forms:
    """The multilinear forms B(x, y), C(x, y, z) of f at y_e by fourth-order central
    differences along unit directions (polarization for mixed arguments, complex arguments
    by linearity): h2 ~ eps^(1/6) and h3 ~ eps^(1/7) balance truncation and round-off."""

    def __init__(self, system: System, y_e, U, scale: float = 1.0):
        self.sys, self.y, self.U = system, np.asarray(y_e, float), U
        s = 1.0 + float(np.max(np.abs(self.y)))
        self.h2 = scale * EPS ** (1.0 / 6.0) * s
        self.h3 = scale * EPS ** (1.0 / 7.0) * s
        self.f0 = system.f(self.y, U)

    def _f(self, v):
        return self.sys.f(self.y + v, self.U)

    def d2(self, v):
        s = np.linalg.norm(v)
        if s == 0.0:
            return np.zeros_like(self.y)
        u, h = v / s, self.h2
        f = self._f
        val = -f(2 * h * u) + 16 * f(h * u) - 30 * self.f0 + 16 * f(-h * u) - f(-2 * h * u)
        return val / (12 * h * h) * s * s

    def d3(self, v):
        s = np.linalg.norm(v)
        if s == 0.0:
            return np.zeros_like(self.y)
        u, h = v / s, self.h3
        f = self._f
        val = (-f(3 * h * u) + 8 * f(2 * h * u) - 13 * f(h * u) + 13 * f(-h * u)
               - 8 * f(-2 * h * u) + f(-3 * h * u))  # fmt: skip
        return val / (8 * h**3) * s**3

    def B_real(self, u, v):
        return 0.25 * (self.d2(u + v) - self.d2(u - v))

    def B(self, x, y):
        xr, xi, yr, yi = x.real, x.imag, y.real, y.imag
        re = self.B_real(xr, yr) - (self.B_real(xi, yi) if np.any(xi) and np.any(yi) else 0.0)
        im = (self.B_real(xr, yi) if np.any(yi) else 0.0) + (
            self.B_real(xi, yr) if np.any(xi) else 0.0
        )
        return re + 1j * im

    def C_qqqbar(self, q):
        """C(q, q, conj q) = C(a,a,a) + C(a,b,b) + i (C(a,a,b) + C(b,b,b)), q = a + i b."""
        a, b = q.real, q.imag
        Da, Db, Dp, Dm = self.d3(a), self.d3(b), self.d3(a + b), self.d3(a - b)
        Caab = (Dp - Dm - 2 * Db) / 6.0
        Cabb = (Dp + Dm - 2 * Da) / 6.0
        return Da + Cabb + 1j * (Caab + Db)


def first_lyapunov(system: System, y_e, U, A, omega, q, p, scale: float = 1.0) -> float:
    """Kuznetsov's l1 = Re[<p, C(q,q,qb)> - 2 <p, B(q, A^-1 B(q,qb))>
    + <p, B(qb, (2 i omega - A)^-1 B(q,q))>] / (2 omega), with A q = i omega q,
    A^T p = -i omega p, <p, q> = p^H q = 1 (Elements of Applied Bifurcation Theory, (3.20))."""
    F = Forms(system, y_e, U, scale)
    n = A.shape[0]
    qb = q.conj()
    h11 = np.linalg.solve(A, F.B(q, qb).real)
    h20 = np.linalg.solve(2j * omega * np.eye(n) - A, F.B(q, q))
    val = np.vdot(p, F.C_qqqbar(q)) - 2 * np.vdot(p, F.B(q, h11)) + np.vdot(p, F.B(qb, h20))
    return float(val.real / (2.0 * omega))


ROUND_OFF = 1e-14  # of an eigenvalue, relative to |J|: where a large N's stiff Jacobian
# leaves Re(lambda) no better, the secant in U jitters below xtol's reach


def critical_pair(J, near=None):
    lam = np.linalg.eigvals(J)
    cplx = lam[lam.imag > 1e-8 * (1.0 + np.abs(lam))]
    if cplx.size == 0:
        return None
    if near is None:
        return cplx[np.argmin(np.abs(cplx.real))]
    return cplx[np.argmin(np.abs(cplx - near))]


def hopf(
    system: System,
    U: float | None = None,
    y=None,
    *,
    options: OrbitOptions | None = None,
    xtol: float = 1e-13,
) -> Hopf:
    """The Hopf point near U on the branch of equilibria through y (default 0): the critical
    pair's real part is driven to zero by the secant method in U (from the linear U_cr where
    the system knows it), then the first Lyapunov coefficient at two difference steps.
    Raises OrbitError where no complex pair or no crossing is found."""
    opts = options or default_options(system)
    if U is None:
        if system.linear_hopf is None:
            raise OrbitError("hopf() needs a starting U for this system")
        guess = system.linear_hopf()
        if guess is None:
            raise OrbitError("no flutter found by the linear analysis")
        U = guess[0]
    y_e = np.zeros(system.n) if y is None else np.asarray(y, dtype=float)
    state = {"y": y_e, "lam": None}

    def growth(u):
        eq = equilibrium(system, u, state["y"], options=opts, figures=False)
        J = system.jacobian4(eq.y, u)
        lam = critical_pair(J, state["lam"])
        if lam is None:
            raise OrbitError(f"no complex pair of eigenvalues at U = {u}")
        state["y"], state["lam"], state["size"] = eq.y, lam, float(np.linalg.norm(J, 1))
        return float(lam.real)

    u0, g0 = float(U), growth(float(U))
    u1 = u0 + 1e-4 * (1.0 + abs(u0))
    g1 = growth(u1)
    for _ in range(60):
        if g1 == g0:
            break
        u2 = u1 - g1 * (u1 - u0) / (g1 - g0)
        u0, g0 = u1, g1
        u1, g1 = u2, growth(u2)
        if abs(u1 - u0) <= xtol * (1.0 + abs(u1)) or abs(g1) <= ROUND_OFF * state["size"]:
            break  # U to xtol, or Re(lambda) zero to the eigenvalues' round-off
    else:
        raise OrbitError("the Hopf point's secant iteration did not converge")
    Uc = u1
    y_e = state["y"]
    d = 1e-5 * (1.0 + abs(Uc))
    slope = (growth(Uc + d) - growth(Uc - d)) / (2.0 * d)
    growth(Uc)  # leave state at U_c
    A = system.jacobian4(y_e, Uc)
    lam, V = np.linalg.eig(A)
    k = int(np.argmin(np.abs(lam - state["lam"])))
    omega = float(lam[k].imag)
    q = V[:, k] / np.linalg.norm(V[:, k])
    lamT, W = np.linalg.eig(A.T)
    j = int(np.argmin(np.abs(lamT - lam[k].conj())))
    p = W[:, j]
    p = p / np.conj(np.vdot(p, q))
    cq = system.section @ q
    if abs(cq) > 0:
        rot = np.conj(cq) / abs(cq)
        q, p = q * rot, p * rot
    l1 = first_lyapunov(system, y_e, Uc, A, omega, q, p)
    l1b = first_lyapunov(system, y_e, Uc, A, omega, q, p, scale=2.0)
    err = abs(l1 - l1b)
    crit = DEGENERATE if abs(l1) <= 10 * err else (SUBCRITICAL if l1 > 0 else SUPERCRITICAL)
    return Hopf(Uc, omega, slope, l1, err, crit, y_e.copy(), q, p, eigen(A), system.section)
