"""The family of magnetization patterns a design moves in: Bernstein polynomials of degree m,
lam(s) = sum_k c_k b_k(s), b_k = C(m, k) s^k (1 - s)^(m - k). With 0 <= c_k <= 1 every lam
lies in [0, 1] (the b_k are a partition of unity), and mean(lam) = sum_k c_k / (m + 1)
(each b_k integrates to 1 / (m + 1)), so that the magnet material used is linear in c."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import Pattern


@dataclass(frozen=True)
class Bernstein:
    """lam(s) = sum_k c_k b_k(s) of degree m = len(c) - 1."""

    degree: int

    @property
    def size(self) -> int:
        return self.degree + 1

    def basis(self, s) -> np.ndarray:
        """b_k(s), shape (m + 1, len(s))."""
        s = np.asarray(s, dtype=float)
        m = self.degree
        k = np.arange(m + 1)[:, None]
        return np.array([math.comb(m, j) for j in range(m + 1)])[:, None] * s**k * \
            (1.0 - s) ** (m - k)  # fmt: skip

    def tail_integral(self, s) -> np.ndarray:
        """int_s^1 b_k, shape (m + 1, len(s)): 1 / (m + 1) less int_0^s b_k, which is
        (1 / (m + 1)) sum_{j > k} b_{j, m+1}(s)."""
        up = Bernstein(self.degree + 1).basis(s)
        csum = np.cumsum(up[::-1], axis=0)[::-1]  # sum over j >= i
        return (1.0 - csum[1:]) / (self.degree + 1)

    def expression(self, c) -> str:
        """lam as an expression hmspipe.pattern parses (its bernstein(), exact to the digit)."""
        if len(c) != self.size:
            raise ValueError(f"{len(c)} coefficients for a family of {self.size}")
        return "bernstein(" + ", ".join(repr(float(ck)) for ck in c) + ")"

    def pattern(self, c) -> Pattern:
        return Pattern(lam=self.expression(c))

    def coefficients_of(self, fn, n_fit: int = 200) -> np.ndarray:
        """The least-squares Bernstein coefficients of a function of s (clipped to [0, 1]):
        exact for a polynomial of degree <= m."""
        s = np.linspace(0.0, 1.0, n_fit)
        B = self.basis(s).T
        c, *_ = np.linalg.lstsq(B, fn(s), rcond=None)
        return np.clip(c, 0.0, 1.0)

    def mean(self, c) -> float:
        """mean(lam) = int_0^1 lam ds."""
        return float(np.sum(c)) / self.size
