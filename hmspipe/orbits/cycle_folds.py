"""The curve of folds of cycles in two parameters (U, q) that starts at a generalized Hopf
(Bautin) point: the edge of the band of hard flutter, where the stable hanging state and a
large stable cycle coexist (between this curve and the Hopf curve).

Beyond a generalized Hopf point the Hopf point is subcritical (l1 > 0): the cycles born
there are unstable and fold back, at U_fold < U_H, into the large stable cycles. The fold of
cycles at q is the point of the branch of cycles (x, U) at fixed q where the branch's
tangent has no U component (kinds' FOLD test). It is followed in q by natural-parameter
continuation of that condition: at each new q the cycle is corrected on the hyperplane
through the predicted fold normal to the last fold's tangent (Continuer.correct, the
shooting problem of shooting.Cycles), and the tangent's U component t_U is driven to zero
by the secant method along the branch's arclength (each trial one corrector step,
Continuer.step). The march starts from the fold that one-parameter continuation locates at
q_start (a subcritical Hopf point's branch, orbits.continuation) and goes towards the
Bautin point q_GH in steps even in rho = sqrt(|q - q_GH| / |q_start - q_GH|), in which the
fold's cycle is analytic (its amplitude is proportional to rho, U_H - U_fold to rho^4); it
ends at rho_min and the curve's last point is the Bautin point itself (amplitude 0). A fold
of the curve in q (a cusp of cycles) is not followed: the march stops there and says so.

The second Lyapunov coefficient l2 at the Bautin point follows from the curve: in
Kuznetsov's normal form (Elements of Applied Bifurcation Theory, 3rd ed., Sec. 8.3, with
the normalization <q, q> = 1, <p, q> = 1 of the Hopf point, hopf_point.Hopf)
r' = r (mu + omega l1 r^2 + omega l2 r^4), mu = Re lambda(U, q) the equilibrium's critical
growth rate, the fold of cycles is at r^2 = -l1 / (2 l2) and mu = omega l1^2 / (4 l2). So
each fold gives l2(q) = omega l1^2 / (4 mu(U_fold, q)) (l1, omega from the Hopf point at the
same q), which tends to l2(q_GH) linearly in q - q_GH: its extrapolation to q_GH from the two
folds nearest it is l2, and its distance from the nearest fold's value the error bound.
l2 < 0 is what makes the folds exist on the side where l1 > 0.

Nothing here knows the pipe: `system_at(q)` gives the System at q.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .base import FOLD, ContinuationOptions, OrbitError, OrbitOptions, default_options
from .continuer import Continuer, Point
from .equilibria import equilibrium
from .hopf_point import hopf
from .shooting import Cycles

STEPS = 8  # steps in rho from q_start to rho_min
RHO_MIN = 0.2  # the march ends at |q - q_GH| = RHO_MIN^2 |q_start - q_GH|
T_TOL = 1e-8  # the fold's |t_U| (tangent of unit weighted norm)
SECANT_ITER = 30


@dataclass
class CycleFold:
    """A fold of cycles at q: its U, the cycle there (start y0 on the section, period,
    figures), the Hopf point at the same q (U_hopf, frequency, l1), the equilibrium's
    critical growth rate at (U, q), the non-trivial multiplier nearest 1 (1 at a fold), and
    U's change at N + 2 (U_error, where estimated)."""

    q: float
    U: float
    period: float
    y0: np.ndarray
    figures: dict
    U_hopf: float
    frequency: float
    l1: float
    growth: float
    multiplier: complex
    U_error: float = math.nan
    point: Point | None = field(default=None, repr=False)
    segments: int = 1

    @property
    def l2(self) -> float:
        """The normal form's second Lyapunov coefficient from this fold (module)."""
        return self.frequency * self.l1**2 / (4.0 * self.growth)


@dataclass
class CycleFoldCurve:
    """The folds of cycles from q_start towards the Bautin point (U, q, frequency), the
    second Lyapunov coefficient there with its error bound, and why the march stopped."""

    folds: list
    bautin: dict
    l2: float
    l2_error: float
    stop: str
    wall_s: float = 0.0


def _fold_on_branch(cont: Continuer, a: Point, s1: float) -> tuple[Point, float] | None:
    """The fold of the branch through a: t_U = 0 by secant steps along the arclength, each
    from the last point (first trial s1), none longer than a quarter of the cycle's size in
    the weighted norm. Returns (point, d t_U / ds there) or None."""
    g_base = float(a.tangent[-1])
    if abs(g_base) <= T_TOL:
        return a, math.nan
    base = a
    n = cont.p.m * cont.p.n
    h_max = 0.25 * math.sqrt(float(np.sum(cont.W2[:n] * a.z[:n] ** 2)))
    ds = math.copysign(min(abs(s1), h_max), s1)
    for _ in range(SECANT_ITER):
        b = cont.step(base, ds)
        g = float(b.tangent[-1]) if b is not None else math.nan
        if not math.isfinite(g):
            ds *= 0.5
            if abs(ds) < 1e-12 * h_max:
                return None
            continue
        kappa = (g - g_base) / ds
        if abs(g) <= T_TOL:
            return b, kappa
        if not (math.isfinite(kappa) and kappa != 0.0):
            return None
        base, g_base = b, g
        ds = -g / kappa
        if abs(ds) > h_max:
            ds = math.copysign(h_max, ds)
        elif abs(ds) <= 1e-13 * h_max:
            return b, kappa
    return None


def _first_point(problem: Cycles, cont: Continuer, y0, T: float, U: float) -> Point:
    x = np.append(y0, T)
    R, DF, info = problem.linearize(x, U)
    z = np.append(x, U)
    t0 = cont.null_tangent(DF, np.ones(z.size))
    return cont.analyse(z, R, DF, info, (0, 1), t0)


def _problem(system, m: int, oo: OrbitOptions, co: ContinuationOptions, T: float):
    problem = Cycles(system, m, oo)
    return problem, Continuer(problem, co, T)


def _record(system, problem: Cycles, pt: Point, q: float, U_hopf_guess: float,
            oo: OrbitOptions, h=None) -> CycleFold:  # fmt: skip
    """A located fold with its cycle's figures, the Hopf point at q (h, where it is known
    already) and the growth rate."""
    seg, T = problem.split(pt.z[:-1])
    U = float(pt.z[-1])
    h = h if h is not None else hopf(system, U_hopf_guess, options=oo)
    eq = equilibrium(system, U, h.y, options=oo, figures=False)
    lam = np.linalg.eigvals(system.jacobian4(eq.y, U))
    crit = lam[int(np.argmin(np.abs(lam - 1j * h.frequency)))]
    mu = pt.data["floquet"].nontrivial
    near = complex(mu[int(np.argmin(np.abs(mu - 1.0)))]) if mu.size else complex(math.nan)
    return CycleFold(q=float(q), U=U, period=T, y0=seg[0].copy(),
                     figures=system.figures(seg, T, U, oo), U_hopf=h.U,
                     frequency=h.frequency, l1=h.l1, growth=float(crit.real),
                     multiplier=near, point=pt, segments=problem.m)  # fmt: skip


def fold_at_start(system, U_hopf: float, options: OrbitOptions | None = None,
                  continuation_options: ContinuationOptions | None = None,
                  span: float = 0.25) -> tuple:  # fmt: skip
    """The first fold of cycles on the branch from the subcritical Hopf point near U_hopf
    (one-parameter continuation over [U_H (1 - span), U_H (1 + span / 10)]): (problem,
    continuer, point) at the fold, or OrbitError where the Hopf point is not subcritical or
    its branch has no fold in that range."""
    oo = options or default_options(system)
    h = hopf(system, U_hopf, options=oo)
    if not h.l1 > 10.0 * h.l1_error:
        raise OrbitError(f"the Hopf point at U = {h.U:.6g} is not subcritical "
                         f"(l1 = {h.l1:.2e}): no fold of cycles starts there")  # fmt: skip
    from .branches import continuation

    co = replace(continuation_options or ContinuationOptions(), switch_period_doubling=False,
                 max_branches=1)  # fmt: skip
    br = continuation(system, (h.U * (1.0 - span), h.U * (1.0 + 0.1 * span)), start=h,
                      options=oo, continuation_options=co)  # fmt: skip
    folds = [b for b in br.bifurcations if b["kind"] == FOLD and b["branch"] == 0]
    if not folds:
        raise OrbitError(f"no fold of cycles below the subcritical Hopf point at U = {h.U:.6g}")
    f = folds[0]
    rec = br.branch_points(0)[f["index"]]
    m = int(rec.get("segments") or 1)
    problem, cont = _problem(system, 1, oo, co, f["period"])
    if m > 1:
        problem, x = problem.resegment(np.append(f["y0"], f["period"]), f["U"], m)
        cont = Continuer(problem, co, f["period"])
        a = _first_point(problem, cont, x[:-1], float(x[-1]), f["U"])
    else:
        a = _first_point(problem, cont, f["y0"], f["period"], f["U"])
    found = _fold_on_branch(cont, a, 1e-3)
    if found is None:
        raise OrbitError(f"the fold of cycles near U = {f['U']:.6g} could not be refined")
    return problem, cont, found[0], found[1], h


def cycle_fold_curve(
    system_at: Callable[[float], object],
    q_start: float,
    bautin: dict,
    hopf_at: Callable[[float], float],
    *,
    q_at=(),
    steps: int = STEPS,
    rho_min: float = RHO_MIN,
    options: OrbitOptions | None = None,
    continuation_options: ContinuationOptions | None = None,
) -> CycleFoldCurve:
    """The folds of cycles from q_start (where the Hopf point is subcritical) towards the
    generalized Hopf point bautin = {U, q, omega} (module docstring); hopf_at(q): a guess of
    the Hopf point's U at q (the Hopf curve's); q_at: values of q between the two where a
    fold is also located. Raises OrbitError where no fold is found at q_start."""
    t0 = time.perf_counter()
    q_b = float(bautin["q"])
    d0 = float(q_start) - q_b
    if d0 == 0.0:
        raise OrbitError("q_start is the generalized Hopf point itself")
    system = system_at(q_start)
    oo = options or default_options(system)
    co = continuation_options or ContinuationOptions()
    problem, cont, pt, kappa, h = fold_at_start(system, hopf_at(q_start), oo, co)
    folds = [_record(system, problem, pt, q_start, hopf_at(q_start), oo, h)]
    rhos = [1.0]
    marks = sorted(((math.sqrt((x - q_b) / d0), float(x)) for x in q_at
                    if 0.0 < (x - q_b) / d0 < 1.0 and math.sqrt((x - q_b) / d0) > rho_min),
                   reverse=True)  # fmt: skip
    drho = (1.0 - rho_min) / steps
    stop = f"{q_b + d0 * rho_min**2:.6g}: the end of the march towards the generalized Hopf point"
    while rhos[-1] > rho_min + 1e-12:
        rho = max(rhos[-1] - drho, rho_min)
        q = q_b + d0 * rho * rho
        if marks and marks[0][0] >= rho - 1e-12:
            rho, q = marks[0]  # a q asked for, exactly
        z1 = folds[-1].point.z
        if len(folds) >= 2:
            z0 = folds[-2].point.z
            z_pred = z1 + (z1 - z0) * (rho - rhos[-1]) / (rhos[-1] - rhos[-2])
        else:
            z_pred = z1.copy()
        system = system_at(q)
        problem, cont = _problem(system, problem.m, oo, co, float(z1[-2]))
        last = folds[-1].point
        res = cont.correct(z_pred, last.tangent, None)
        found = None
        if res is not None:
            z, R, DF, info, it = res
            a = cont.analyse(z, R, DF, info, it, last.tangent)
            s1 = -a.tangent[-1] / kappa if math.isfinite(kappa) and kappa else 1e-3
            found = _fold_on_branch(cont, a, s1)
        if found is None:
            if drho < (1.0 - rho_min) / (16 * steps):
                stop = f"{q:.6g}: the fold of cycles was lost (a cusp of cycles, or a fold in q)"
                break
            drho *= 0.5
            continue
        pt, k = found
        kappa = k if math.isfinite(k) else kappa
        folds.append(_record(system, problem, pt, q, hopf_at(q), oo))
        rhos.append(rho)
        if marks and marks[0][1] == q:
            marks.pop(0)
    l2, l2_err = _second_lyapunov(folds, rhos)
    return CycleFoldCurve(folds=folds, bautin=dict(bautin) | {"l2": l2, "l2_error": l2_err},
                          l2=l2, l2_error=l2_err, stop=stop,
                          wall_s=time.perf_counter() - t0)  # fmt: skip


def _second_lyapunov(folds: list, rhos: list) -> tuple[float, float]:
    """l2 at the Bautin point: each fold's l2(q), linear in q - q_GH ~ rho^2, extrapolated
    to rho = 0 from the two folds nearest it; its error bound the extrapolation's distance
    from the nearest fold's value (module docstring)."""
    if len(folds) < 2:
        v = folds[0].l2 if folds else math.nan
        return v, math.inf
    (ra, a), (rb, b) = sorted(zip(rhos, folds, strict=True), key=lambda t: t[0])[:2]
    x, y = ra * ra, rb * rb
    l2 = a.l2 - x * (b.l2 - a.l2) / (y - x)
    return float(l2), float(abs(l2 - a.l2))


def pad_state(z: np.ndarray, n_from: int, n_to: int, m: int) -> np.ndarray:
    """A shooting point [x_0 .. x_{m-1}, T, U] of y = [p, p'] with n_from modes as one of
    n_to >= n_from modes (hierarchical bases: the new coefficients 0)."""
    seg = z[: m * 2 * n_from].reshape(m, 2, n_from)
    out = np.zeros((m, 2, n_to))
    out[:, :, :n_from] = seg
    return np.concatenate([out.ravel(), z[m * 2 * n_from :]])


def fold_error(fold: CycleFold, system_fine, n_from: int, n_to: int,
               options: OrbitOptions | None = None,
               continuation_options: ContinuationOptions | None = None) -> float:  # fmt: skip
    """|U_fold at n_to modes - U_fold| at the same q: the fold re-located on the finer System
    from this fold's cycle and tangent (padded); inf where it is not found there."""
    oo = options or default_options(system_fine)
    co = continuation_options or ContinuationOptions()
    pt = fold.point
    m = fold.segments
    z = pad_state(pt.z, n_from, n_to, m)
    tau = pad_state(pt.tangent, n_from, n_to, m)
    problem, cont = _problem(system_fine, m, oo, co, fold.period)
    res = cont.correct(z, tau, None)
    if res is None:
        return math.inf
    zc, R, DF, info, it = res
    a = cont.analyse(zc, R, DF, info, it, tau)
    found = _fold_on_branch(cont, a, 1e-3 if a.tangent[-1] > 0 else -1e-3)
    return math.inf if found is None else abs(float(found[0].z[-1]) - fold.U)
