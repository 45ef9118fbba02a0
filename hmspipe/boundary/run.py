"""The entry points: every boundary curve over a q range from the crossings at seed values
of q (boundaries), and the same converged, with the change of every crossing and every
special point at N + 2 (converged_boundaries)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..params import Field, Numerics, Pattern, Pipe
from .base import (
    CROSSING,
    CYCLE_FOLD_CURVE,
    FOLD_CURVE,
    HOPF_CURVE,
    Boundaries,
    BoundaryError,
    Curve,
)
from .curves import CurveOptions, follow
from .defining import Defining, newton
from .events import lyapunov_of
from .hard_flutter import cycle_fold_curves, cycle_fold_errors
from .pencil import Pencil
from .regions import stability_regions
from .truncation import special_errors

SEED_XTOL = 1e-2  # a seed's crossings: only starts for Newton on the defining system
SEEDS = 5  # q values, evenly over the range, where every crossing starts a curve


def default_seeds(lo: float, hi: float, q_at=()) -> list:
    """Where the curves are started: SEEDS values evenly over [lo, hi] (a curve that crosses
    none of them within the U range is not found), and the q values asked for where they
    are no more than SEEDS (each seed costs a U_cr search, a ladder with a target)."""
    extra = [float(x) for x in q_at] if len(q_at) <= SEEDS else []
    out: list = []
    for x in sorted(extra + np.linspace(lo, hi, SEEDS).tolist()):  # one of each value
        if not out or abs(x - out[-1]) > 1e-12 * max(1.0, abs(x)):
            out.append(x)
    return out


def boundaries(pipe: Pipe, field_: Field, pattern: Pattern, numerics: Numerics, q: str,
               q_range, U_range=(0.0, 30.0), q_at=(), seeds=None, lyapunov: bool = True,
               options: CurveOptions | None = None, starts=None, regions: bool = False,
               cycle_folds: bool = False) -> Boundaries:  # fmt: skip
    """The Hopf and fold curves of the hanging state in (U, q) over q_range: each started
    from the crossings (stability.every_crossing) at the seed values of q (default:
    default_seeds; starts: {seed: crossings} found already, at this N or near
    it), a crossing already on a traced curve skipped; the curves' points at q_at and at the
    seeds labelled as crossings; regions: also the grid of stability_regions (for a
    figure's shading); cycle_folds (with lyapunov): also the curves of folds of cycles from
    the generalized Hopf points (cycle_fold_curves), their points at q_at labelled."""
    import time

    from ..stability import LinearStability

    t0 = time.perf_counter()
    lo, hi = float(min(q_range)), float(max(q_range))
    seeds = default_seeds(lo, hi, q_at) if seeds is None else list(seeds)
    marks = sorted(set(float(x) for x in list(q_at) + seeds))
    pencil = Pencil(pipe, field_, pattern, numerics, q, (lo, hi))
    l1 = lyapunov_of(pencil) if lyapunov else None
    curves: list[Curve] = []

    def at_seed(qs) -> list:
        """Each crossing at the seed qs on its defining system at this N: from `starts`
        (crossings at or near this N), or from a scan at this N where there are none or
        Newton fails from one of them."""
        given = starts.get(qs) if starts is not None else None
        for found in ([given] if given is not None else []) + [None]:
            if found is None:
                ls = LinearStability(*pencil.objects(qs), numerics)
                found = ls.critical_flow_velocity(U_max=max(U_range)).crossings
            out = []
            for cr in found:
                kind = FOLD_CURVE if cr.kind == "divergence" else HOPF_CURVE
                guess = (cr.U, qs, cr.frequency) if kind == HOPF_CURVE else (cr.U, qs)
                out.append((kind, newton(Defining(pencil, kind), np.asarray(guess, float), None)))
            if all(z is not None for _, z in out):
                break
        return [(kind, z) for kind, z in out if z is not None]

    for qs in seeds:
        for kind, start in at_seed(qs):
            known = any(c.kind == kind and any(abs(p.U - start[0]) <= 1e-6 * max(1.0, p.U)
                                               for p in c.at_q(qs)) for c in curves)  # fmt: skip
            if known or not (min(U_range) <= start[0] <= max(U_range)):
                continue
            try:
                curves.append(follow(pencil, kind, start, (lo, hi), U_range, marks, options,
                                     l1 if kind == HOPF_CURVE else None))  # fmt: skip
            except BoundaryError:
                continue
    if cycle_folds and l1 is not None:
        curves += cycle_fold_curves(pencil, curves, (lo, hi), q_at)
    from ..params import as_dict

    regions = stability_regions(pencil, (lo, hi), U_range) if regions else None
    return Boundaries(q=q, q_range=(lo, hi), U_range=tuple(U_range), curves=curves,
                      seeds=seeds, inputs=as_dict(pipe, field_, pattern) | {
                          "modes": numerics.modes, "basis": numerics.basis},
                      wall_s=time.perf_counter() - t0, regions=regions)  # fmt: skip


def _seed_ladder(pen: Pencil, base: Numerics, s: float, target: float, u_max: float,
                 first_modes: int) -> tuple[list, int]:  # fmt: skip
    """(every crossing, N) at the seed q = s: stability's ladder (N raised by 2 until the
    tail from the last two changes of U_cr is below target |U_cr|, from first_modes), its
    first rung a scan and each later one Newton on the defining system from the last
    rung's U_cr (q held); then every crossing by a scan at the last rung but one, N - 2
    (where U_cr is already within target of N's: convergence.tail_estimate is never below
    the last change), each only to SEED_XTOL, for it is a start of Newton at N in
    boundaries() (which scans at N where Newton fails from one). Where that scan's first
    loss is not the ladder's U_cr (a lower crossing came in) or Newton fails, stability's
    ladder of scans decides."""
    from .. import schema
    from ..convergence import U_NOISE, tail_estimate
    from ..crossings import DIVERGENCE, LOSS, every_crossing
    from ..stability import STABLE, LinearStability

    objs = pen.objects(s)
    num = replace(base, modes=max(base.modes, int(first_modes)), quadrature=None)

    def scans():
        r = LinearStability(*objs, base).converged(target, U_max=u_max, first_modes=first_modes,
                                                   crossing_xtol=1e-6)  # fmt: skip
        return r.crossings, r.truncation_modes

    first = LinearStability(*objs, num)._critical(u_max, schema.DU, schema.XTOL)
    if first.kind == STABLE:
        return scans()
    kind = FOLD_CURVE if first.kind == DIVERGENCE else HOPF_CURVE
    z = np.array([first.U_cr, s] + ([first.frequency] if kind == HOPF_CURVE else []))
    changes: list[float] = []
    while True:
        if num.modes + 2 > schema.MAX_MODES:
            return scans()
        below, z_below = num, z
        num = replace(num, modes=num.modes + 2, quadrature=None)
        zn = newton(Defining(Pencil(*objs, num, pen.q), kind), z, None)
        if zn is None:
            return scans()
        changes.append(abs(zn[0] - z[0]))
        z = zn
        if len(changes) >= 2 and tail_estimate(changes[-2], changes[-1], num.modes - 2,
                                                num.modes, U_NOISE * abs(z[0])) \
                <= target * abs(z[0]):  # fmt: skip
            break
    ls = LinearStability(*objs, below)
    found = every_crossing(ls, *ls.scan(u_max, schema.DU), SEED_XTOL)
    if not found or found[0].direction != LOSS or \
            abs(found[0].U - z_below[0]) > 5.0 * SEED_XTOL:  # fmt: skip
        return scans()
    return found, num.modes


def converged_boundaries(
    pipe: Pipe,
    field_: Field,
    pattern: Pattern,
    numerics: Numerics,
    q: str,
    q_range,
    target: float | None = None,
    **kw,
) -> Boundaries:
    """boundaries() with their truncation error: with a target, on the Legendre basis at the
    largest N at which U_cr meets the target at the seeds (stability's ladder, each seed's
    from the N of the seeds before it, its crossings refined by the curves' Newton); then every
    crossing of every curve, and every fold of cycles, re-solved at N + 2 (q held) and its
    U's change stored as `U_error` on the point (inf where it is not found there); every
    special point located again at N + 2, its changes of U and q stored as `U_error` and
    `q_error` on its record (truncation.special_errors)."""
    import time

    from ..convergence import target_numerics

    t0 = time.perf_counter()
    lo, hi = float(min(q_range)), float(max(q_range))
    seeds = kw.get("seeds") or default_seeds(lo, hi, kw.get("q_at", ()))
    kw["seeds"] = seeds
    if target is not None:
        base = target_numerics(numerics)
        pen = Pencil(pipe, field_, pattern, base, q)
        u_max = max(kw.get("U_range", (0.0, 30.0)))
        starts, modes = {}, base.modes
        for s in seeds:  # each ladder from where the last ended, less the two rungs it needs
            starts[s], n = _seed_ladder(pen, base, s, target, u_max, modes - 4)
            modes = max(modes, n)
        numerics = replace(base, modes=modes, quadrature=None)
        kw["starts"] = starts  # Newton takes them to N
    out = boundaries(pipe, field_, pattern, numerics, q, (lo, hi), **kw)
    finer = replace(numerics, modes=numerics.modes + 2, quadrature=None)
    fine = Pencil(pipe, field_, pattern, finer, q, (lo, hi))
    fine_l1 = lyapunov_of(fine) if kw.get("lyapunov", True) else None
    for c in out.curves:
        if c.kind == CYCLE_FOLD_CURVE:
            cycle_fold_errors(c, fine, numerics.modes)
            continue
        dfn = Defining(fine, c.kind)
        for p in c.points:
            if p.label != CROSSING:
                continue
            z0 = np.array([p.U, p.q] + ([p.omega] if c.kind == HOPF_CURVE else []))
            dfn.borders = None
            z = newton(dfn, z0, None)
            p.U_error = abs(z[0] - p.U) if z is not None else math.inf
        special_errors(c, fine, (lo, hi), fine_l1)
    out.inputs |= {"modes": numerics.modes, "basis": numerics.basis, "target": target}
    out.wall_s = time.perf_counter() - t0
    return out
