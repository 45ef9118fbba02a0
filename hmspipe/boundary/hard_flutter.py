"""The curves of folds of cycles from the generalized Hopf points of the Hopf curves
(orbits.cycle_folds on the pipe at each q), the edge of the band of hard flutter, with
their change at N + 2."""

from __future__ import annotations

import math

import numpy as np

from .base import BAUTIN, CROSSING, CYCLE_FOLD_CURVE, HOPF_CURVE, Curve, CurvePoint
from .pencil import Pencil


def _hard_stretch(points: list, i: int):
    """The points of a Hopf curve from its generalized Hopf point points[i] into the side
    where l1 > 0, while q moves one way, l1 stays positive and the curve bounds the stable
    state; and the q where the folds of cycles are started: the stretch's end, or midway to
    the next generalized Hopf point. None where there is no such side."""
    for step in (1, -1):
        j = i + step
        if not (0 <= j < len(points)) or not points[j].l1 > 0 or points[j].q == points[i].q:
            continue
        sense = math.copysign(1.0, points[j].q - points[i].q)
        out, next_gh = [points[i]], None
        while 0 <= j < len(points):
            p = points[j]
            if (p.q - out[-1].q) * sense <= 0.0 or p.unstable != 0:
                break
            if not p.l1 > 0:
                next_gh = p
                break
            out.append(p)
            j += step
        if len(out) < 2:
            return None
        q_end = out[-1].q if next_gh is None else 0.5 * (points[i].q + next_gh.q)
        return out, q_end
    return None


def cycle_fold_curves(pencil: Pencil, curves: list, q_range, q_at=(), options=None) -> list:
    """From each generalized Hopf point of a Hopf curve where it bounds the stable state,
    the curve of folds of cycles into the side where the onset is hard
    (orbits.cycle_folds.cycle_fold_curve, started at the far end of that side's stretch of
    the Hopf curve within q_range, or midway to the next generalized Hopf point): the edge
    of the bistable band between it and the Hopf curve. Its last point is the generalized
    Hopf point, whose special record gets the second Lyapunov coefficient l2 (and
    l2_error), or the reason why no fold was found (`cycle_folds`)."""
    from ..orbits import pipe_system
    from ..orbits.base import OrbitError
    from ..orbits.cycle_folds import cycle_fold_curve

    def system_at(q):
        return pipe_system(*pencil.objects(q), pencil.numerics, linear=False)

    def same(a, b):
        return abs(a - b) <= 1e-12 * max(1.0, abs(b))

    out = []
    for c in curves:
        if c.kind != HOPF_CURVE:
            continue
        for i, gh in enumerate(c.points):
            if gh.label != BAUTIN or gh.unstable != 0:
                continue
            sp = next((x for x in c.special if x["kind"] == BAUTIN and same(x["q"], gh.q)), {})
            found = _hard_stretch(c.points, i)
            if found is None:
                sp["cycle_folds"] = "no stretch of hard onset that bounds the stable state"
                continue
            pts, q_start = found
            q_start = min(max(q_start, min(q_range)), max(q_range))
            order = np.argsort([p.q for p in pts])
            qs = np.array([pts[k].q for k in order])
            Us = np.array([pts[k].U for k in order])
            try:
                cur = cycle_fold_curve(system_at, q_start,
                                       {"U": gh.U, "q": gh.q, "omega": gh.omega},
                                       lambda q, qs=qs, Us=Us: float(np.interp(q, qs, Us)),
                                       q_at=q_at, options=options)  # fmt: skip
            except OrbitError as exc:
                sp["cycle_folds"] = str(exc)
                continue
            sp["l2"], sp["l2_error"] = cur.l2, cur.l2_error
            points = [CurvePoint(U=f.U, q=f.q, omega=2.0 * math.pi / f.period, tangent=None,
                                 unstable=0, others=math.nan,
                                 label=CROSSING if any(same(f.q, x) for x in q_at) else "",
                                 amplitude=f.figures.get("theta_tip_max_deg", math.nan))
                      for f in cur.folds]  # fmt: skip
            points.append(CurvePoint(U=gh.U, q=gh.q, omega=gh.omega, tangent=None, unstable=0,
                                     others=math.nan, label=BAUTIN, amplitude=0.0))  # fmt: skip
            out.append(Curve(CYCLE_FOLD_CURVE, points, stop=(
                f"{pencil.q} = {q_start:.6g}: started on the branch of cycles from the Hopf "
                f"point; {pencil.q} = {cur.stop}"), folds=cur.folds))  # fmt: skip
    return out


def cycle_fold_errors(c: Curve, fine: Pencil, modes: int) -> None:
    """Each fold of cycles of c re-located at N + 2 at its q (orbits.cycle_folds.fold_error),
    its U's change stored as U_error (inf where it is not found there)."""
    from ..orbits import pipe_system
    from ..orbits.cycle_folds import fold_error

    for p, f in zip(c.points, c.folds, strict=False):
        system = pipe_system(*fine.objects(f.q), fine.numerics, linear=False)
        p.U_error = fold_error(f, system, modes, fine.numerics.modes)
