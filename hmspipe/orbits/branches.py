"""What a continuation found (Branches), and the continuation of a system or of the pipe
from its Hopf point, from an orbit, or along its equilibria."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .base import (
    CYCLE,
    EQUILIBRIUM,
    FOLD,
    HOPF,
    HOPF_POINT,
    SUPERCRITICAL,
    ContinuationOptions,
    OrbitError,
    OrbitOptions,
    default_options,
    deflected,
)
from .equilibria import Equilibrium, equilibrium
from .hopf_point import Hopf, hopf
from .pipe import pipe_system
from .run import Branch, Run
from .shooting import Orbit, shoot
from .spectra import by_modulus
from .system import System


@dataclass
class Branches:
    """What a continuation found.

    hopf: the Hopf point the cycles start from (dict: U, frequency, criticality, l1, l1_error,
        slope, period), or None.
    bifurcations: dicts kind (fold, branch_point, period_doubling, torus, hopf), U, branch,
        index (of its record in that branch's points), period, critical (multiplier or
        eigenvalue), y0.
    points: the points of every branch, branch after branch and in order along each; every
        one has the keys U, period (None for equilibria), the figures (hmspipe.steady's
        FIGURES for the pipe: theta_tip_max_deg ... sigma_min; max, min, amplitude of c . y
        for a generic system), stable, multipliers (the n - 1 non-trivial ones; None for
        equilibria), trivial_error, eigenvalues (equilibria and the Hopf point), y0 (the
        orbit's start on the section, or the equilibrium), segments, kind ('cycle',
        'equilibrium', or 'hopf' for the Hopf point that opens a cycle branch), branch,
        label (the bifurcation a point is, else ''), iterations.
    branches: dicts id, kind, parent, origin, stop, period_multiple, points, rejected.
    """

    hopf: dict | None
    bifurcations: list
    points: list
    branches: list
    wall_s: float = 0.0
    evaluations: int = 0
    modes: int | None = None  # the pipe's N and basis (None for a generic system)
    basis: str | None = None
    numerics: object = None  # the pipe's Numerics
    truncation: dict | None = None  # orbits.truncation.annotate's summary, if estimated

    def branch_points(self, branch: int) -> list:
        return [p for p in self.points if p["branch"] == branch]

    def cycles_at(self, system: System, U: float, options: OrbitOptions | None = None):
        """The cycles of the continued branches at exactly U: wherever two consecutive cycle
        points of a branch bracket U, the orbit shot at U (Newton at fixed U) from their
        interpolated start and period. A list of (branch id, both neighbours stable,
        Orbit), one per bracket where Newton converged (a branch that folds back gives
        several)."""
        found = []
        by_branch: dict = {}
        for p in self.points:
            if p["kind"] == CYCLE:
                by_branch.setdefault(p["branch"], []).append(p)
        for bid, pts in by_branch.items():
            for a, b in zip(pts, pts[1:], strict=False):
                if a["U"] == b["U"] or not min(a["U"], b["U"]) <= U <= max(a["U"], b["U"]):
                    continue
                w = (U - a["U"]) / (b["U"] - a["U"])
                y0 = (1.0 - w) * a["y0"] + w * b["y0"]
                T = (1.0 - w) * a["period"] + w * b["period"]
                try:
                    orbit = shoot(system, y0, T, U, options=options)
                except OrbitError:
                    continue
                found.append((bid, bool(a["stable"] and b["stable"]), orbit))
        return found


def continuation(
    system: System,
    U_range,
    *,
    start=None,
    y_eq=None,
    kind: str = CYCLE,
    options: OrbitOptions | None = None,
    continuation_options: ContinuationOptions | None = None,
    progress=None,
    rest: Equilibrium | None = None,
) -> Branches:
    """Continue a branch of cycles or equilibria of `system` over U_range = (U0, U1);
    progress (optional) is called with every point as it is recorded. rest: a deflected
    equilibrium at U0 (where a buckled pipe rests while its hanging state diverges, before
    the flow restabilizes it: P = -10 up to U = 2.075), whose branch is continued first,
    besides the hanging state's and the cycles off its Hopf point.

    kind 'cycle' with start None: from the Hopf point (hopf(system, ...), near the system's
    linear U_cr or found on the branch of equilibria through y_eq from U0), first its branch
    of equilibria from U0 to the Hopf point, then the cycles off it; start an Orbit (from
    shoot) or a Hopf: from there, towards U1. kind 'equilibrium': the equilibria through
    y_eq (or start, an Equilibrium) from U0 to U1, and the cycles off its first Hopf point
    if any (and kind == 'cycle'). Period doublings start the doubled branch (up to
    max_branches branches)."""
    t0 = time.perf_counter()
    ev0 = system.evaluations
    oo = options or default_options(system)
    co = continuation_options or ContinuationOptions()
    U0, U1 = float(U_range[0]), float(U_range[1])
    direction = 1.0 if U1 >= U0 else -1.0
    run = Run(system, (U0, U1), oo, co, progress)
    h = None

    def equilibria(first, last, y, detect, bent=False) -> Branch:
        """The branch of equilibria through y from first to last; bent: of a deflected
        state, whose folds at the hanging state are its pitchforks (without_pitchforks)."""
        origin = "deflected equilibrium" if bent else "equilibrium"
        sub = Run(system, (first, last), oo, replace(co, detect=detect), progress)
        sub.branches = run.branches
        problem, pt = sub.first_equilibrium(first, y, 1.0 if last >= first else -1.0)
        b = sub.new_branch(EQUILIBRIUM, origin=f"{origin} at U = {first:g}")
        sub.run_branch(problem, pt, b, co.ds_max, 1.0)
        if bent:
            without_pitchforks(b)
        return b

    if isinstance(start, Hopf):
        h = start
    elif isinstance(start, Orbit):
        problem, pt = run.cycle_from_orbit(start, direction)
        b = run.new_branch(CYCLE, origin=f"orbit at U = {start.U:g}")
        run.run_branch(problem, pt, b, co.ds, start.period)
    elif kind == EQUILIBRIUM or isinstance(start, Equilibrium) or system.linear_hopf is None:
        y = start.y if isinstance(start, Equilibrium) else y_eq
        line = equilibria(U0, U1, y, co.detect, isinstance(start, Equilibrium) and
                          deflected(start.y))  # fmt: skip
        hops = [b for b in line.bifurcations if b.kind == HOPF]
        if kind == CYCLE and hops:
            h = hopf(system, hops[0].U, hops[0].y0, options=oo)
    else:
        if rest is not None:
            equilibria(U0, U1, rest.y, co.detect, True)
        h = hopf(system, None, y_eq, options=oo)
        if min(U0, U1) < h.U:  # the hanging state up to the Hopf point, for the diagram
            equilibria(min(U0, U1), h.U, h.y, False)
    if h is not None and kind == CYCLE:
        # a Hopf point outside the range: the cycles are followed from it into the range
        run.lo, run.hi = min(run.lo, h.U), max(run.hi, h.U)
        problem, pt, T0 = run.first_cycle_from_hopf(h)
        b = run.new_branch(CYCLE, origin=f"{h.criticality} Hopf point at U = {h.U:.9g}")
        hrec = hopf_record(system, h, b.id)
        b.points.append(hrec)
        run.run_branch(problem, pt, b, co.ds, T0)
    # branch switching at the located bifurcations that start branches (kinds.Kind.switch)
    while run.queue and len(run.branches) < co.max_branches:
        sw = run.queue.pop(0)
        sw.kind.switch(run, sw)
    points = [p for br in run.branches for p in br.points]
    bifs = [bf.to_dict() for br in run.branches for bf in br.bifurcations]
    summary = [
        {"id": br.id, "kind": br.kind, "parent": br.parent, "origin": br.origin,
         "stop": br.stop, "period_multiple": br.period_multiple, "points": len(br.points),
         "rejected": dict(br.rejected)}
        for br in run.branches
    ]  # fmt: skip
    return Branches(
        hopf=h.to_dict() if h is not None else None, bifurcations=bifs, points=points,
        branches=summary, wall_s=time.perf_counter() - t0,
        evaluations=system.evaluations - ev0,
    )  # fmt: skip


def hopf_record(system: System, h: Hopf, branch: int) -> dict:
    T = 2.0 * math.pi / h.frequency
    figs = system.equilibrium_figures(h.y, h.U) | {"period": T}
    mu = np.exp(h.eigenvalues * T)
    k = int(np.argmin(np.abs(h.eigenvalues - 1j * h.frequency)))
    mu = np.delete(mu, k)
    mu = mu[by_modulus(mu)]
    # stable: cycles are born stable there and nothing else grows (a Hopf point of a state
    # that a real eigenvalue already destabilizes, as the buckled P = -20, is not)
    lam = h.eigenvalues
    pair = [int(np.argmin(np.abs(lam - 1j * h.frequency))),
            int(np.argmin(np.abs(lam + 1j * h.frequency)))]  # fmt: skip
    rest = np.delete(lam, pair)
    stable = h.criticality == SUPERCRITICAL and not np.any(rest.real > 0.0)
    return {"U": h.U} | figs | {
        "stable": stable, "multipliers": mu, "trivial_error": 0.0,
        "y0": h.y.copy(), "kind": HOPF_POINT, "branch": branch, "label": HOPF, "iterations": 0,
        "segments": 1, "eigenvalues": h.eigenvalues.copy(),
    }  # fmt: skip


def continue_branch(
    pipe=None,
    field=None,
    pattern=None,
    numerics=None,
    U_range=(6.0, 16.0),
    *,
    start=None,
    kind: str = CYCLE,
    options: OrbitOptions | None = None,
    continuation_options: ContinuationOptions | None = None,
    progress=None,
) -> Branches:
    """The bifurcation diagram of one pipe over U_range by continuation: the hanging state up
    to the Hopf point (U_cr of hmspipe.stability, refined on the nonlinear kernel), the
    cycles off it (or off `start`: an Orbit, or a periodic hmspipe.steady.SteadyState), and
    the branches that period doublings on them start. kind 'equilibrium' continues the
    equilibria (start: a state y, e.g. a deflected one of P < 0 or an inclined field). A
    branch that starts at a Hopf point outside U_range keeps its points on the way into it.
    For an inclined field (no linear U_cr) the Hopf point is found on the continued branch
    of deflected equilibria from U_range[0]; so is it for a buckled pipe whose hanging state
    never flutters from stability (deflected_start)."""
    system = pipe_system(pipe, field, pattern, numerics)
    oo = options or default_options(system)
    rest = None  # where a buckled pipe rests at U_range[0], a branch of its own
    if start is None and kind == CYCLE:
        found = deflected_start(system, U_range[0], oo)
        if system.linear_hopf is None:
            start = found  # the cycles are those off the deflected state's own Hopf point
        elif isinstance(found, Equilibrium):
            rest = found  # besides the hanging state's branch and the cycles off its onset
    if start is not None and hasattr(start, "status"):  # a SteadyState
        if start.status != "periodic" or start.state is None:
            raise OrbitError(f"a periodic steady state is needed, not {start.status!r}")
        start = shoot(system, start.state, start.period, start.U, options=oo)
    if kind == EQUILIBRIUM and start is not None and not isinstance(start, Equilibrium):
        start = equilibrium(system, U_range[0], start, options=oo)
    return continuation(
        system,
        U_range,
        start=start,
        kind=kind,
        options=oo,
        continuation_options=continuation_options,
        progress=progress,
        rest=rest,
    )


def deflected_start(system: System, U0: float, options: OrbitOptions):
    """Where a buckled pipe rests at U0, for a continuation of its cycles whose hanging state
    has no flutter onset in reach (pipe_system's linear_hopf None) and diverges at U0 (a real
    eigenvalue in the right half plane: P = -20, a field opposing the magnetization): not the
    hanging state, whose Hopf points (P = -20: U = 1.386) start only unstable cycles, but
    the state the pipe settles in, relaxed by hmspipe.steady.simulate from its perturbed
    rest. A deflected equilibrium (Equilibrium: its branch is continued, and the cycles off
    its first Hopf point), or a periodic steady state (an Orbit); None where the hanging
    state does not diverge at U0 or the motion does not settle (the hanging state's branch
    is then continued, as before)."""
    from ..steady import simulate

    hanging = equilibrium(system, U0, None, options=options, figures=False)
    lam = hanging.eigenvalues
    if not np.any((lam.real > 0.0) & (np.abs(lam.imag) <= 1e-9 * np.abs(lam))):
        return None
    m = system.model
    rest = simulate(m.pipe, m.field, m.pattern, m.numerics, U=U0)
    try:
        if rest.status == "periodic" and rest.state is not None:
            return shoot(system, rest.state, rest.period, U0, options=options)
        if rest.status == "static" and rest.state is not None and deflected(rest.state):
            return equilibrium(system, U0, rest.state, options=options)
    except OrbitError:
        return None
    return None


PITCHFORK_NEAR = 0.05  # a fold this close to the hanging state is its pitchfork


def without_pitchforks(branch: Branch) -> None:
    """Drop, from a branch of deflected equilibria, the folds where it meets the hanging
    state (its deflection there within PITCHFORK_NEAR of the hanging state's, relative to
    the branch's largest): they are the pitchforks of the hanging state's divergence, where
    the branch crosses the hanging state's and the extended system is singular, so the
    fold is located at a state still deflected (1.2 % at P = -10, N = 8) and its U is off by
    more than its ladder estimates (P = -10: 2.075349 at N = 8, 2.075415 +- 1.3e-6 at
    N = 18, where the linear regain of hmspipe.stability and the independent w-form are
    2.075430). That U is the linear crossing, which hmspipe stability reports to its own
    estimate. A fold of the deflected states themselves (P = -20: U = 3.609, 122 deg of
    167) is kept."""
    size = max((float(np.max(np.abs(p["y0"]))) for p in branch.points), default=0.0)
    keep = []
    for bf in branch.bifurcations:
        if bf.kind == FOLD and float(np.max(np.abs(bf.y0))) <= PITCHFORK_NEAR * size:
            branch.points[bf.index]["label"] = ""
        else:
            keep.append(bf)
    branch.bifurcations[:] = keep
