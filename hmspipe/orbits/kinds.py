"""The bifurcation kinds a continuation detects: one table, one row a kind (after
BifurcationKit's events and bifurcation points, and MatCont's test functions).

A row says, for the branches it is found on (cycles, equilibria), its test functions at a
point of the branch (`test`: a tuple; the kind lies between two points where `crossed` says
so, by default where every component changed), what must not be detected between the same
points for it to count (`unless`: a branch point is no fold), and its locator (`locate`: the
continuous function of a point that vanishes at the bifurcation, which the Illinois method
drives to zero along the arclength, and the critical multiplier or eigenvalue). Then what a
located point starts (`switch`, called with the run and the Switch), and how the store and
the plots name and mark it (`label`, `mark`, `description`).

To add a kind: a row, and its test and locator functions. The order of the rows is the order
in which kinds between two points are located and recorded.

Nothing here integrates or imports the numerical kernels: the store and the plots read the
table (`BY_NAME`) as they draw and describe.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .base import BRANCH_POINT, CYCLE, FOLD, HOPF, PERIOD_DOUBLING, TORUS

NEUTRAL_SADDLE = "neutral_saddle"


def phase_sign(z: np.ndarray) -> float:
    """Sign of a product of factors z_i (real or in conjugate pairs) from their phases."""
    if z.size == 0:
        return 1.0
    ph = np.prod(z / np.maximum(np.abs(z), 1e-300))
    return 1.0 if ph.real >= 0 else -1.0


def every_changed(a: tuple, b: tuple) -> bool:
    return all(x != y for x, y in zip(a, b, strict=True))


def sign_changed(a: tuple, b: tuple) -> bool:
    """The first component changed sign strictly (a fold's tangent component)."""
    return a[0] * b[0] < 0


@dataclass(frozen=True)
class Detection:
    """How a kind is found on one kind of branch (see the module)."""

    test: Callable[[object], tuple]
    locate: Callable[[object], tuple[float, complex]]
    crossed: Callable[[tuple, tuple], bool] = every_changed
    unless: tuple[str, ...] = ()


@dataclass(frozen=True)
class Kind:
    """A bifurcation kind: its name (as stored), where and how it is found, what it starts."""

    name: str
    label: str  # as a legend names it
    mark: str  # matplotlib marker
    description: str
    cycle: Detection | None = None
    equilibrium: Detection | None = None
    switch: Callable | None = None  # (run, Switch) -> None, for a located point

    def on(self, branch_kind: str) -> Detection | None:
        return self.cycle if branch_kind == CYCLE else self.equilibrium


@dataclass
class Switch:
    """A located point from which another branch starts (Kind.switch)."""

    kind: Kind
    problem: object
    point: object
    branch: int


# ------------------------------------------------------------------ test functions


def _multipliers(pt) -> np.ndarray:
    return pt.data["floquet"].nontrivial


def _tangent_U(pt) -> tuple:
    return (float(pt.tangent[-1]),)


def _real_through_one(pt) -> tuple:
    return (phase_sign(_multipliers(pt) - 1.0),)


def _real_through_minus_one(pt) -> tuple:
    return (phase_sign(_multipliers(pt) + 1.0),)


def _complex_through_circle(pt) -> tuple:
    """prod_{i<j}(mu_i mu_j - 1) changes sign where a pair crosses |mu| = 1; the count of
    complex multipliers outside the circle tells a real pair's crossing apart."""
    mu = _multipliers(pt)
    iu = np.triu_indices(mu.size, 1)
    outside = int(np.sum((np.abs(mu) > 1.0) & (np.abs(mu.imag) > 1e-6)))
    return phase_sign(mu[iu[0]] * mu[iu[1]] - 1.0), outside


def _determinant(pt) -> tuple:
    return (float(np.sign(np.linalg.det(pt.info["jacobian"]))),)


def _pair_through_axis(pt) -> tuple:
    """prod_{i<j}(lambda_i + lambda_j) changes sign where a complex pair crosses the
    imaginary axis (or a real pair's sum passes zero); the count of unstable complex
    eigenvalues tells the two apart."""
    lam = pt.data["eigenvalues"]
    iu = np.triu_indices(lam.size, 1)
    unstable = int(np.sum((lam.real > 0) & (np.abs(lam.imag) > 1e-8)))
    return phase_sign(lam[iu[0]] + lam[iu[1]]), unstable


def _real_pair_sum_through_zero(pt) -> tuple:
    """The Hopf test's sign with the count of unstable complex eigenvalues: where the sign
    changes and the count does not, two real eigenvalues of opposite sign passed
    lambda_i + lambda_j = 0 (a neutral saddle), not a complex pair the imaginary axis."""
    return _pair_through_axis(pt)


def sum_changed_alone(a: tuple, b: tuple) -> bool:
    return a[0] != b[0] and a[1] == b[1]


# ------------------------------------------------------------------------ locators


def _fold_of_cycles(pt) -> tuple[float, complex]:
    mu = _multipliers(pt)
    crit = complex(mu[np.argmin(np.abs(mu - 1.0))]) if mu.size else None
    return float(pt.tangent[-1]), crit


def _fold_of_equilibria(pt) -> tuple[float, complex]:
    lam = pt.data["eigenvalues"]
    return float(pt.tangent[-1]), complex(lam[np.argmin(np.abs(lam))])


def _multiplier_near_circle(pick: Callable[[np.ndarray, np.ndarray], np.ndarray]):
    """log |mu| of the multiplier of the right kind nearest the unit circle on a log scale
    (one that crossed it has moved on, the others may be far inside)."""

    def locate(pt) -> tuple[float, complex]:
        mu = _multipliers(pt)
        real = np.abs(mu.imag) <= 1e-6 * (1.0 + np.abs(mu))
        idx = np.nonzero(pick(mu, real))[0]
        if idx.size == 0:
            return math.nan, complex(math.nan)
        logs = np.log(np.maximum(np.abs(mu[idx]), 1e-300))
        k = idx[int(np.argmin(np.abs(logs)))]
        return float(np.log(abs(mu[k]))), complex(mu[k])

    return locate


def _real_eigenvalue(pt) -> tuple[float, complex]:
    lam = pt.data["eigenvalues"]
    real = np.nonzero(np.abs(lam.imag) <= 1e-8 * (1 + np.abs(lam)))[0]
    k = real[np.argmin(np.abs(lam[real]))] if real.size else int(np.argmin(np.abs(lam)))
    return float(lam[k].real), complex(lam[k])


def _complex_eigenvalue(pt) -> tuple[float, complex]:
    lam = pt.data["eigenvalues"]
    cplx = np.nonzero(lam.imag > 1e-8 * (1 + np.abs(lam)))[0]
    if cplx.size == 0:
        return math.nan, complex(math.nan)
    k = cplx[np.argmin(np.abs(lam[cplx].real))]
    return float(lam[k].real), complex(lam[k])


def _real_pair_sum(pt) -> tuple[float, complex]:
    """lambda_i + lambda_j of the two real eigenvalues whose sum is nearest zero, and the
    larger of them (the saddle's unstable rate)."""
    lam = pt.data["eigenvalues"]
    real = np.sort(lam[np.abs(lam.imag) <= 1e-8 * (1 + np.abs(lam))].real)
    if real.size < 2:
        return math.nan, complex(math.nan)
    iu = np.triu_indices(real.size, 1)
    sums = real[iu[0]] + real[iu[1]]
    k = int(np.argmin(np.abs(sums)))
    return float(sums[k]), complex(real[iu[1][k]])


# ----------------------------------------------------------------------- switching


def doubled_cycles(run, sw: Switch) -> None:
    """The branch of period-doubled cycles from a period doubling (Run.doubled_from)."""
    from .base import OrbitError

    try:
        new, pt, T2 = run.doubled_from(sw.problem, sw.point)
    except OrbitError:
        return
    parent = run.branches[sw.branch]
    b = run.new_branch(CYCLE, sw.branch, f"period doubling at U = {sw.point.z[-1]:.9g}",
                       parent.period_multiple * 2)  # fmt: skip
    run.run_branch(new, pt, b, run.co.ds, T2)


# --------------------------------------------------------------------------- table

KINDS: tuple[Kind, ...] = (
    Kind(FOLD, "fold", "v", "a fold (limit point): the branch turns back in U",
         cycle=Detection(_tangent_U, _fold_of_cycles, crossed=sign_changed),
         equilibrium=Detection(_tangent_U, _fold_of_equilibria, crossed=sign_changed)),
    Kind(BRANCH_POINT, "branch point", "h", "a branch point: a real multiplier through +1 "
         "(an eigenvalue through 0) that is no fold; another branch crosses",
         cycle=Detection(_real_through_one, _multiplier_near_circle(
             lambda mu, real: real & (mu.real > 0)), unless=(FOLD,)),
         equilibrium=Detection(_determinant, _real_eigenvalue, unless=(FOLD,))),
    Kind(PERIOD_DOUBLING, "period doubling", "p", "a period doubling (flip): a multiplier "
         "through -1; cycles of twice the period branch off",
         cycle=Detection(_real_through_minus_one, _multiplier_near_circle(
             lambda mu, real: real & (mu.real < 0))), switch=doubled_cycles),
    Kind(TORUS, "torus", "X", "a torus (Neimark-Sacker) bifurcation: a complex pair of "
         "multipliers through the unit circle",
         cycle=Detection(_complex_through_circle, _multiplier_near_circle(
             lambda mu, real: ~real))),
    Kind(HOPF, "Hopf", "P", "a Hopf point: a complex pair of eigenvalues through the "
         "imaginary axis; cycles branch off (the onset of flutter)",
         equilibrium=Detection(_pair_through_axis, _complex_eigenvalue)),
    Kind(NEUTRAL_SADDLE, "neutral saddle", "d", "a neutral saddle: two real eigenvalues of "
         "opposite sign with zero sum (no bifurcation of the equilibrium; the Hopf curve's "
         "continuation beyond a Bogdanov-Takens point)",
         equilibrium=Detection(_real_pair_sum_through_zero, _real_pair_sum,
                               crossed=sum_changed_alone)),
)  # fmt: skip
BY_NAME: dict[str, Kind] = {k.name: k for k in KINDS}


def tests(pt, branch_kind: str) -> dict:
    """The test functions of every kind found on this kind of branch, at a point."""
    return {k.name: d.test(pt) for k in KINDS if (d := k.on(branch_kind)) is not None}


def between(branch_kind: str, a, b) -> list[Kind]:
    """The kinds that lie between two points of a branch, in the order of the table."""
    found: list[Kind] = []
    for k in KINDS:
        d = k.on(branch_kind)
        if d is None or any(u in (f.name for f in found) for u in d.unless):
            continue
        if d.crossed(a.data["tests"][k.name], b.data["tests"][k.name]):
            found.append(k)
    return found
