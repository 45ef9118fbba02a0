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


FREE = ("phi0", "P")  # the scalar parameters a design may move besides lam, in this order


@dataclass(frozen=True)
class Space:
    """The variables of a design: x = (c_0, ..., c_m, then the free parameters of FREE that
    it moves, in FREE's order). phi0 moves at fixed dimensionless groups (Eq. 16 scales
    stiffness and mass by the clamp's composition, so it sets only the grading's contrast:
    J = E(phi0 lam) / E(phi0), Gam = rho(phi0 lam) / rho(phi0)); P is the field (Eq. 24)."""

    family: Bernstein
    free: tuple = ()

    def __post_init__(self):
        bad = [f for f in self.free if f not in FREE]
        if bad or len(set(self.free)) != len(self.free):
            raise ValueError(f"free parameters {self.free!r}: each one of {', '.join(FREE)}")
        object.__setattr__(self, "free", tuple(f for f in FREE if f in self.free))

    @property
    def size(self) -> int:
        return self.family.size + len(self.free)

    @property
    def labels(self) -> list[str]:
        return [f"lam coefficient {k}" for k in range(self.family.size)] + list(self.free)

    def coefficients(self, x) -> np.ndarray:
        return np.asarray(x, dtype=float)[: self.family.size]

    def values(self, x) -> dict:
        """The free parameters' values at x."""
        tail = np.asarray(x, dtype=float)[self.family.size :]
        return {name: float(v) for name, v in zip(self.free, tail, strict=True)}

    def at(self, x, pipe, field_) -> tuple:
        """(pipe, field, pattern) at x: the scene's pipe and field with x's free values."""
        from dataclasses import replace

        v = self.values(x)
        if "phi0" in v:
            pipe = replace(pipe, phi0=v["phi0"])
        if "P" in v:
            field_ = replace(field_, P=v["P"])
        return pipe, field_, self.family.pattern(self.coefficients(x))

    def point(self, c, pipe, field_) -> np.ndarray:
        """x of the coefficients c with the free parameters at the scene's values."""
        scene = {"phi0": pipe.phi0, "P": field_.P}
        return np.concatenate([np.asarray(c, dtype=float), [scene[f] for f in self.free]])

    def mean(self, x, phi0_scene: float | None = None) -> float:
        """The magnet material used: mean(lam), times phi0 / phi0_scene where phi0 moves
        (the mean particle fraction relative to the scene's clamp fraction)."""
        v = self.family.mean(self.coefficients(x))
        if "phi0" in self.free and phi0_scene:
            v *= self.values(x)["phi0"] / phi0_scene
        return v

    def mean_gradient(self, x, phi0_scene: float | None = None) -> np.ndarray:
        """d mean / dx: 1 / (m + 1) for each coefficient (times phi0 / phi0_scene where phi0
        moves, and mean(lam) / phi0_scene for phi0 itself), 0 for P."""
        m = self.family.size
        g = np.concatenate([np.full(m, 1.0 / m), np.zeros(len(self.free))])
        if "phi0" in self.free and phi0_scene:
            k = m + self.free.index("phi0")
            g[:m] *= self.values(x)["phi0"] / phi0_scene
            g[k] = self.family.mean(self.coefficients(x)) / phi0_scene
        return g


def as_space(family) -> Space:
    """A Space of a Bernstein family (no free parameters) or the Space itself."""
    return family if isinstance(family, Space) else Space(family)
