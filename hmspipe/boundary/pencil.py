"""The quadratic pencil of Eq. (27) as a function of (Omega, U, q), and its bordering (the
minimally extended systems' scalar g with its null vectors)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..errors import HmspipeError
from ..galerkin import PipeModel
from ..params import Field, Numerics, Pattern, Pipe

Q_STEP = 1e-6  # relative step of the central difference in q, where q enters non-linearly


class Pencil:
    """Q(Omega; U, q) of one pipe, field and pattern, q one named scalar (the others fixed).

    Where each matrix is a combination of 1, q and sqrt(q) (P, gamma, alpha linearly; beta
    through the mass per length beta + (1 - beta) Gamma, the tension and the Coriolis
    matrix 2 sqrt(beta) G1: galerkin.PipeModel.linear), the matrices are fitted once from
    three builds over q_range, the fit checked at a fourth q to 1e-12 (three coefficients:
    a fourth value off the fit shows a dependence outside the basis), and Q and its q
    derivative are exact and cheap; elsewhere (phi0, n) every q rebuilds the matrices and
    the derivative is a central difference of them."""

    BASIS = (lambda q: 1.0, lambda q: q, lambda q: math.sqrt(max(q, 0.0)))
    D_BASIS = (lambda q: 0.0, lambda q: 1.0, lambda q: 0.5 / math.sqrt(max(q, 1e-300)))

    def __init__(self, pipe: Pipe, field_: Field, pattern: Pattern, numerics: Numerics,
                 q: str, q_range=None):  # fmt: skip
        self.pipe, self.field, self.pattern, self.numerics, self.q = (
            pipe, field_, pattern, numerics, q)  # fmt: skip
        self._cache: dict = {}
        self._last: tuple | None = None
        self._stack: tuple | None = None
        self.fit = None
        if q not in ("P", "n") and q_range is not None:
            self.fit = self._fitted(q_range)

    @cached_property
    def base(self):
        """The linear matrices at the pencil's own q (read where q = P, which enters
        linearly: Q's K0 is K + K_gamma + P K_m1)."""
        return PipeModel(self.pipe, self.field, self.pattern, self.numerics).linear

    def _fitted(self, q_range):
        lo, hi = min(q_range), max(q_range)
        if not hi > lo:
            return None
        at = [lo + f * (hi - lo) for f in (0.0, 0.5, 1.0)]
        try:
            built = [self._built(q) for q in at]
            checks = [lo + 0.37 * (hi - lo)]
            wanted = [self._built(q) for q in checks]
        except HmspipeError:
            return None
        V = np.array([[f(q) for f in self.BASIS] for q in at])
        coef = []
        for k in range(5):
            stack = np.stack([b[k] for b in built])
            c = np.tensordot(np.linalg.inv(V), stack, axes=(1, 0))
            for q, want in zip(checks, wanted, strict=True):
                got = np.tensordot(np.array([f(q) for f in self.BASIS]), c, axes=(0, 0))
                if np.max(np.abs(got - want[k])) > 1e-12 * max(1.0, np.max(np.abs(want[k]))):
                    return None
            coef.append(c)
        return coef

    def value(self) -> float:
        """The q of the pipe this pencil was made for."""
        if self.q == "n":
            return float(self.pattern.degree)
        return float(getattr(self.field if self.q == "P" else self.pipe, self.q))

    def objects(self, q: float):
        """The pipe, field and pattern at q."""
        if self.q == "P":
            return self.pipe, replace(self.field, P=q), self.pattern
        if self.q == "n":
            return self.pipe, self.field, Pattern(q)
        return replace(self.pipe, **{self.q: q}), self.field, self.pattern

    def _built(self, q: float):
        pipe, fld, pat = self.objects(q)
        b = PipeModel(pipe, fld, pat, self.numerics).linear
        return (b.Mbar, b.G1, b.D, b.K + b.K_gamma + fld.P * b.K_m1, b.K_U1)

    def matrices(self, q: float):
        """(Mbar, G1, D, K0, K_U1) at q: Q = O^2 Mbar + O (U G1 + D) + K0 + U^2 K_U1."""
        if self.q == "P":
            b = self.base
            return b.Mbar, b.G1, b.D, b.K + b.K_gamma + q * b.K_m1, b.K_U1
        if self.fit is not None:
            if self._last is None or self._last[0] != q:  # Newton asks thrice for one q
                f = [g(q) for g in self.BASIS]
                self._last = (q, tuple(f[0] * c[0] + f[1] * c[1] + f[2] * c[2] for c in self.fit))
            return self._last[1]
        key = float(q)
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = self._built(q)
        return self._cache[key]

    def d_dq(self, q: float):
        """The derivatives of matrices(q) in q."""
        if self.q == "P":
            z = np.zeros_like(self.base.K)
            return z, z, z, self.base.K_m1, z
        if self.fit is not None:
            f = [g(q) for g in self.D_BASIS]
            return tuple(f[1] * c[1] + f[2] * c[2] for c in self.fit)
        h = Q_STEP * max(abs(q), 1.0)
        a, b = self.matrices(q + h), self.matrices(q - h)
        return tuple((x - y) / (2.0 * h) for x, y in zip(a, b, strict=True))

    def stacked(self, q: float, dq: bool = True) -> np.ndarray:
        """matrices(q) and then d_dq(q) as one (10, N, N) array: the defining systems' every
        derivative of g is a combination of the bilinear forms w^H X v of these ten. dq False:
        the derivatives may be zeros (Newton at fixed q never reads them; where they are
        central differences, two builds saved)."""
        if self._stack is None or self._stack[0] != q or (dq and not self._stack[1]):
            if self.fit is not None:
                w = np.array([[g(q) for g in self.BASIS], [g(q) for g in self.D_BASIS]])
                X = np.einsum("ab,kbij->akij", w, self._fit_array).reshape(
                    (10,) + self._fit_array.shape[2:]
                )
            else:
                mats = self.matrices(q)
                der = self.d_dq(q) if dq or self.q == "P" else tuple(np.zeros_like(m) for m in mats)
                X = np.stack(mats + der)
            self._stack = (q, dq or self.fit is not None or self.q == "P", X)
        return self._stack[2]

    @property
    def _fit_array(self) -> np.ndarray:
        if not hasattr(self, "_fit_stack"):
            self._fit_stack = np.stack([np.asarray(c) for c in self.fit])  # (5, 3, N, N)
        return self._fit_stack

    def Q(self, om: complex, U: float, q: float) -> np.ndarray:
        M, G, D, K0, KU = self.matrices(q)
        return om * om * M + om * (U * G + D) + K0 + U * U * KU

    def eigenvalues(self, U: float, q: float) -> np.ndarray:
        """Every Omega of the pencil (its companion linearization)."""
        M, G, D, K0, KU = self.matrices(q)
        n = M.shape[0]
        Minv = np.linalg.inv(M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ (K0 + U * U * KU)
        A[n:, n:] = -Minv @ (U * G + D)
        return np.linalg.eigvals(A)


@dataclass
class Borders:
    """The borders b, c of the extended matrix, from the singular vectors of Q near the curve
    (kept while they keep it well conditioned)."""

    b: np.ndarray
    c: np.ndarray

    @classmethod
    def at(cls, Qm: np.ndarray) -> Borders:
        u, _, vh = np.linalg.svd(Qm)
        return cls(b=u[:, -1].copy(), c=vh[-1].conj().copy())


def bordered(Qm: np.ndarray, br: Borders):
    """g and the right and left vectors v, w of [[Q, b], [c^H, 0]]: g_p = -w^H Q_p v."""
    n = Qm.shape[0]
    B = np.zeros((n + 1, n + 1), dtype=complex)
    B[:n, :n], B[:n, n], B[n, :n] = Qm, br.b, br.c.conj()
    rhs = np.zeros(n + 1, dtype=complex)
    rhs[n] = 1.0
    x = np.linalg.solve(B, rhs)
    y = np.linalg.solve(B.conj().T, rhs)
    return x[n], x[:n], y[:n]
