"""Validated parameter objects and the material laws of the graded pipe.

Every quantity is dimensionless as in Eq. (16) of the paper. The material grading follows
Eqs. (1)-(3): the particle volume fraction phi(s) = phi0 lam(s) sets the Young's modulus
E = E0 exp(2.5 phi / (1 - 1.35 phi)) and the density rho = rho_m (1 - phi) + rho_e phi, so that

    J(s)   = E(phi(s)) / E(phi0)              stiffness ratio (the paper's script-J)
    Gam(s) = rho(phi(s)) / rho(phi0)          pipe mass ratio (Gamma)
    mu(s)  = beta + (1 - beta) Gam(s)         line mass of pipe and fluid
    T(s)   = int_s^1 mu                       weight carried below s (gravity tension / gamma)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import ParameterError

PHI_MAX = 0.4


def _finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a real number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite real number")
    return v


@dataclass(frozen=True)
class Pipe:
    """The pipe and its fluid: mass ratio, gravity, damping and the particle loading.

    beta:  fluid mass ratio M / (M + m(phi0)), 0 < beta < 1 (Eq. 16)
    gamma: gravity parameter (M + m) g L^3 / (E I), >= 0, hanging pipe (tension)
    alpha: Kelvin-Voigt damping, >= 0
    phi0:  particle volume fraction at the clamp, 0 < phi0 <= 0.4
    density_ratio: rho_m / rho_e of polymer and particles (PDMS / NdFeB: 0.1287)
    """

    beta: float = 0.142
    gamma: float = 18.9
    alpha: float = 0.0018
    phi0: float = 0.2
    density_ratio: float = 0.1287

    def __post_init__(self):
        for name in ("beta", "gamma", "alpha", "phi0", "density_ratio"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if not 0.0 < self.beta < 1.0:
            raise ParameterError("beta", self.beta, "0 < beta < 1")
        if self.gamma < 0.0:
            raise ParameterError("gamma", self.gamma, "gamma >= 0 (hanging pipe)")
        if self.alpha < 0.0:
            raise ParameterError("alpha", self.alpha, "alpha >= 0")
        if not 0.0 < self.phi0 <= PHI_MAX:
            raise ParameterError("phi0", self.phi0, "0 < phi0 <= 0.4")
        if not self.density_ratio > 0.0:
            raise ParameterError("density_ratio", self.density_ratio, "density_ratio > 0")


@dataclass(frozen=True)
class Field:
    """The applied uniform magnetic field.

    P: magnetic parameter A L^2 |B_r| |B_a| / (E I mu_0) (Eq. 16). Negative P is a field
       antiparallel to the magnetization.
    angle: inclination of the field from the X-axis in radians (Sec. 4); the magnetic
       moment term becomes P lam sin(theta - angle). Zero for the paper's Secs. 5.
    """

    P: float = 0.0
    angle: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "P", _finite("P", self.P))
        object.__setattr__(self, "angle", _finite("angle", self.angle))
        if abs(self.angle) > math.pi:
            raise ParameterError("angle", self.angle, "-pi <= angle <= pi (radians)")


@dataclass(frozen=True)
class Pattern:
    """The magnetic polarity pattern lam(s) (Eq. 3): uniform (n = None) or lam = 1 - s^n.

    Uniform magnetization is the limit n -> inf of 1 - s^n; n = inf is accepted as uniform.
    """

    n: float | None = None

    def __post_init__(self):
        if self.n is None:
            return
        try:
            n = float(self.n)
        except (TypeError, ValueError):
            raise ParameterError("n", self.n, "n > 0, or 'uniform'") from None
        if n == math.inf:
            object.__setattr__(self, "n", None)
            return
        if not (math.isfinite(n) and n > 0.0):
            raise ParameterError("n", self.n, "n > 0, or 'uniform'")
        object.__setattr__(self, "n", n)

    @property
    def uniform(self) -> bool:
        return self.n is None

    @property
    def label(self) -> str:
        return "uniform" if self.n is None else f"1 - s^{self.n:g}"

    def lam(self, s):
        s = np.asarray(s, dtype=float)
        if self.n is None:
            return np.ones_like(s)
        return 1.0 - s**self.n

    def lam_integral_from(self, s):
        """int_s^1 lam, in closed form."""
        s = np.asarray(s, dtype=float)
        if self.n is None:
            return 1.0 - s
        n = self.n
        return (1.0 - s) - (1.0 - s ** (n + 1.0)) / (n + 1.0)

    def lam_tip(self) -> float:
        return 1.0 if self.n is None else 0.0

    def check_against(self, pipe: Pipe) -> None:
        """phi = phi0 lam must stay in [0, 0.4] (Sec. 2): lam in [0, 1] here, so phi0 <= 0.4."""
        lam_max = 1.0
        if pipe.phi0 * lam_max > PHI_MAX:
            raise ParameterError("phi0", pipe.phi0, "phi0 * max(lam) <= 0.4")


BASES = ("cantilever", "legendre")
ROOTS = ("exact", "paper")
INTEGRATORS = ("auto", "dopri5", "dop853", "radau")


@dataclass(frozen=True)
class Numerics:
    """Discretization and time-integration settings.

    modes: number N of Galerkin terms (Eq. 18).
    quadrature: points of the quadrature grid along s (None: chosen from N).
    roots: 'exact' roots of 1 + cos l cosh l = 0, or 'paper' for the rounded ones of Eq. (20).
    basis: trial functions; 'cantilever' is the paper's Eq. (19); 'legendre' imposes only
        theta(0) = 0 and converges spectrally for every scene (see basis.LegendreBasis).
    """

    modes: int = 4
    quadrature: int | None = None
    roots: str = "exact"
    basis: str = "cantilever"
    rtol: float = 1e-8
    atol: float = 1e-10
    t_max: float = 2000.0
    integrator: str = "auto"

    def __post_init__(self):
        if isinstance(self.modes, bool) or not isinstance(self.modes, int | np.integer):
            if not (isinstance(self.modes, float) and float(self.modes).is_integer()):
                raise ParameterError("modes", self.modes, "an integer 1 <= modes <= 40")
        object.__setattr__(self, "modes", int(self.modes))
        if not 1 <= self.modes <= 40:
            raise ParameterError("modes", self.modes, "an integer 1 <= modes <= 40")
        if self.quadrature is not None:
            try:
                q = int(self.quadrature)
            except (TypeError, ValueError):
                raise ParameterError(
                    "quadrature", self.quadrature, "an integer 8 <= q <= 4096"
                ) from None
            if q != self.quadrature or not 8 <= q <= 4096:
                raise ParameterError("quadrature", self.quadrature, "an integer 8 <= q <= 4096")
            object.__setattr__(self, "quadrature", q)
        if self.roots not in ROOTS:
            raise ParameterError("roots", self.roots, "one of " + ", ".join(ROOTS))
        if self.basis not in BASES:
            raise ParameterError("basis", self.basis, "one of " + ", ".join(BASES))
        for name in ("rtol", "atol", "t_max"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if not 1e-14 <= self.rtol <= 1e-1:
            raise ParameterError("rtol", self.rtol, "1e-14 <= rtol <= 0.1")
        if not self.atol > 0:
            raise ParameterError("atol", self.atol, "atol > 0")
        if not self.t_max > 0:
            raise ParameterError("t_max", self.t_max, "t_max > 0")
        if self.integrator not in INTEGRATORS:
            raise ParameterError("integrator", self.integrator, "one of " + ", ".join(INTEGRATORS))


@dataclass(frozen=True)
class Material:
    """Material laws sampled on points s: J, Gam, mu, T, lam (see the module docstring)."""

    s: np.ndarray
    J: np.ndarray
    Gam: np.ndarray
    mu: np.ndarray
    T: np.ndarray
    lam: np.ndarray


def young_ratio(phi) -> np.ndarray:
    """E(phi) / E0, Eq. (1)."""
    phi = np.asarray(phi, dtype=float)
    return np.exp(2.5 * phi / (1.0 - 1.35 * phi))


def density(phi, density_ratio: float) -> np.ndarray:
    """rho(phi) / rho_e, Eq. (2)."""
    phi = np.asarray(phi, dtype=float)
    return density_ratio * (1.0 - phi) + phi


def material(pipe: Pipe, pattern: Pattern, s) -> Material:
    """Sample J, Gam, mu, T and lam at the points s (T in closed form: rho is linear in phi)."""
    pattern.check_against(pipe)
    s = np.asarray(s, dtype=float)
    lam = pattern.lam(s)
    phi = pipe.phi0 * lam
    J = young_ratio(phi) / young_ratio(pipe.phi0)
    rho0 = density(pipe.phi0, pipe.density_ratio)
    Gam = density(phi, pipe.density_ratio) / rho0
    mu = pipe.beta + (1.0 - pipe.beta) * Gam
    r = pipe.density_ratio
    int_gam = (r * (1.0 - s) + (1.0 - r) * pipe.phi0 * pattern.lam_integral_from(s)) / rho0
    T = pipe.beta * (1.0 - s) + (1.0 - pipe.beta) * int_gam
    return Material(s=s, J=J, Gam=Gam, mu=mu, T=T, lam=lam)


def as_dict(*objs) -> dict:
    """Flat dictionary of the fields of parameter objects, for records and attributes."""
    out = {}
    for obj in objs:
        for k, v in asdict(obj).items():
            out[k] = "uniform" if (k == "n" and v is None) else v
    return out
