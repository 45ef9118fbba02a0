"""The stability of what a branch holds: the Floquet multipliers of a cycle, the eigenvalues
of an equilibrium."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Floquet:
    """Floquet multipliers of a periodic orbit.

    multipliers: the n eigenvalues of the monodromy matrix, by decreasing modulus.
    trivial: the one closest to 1; trivial_error = |trivial - 1| (the accuracy check).
    nontrivial: the n - 1 multipliers of the Poincare map, by decreasing modulus.
    stable: every non-trivial |mu| < 1.
    """

    multipliers: np.ndarray
    trivial: complex
    trivial_error: float
    nontrivial: np.ndarray
    stable: bool
    vectors: np.ndarray | None = None  # eigenvectors of M, columns in the order of multipliers

    @property
    def max_modulus(self) -> float:
        return float(np.max(np.abs(self.nontrivial))) if self.nontrivial.size else 0.0


def by_modulus(z: np.ndarray) -> np.ndarray:
    return np.lexsort((-z.imag, -np.abs(z)))


def floquet(monodromy, f0=None) -> Floquet:
    """Floquet multipliers of the monodromy matrix M; with f0 = f(y0) (the flow direction at
    the orbit's start), the non-trivial ones come from the Poincare map
    (I - f0 f0^T / |f0|^2) M on f0's orthogonal complement (exact in the presence of a
    second multiplier near 1); without it, they are eig(M) less the one closest to 1."""
    M = np.asarray(monodromy, dtype=float)
    n = M.shape[0]
    mu, V = np.linalg.eig(M)
    order = by_modulus(mu)
    mu, V = mu[order], V[:, order]
    k = int(np.argmin(np.abs(mu - 1.0)))
    trivial = complex(mu[k])
    if f0 is not None and np.linalg.norm(f0) > 0.0:
        f0 = np.asarray(f0, dtype=float)
        u = f0 / np.linalg.norm(f0)
        Q = np.linalg.svd(np.eye(n) - np.outer(u, u))[0][:, : n - 1]
        P = M - np.outer(u, u @ M)
        nontriv = np.linalg.eigvals(Q.T @ P @ Q)
    else:
        nontriv = np.delete(mu, k)
    nontriv = nontriv[by_modulus(nontriv)]
    stable = bool(np.all(np.abs(nontriv) < 1.0))
    return Floquet(mu, trivial, float(abs(trivial - 1.0)), nontriv, stable, V)


def eigen(J):
    """The eigenvalues of J, by decreasing real part."""
    lam = np.linalg.eigvals(J)
    return lam[np.lexsort((-lam.imag, -lam.real))]
