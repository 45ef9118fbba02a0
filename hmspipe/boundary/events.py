"""The special points along a curve, each located by the Illinois method on its test
function (folds in q, crossings at given q, Hopf-Hopf, zero-Hopf, Bogdanov-Takens, sign
changes of l1), and the first Lyapunov coefficient of a Hopf point."""

from __future__ import annotations

import math

import numpy as np

from .base import (
    BAUTIN,
    BOGDANOV_TAKENS,
    CROSSING,
    FOLD_CURVE,
    FOLD_IN_Q,
    HOPF_CURVE,
    HOPF_HOPF,
    ZERO_HOPF,
    Curve,
    CurvePoint,
)
from .defining import bogdanov_takens, newton, other_is_real, others_at, secant, tangent
from .pencil import Pencil


def event_tests(kind: str, pencil: Pencil, q_at=(), lyapunov=None) -> list:
    """(label, test) of every event a curve of `kind` is searched for; test(z, t, p) is the
    test function at z with tangent t, read from the point p where it is given (its stored
    others and l1) and computed at z where p is None."""
    tests = [(FOLD_IN_Q, lambda z, t, p: t[1])]
    tests += [(CROSSING, lambda z, t, p, qk=qk: z[1] - qk) for qk in q_at]
    tests.append(
        (
            HOPF_HOPF if kind == HOPF_CURVE else ZERO_HOPF,
            lambda z, t, p: p.others if p is not None else others_at(pencil, kind, z)[1],
        )
    )
    if lyapunov is not None and kind == HOPF_CURVE:
        tests.append((BAUTIN, lambda z, t, p: p.l1 if p is not None else lyapunov(z)))
    return tests


def point_vector(kind: str, p: CurvePoint) -> np.ndarray:
    """The unknowns of the defining system at p: (U, q, omega) on a Hopf curve, (U, q) on a
    fold curve."""
    return np.array([p.U, p.q] + ([p.omega] if kind == HOPF_CURVE else []))


def locate_between(dfn, za, ta, zb, S, test, fa: float, fb: float):
    """(z, tangent) of the zero of `test` between the curve's points za (tangent ta) and zb,
    where it changes sign (fa, fb): the Illinois method on the fraction of the chord, the
    curve re-solved across the chord at each; (None, None) where the corrector fails."""
    chord = (zb - za) / S
    n = chord / np.linalg.norm(chord)

    def on(s):
        ref = za + s * (zb - za)
        z = newton(dfn, ref, n, ref, S)
        return (None, None) if z is None else (z, tangent(dfn, z, S, ta))

    def f(s):
        z, t = on(s)
        return math.nan if z is None else test(z, t, None)

    return on(secant(f, 0.0, 1.0, fa, fb))


def locate_events(curve: Curve, dfn, pencil, S, q_at, lyapunov, U_range) -> None:
    """Between each two points: folds in q, crossings at q_at, Hopf-Hopf or zero-Hopf, and
    sign changes of l1, each located on the segment (the curve re-solved across the chord
    at the Illinois method's fraction); the located points join the curve with their label."""
    kind = curve.kind
    pts = curve.points
    if lyapunov is not None and kind == HOPF_CURVE:
        for p in pts:
            p.l1 = lyapunov(np.array([p.U, p.q, p.omega]))
    tests = event_tests(kind, pencil, q_at, lyapunov)
    extra = []
    for a, b in zip(pts, pts[1:], strict=False):
        za, zb = point_vector(kind, a), point_vector(kind, b)
        for label, test in tests:
            fa, fb = test(za, a.tangent, a), test(zb, b.tangent, b)
            if not (np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0):
                continue
            if label == CROSSING:  # q is known: Newton at that q from the chord's point
                z0 = za + fa / (fa - fb) * (zb - za)
                z0[1] = za[1] - fa  # q_k itself
                z = newton(dfn, z0, None)
                t = None if z is None else tangent(dfn, z, S, a.tangent)
            else:
                z, t = locate_between(dfn, za, a.tangent, zb, S, test, fa, fb)
            if z is None:
                continue
            if not (min(U_range) <= z[0] <= max(U_range)):
                continue
            n_un, top = others_at(pencil, kind, z)
            if label in (HOPF_HOPF, ZERO_HOPF):  # what crosses: a pair, or a real eigenvalue
                label = ZERO_HOPF if (kind == HOPF_CURVE) == other_is_real(pencil, kind, z) \
                    else HOPF_HOPF  # fmt: skip
                if kind == FOLD_CURVE and label == HOPF_HOPF:
                    label = BOGDANOV_TAKENS  # two real eigenvalues at 0 on a fold curve
                    bt = bogdanov_takens(pencil, float(z[0]), float(z[1]))
                    if bt is not None:
                        z = np.array(bt)
            p = CurvePoint(U=z[0], q=z[1], omega=z[2] if kind == HOPF_CURVE else 0.0,
                           tangent=t, unstable=n_un, others=top, label=label)  # fmt: skip
            if lyapunov is not None and kind == HOPF_CURVE:
                p.l1 = lyapunov(z)
            extra.append((a, p))
    for a, p in reversed(extra):
        curve.points.insert(curve.points.index(a) + 1, p)
    for p in curve.points:
        if p.label and p.label != CROSSING:
            curve.special.append({"kind": p.label, "U": p.U, "q": p.q, "omega": p.omega,
                                  "l1": p.l1})  # fmt: skip
    if kind == HOPF_CURVE and curve.points and curve.points[-1].omega <= 1e-9:
        last = curve.points[-1]
        curve.special.append({"kind": BOGDANOV_TAKENS, "U": last.U, "q": last.q, "omega": 0.0,
                              "l1": math.nan})  # fmt: skip


def lyapunov_of(pencil: Pencil):
    """z = (U, q, omega) -> the first Lyapunov coefficient of the hanging state at the Hopf
    point z (Kuznetsov's formula on the nonlinear kernel: orbits.first_lyapunov): negative
    for a soft (supercritical) onset, positive for a hard one."""
    from ..orbits import pipe_system
    from ..orbits.hopf_point import first_lyapunov

    def l1(z) -> float:
        U, q, om = float(z[0]), float(z[1]), float(z[2])
        system = pipe_system(*pencil.objects(q), pencil.numerics, linear=False)
        y = np.zeros(system.n)
        A = system.jacobian4(y, U)
        lam, V = np.linalg.eig(A)
        k = int(np.argmin(np.abs(lam - 1j * om)))
        v = V[:, k] / np.linalg.norm(V[:, k])
        lamT, W = np.linalg.eig(A.T)
        p = W[:, int(np.argmin(np.abs(lamT - lam[k].conj())))]
        p = p / np.conj(np.vdot(p, v))
        return first_lyapunov(system, y, U, A, float(lam[k].imag), v, p)

    return l1
