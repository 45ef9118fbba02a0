"""Equilibria f(y; U) = 0: the problem, the equilibrium, and `equilibrium`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import EQUILIBRIUM, OrbitOptions, default_options
from .continuer import newton
from .spectra import eigen
from .system import System


class Equilibria:
    """The equilibrium equations f(y; U) = 0."""

    kind = EQUILIBRIUM

    def __init__(self, system: System, opts: OrbitOptions):
        self.sys, self.opts = system, opts
        self.n = self.dim = system.n

    def residual(self, x, U):
        return self.sys.f(x, U)

    def linearize(self, x, U):
        J = self.sys.jacobian(x, U, self.opts.fd_step)
        DF = np.empty((self.n, self.n + 1))
        DF[:, :-1] = J
        DF[:, -1] = self.sys.f_U(x, U, self.opts.param_step)
        return self.sys.f(x, U), DF, {"jacobian": J}

    def error(self, R, x):
        return float(np.max(np.abs(R)) / (1.0 + np.max(np.abs(x))))

    def weights(self):
        return self.sys.weights.copy()


@dataclass
class Equilibrium:
    """An equilibrium: state, eigenvalues of J (by decreasing real part) and stability."""

    U: float
    y: np.ndarray
    eigenvalues: np.ndarray
    stable: bool
    figures: dict
    residual: float
    iterations: int


def equilibrium(
    system: System, U: float, y=None, *, options: OrbitOptions | None = None, figures=True
) -> Equilibrium:
    """The equilibrium near y (default 0) at parameter U, by Newton; raises OrbitError."""
    opts = options or default_options(system)
    problem = Equilibria(system, opts)
    x = np.zeros(system.n) if y is None else np.asarray(y, dtype=float).copy()
    x, R, DF, info, it = newton(problem, x, U)
    lam = eigen(info["jacobian"])
    return Equilibrium(
        float(U), x, lam, bool(np.all(lam.real < 0)),
        system.equilibrium_figures(x, U) if figures else {}, problem.error(R, x), sum(it),
    )  # fmt: skip
