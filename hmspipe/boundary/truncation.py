"""The truncation error of a curve's special points (issue 20, item 2): each located again
on the curve at N + 2, and its change of U and q recorded as its error (`U_error`,
`q_error`, as the crossings' `U_error`). A special point the finer curve does not have near
its place (the test function keeps its sign over REACH points either side) is vanishing
there: its errors are inf, and the text, the store and the figure say it.

Hopf-Hopf, zero-Hopf, generalized Hopf points and folds in q are found again between the
coarse curve's neighbours of the point, each re-solved on the finer defining system across
its own tangent, by the test function that found the point (events.event_tests) and the same
Illinois search (events.locate_between); a Bogdanov-Takens point by its own system
(defining.bogdanov_takens) from the coarse point.
"""

from __future__ import annotations

import math

import numpy as np

from .base import BOGDANOV_TAKENS, HOPF_HOPF, ZERO_HOPF, Curve
from .curves import scales
from .defining import Defining, bogdanov_takens, newton, tangent
from .events import event_tests, locate_between, point_vector
from .pencil import Pencil

REACH = 3  # the coarse curve's points either side of a special point searched at N + 2


def special_errors(curve: Curve, fine: Pencil, q_range, lyapunov=None) -> None:
    """Record U_error and q_error (the change at the finer pencil `fine`, inf where the point
    is not found there) on every special point of `curve`; lyapunov: l1 at `fine` (a
    function of z = (U, q, omega), events.lyapunov_of), needed for the generalized Hopf
    points (their errors are nan without it)."""
    kind = curve.kind
    tests = dict(event_tests(kind, fine, (), lyapunov))
    tests[ZERO_HOPF] = tests[HOPF_HOPF] = tests.get(HOPF_HOPF, tests.get(ZERO_HOPF))
    dfn = Defining(fine, kind)
    for sp in curve.special:
        if sp["kind"] != BOGDANOV_TAKENS and sp["kind"] not in tests:
            sp["U_error"] = sp["q_error"] = math.nan
            continue
        try:
            z = _relocate_special(curve, sp, dfn, fine, tests, q_range)
        except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
            z = None  # a finer system too singular to solve there: not found either
        sp["found_at_finer_N"] = z is not None  # JSON has no inf: said in words too
        if z is None:
            sp["U_error"] = sp["q_error"] = math.inf
        else:
            sp["U_error"], sp["q_error"] = abs(z[0] - sp["U"]), abs(z[1] - sp["q"])


def _relocate_special(curve, sp, dfn, fine, tests, q_range):
    """sp located at the finer pencil (z, or None where it is not found there)."""
    if sp["kind"] == BOGDANOV_TAKENS:
        z = bogdanov_takens(fine, float(sp["U"]), float(sp["q"]))
        if z is None:  # a fold curve's, found as a second real eigenvalue through 0
            z = _relocate(curve, sp, dfn, tests[ZERO_HOPF], q_range)
        return z
    return _relocate(curve, sp, dfn, tests[sp["kind"]], q_range)


def _relocate(curve: Curve, sp: dict, dfn: Defining, test, q_range):
    """The zero of `test` on the finer curve between the coarse curve's neighbours of the
    special point sp, the nearest pair first (up to REACH either side); None if none."""
    kind, pts = curve.kind, curve.points
    k = next((i for i, p in enumerate(pts) if p.label == sp["kind"] and p.U == sp["U"] and
              p.q == sp["q"]), None)  # fmt: skip
    if k is None:
        return None
    S = scales(point_vector(kind, pts[k]), q_range)

    def finer(p):
        """p re-solved at N + 2 across its own tangent, with its tangent there."""
        z0 = point_vector(kind, p)
        z = newton(dfn, z0, p.tangent, z0, S)
        return (None, None) if z is None else (z, tangent(dfn, z, S, p.tangent))

    for r in range(1, REACH + 1):
        a, b = pts[max(k - r, 0)], pts[min(k + r, len(pts) - 1)]
        if a is b:
            continue
        (za, ta), (zb, tb) = finer(a), finer(b)
        if za is None or zb is None:
            continue
        fa, fb = test(za, ta, None), test(zb, tb, None)
        if math.isfinite(fa) and math.isfinite(fb) and fa * fb < 0:
            z, _ = locate_between(dfn, za, ta, zb, S, test, fa, fb)
            if z is not None:
                return z
    return None
