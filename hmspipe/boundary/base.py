"""The names of hmspipe.boundary (curve kinds, the labels of special points, the codes of
the region grid) and its plain results: CurvePoint, Curve, Boundaries. Nothing numerical
here: the store, the texts and the plots read these without loading the model."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import HmspipeError

HOPF_CURVE, FOLD_CURVE = "flutter", "divergence"  # a Hopf curve, a fold curve

CYCLE_FOLD_CURVE = "cycle_fold"  # folds of cycles: the edge of the band of hard flutter

FOLD_IN_Q, CROSSING, HOPF_HOPF, ZERO_HOPF = "fold_q", "crossing", "hopf_hopf", "zero_hopf"

BOGDANOV_TAKENS, BAUTIN = "bogdanov_takens", "generalized_hopf"
STABLE, FLUTTERING, DIVERGING = 0, 1, 2  # the codes of the region grid (regions.py)


class BoundaryError(HmspipeError):
    """A boundary that cannot be followed (no start, a corrector that does not converge)."""


@dataclass
class CurvePoint:
    """A point of a boundary: U, q, omega (0 on a fold curve), the tangent, the count of the
    other eigenvalues with Re(Omega) > 0 (0: the curve bounds the stable region here), and
    the first Lyapunov coefficient (Hopf curves, where computed)."""

    U: float
    q: float
    omega: float
    tangent: np.ndarray
    unstable: int
    others: float  # the largest real part of the other eigenvalues
    label: str = ""
    l1: float = math.nan
    U_error: float = math.nan  # its change at N + 2 (labelled points)
    growth_slope: float = math.nan  # dRe(Omega)/dU of the critical eigenvalue: > 0 a loss
    amplitude: float = math.nan  # a fold of cycles: its cycle's tip rotation maximum (deg)

    @property
    def direction(self) -> str:
        """Along U at fixed q: 'loss' where the critical eigenvalue enters Re > 0 ('' on a
        curve of folds of cycles, where the hanging state does not change)."""
        if not math.isfinite(self.growth_slope):
            return ""
        return "loss" if self.growth_slope > 0 else "regain"


@dataclass
class Curve:
    kind: str  # HOPF_CURVE, FOLD_CURVE or CYCLE_FOLD_CURVE
    points: list
    special: list = field(default_factory=list)  # dicts kind, U, q, omega (, l1)
    stop: str = ""
    folds: list = field(default_factory=list, repr=False)  # a cycle fold curve's CycleFolds

    def at_q(self, q: float) -> list:
        """The curve's points labelled as crossings at q (every one: S-shapes give several)."""
        return [p for p in self.points if p.label == CROSSING and abs(p.q - q) <= 1e-12 *
                max(1.0, abs(q))]  # fmt: skip


@dataclass
class Boundaries:
    """Every boundary curve found over q_range (Hopf and fold curves), and the inputs."""

    q: str
    q_range: tuple
    U_range: tuple
    curves: list
    seeds: list
    inputs: dict = field(default_factory=dict)
    wall_s: float = 0.0
    regions: tuple | None = None  # (q values, U values, code (q, U)): stability_regions

    def crossings_at(self, q: float) -> list:
        """Every crossing of the stability boundary at q: (U, kind, frequency), by U."""
        out = []
        for c in self.curves:
            out += [(p.U, c.kind, p.omega) for p in c.at_q(q)]
        return sorted(out)
