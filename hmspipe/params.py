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
from dataclasses import asdict, dataclass, replace

import numpy as np

from . import schema
from .errors import ParameterError
from .pattern import Pattern

__all__ = ["Field", "Material", "Numerics", "Pattern", "Pipe", "SettleOptions", "material"]

PHI_MAX = 0.4  # the largest particle volume fraction of the material laws (Sec. 2)


def _checked(obj, section: str, names) -> None:
    """Type and range-check fields of a frozen dataclass against the schema, in place."""
    for name in names:
        value = schema.BY_KEY[f"{section}.{name}"].check(getattr(obj, name), name)
        object.__setattr__(obj, name, value)


def _d(key: str):
    return schema.default(key)


@dataclass(frozen=True)
class Pipe:
    """The pipe and its fluid: mass ratio, gravity, damping and the particle loading (Eq. 16;
    the ranges are those of hmspipe.schema)."""

    beta: float = _d("pipe.beta")
    gamma: float = _d("pipe.gamma")
    alpha: float = _d("pipe.alpha")
    phi0: float = _d("pipe.phi0")
    density_ratio: float = _d("pipe.density_ratio")

    def __post_init__(self):
        _checked(self, "pipe", schema.SECTIONS["pipe"])


@dataclass(frozen=True)
class Field:
    """The applied uniform magnetic field.

    P: magnetic parameter A L^2 |B_r| |B_a| / (E I mu_0) (Eq. 16). Negative P is a field
       antiparallel to the magnetization.
    angle: inclination of the field from the X-axis in radians (Sec. 4); the magnetic
       moment term becomes P lam sin(theta - angle). Zero for the paper's Secs. 5.
    """

    P: float = _d("field.P")
    angle: float = 0.0

    def __post_init__(self):
        _checked(self, "field", ("P",))
        try:
            deg = math.degrees(float(self.angle))
        except (TypeError, ValueError):
            raise ParameterError("angle", self.angle, "a real number (radians)") from None
        schema.BY_KEY["field.angle_deg"].check(deg, "angle_deg")
        object.__setattr__(self, "angle", float(self.angle))


def time_tolerances(rtol: float | None, atol: float | None, target: float | None):
    """The (rtol, atol) a case runs with. Given values are kept. Without a target the
    defaults are schema.RTOL and ATOL; with one, rtol = target * TIME_SHARE and atol = rtol:
    the time-integration error (a few rtol) is then far below the target, and nothing is
    spent on accuracy nobody asked for (an atol of 1e-10 on the small amplitudes of the
    high modes of a converged run costs 3 to 4 times the steps: scripts/bench_implicit.py)."""
    if target is None:
        return (schema.RTOL if rtol is None else rtol), (schema.ATOL if atol is None else atol)
    rtol = max(target * schema.TIME_SHARE, 1e-14) if rtol is None else rtol
    return rtol, (rtol if atol is None else atol)


_NUMERIC = ("modes", "quadrature", "roots", "basis", "rtol", "atol", "t_max", "integrator")


@dataclass(frozen=True)
class Numerics:
    """Discretization and time-integration settings (ranges in hmspipe.schema).

    modes: number N of Galerkin terms (Eq. 18); the default is the paper's N (and the first N
        of a target's ladder): these objects are one discretization, and a scene without
        numerics.modes climbs N from here to its target (steady.simulate, target=...).
    quadrature: points of the quadrature grid along s (None: chosen from N).
    roots: 'exact' roots of 1 + cos l cosh l = 0, or 'paper' for the rounded ones of Eq. (20).
    basis: trial functions; 'cantilever' is the paper's Eq. (19); 'legendre' imposes only
        theta(0) = 0 and converges spectrally for every scene (see basis.LegendreBasis).
    """

    modes: int = schema.FIRST_MODES
    quadrature: int | None = _d("numerics.quadrature")
    roots: str = _d("numerics.roots")
    basis: str = _d("numerics.basis")
    rtol: float | None = _d("numerics.rtol")  # None: see time_tolerances
    atol: float | None = _d("numerics.atol")
    t_max: float = _d("numerics.t_max")
    integrator: str = _d("numerics.integrator")

    def __post_init__(self):
        if self.modes is None:
            raise ParameterError("modes", None, schema.BY_KEY["numerics.modes"].allowed)
        _checked(self, "numerics", _NUMERIC)

    def with_tolerances(self, target: float | None = None) -> Numerics:
        """These numerics with the time tolerances resolved (time_tolerances)."""
        rtol, atol = time_tolerances(self.rtol, self.atol, target)
        return self if (rtol, atol) == (self.rtol, self.atol) else replace(self, rtol=rtol,
                                                                            atol=atol)  # fmt: skip


@dataclass(frozen=True)
class SettleOptions:
    """How a steady state is recognised and resolved (hmspipe.steady; ranges in the schema).

    tol: relative cycle-to-cycle change of max, min and period that counts as settled.
    min_cycles: cycles to see before settling is tested.
    n_phase: samples of the resolved period.
    decay_amp: tip-rotation half-amplitude (rad) under which a shrinking motion counts as
        decayed (the linear range, where shrinking means stable).
    wall_limit: seconds of wall time a case may take before it is recorded as failed.
    perturbation_deg: tip rotation of the first-mode start when no initial state is given.
    classify_after: tau from which a motion that has not settled is watched (steady.Watch).
    still_tol: |y'| below still_tol (1 + |y|) counts as at rest.
    chunk: steps per call of the compiled driver (between wall-time checks).
    """

    tol: float = _d("settle.tol")
    min_cycles: int = _d("settle.min_cycles")
    n_phase: int = _d("settle.n_phase")
    decay_amp: float = _d("settle.decay_amp")
    wall_limit: float = _d("settle.wall_limit")
    perturbation_deg: float = _d("settle.perturbation_deg")
    classify_after: float = _d("settle.classify_after")
    still_tol: float = 1e-10
    chunk: int = 20000

    def __post_init__(self):
        _checked(self, "settle", schema.SECTIONS["settle"])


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
    s = np.asarray(s, dtype=float)
    lam = pattern.values(s)
    phi = pipe.phi0 * lam
    J = young_ratio(phi) / young_ratio(pipe.phi0)
    rho0 = density(pipe.phi0, pipe.density_ratio)
    Gam = density(phi, pipe.density_ratio) / rho0
    mu = pipe.beta + (1.0 - pipe.beta) * Gam
    r = pipe.density_ratio
    int_gam = (r * (1.0 - s) + (1.0 - r) * pipe.phi0 * pattern.integral_from(s)) / rho0
    T = pipe.beta * (1.0 - s) + (1.0 - pipe.beta) * int_gam
    return Material(s=s, J=J, Gam=Gam, mu=mu, T=T, lam=lam)


def as_dict(*objs) -> dict:
    """Flat dictionary of the fields of parameter objects, for records and attributes (a
    pattern as its label, and n where it is one of 1 - s^n or uniform)."""
    out = {}
    for obj in objs:
        if isinstance(obj, Pattern):
            out["pattern"] = obj.label
            if obj.kind in ("uniform", "power"):
                out["n"] = schema.UNIFORM if obj.uniform else obj.n
            continue
        out.update(asdict(obj))
    return out
