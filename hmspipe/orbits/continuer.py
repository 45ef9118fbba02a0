"""Pseudo-arclength continuation of one problem (cycles or equilibria): the tangent
predictor, the corrector (quasi_newton on an ExtendedSystem: Broyden steps with fresh
linearizations, or Newton where a problem's linearization costs a few of its residuals),
Newton at fixed U, and the locator of a bifurcation between two points (after
BifurcationKit's Contbase)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import kinds
from .base import CYCLE, ContinuationOptions, OrbitError, solve
from .spectra import eigen, floquet


@dataclass
class Point:
    """A converged point of a branch (internal)."""

    z: np.ndarray
    DF: np.ndarray
    info: dict
    tangent: np.ndarray
    iterations: tuple  # (Broyden iterations, linearizations) of its corrector
    data: dict  # floquet / eigenvalues and the tests
    bend: np.ndarray | None = None  # d(tangent)/ds from the point before (Continuer.step)


def weights_of(problem, T_scale):
    w = problem.weights()
    if problem.kind == CYCLE:
        w = np.concatenate([w, [1.0 / max(T_scale, 1e-12)]])
    return np.concatenate([w, [1.0]])


def newton_corrector(problem) -> bool:
    """Whether the problem is corrected with Newton (newton_iteration) rather than Broyden:
    its linearization is cheap (Cycles.newton_corrector; equilibria and the others: no)."""
    return bool(getattr(problem, "newton_corrector", False))


class ExtendedSystem:
    """G(z) = [F(z); the arclength condition tau . W (z - z_pred)] (or [F(z); U - U_fixed])
    of one corrector solve, and the count of its residuals (quasi-Newton steps) and
    linearizations, which the solve reports."""

    def __init__(self, problem, W2, z_pred, tau, U_fixed=None, final_linearization=True):
        self.p, self.z_pred, self.U_fixed = problem, z_pred, U_fixed
        # False: a point wanted for its state alone (no multipliers) is accepted on the
        # Broyden Jacobian once its step is below stall_tol (orbits.checks)
        self.final_linearization = final_linearization
        self.max_step = math.inf  # a larger Newton step (relative) is cut to it, or relinearized
        # Newton (a linearization at every iterate) where the problem's linearization is
        # cheap (newton_corrector) and the point is wanted with its own multipliers
        self.newton = final_linearization and newton_corrector(problem)
        if U_fixed is None:
            self.row = tau * W2
        else:
            self.row = np.zeros(z_pred.size)
            self.row[-1] = 1.0
        self.quasi = self.full = 0

    def value(self, R, z):
        """G(z) from F(z) = R."""
        g = float(self.row @ (z - self.z_pred)) if self.U_fixed is None else z[-1] - self.U_fixed
        return np.append(R, g)

    def linearize(self, z):
        """A fresh linearization at z: (R, DF, info, the Jacobian of G)."""
        self.full += 1
        R, DF, info = self.p.linearize(z[:-1], z[-1])
        return R, DF, info, np.vstack([DF, self.row])

    def start(self, z, DF0):
        """(R, DF, info, A, exact) at the predictor z: a linearization where DF0 is None,
        else the residual with DF0's Jacobian of G (DF and info None)."""
        if DF0 is None:
            R, DF, info, A = self.linearize(z)
            return R, DF, info, A, True
        R = self.p.residual(z[:-1], z[-1])
        self.quasi += 1
        return R, None, None, np.vstack([DF0, self.row]), False

    def settled(self, R, z) -> bool:
        """Whether the residual R at z is what an exact step would need to land within tol
        (1e3 tol): the residual test of every acceptance."""
        return self.p.error(R, z[:-1]) <= 1e3 * self.p.opts.tol

    def last_step(self, z, dz):
        """(z + dz, its residual R) where R meets the residual an exact step would need (1e3
        tol), else None: the point Newton lands on, checked with one residual."""
        z_new = z + dz
        self.quasi += 1
        try:
            R = self.p.residual(z_new[:-1], z_new[-1])
        except OrbitError:
            return None
        ok = np.all(np.isfinite(R)) and self.settled(R, z_new)
        return (z_new, R) if ok else None

    def search(self, z, dz, norm: float, step: float, exact: bool):
        """The step z + lam dz that reduces |G| below 0.9 norm (any step where `step` is below
        1e-7), lam halved up to four times where the Jacobian is exact, else lam = 1 only:
        (z_new, R_new, G_new), G_new None where no step did."""
        R_new = None
        lam = 1.0
        for _ in range(5 if exact else 1):
            z_new = z + lam * dz
            try:
                R_new = self.p.residual(z_new[:-1], z_new[-1])
                G_new = self.value(R_new, z_new)
            except OrbitError:
                G_new = None
            self.quasi += 1
            if G_new is not None and np.all(np.isfinite(G_new)):
                if np.linalg.norm(G_new) <= 0.9 * norm or step < 1e-7:
                    break
            G_new = None
            lam *= 0.5
        return z_new, R_new, G_new


def quasi_newton(ext: ExtendedSystem, DF0, first=None):
    """The iteration of Continuer.correct on ext from its predictor: Broyden steps, and a
    fresh linearization where they fail to contract or more than 12 followed the last one,
    and at convergence (unless ext.final_linearization is off: then a Broyden step below
    stall_tol with the residual an exact step would need, 1e3 tol, is accepted, DF the
    Broyden Jacobian and info None); Newton (newton_iteration, from `first`, a
    linearization at the predictor where the caller has one) where ext.newton. Returns
    (z, R, DF, info, (quasi, full)) or None."""
    if ext.newton:
        return newton_iteration(ext, first)
    opts = ext.p.opts
    z = ext.z_pred.copy()
    try:
        R, DF, info, A, exact = ext.start(z, DF0)
    except OrbitError:
        return None
    G = ext.value(R, z)
    prev_step = math.inf
    since = 0  # quasi-Newton steps since the last linearization
    while ext.quasi + ext.full < opts.max_iter + 15:
        if not np.all(np.isfinite(G)):
            return None
        dz = solve(A, -G)
        step = float(np.max(np.abs(dz) / (1.0 + np.abs(z))))
        small = step <= opts.tol and ext.settled(R, z)
        stalled = exact and step <= opts.stall_tol and step > 0.5 * prev_step
        if not (exact or ext.final_linearization) and step <= opts.stall_tol and \
                ext.settled(R, z):  # fmt: skip
            return z, R, A[:-1], None, (ext.quasi, ext.full)
        if small or stalled:
            if exact:
                return z, R, DF, info, (ext.quasi, ext.full)
            try:
                R, DF, info, A = ext.linearize(z)
            except OrbitError:
                return None
            G, exact = ext.value(R, z), True
            prev_step = step
            continue
        norm = float(np.linalg.norm(G))
        wild = step > ext.max_step
        if wild and exact:
            dz, step, wild = dz * (ext.max_step / step), ext.max_step, False
        z_new, R_new, G_new = (z, None, None) if wild else ext.search(z, dz, norm, step, exact)
        since += 1
        if G_new is None or (not exact and since > 12):
            if exact:
                return None  # even damped Newton steps do not reduce G
            try:
                R, DF, info, A = ext.linearize(z)  # Broyden failed: a fresh Jacobian
            except OrbitError:
                return None
            G, exact = ext.value(R, z), True
            since = 0
            continue
        s_vec = z_new - z
        A = A + np.outer((G_new - G) - A @ s_vec, s_vec) / float(s_vec @ s_vec)
        z, R, G, exact = z_new, R_new, G_new, False
        prev_step = step
    return None


NEWTON_MAX = 12  # linearizations a Newton correction may take


def converges_in_one(step: float, prev_step: float, opts) -> bool:
    """Whether Newton's step `step`, after `prev_step`, lands within tol: it is at most
    stall_tol and contracting quadratically (s_k+1 = C s_k^2 with C = s_k / s_k-1^2 read
    from the two), so the step after it, C step^2, would be below tol."""
    return step <= opts.stall_tol and step**3 <= opts.tol * prev_step**2


def newton_iteration(ext: ExtendedSystem, first=None):
    """Newton on ext from its predictor, a fresh linearization at every iterate: for a
    problem whose linearization costs a few residuals (newton_corrector: the implicit
    monodromy of the pipe, about 3 flows) three to five linearizations a point beat
    Broyden's 10 to 13 residuals and the final linearization (P = 40, N = 20). The point is
    accepted as quasi_newton accepts one on an exact Jacobian: its exact step below tol, or
    below stall_tol without contracting (the noise floor of the integration), and the
    residual an exact step would need, 1e3 tol; its DF and multipliers are its own. Or,
    where a step converges_in_one, the point it lands on, its residual checked (one flow
    in place of a linearization), with the DF and multipliers of the iterate at most
    stall_tol from it, the distance of the noise floor. Where an iterate
    does not reduce |G| (or cannot be evaluated), the step from the one before is halved
    (ExtendedSystem.search, on residuals alone) until it does, and the steps after it are
    tried on a residual before they are linearized, until a full step passes; None where
    no halving does or after NEWTON_MAX linearizations. first: (R, DF, info) of a
    linearization at the predictor already made (shoot's, for its segment count). Returns
    (z, R, DF, info, (residuals, linearizations)) or None."""
    opts = ext.p.opts
    z = ext.z_pred.copy()
    prev = None  # (z, dz, |G|, step) of the last iterate
    damped = False  # steps are tried on residuals first (after an iterate failed to reduce |G|)
    while True:
        if first is not None:
            (R, DF, info), first = first, None
            A = np.vstack([DF, ext.row])
        elif ext.full >= NEWTON_MAX:
            return None
        else:
            try:
                R, DF, info, A = ext.linearize(z)
            except OrbitError:
                R = None
        G = ext.value(R, z) if R is not None else None
        norm = float(np.linalg.norm(G)) if G is not None and np.all(np.isfinite(G)) else math.inf
        if prev is not None and not norm < prev[2]:
            z_b, _, G_b = ext.search(prev[0], 0.5 * prev[1], prev[2], 0.5 * prev[3], True)
            if G_b is None:
                return None
            z, prev, damped = z_b, None, True
            continue
        if not math.isfinite(norm):
            return None
        dz = solve(A, -G)
        step = float(np.max(np.abs(dz) / (1.0 + np.abs(z))))
        stalled = prev is not None and opts.tol < step <= opts.stall_tol and step > 0.5 * prev[3]
        if (step <= opts.tol or stalled) and ext.settled(R, z):
            return z, R, DF, info, (ext.quasi, ext.full)
        if prev is not None and converges_in_one(step, prev[3], opts):
            landed = ext.last_step(z, dz)
            if landed is not None:
                return landed[0], landed[1], DF, info, (ext.quasi, ext.full)
        if step > ext.max_step:
            dz, step = dz * (ext.max_step / step), ext.max_step
        prev = (z, dz, norm, step)
        if damped:  # a residual (one flow) before the linearization (a few)
            z_new, _, G_new = ext.search(z, dz, norm, step, True)
            if G_new is None:
                return None
            damped = not np.array_equal(z_new, z + dz)  # the full step: undamped again
            z = z_new
        else:
            z = z + dz


class Continuer:
    """Pseudo-arclength continuation of one problem (cycles or equilibria): the tangents,
    the analysis of a converged point, and a step (tangent predictor, then the corrector)."""

    def __init__(self, problem, opts: ContinuationOptions, T_scale: float = 1.0):
        self.p, self.o = problem, opts
        self.sys = problem.sys
        self.W2 = weights_of(problem, T_scale) ** 2
        self.newton = newton_corrector(problem)  # see next_step

    # the tangent: null vector of DF, oriented along `prev`
    def tangent(self, DF, prev):
        A = np.vstack([DF, prev * self.W2])
        b = np.zeros(A.shape[0])
        b[-1] = 1.0
        t = solve(A, b)
        t /= math.sqrt(float(t @ (self.W2 * t)))
        if t @ (self.W2 * prev) < 0:
            t = -t
        return t

    def null_tangent(self, DF, hint):
        """Tangent of the branch at a first point: the null vector of DF closest to hint."""
        Wi = 1.0 / np.sqrt(self.W2)
        _, _, Vt = np.linalg.svd(DF * Wi[None, :])
        t = Wi * Vt[-1]
        t /= math.sqrt(float(t @ (self.W2 * t)))
        if t @ (self.W2 * hint) < 0:
            t = -t
        return t

    def analyse(self, z, R, DF, info, it, prev_tangent) -> Point:
        """The converged point with its tangent, its stability and the test functions of
        every bifurcation kind (hmspipe.orbits.kinds)."""
        tan = self.tangent(DF, prev_tangent)
        data = {}
        if self.p.kind == CYCLE:
            fl = floquet(info["monodromy"], info["f0"])
            data["floquet"] = fl
            data["stable"] = fl.stable
        else:
            lam = eigen(info["jacobian"])
            data["eigenvalues"] = lam
            data["stable"] = bool(np.all(lam.real < 0))
        pt = Point(z.copy(), DF, info, tan, it, data)
        data["tests"] = kinds.tests(pt, self.p.kind)
        return pt

    def correct(self, z_pred, tau, DF0, U_fixed=None, first=None):
        """Newton on G(z) = [F(z); tau . W (z - z_pred)] = 0 (or U = U_fixed) with Broyden's
        update of the extended Jacobian, starting from DF0 (the previous point's; None: a
        linearization at z_pred), and a fresh linearization (variational equations) whenever
        an iteration fails to contract and at the converged point, so that the point's DF
        and multipliers are its own; or, where the problem's linearization is cheap
        (newton_corrector), Newton with a linearization at every iterate (from `first`, one
        at z_pred already made; DF0 unused). Returns (z, R, DF, info, (quasi, full)) or
        None."""
        ext = ExtendedSystem(self.p, self.W2, z_pred, tau, U_fixed)
        return quasi_newton(ext, DF0, first)

    def step(self, pt: Point, ds: float, U_fixed=None):
        """The point at arclength ds from pt: predicted along its tangent, and along its
        bend where it has one (z + ds t + ds^2 / 2 dt/ds: the error of the predictor
        O(ds^3), not O(ds^2)), corrected on the hyperplane normal to the tangent."""
        z_pred = pt.z + ds * pt.tangent
        if pt.bend is not None:
            z_pred += 0.5 * ds * ds * pt.bend
        res = self.correct(z_pred, pt.tangent, pt.DF, U_fixed)
        if res is None:
            return None
        z, R, DF, info, it = res
        return self.analyse(z, R, DF, info, it, pt.tangent)


def newton(problem, x, U, DF0=None, first=None):
    """problem(x; U) = 0 at fixed U: quasi-Newton (Broyden) steps from the Jacobian DF0 (or a
    linearization at x), fresh linearizations where they fail to contract and at the
    solution, or Newton where the problem's linearization is cheap, from `first` (R, DF,
    info) at x where given (see Continuer.correct). Returns (x, R, DF, info, (broyden,
    linearizations)); raises OrbitError."""
    cont = Continuer(problem, ContinuationOptions())
    res = cont.correct(np.append(x, U), None, DF0, U_fixed=U, first=first)
    if res is None:
        raise OrbitError(f"Newton did not converge ({problem.kind} at U = {U:g})")
    z, R, DF, info, it = res
    return z[:-1], R, DF, info, it


def locate(cont: Continuer, a: Point, ds_b: float, b: Point, value):
    """The point between a and b (at arclength ds_b from a) where value(point) (a kind's
    locator: (test, critical)) vanishes: Illinois iterations on the arclength from a.
    Returns (point, critical)."""
    ga, _ = value(a)
    gb, crit_b = value(b)
    if not (math.isfinite(ga) and math.isfinite(gb)) or ga * gb > 0:
        return b, crit_b
    sa, sb = 0.0, ds_b
    best, best_g, crit = b, abs(gb), crit_b
    side = 0
    tol = cont.o.locate_tol * (1.0 + abs(b.z[-1]))
    Ua, Ub = a.z[-1], b.z[-1]
    for _ in range(cont.o.locate_iter):
        s = sb - gb * (sb - sa) / (gb - ga)
        if not (min(sa, sb) < s < max(sa, sb)):
            s = 0.5 * (sa + sb)
        pt = cont.step(a, s)
        if pt is None:
            break
        g, c = value(pt)
        if abs(g) < best_g:
            best, best_g, crit = pt, abs(g), c
        if g * gb > 0:
            sb, gb, Ub = s, g, pt.z[-1]
            if side == 1:
                ga *= 0.5
            side = 1
        else:
            sa, ga, Ua = s, g, pt.z[-1]
            if side == -1:
                gb *= 0.5
            side = -1
        if abs(Ub - Ua) <= tol and abs(sb - sa) <= 1e3 * tol or g == 0.0:
            break
    return best, crit
