"""What a continuation found (Branches), and the continuation of a system or of the pipe
from its Hopf point, from an orbit, or along its equilibria."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from .base import (
    CYCLE,
    EQUILIBRIUM,
    HOPF,
    HOPF_POINT,
    SUPERCRITICAL,
    ContinuationOptions,
    OrbitError,
    OrbitOptions,
    default_options,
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
) -> Branches:
    """Continue a branch of cycles or equilibria of `system` over U_range = (U0, U1);
    progress (optional) is called with every point as it is recorded.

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

    def equilibria(first, last, y, detect) -> Branch:
        sub = Run(system, (first, last), oo, replace(co, detect=detect), progress)
        sub.branches = run.branches
        problem, pt = sub.first_equilibrium(first, y, 1.0 if last >= first else -1.0)
        b = sub.new_branch(EQUILIBRIUM, origin=f"equilibrium at U = {first:g}")
        sub.run_branch(problem, pt, b, co.ds_max, 1.0)
        return b

    if isinstance(start, Hopf):
        h = start
    elif isinstance(start, Orbit):
        problem, pt = run.cycle_from_orbit(start, direction)
        b = run.new_branch(CYCLE, origin=f"orbit at U = {start.U:g}")
        run.run_branch(problem, pt, b, co.ds, start.period)
    elif kind == EQUILIBRIUM or isinstance(start, Equilibrium) or system.linear_hopf is None:
        y = start.y if isinstance(start, Equilibrium) else y_eq
        line = equilibria(U0, U1, y, co.detect)
        hops = [b for b in line.bifurcations if b.kind == HOPF]
        if kind == CYCLE and hops:
            h = hopf(system, hops[0].U, hops[0].y0, options=oo)
    else:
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
    return {"U": h.U} | figs | {
        "stable": h.criticality == SUPERCRITICAL, "multipliers": mu, "trivial_error": 0.0,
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
    of deflected equilibria from U_range[0]."""
    system = pipe_system(pipe, field, pattern, numerics)
    oo = options or default_options(system)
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
    )


def run_at(
    pipe, field, pattern, numerics, U_range, continuation_options=None, progress=None
) -> Branches:
    """One run of a ladder: the diagram at these numerics, which it carries (modes, basis)."""
    br = continue_branch(pipe, field, pattern, numerics, U_range,
                         continuation_options=continuation_options, progress=progress)  # fmt: skip
    br.modes, br.basis, br.numerics = numerics.modes, numerics.basis, numerics
    return br


def whole_run(pipe, field, pattern, U_range, continuation_options, numerics) -> Branches:
    """run_at with the numerics last: the whole run a Checks makes where it must (picklable,
    for a check made in another process)."""
    return run_at(pipe, field, pattern, numerics, U_range, continuation_options)


def continue_converged(
    pipe=None,
    field=None,
    pattern=None,
    numerics=None,
    U_range=(6.0, 16.0),
    *,
    target: float | None = None,
    truncation: bool = True,
    continuation_options: ContinuationOptions | None = None,
    progress=None,
    map_runs=None,
) -> Branches:
    """The bifurcation diagram with its truncation error (orbits.truncation), continued in
    whole at one N only (the reported run) and checked at two others (orbits.checks: the
    Hopf point, the checked cycles and the bifurcations, each found again there).

    With a target, on the Legendre basis: the run at N, where N is the larger of the N at
    which the linear U_cr and the steady state at the end of the range meet the target (the
    largest cycle needs the most modes; steady.simulate), checked at N - 4 and N - 2; N
    raised by 2 (a whole run again, the previous one now checked) until every estimate (the
    Hopf point's and each bifurcation's U, each cycle's figures) is below target
    (relative). With a fixed N (target None): the run at N, checked at N + 2 and N + 4
    (truncation False: the run at N alone). progress gets each point of a whole run with its
    N under 'modes' (where the runs are made in this process); map_runs(fn, jobs) ->
    results, e.g. runner.Pool.results, makes the checks at the two other N side by side
    (checks.checks(*job) each)."""
    from dataclasses import replace as _replace

    from .. import schema
    from ..convergence import target_numerics
    from ..params import Numerics
    from ..steady import FIGURES
    from . import checks as _checks
    from .truncation import annotate, check_points

    numerics = numerics or Numerics()
    scales = {k: schema.OUTPUT[k].scale for k in FIGURES}
    t0 = time.perf_counter()

    def run(num):
        def seen(p):
            if progress is not None:
                progress(p | {"modes": num.modes})

        return run_at(pipe, field, pattern, num, U_range, continuation_options, seen)

    if target is None and not truncation:
        return run(numerics)

    def at(modes):
        return _replace(base, modes=modes, quadrature=None)

    def checked(rep, others: list, wholes: dict) -> list:
        pts = check_points(rep)
        whole = run if map_runs is None else partial(whole_run, pipe, field, pattern, U_range,
                                                     continuation_options)  # fmt: skip
        jobs = [(pipe, field, pattern, num, rep, U_range, pts, continuation_options,
                 wholes.get(num.modes), whole) for num in others]  # fmt: skip
        made = [_checks.checks(*job) for job in jobs] if map_runs is None else \
            map_runs(_checks.checks, jobs)  # fmt: skip
        for c in made:
            if getattr(c, "whole", None) is not None:
                wholes[c.modes] = c.whole  # a fallback's whole run serves the next climb
        return made

    wholes: dict = {}  # the whole runs made, by N
    if target is None:
        base = numerics
        rep = run(numerics)
        others = [at(numerics.modes + k) for k in (2, 4) if numerics.modes + k <= schema.MAX_MODES]
        runs = [rep, *checked(rep, others, wholes)]
        summary = annotate(runs, [r.modes for r in runs], True, scales)
    else:
        from ..stability import LinearStability

        base = target_numerics(numerics)
        lin = LinearStability(pipe, field, pattern, base).converged(target)
        guess = max(lin.truncation_modes, _steady_modes(pipe, field, pattern, base, U_range,
                                                        target, lin.U_cr))  # fmt: skip
        modes = max(schema.FIRST_MODES, min(guess, schema.MAX_MODES) - 4) + 4
        rep = run(at(modes))
        while True:
            runs = [*checked(rep, [at(modes - 4), at(modes - 2)], wholes), rep]
            summary = annotate(runs, [r.modes for r in runs], False, scales)
            if summary["estimate"] <= target or modes + 2 > schema.MAX_MODES:
                break
            wholes[modes] = rep
            try:
                rep = run(at(modes + 2))
            except OrbitError as exc:  # the ladder ends here, its target not met: say why
                summary["stopped"] = f"the run at N = {modes + 2} failed: {exc}"
                break
            modes += 2
    failed = [f"the whole run at N = {r.modes} failed: {r.whole_failed}" for r in runs
              if getattr(r, "whole_failed", "")]  # fmt: skip
    if failed:
        summary["checks_failed"] = failed
    summary["target"] = target
    summary["met"] = target is None or summary["estimate"] <= target
    summary["wall_s"] = [r.wall_s for r in runs]
    rep.truncation = summary
    rep.wall_s = time.perf_counter() - t0
    return rep


STEADY_GUESSES = 8  # steady states across the range whose N the ladder starts from


def _steady_modes(pipe, field, pattern, numerics, U_range, target, U_cr=math.nan) -> int:
    """The ladder's guess of the N at which a branch converges: the largest N at which the
    steady state meets target at STEADY_GUESSES values of U evenly over the part of U_range
    above U_cr (0 for one that is not a converged cycle). Not the far end alone: the N the
    steady states need is not monotone in U (the uniform pipe at P = 40: 16 at U = 13 and
    14.4, 20 at 15, 18 at 16), and a guess below the N the cycles need costs a whole run."""
    from ..steady import simulate

    lo, hi = min(U_range), max(U_range)
    start = max(lo, U_cr) if math.isfinite(U_cr) and U_cr < hi else lo
    best = 0
    for k in range(1, STEADY_GUESSES + 1):
        U = start + (hi - start) * k / STEADY_GUESSES
        res = simulate(pipe, field, pattern, numerics, U=U, target=target)
        est = res.error_estimate
        if res.status == "periodic" and est is not None and est <= target:
            best = max(best, res.modes)
    return best
