"""One boundary curve followed both ways by pseudo-arclength continuation of its defining
system, to the ends of the q and U ranges or to a Bogdanov-Takens point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import CROSSING, HOPF_CURVE, BoundaryError, Curve, CurvePoint
from .defining import Defining, bogdanov_takens, growth_slope, newton, others_at, tangent
from .events import locate_events
from .pencil import Pencil


@dataclass(frozen=True)
class CurveOptions:
    ds: float = 0.02  # first step along the arclength, in the scaled variables
    ds_min: float = 1e-7
    ds_max: float = 0.25
    max_points: int = 2000
    min_cos: float = 0.95  # a step whose tangent turns more than this is halved
    max_correction: float = 0.5  # and one whose corrector moves more than this times ds (a
    # jump to another branch: the S-shaped curves' two sides lie close near their folds)


def scales(z, q_range) -> np.ndarray:
    """Scaled variables: U and omega by their size, q by a tenth of its range."""
    qs = max(abs(q_range[1] - q_range[0]) / 10.0, 1e-12)
    out = [max(1.0, abs(z[0])), qs]
    return np.array(out + ([max(1.0, abs(z[2]))] if z.size == 3 else []))


def follow(pencil: Pencil, kind: str, start, q_range, U_range, q_at=(),
           options: CurveOptions | None = None, lyapunov=None) -> Curve:  # fmt: skip
    """The curve of `kind` through start = (U, q[, omega]) both ways, within q_range and
    U_range, with its special points and its points at the q values q_at; lyapunov: a
    function of a Hopf point z = (U, q, omega) -> l1 (None: not computed)."""
    opts = options or CurveOptions()
    dfn = Defining(pencil, kind)
    z0 = newton(dfn, np.asarray(start, float), None)
    if z0 is None:
        raise BoundaryError(f"no {kind} point near U = {start[0]:g}, q = {start[1]:g}")
    S = scales(z0, q_range)
    t0 = tangent(dfn, z0, S)
    if t0[1] < 0:
        t0 = -t0
    halves = []
    for sign in (1.0, -1.0):
        dfn.refresh_borders(z0)
        halves.append(march(dfn, kind, z0, sign * t0, S, q_range, U_range, opts))
    (fwd, why_f), (back, why_b) = halves
    pts = [(z, -t) for z, t in reversed(back[1:])] + fwd
    curve = Curve(kind=kind, points=[], stop=f"q falling: {why_b}; q rising: {why_f}")
    for z, t in pts:
        n_un, top = others_at(pencil, kind, z)
        curve.points.append(CurvePoint(U=z[0], q=z[1], omega=z[2] if kind == HOPF_CURVE else 0.0,
                                       tangent=t, unstable=n_un, others=top))  # fmt: skip
    for p in curve.points:
        if any(abs(p.q - qk) <= 1e-12 * max(1.0, abs(qk)) for qk in q_at):
            p.label = CROSSING
    locate_events(curve, dfn, pencil, S, q_at, lyapunov, U_range)
    for p in curve.points:
        if p.label:
            p.growth_slope = growth_slope(pencil, kind, p)
    return curve


def march(dfn, kind, z0, t, S, q_range, U_range, opts):
    out = [(z0.copy(), t.copy())]
    z, ds = z0, opts.ds
    qlo, qhi = min(q_range), max(q_range)
    ulo, uhi = min(U_range), max(U_range)
    stop = "max_points"
    while len(out) < opts.max_points:
        pred = z + ds * S * t
        znew = newton(dfn, pred, t, pred, S)
        tn = None if znew is None else tangent(dfn, znew, S, t)
        if znew is None or tn @ t < opts.min_cos or \
                np.linalg.norm((znew - pred) / S) > opts.max_correction * ds:  # fmt: skip
            ds *= 0.5
            if ds < opts.ds_min:
                stop = "the corrector failed"
                break
            dfn.refresh_borders(z)
            continue
        if kind == HOPF_CURVE and znew[2] <= 1e-9:  # omega through 0: the curve ends
            out.append(omega_zero(dfn, z, znew, S, t))
            stop = "omega -> 0 (Bogdanov-Takens)"
            break
        z, t = znew, tn
        out.append((z.copy(), t.copy()))
        if not (qlo <= z[1] <= qhi):
            stop = "the end of the q range"
            break
        if not (ulo <= z[0] <= uhi):
            stop = "the end of the U range"
            break
        ds = min(opts.ds_max, ds * 1.5)
        if len(out) % 8 == 0:
            dfn.refresh_borders(z)
    return out, stop


def omega_zero(dfn, za, zb, S, t_a):
    """(z, tangent) of the Bogdanov-Takens point where the Hopf curve's omega reaches 0
    between its points za and zb (omega(zb) <= 0 < omega(za); past the point the Hopf system
    goes on as its mirror image, omega -> -omega, turning back in (U, q)): from the chord's
    zero of omega, refined by bogdanov_takens (the chord's point where that fails), with
    za's tangent t_a (the mirror image's turn is no fold in q of the curve)."""
    f = float(za[2]) / (float(za[2]) - float(zb[2])) if za[2] != zb[2] else 1.0
    guess = za + f * (zb - za)
    bt = bogdanov_takens(dfn.p, float(guess[0]), float(guess[1]))
    z = guess.copy()
    if bt is not None and np.all(np.abs((np.array(bt) - guess[:2]) / S[:2]) <= 1.0):
        z[:2] = bt
    z[2] = 0.0
    return z, t_a.copy()
