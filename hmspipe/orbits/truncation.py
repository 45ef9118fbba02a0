"""What the modal truncation does to a bifurcation diagram: the continuation again at finer N,
each bifurcation matched across the runs and reported with the change of its U, or as
vanishing where the finer runs do not have it.

A run at N modes is one `Branches`; a ladder is the runs at N, N + 2, N + 4 (and on, to a
target). The estimate of a quantity q (a bifurcation's U, the Hopf point's U, a cycle's
figures at its U) follows the figures' rule (convergence.tail_estimate, docs/MODEL.md
Sec. 3.1): with a fixed N the result is the run at N and its error is the two changes seen
plus the tail estimated from them; with a target the result is the finest run and its error
is the tail. A bifurcation the reported run has and a run of the estimate lacks (within the
continued range) has no change to measure: it is `vanishing` at a fixed N (the finer runs do
not have it: an artefact of N, with what the finest run has there instead) and unconfirmed
(inf) with a target; a bifurcation the coarser runs of a target have and the finest lacks is
listed among `vanished`.

Nothing here integrates: the runs are given (hmspipe.orbits.branches.continue_branch makes
the reported one, hmspipe.orbits.checks the others), and only what they found is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..convergence import U_NOISE, tail_estimate
from .base import CYCLE, EQUILIBRIUM, deflected

LOCATED, VANISHING = "located", "vanishing"
# The precision of the values a ladder compares (relative; convergence.tail_estimate's
# floor): changes below it need not shrink, for they are the solvers' noise, not truncation.
# A located U: convergence.U_NOISE; a shot cycle's figures near its Hopf point are
# reproducible to about 2e-6.
FIGURES_NOISE = 1e-5


@dataclass
class Estimate:
    """One quantity across the runs: its values (None where a run lacks it), the changes
    between successive runs and the error estimate of the reported value."""

    values: list
    error: float
    changes: list = field(default_factory=list)


def estimate(values: list, modes: list, fixed: bool) -> Estimate:
    """The error of values[0] (fixed N) or values[-1] (a target) from the changes of values
    along modes (the figures' rule; inf with a value missing or fewer than three runs)."""
    if any(v is None or not math.isfinite(v) for v in values) or len(values) < 3:
        return Estimate(values, math.inf)
    changes = [abs(b - a) for a, b in zip(values, values[1:], strict=False)]
    floor = U_NOISE * max(abs(v) for v in values)
    tail = tail_estimate(changes[-2], changes[-1], modes[-2], modes[-1], floor)
    return Estimate(values, (sum(changes) + tail) if fixed else tail, changes)


def first_branch(br, kind: str) -> list:
    """The points of the first branch of this kind (CYCLE: the cycles off the Hopf point), in
    order."""
    ids = [b["id"] for b in br.branches if b["kind"] == kind]
    return [p for p in br.points if ids and p["branch"] == ids[0]]


def _bracket(points: list, U: float):
    """The index i of the first pair of consecutive points (i, i + 1) around U, or None."""
    for i, (a, b) in enumerate(zip(points, points[1:], strict=False)):
        if a["U"] != b["U"] and min(a["U"], b["U"]) <= U <= max(a["U"], b["U"]):
            return i
    return None


def figures_at(points: list, U: float, names) -> dict | None:
    """The figures of a cycle branch at U (None where the branch does not reach U): the
    cubic through the two points around U and one on either side where U runs monotonically
    through the four (its error, of order h^4 times the fourth derivative, is far below the
    changes with N it measures; a line's, h^2, is not: 1e-2 on the uniform pipe at P = 40
    where the true change was 1e-5), else the line through the two."""
    i = _bracket(points, U)
    if i is None:
        return None
    pick = [j for j in (i - 1, i, i + 1, i + 2) if 0 <= j < len(points)]
    us = np.array([points[j]["U"] for j in pick])
    steps = np.diff(us)
    if len(pick) < 4 or not (np.all(steps > 0) or np.all(steps < 0)) or any(
            points[j].get("kind") != points[i].get("kind") for j in pick):  # fmt: skip
        pick, us = [i, i + 1], np.array([points[i]["U"], points[i + 1]["U"]])
    weights = np.array([np.prod([(U - us[m]) / (us[k] - us[m]) for m in range(len(us)) if m != k])
                        for k in range(len(us))])  # fmt: skip
    out = {}
    for k in names:
        vals = [points[j].get(k) for j in pick]
        out[k] = None if any(v is None for v in vals) else float(weights @ np.array(vals))
    return out


def motion_at(br, U: float) -> str:
    """What a run has at U on its cycles off the Hopf point, in words."""
    hopf = br.hopf
    if hopf is not None and U < hopf["U"] and hopf.get("criticality") == "supercritical":
        return "the stable hanging state"
    pts = first_branch(br, CYCLE)
    i = _bracket(pts, U)
    if i is None:
        return "no cycle of the continued branch"
    a, b = pts[i], pts[i + 1]
    if a["stable"] and b["stable"]:
        at = figures_at(pts, U, ("period",))  # the points can be 0.5 apart in U
        return f"a stable cycle (period {at['period']:.4g})"
    return "an unstable cycle"


def _match(bif: dict, run) -> dict | None:
    """The bifurcation of the same kind in another run nearest in U, or None."""
    same = [b for b in run.bifurcations if b["kind"] == bif["kind"]]
    return min(same, key=lambda b: abs(b["U"] - bif["U"])) if same else None


CHECKS = 12  # cycles of the reported branch whose figures are estimated (evenly by index)


def check_points(rep) -> list:
    """The points of rep whose figures are estimated: CHECKS of the interior cycles of its
    first cycle branch, evenly by index (interior only: every run's branch brackets them;
    the first cycle off the Hopf point of one run lies below the first of another's, whose
    Hopf point is not a cycle), then CHECKS of the deflected points of its first branch of
    equilibria (a buckled pipe's or an inclined field's; the hanging state's figures are 0
    at every N), evenly by index."""
    cycles = [p for p in first_branch(rep, CYCLE) if p.get("kind") == CYCLE][1:-1]
    states = [p for p in first_branch(rep, EQUILIBRIUM)
              if p.get("kind") == EQUILIBRIUM and deflected(p["y0"])]  # fmt: skip
    return _evenly(cycles) + _evenly(states)


def _evenly(points: list) -> list:
    if not points:
        return []
    picked = sorted({round(k * (len(points) - 1) / max(CHECKS - 1, 1)) for k in range(CHECKS)})
    return [points[j] for j in picked]


def annotate(runs: list, modes: list, fixed: bool, scales: dict, cycle_at=None) -> dict:
    """Put the truncation estimates on the reported run (runs[0] for a fixed N, runs[-1] for
    a target), in place, and return the summary: for the Hopf point `U_error`; for each
    bifurcation `U_error`, `status` (located, vanishing), `U_by_modes`, and for a vanishing
    one `instead` (the finest run's motion there); for each of the reported run's
    check_points `truncation_error` (relative; scales maps each figure to the figures whose
    size it is measured against besides its own, the other end of a max/min pair, as
    steady.figure_change measures a change). The other runs are Branches or
    orbits.checks.Checks (which carry the figures at the check points, shot there); for a
    Branches cycle_at(i, U) gives run i's cycle figures at exactly U, by default the cubic
    through its points (figures_at), and its first branch of equilibria those of an
    equilibrium check point (figures_at). A bifurcation the finest run lacks is vanishing
    only where that run covered the whole range (a Checks without its whole run: unconfirmed, inf).
    The summary: modes, the largest relative estimate, and `vanished` (a target's coarser
    bifurcations the finest run lacks, sought in its coarser runs that are whole:
    `vanished_searched` names their N)."""
    rep = runs[0] if fixed else runs[-1]
    finest = runs[-1]
    complete = getattr(finest, "complete", True)
    summary = {"modes": list(modes), "fixed": fixed, "vanished": []}
    worst = 0.0
    if rep.hopf is not None:
        hv = [r.hopf["U"] if r.hopf is not None else None for r in runs]
        e = estimate(hv, modes, fixed)
        rep.hopf["U_error"] = e.error
        rep.hopf["U_by_modes"] = hv
        worst = max(worst, e.error / abs(rep.hopf["U"]))
    for bif in rep.bifurcations:
        matched = [bif if r is rep else _match(bif, r) for r in runs]
        values = [m["U"] if m is not None else None for m in matched]
        e = estimate(values, modes, fixed)
        bif["U_by_modes"] = values
        bif["U_error"] = e.error
        gone = fixed and matched[-1] is None and complete
        bif["status"] = VANISHING if gone else LOCATED
        if gone:
            bif["instead"] = _motion(finest, bif["U"])
        else:
            worst = max(worst, e.error / max(abs(bif["U"]), 1e-12))
    if not fixed:
        # only a whole run shows what the finest lacks: a Checks sought only the finest's
        searched = [(r, n) for r, n in zip(runs[:-1], modes[:-1], strict=True)
                    if getattr(r, "complete", True)]  # fmt: skip
        summary["vanished_searched"] = [n for _, n in searched]
        for r, n in searched:
            for bif in r.bifurcations:
                if _match(bif, finest) is None:
                    summary["vanished"].append({
                        "kind": bif["kind"], "U": bif["U"], "modes": n, "status": VANISHING,
                        "instead": _motion(finest, bif["U"]),
                    })  # fmt: skip
    names = tuple(scales)
    me = runs.index(rep)
    if cycle_at is None:
        others = [first_branch(r, CYCLE) for r in runs]

        def cycle_at(i, U):
            return figures_at(others[i], U, names)

    for k, p in enumerate(check_points(rep)):
        seen = []
        for i, r in enumerate(runs):
            if i == me:
                seen.append({n: p.get(n) for n in names})
            elif hasattr(r, "cycles"):  # orbits.checks.Checks: shot at the check points
                seen.append(r.cycles[k])
            elif p.get("kind") == EQUILIBRIUM:
                seen.append(figures_at(first_branch(r, EQUILIBRIUM), p["U"], names))
            else:
                seen.append(cycle_at(i, p["U"]))
        p["truncation_error"] = _figures_error(seen, modes, fixed, scales)
        if p["truncation_error"] is not None:
            worst = max(worst, p["truncation_error"])
    summary["estimate"] = worst
    return summary


def _motion(run, U: float) -> str:
    """A run's motion at U in words (a Checks says it from its whole run)."""
    return run.motion_at(U) if hasattr(run, "motion_at") else motion_at(run, U)


def _figures_error(seen: list, modes: list, fixed: bool, scales: dict) -> float:
    """The relative error of a cycle's figures from their values across the runs, as
    steady's estimate is made: the change from run to run is the largest change of a figure
    relative to the size of the reported figure and of those it is scaled by, and the
    estimate is the tail of those changes (inf where a run lacks the cycle)."""
    if any(s is None for s in seen):
        return math.inf
    rep = seen[0] if fixed else seen[-1]
    changes = []
    for a, b in zip(seen, seen[1:], strict=False):
        worst = 0.0
        for k, others in scales.items():
            if a.get(k) is None and b.get(k) is None:
                continue
            if a.get(k) is None or b.get(k) is None:
                return math.inf
            size = max([1e-12] + [abs(rep[o]) for o in (k, *others) if rep.get(o) is not None])
            worst = max(worst, abs(b[k] - a[k]) / size)
        changes.append(worst)
    if len(changes) < 2:
        return math.inf
    tail = tail_estimate(changes[-2], changes[-1], modes[-2], modes[-1], FIGURES_NOISE)
    return (sum(changes) + tail) if fixed else tail
