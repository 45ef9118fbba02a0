"""The runs of a ladder besides the reported one, made without their continuation: what
the truncation estimate reads of a run at another N, and only that.

orbits.truncation compares the reported run (a whole continuation at N) with runs at two
other N: their Hopf point, their cycles at the U of the reported run's checked cycles, and
their bifurcations matched to the reported ones. A whole continuation at each of those N
(the ladder did that: three or four runs of 8 to 18 s each at P = 40) computes much that
is never read. Here a run at N' is

- its Hopf point: the secant of hopf() from the reported one, its equilibrium resized;
- each checked cycle: Newton at the cycle's U from the reported orbit resized to N' (the
  bases are hierarchical, so its coefficients are the N' run's to within the truncation
  change), on Broyden steps whose Jacobian is carried from one check to the next, without
  the final linearization a point of a branch needs for its multipliers (the figures need
  the state alone); where that start is too far (an unconverged N: the paper's N = 4 at
  P = 40 is 30 % off), from the whole run at N' (below);
- each bifurcation: sought by a continuation at N' over a window of U around the reported
  one (WINDOW of the continued range either side, from the reported branch's point there
  resized), the same kind nearest in U. Where a window does not have it, or a check did not
  converge, the whole run at N' is made after all, so that a bifurcation is only called
  vanishing (or a coarser one vanished) on the evidence the ladder always had: a whole
  continuation over the range; the failed checks are then shot from its points.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .base import CYCLE, EQUILIBRIUM, HOPF_POINT, OrbitError, default_options

# a check's Newton step (relative to 1 + |x|) at most: a start within the truncation change
# needs no more, and a Broyden step past it (a Jacobian carried from the previous check) is
# taken from a fresh linearization instead of being integrated from a far state
MAX_STEP = 0.3
# a check's cycle at most this far from its start (relative, the weighted state and the
# period): the same cycle at N' differs from the reported one by the truncation change
NEAR = 0.1
WINDOW = 0.1  # the half-width of a bifurcation's window, as a share of the continued range
LOCAL_POINTS = 60  # points of one window's continuation at most


def resized(y, n_to: int) -> np.ndarray:
    """A pipe state y = [p, p'] of N modes as one of n_to modes: the coefficients the two
    share, zeros for modes y lacks (both bases are hierarchical: phi_n does not depend on
    N)."""
    y = np.asarray(y, dtype=float)
    n_from = y.size // 2
    k = min(n_from, n_to)
    out = np.zeros(2 * n_to)
    out[:k], out[n_to : n_to + k] = y[:k], y[n_from : n_from + k]
    return out


@dataclass
class Checks:
    """A run at `modes` reduced to what orbits.truncation.annotate reads: the Hopf point
    (dict with U, or None), the bifurcations found (dicts kind, U, as a Branches has them),
    the figures (with the period) of the cycle at each checked point of the reported run, in
    the order of truncation.check_points (None where Newton failed there), and the whole run
    at this N where one had to be made (whole_failed: it was tried and raised)."""

    modes: int
    hopf: dict | None
    bifurcations: list
    cycles: list
    whole: object = None
    whole_failed: str = ""
    wall_s: float = 0.0
    points: list = field(default_factory=list)  # a Branches' points: none of its own
    branches: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Whether a bifurcation it lacks is known to be absent from the whole range."""
        return self.whole is not None

    def motion_at(self, U: float) -> str:
        from .truncation import motion_at

        if self.whole is None:
            return "not determined (the whole run at this N failed)"
        return motion_at(self.whole, U)


def checks(pipe, field_, pattern, numerics, rep, U_range, points, continuation_options=None,
           whole=None, run_whole=None) -> Checks:  # fmt: skip
    """The Checks at numerics.modes of the reported run rep (a Branches over U_range):
    points are its checked cycle points (truncation.check_points); whole, the whole run at
    this N where it exists; run_whole(numerics) makes it where a check fails, the Hopf point
    is lost or a bifurcation is not in its window (the steps after the first that needs it
    are not taken: the whole run has what they would find)."""
    from .pipe import pipe_system

    t0 = time.perf_counter()
    system = pipe_system(pipe, field_, pattern, numerics)
    oo = default_options(system)
    n = numerics.modes
    out = Checks(n, None, [], [])
    out.cycles = _cycles(system, points, n, oo, give_up=whole is None and run_whole is not None)
    # each step only where no earlier one already needs the whole run (it has them all)
    need = whole is None and None in out.cycles
    if whole is None and not (need and run_whole):
        out.hopf = _hopf(system, rep, n, oo)
        need = need or (rep.hopf is not None and out.hopf is None)
    if whole is None and not (need and run_whole):
        out.bifurcations, missing = _bifurcations(system, rep, U_range, n, oo,
                                                  continuation_options)  # fmt: skip
        need = need or missing
    if need and run_whole is not None:
        try:
            whole = run_whole(numerics)
        except OrbitError as exc:
            out.whole_failed = str(exc)
    if whole is not None:
        out.whole, out.hopf, out.bifurcations = whole, whole.hopf, list(whole.bifurcations)
        out.cycles = [c if c is not None else _on_whole(system, whole, p)
                      for c, p in zip(out.cycles, points, strict=True)]  # fmt: skip
    out.wall_s = time.perf_counter() - t0
    return out


def _on_whole(system, whole, p: dict) -> dict | None:
    """The figures of the whole run's first cycle branch at exactly the check point p's U
    (shot there from its points around U: Branches.cycles_at), or for an equilibrium point
    of its first branch of equilibria (truncation.figures_at); None where it has none."""
    from ..steady import FIGURES
    from .truncation import figures_at, first_branch

    U = float(p["U"])
    if p.get("kind") == EQUILIBRIUM:
        return figures_at(first_branch(whole, EQUILIBRIUM), U, FIGURES)
    first = next((b["id"] for b in whole.branches if b["kind"] == CYCLE), None)
    if first is None:
        return None
    for bid, _, orbit in whole.cycles_at(system, U):
        if bid == first:
            return orbit.figures | {"period": orbit.period}
    return None


def _hopf(system, rep, n, oo) -> dict | None:
    """The Hopf point at n modes by hopf() from the reported one (None where it fails)."""
    from .hopf_point import hopf

    if rep.hopf is None:
        return None
    start = next((p["y0"] for p in rep.points if p.get("kind") == HOPF_POINT), None)
    try:
        h = hopf(system, rep.hopf["U"], None if start is None else resized(start, n),
                 options=oo)  # fmt: skip
    except OrbitError:
        return None
    return h.to_dict()


def _cycles(system, points, n, oo, give_up: bool = False) -> list:
    """The figures of the cycle at each point's U at n modes (of the equilibrium, at an
    equilibrium point: _equilibrium), Newton from its orbit resized,
    the Broyden Jacobian carried along; None where Newton fails or ends farther than NEAR
    from its start, since it may have found another solution (the equilibrium itself solves
    the shooting equations; another cycle may be nearer an unconverged N's orbit than its
    own). give_up: None for every point after the first failure (the whole run that a
    failure makes gives them all; at an unconverged N, such as the paper's 4 at P = 40,
    21 of 24 checks fail, and trying each cost as much as the whole run's own shots)."""
    from .continuer import ExtendedSystem, quasi_newton
    from .shooting import Cycles

    problem = Cycles(system, 1, oo)
    w = system.weights
    DF = None
    out = []
    for p in points:
        if give_up and None in out:
            out.append(None)
            continue
        U = float(p["U"])
        y0 = resized(p["y0"], n)
        if p.get("kind") == EQUILIBRIUM:
            out.append(_equilibrium(system, U, y0, oo))
            continue
        res = None
        if (p.get("segments") or 1) == 1:
            z = np.concatenate([y0, [p["period"], U]])
            ext = ExtendedSystem(problem, None, z, None, U_fixed=U, final_linearization=False)
            ext.max_step = MAX_STEP
            res = quasi_newton(ext, DF)
        figures = None
        if res is not None:
            x, _, DF, _, _ = res
            seg, T = problem.split(x[:-1])
            moved = np.max(np.abs(w * (seg[0] - y0))) / max(np.max(np.abs(w * y0)), 1e-300)
            if moved <= NEAR and abs(T - p["period"]) <= NEAR * p["period"]:
                try:
                    figures = system.figures(seg, T, U, oo) | {"period": T}
                except OrbitError:
                    figures = None
            if figures is not None and not _same_swing(figures, p):
                figures = None
        if figures is None:
            DF = None  # not carried from another solution, or from none
        out.append(figures)
    return out


def _equilibrium(system, U: float, y0, oo) -> dict | None:
    """The figures of the equilibrium at U at this N by Newton from y0 (a reported deflected
    state resized), None where Newton fails or ends farther than NEAR from y0 (the hanging
    state, or another deflected state, also solves f = 0)."""
    from .equilibria import equilibrium

    try:
        eq = equilibrium(system, U, y0, options=oo)
    except OrbitError:
        return None
    w = system.weights
    moved = np.max(np.abs(w * (eq.y - y0))) / max(np.max(np.abs(w * y0)), 1e-300)
    return eq.figures | {"period": None} if moved <= NEAR else None


def _same_swing(figures: dict, p: dict) -> bool:
    """Whether a check's cycle swings like the reported one (max - min of the tip rotation
    within NEAR of it): the whole state is no test where the equilibrium is deflected and
    the cycle small about it (an inclined field), while the swing of the equilibrium is 0."""
    hi, lo = p.get("theta_tip_max_deg"), p.get("theta_tip_min_deg")
    if hi is None or lo is None:
        return True
    swing = hi - lo
    mine = figures.get("theta_tip_max_deg", math.nan) - figures.get("theta_tip_min_deg", math.nan)
    return abs(mine - swing) <= NEAR * abs(swing)


def _bifurcations(system, rep, U_range, n, oo, co) -> tuple[list, bool]:
    """Each bifurcation of rep sought at n modes in its window: (the bifurcations the
    windows found, whether one of rep's is missing from its window)."""
    from .base import ContinuationOptions
    from .branches import continuation
    from .equilibria import equilibrium
    from .shooting import shoot

    co = replace(co or ContinuationOptions(), max_branches=1, max_points=LOCAL_POINTS)
    lo, hi = min(U_range), max(U_range)
    width = WINDOW * (hi - lo)
    kinds = {b["id"]: b["kind"] for b in rep.branches}
    found, missing = [], False
    for bif in rep.bifurcations:
        pts = rep.branch_points(bif["branch"])
        i = min(bif["index"], len(pts) - 1)
        U_b = float(bif["U"])
        # the branch's last point at least `width` before the bifurcation along the branch
        j = i
        while j > 0 and abs(pts[j]["U"] - U_b) < width and pts[j - 1].get("kind") != HOPF_POINT:
            j -= 1
        start = pts[j]
        ahead = float(np.sign(pts[min(j + 1, len(pts) - 1)]["U"] - start["U"])) or 1.0
        end = min(max(U_b + ahead * width, lo), hi)
        window = (float(start["U"]), end)
        local = None
        try:
            if kinds.get(bif["branch"]) == EQUILIBRIUM:
                eq = equilibrium(system, start["U"], resized(start["y0"], n), options=oo)
                local = continuation(system, window, start=eq, kind=EQUILIBRIUM, options=oo,
                                     continuation_options=co)  # fmt: skip
            elif start.get("kind") == CYCLE:
                orbit = shoot(system, resized(start["y0"], n), start["period"], start["U"],
                              options=oo)  # fmt: skip
                local = continuation(system, window, start=orbit, options=oo,
                                     continuation_options=co)  # fmt: skip
        except OrbitError:
            local = None
        same = [] if local is None else [b for b in local.bifurcations if b["kind"] == bif["kind"]]
        if not same:
            missing = True
            continue
        near = min(same, key=lambda b: abs(b["U"] - U_b))
        if not any(b["kind"] == near["kind"] and math.isclose(b["U"], near["U"], rel_tol=1e-9)
                   for b in found):  # fmt: skip
            found.append(near)
    return found, missing
