"""The bifurcation diagram with its truncation error: the ladder of runs at several N
(orbits.truncation reads them): the reported run continued in whole (orbits.branches), the
others checked (orbits.checks), and where the ladder starts and how it climbs."""

from __future__ import annotations

import math
import time
from functools import partial

from .base import ContinuationOptions, OrbitError
from .branches import Branches, continue_branch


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

    With a target, on the Legendre basis: the run at N, where N is the largest of the N at
    which the linear U_cr and the steady states across the range meet the target
    (_steady_modes), checked at N - 4 and N - 2; N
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

    def checked(rep, others: list) -> list:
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
        runs = [rep, *checked(rep, others)]
        summary = annotate(runs, [r.modes for r in runs], True, scales)
    else:
        from ..stability import LinearStability

        base = target_numerics(numerics)
        lin_modes, U_cr = 0, math.nan  # an inclined field: no linear U_cr about theta = 0
        if field is None or field.angle == 0.0:
            lin = LinearStability(pipe, field, pattern, base).converged(target)
            lin_modes, U_cr = lin.truncation_modes, lin.U_cr
        guess = max(lin_modes, _steady_modes(pipe, field, pattern, base, U_range, target, U_cr))
        modes = max(schema.FIRST_MODES, min(guess, schema.MAX_MODES) - 4) + 4
        rep = run(at(modes))
        while True:
            runs = [*checked(rep, [at(modes - 4), at(modes - 2)]), rep]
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
