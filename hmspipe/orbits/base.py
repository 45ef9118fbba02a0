"""What every part of hmspipe.orbits shares: the names of branches and bifurcation kinds,
the error, the options of the orbit computations and of the continuation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import HmspipeError

EPS = float(np.finfo(float).eps)
FD_STEP = EPS ** (1.0 / 3.0)  # central differences of first derivatives: ~6e-6

CYCLE, EQUILIBRIUM, HOPF_POINT = "cycle", "equilibrium", "hopf"
FOLD, BRANCH_POINT, PERIOD_DOUBLING, TORUS, HOPF = (
    "fold",
    "branch_point",
    "period_doubling",
    "torus",
    "hopf",
)
SUPERCRITICAL, SUBCRITICAL, DEGENERATE = "supercritical", "subcritical", "degenerate"


class OrbitError(HmspipeError, RuntimeError):
    """A computation of this module that did not converge (the message says which): for the
    CLI one line and exit 1, not a traceback."""


@dataclass(frozen=True)
class OrbitOptions:
    """Tolerances of the orbit computations.

    rtol, atol: DOP853 tolerances of the flow and of the variational equations.
    tol: Newton convergence: every component of the Newton step below tol (1 + |x_i|), and
        the scaled residual below 1e3 tol; an iteration that stalls at the noise floor of
        the integration is accepted when its step is below stall_tol.
    segments: shooting segments; None chooses them from the growth of the fundamental
        matrix (one segment unless |M| exceeds growth_limit, then enough segments that each
        grows by about growth_limit).
    fd_step: relative step of the central differences of J v (in the natural units of the
        state, System.weights).
    param_step: relative step of the central differences of df/dU.
    n_phase: samples of one period for the figures (those of hmspipe.steady).
    """

    rtol: float = 1e-10
    atol: float = 1e-12
    tol: float = 1e-10
    max_iter: int = 25
    stall_tol: float = 1e-7
    segments: int | None = None
    growth_limit: float = 1e3
    max_segments: int = 64
    fd_step: float = FD_STEP
    param_step: float = FD_STEP
    n_phase: int = 256
    max_steps: int = 10**6


def deflected(y) -> bool:
    """Whether an equilibrium state of the pipe is off the hanging state y = 0 by more than
    round-off of a state of size 1 (far less than a field or a buckling deflects it): the
    hanging state is 0 at every N, a deflected state changes with N."""
    return bool(np.max(np.abs(np.asarray(y, dtype=float)), initial=0.0) > 1e-9)


IMPLICIT_TOL = 1e-8  # rtol = atol of the orbit computations of a stiff space by default


def default_options(system) -> OrbitOptions:
    """The orbit tolerances when none are given: OrbitOptions() on the explicit path; in a
    stiff space (System.implicit) rtol = atol = IMPLICIT_TOL, since Radau IIA at rtol 1e-10
    and atol 1e-12 on the small high-mode amplitudes costs three to four times the steps
    for figures that move by 2e-8 (`hmspipe continue --P 40 --basis legendre --modes 16
    --U 10:16`: 146 s against 39 s; at U = 14 the trivial multiplier is within 1.5e-8 of 1
    at either). Not looser with a target, as simulate's are (target / 1000): next to a Hopf
    point the amplitude at fixed U goes as sqrt(U - U_H), and a cycle's relative error is
    about dU / (2 (U - U_H)), dU some rtol (scripts/orbit_tolerances.py). At rtol 1e-6 the
    first cycles of the uniform pipe at P = 40 are 7 % (U - U_H = 3.5e-5) and 7e-4 (the
    first checked one, 7e-4) off, where a whole run at N = 20 would cost 2.4 times less."""
    if getattr(system, "implicit", False):
        return OrbitOptions(rtol=IMPLICIT_TOL, atol=IMPLICIT_TOL)
    return OrbitOptions()


@dataclass(frozen=True)
class ContinuationOptions:
    """Pseudo-arclength continuation: step sizes (in the weighted norm of the unknowns, which
    is U itself where the branch runs along U), the step-size control and the detection.

    fast_iter / slow_iter: corrector (Broyden) iterations at or below which the step grows by
        `grow` (if the only linearization was the final one), at or above which it shrinks
        by `shrink` (as it does after three linearizations).
    fast_newton / slow_newton: the same in linearizations, for Newton's corrector (a problem
        whose linearization is cheap: continuer.newton_iteration). From the predictor its
        steps fall quadratically, 1e-2, 1e-4, 1e-8, and the last, which lands within tol,
        is taken and checked on a residual (continuer.converges_in_one): three
        linearizations where the predictor is good, four to six where it is at the
        basin's edge. There the steps are also capped by the turn (run.turn_capped).
    max_angle_deg: largest turn of the tangent between two points (a larger turn redoes the
        step with half the size).
    max_period_change: largest relative change of the period between two points.
    locate_tol: a bifurcation is located when its U is known to locate_tol (1 + |U|).
    hopf_amplitude: amplitude of c . y of the first cycle off a Hopf point.
    switch_amplitude: distance (weighted norm) of the first point of a doubled branch.
    max_branches: branches in all (the first included) before branch switching stops.
    """

    ds: float = 0.05
    ds_min: float = 1e-6
    ds_max: float = 1.0
    max_points: int = 400
    fast_iter: int = 10
    slow_iter: int = 16
    fast_newton: int = 4
    slow_newton: int = 6
    grow: float = 1.6
    shrink: float = 0.6
    max_angle_deg: float = 20.0
    max_period_change: float = 0.2
    detect: bool = True
    locate: bool = True
    locate_tol: float = 1e-7
    locate_iter: int = 30
    hopf_amplitude: float = 1e-2
    switch_period_doubling: bool = True
    switch_amplitude: float = 2e-2
    max_branches: int = 4

    def switches(self, kind: str) -> bool:
        """Whether the branch a located bifurcation of this kind starts is followed."""
        return kind != PERIOD_DOUBLING or self.switch_period_doubling


def solve(A, b):
    """A x = b, by least squares where A is singular."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, b, rcond=None)[0]
