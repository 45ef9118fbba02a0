"""A continuation run: its branches, the points recorded on them, the bifurcations located
between points (hmspipe.orbits.kinds) and the branches they start."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import kinds
from .base import CYCLE, DEGENERATE, OrbitError
from .continuer import Continuer, Point, locate, weights_of
from .equilibria import Equilibria, equilibrium
from .hopf_point import Hopf
from .shooting import Cycles, Orbit, auto_segments
from .system import System


@dataclass
class Bifurcation:
    """A located bifurcation: kind (fold, branch_point, period_doubling, torus, hopf), U,
    the branch it lies on and the index of its own record among that branch's points (it is
    recorded as a point too, labelled with its kind), the period (cycles), the critical
    multiplier or eigenvalue, and the state (y0 of the orbit, or the equilibrium)."""

    kind: str
    U: float
    branch: int
    index: int
    period: float | None
    critical: complex
    y0: np.ndarray
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "kind": self.kind, "U": self.U, "branch": self.branch, "index": self.index,
            "period": self.period, "critical": self.critical, "y0": self.y0,
        } | self.extra  # fmt: skip


@dataclass
class Branch:
    """A continued branch: kind ('cycle' or 'equilibrium'), its points (dicts, in order along
    the branch), the bifurcations located on it, where it came from, and why it stopped."""

    id: int
    kind: str
    points: list
    bifurcations: list
    parent: int | None = None
    origin: str = ""
    stop: str = ""
    period_multiple: int = 1
    rejected: dict = field(default_factory=dict)  # rejected steps by reason


class Run:
    """Continuation of one or more branches (branch switching at period doublings)."""

    def __init__(self, system: System, U_range, orbit_opts, cont_opts, progress=None):
        self.sys = system
        self.lo, self.hi = min(U_range), max(U_range)
        self.U_range = U_range
        self.oo, self.co = orbit_opts, cont_opts
        self.branches: list[Branch] = []
        self.queue: list[kinds.Switch] = []  # located points that start other branches
        self.progress = progress  # called with each point recorded

    def record(self, problem, pt: Point, branch: Branch, label: str | None = None) -> dict:
        z = pt.z
        U = float(z[-1])
        if problem.kind == CYCLE:
            seg, T = problem.split(z[:-1])
            fl = pt.data["floquet"]
            figs = self.sys.figures(seg, T, U, self.oo)
            rec = {"U": U, "period": T} | figs | {
                "stable": fl.stable, "multipliers": fl.nontrivial.copy(),
                "trivial_error": fl.trivial_error, "y0": seg[0].copy(), "segments": problem.m,
                "eigenvalues": None,
            }  # fmt: skip
        else:
            lam = pt.data["eigenvalues"]
            figs = self.sys.equilibrium_figures(z[:-1], U)
            rec = {"U": U} | figs | {
                "period": None, "stable": bool(np.all(lam.real < 0)), "eigenvalues": lam.copy(),
                "multipliers": None, "y0": z[:-1].copy(), "trivial_error": None, "segments": None,
            }  # fmt: skip
        rec["kind"] = problem.kind
        rec["branch"] = branch.id
        rec["label"] = label or ""
        rec["iterations"] = int(sum(pt.iterations))
        branch.points.append(rec)
        if self.progress is not None:
            self.progress(rec)
        return rec

    def run_branch(self, problem, first: Point, branch: Branch, ds0: float, T_scale: float):
        """Continue from `first` (already analysed, tangent set) until U leaves the range."""
        co = self.co
        cont = Continuer(problem, co, T_scale)
        cont.W2 = weights_of(problem, T_scale) ** 2
        pt = first
        self.record(problem, pt, branch)
        U, tU = float(pt.z[-1]), float(pt.tangent[-1])
        tol = 1e-10 * (1.0 + abs(U))
        if (U >= self.hi - tol and tU > 0) or (U <= self.lo + tol and tU < 0):
            branch.stop = "started at the end of the U range"
            return
        ds = ds0
        cos_max = math.cos(math.radians(co.max_angle_deg))
        while True:
            if len(branch.points) >= co.max_points:
                branch.stop = "max_points"
                return
            U = pt.z[-1]
            if not (self.lo - 1e-12 <= U <= self.hi + 1e-12):
                branch.stop = "left the U range"
                return
            if problem.kind == CYCLE and pt.tangent[-2] != 0.0:
                # the period may change by max_period_change: cap the step from the tangent
                cap = 0.8 * co.max_period_change * abs(pt.z[-2] / pt.tangent[-2])
                ds = max(min(ds, cap), co.ds_min)
            new = cont.step(pt, ds)
            why = "corrector" if new is None else ""
            if not why and float(new.tangent @ (cont.W2 * pt.tangent)) < cos_max:
                why = "turn"
            if not why and problem.kind == CYCLE:
                T0, T1 = pt.z[-2], new.z[-2]
                if abs(T1 - T0) > co.max_period_change * abs(T0):
                    why = "period"
            if why:
                branch.rejected[why] = branch.rejected.get(why, 0) + 1
                ds *= 0.5
                if ds < co.ds_min:
                    branch.stop = "step size below ds_min"
                    return
                continue
            Un = new.z[-1]
            end = None
            if Un > self.hi or Un < self.lo:
                end = self.hi if Un > self.hi else self.lo
                last = cont.step(pt, ds, U_fixed=end)
                if last is not None:
                    new = last
            if co.detect:
                self.detect(cont, problem, pt, new, ds, branch)
            self.record(problem, new, branch)
            Un = float(new.z[-1])
            for edge in (self.lo, self.hi):
                if end is None and abs(Un - edge) <= 1e-10 * (1.0 + abs(edge)):
                    end = edge
            if end is not None:
                branch.stop = f"reached U = {end:g}"
                return
            if self.returned_to_start(problem, branch, new):
                branch.stop = "shrank to an equilibrium"
                return
            if problem.kind == CYCLE and self.oo.segments is None:
                factor = auto_segments(new.info["growth"], self.oo)
                if factor > 1 and problem.m < self.oo.max_segments:
                    problem, cont, new = self.resegment(problem, new, factor, T_scale)
            quasi, full = new.iterations
            if full <= 1 and quasi <= co.fast_iter:
                ds = min(ds * co.grow, co.ds_max)
            elif full >= 3 or quasi >= co.slow_iter:
                ds = max(ds * co.shrink, co.ds_min)
            pt = new

    def resegment(self, problem, pt: Point, factor: int, T_scale: float):
        """Continue with `factor` times the segments from pt on (the fundamental matrix of a
        segment grew past growth_limit): the orbit resampled, linearized and its tangent
        oriented along pt's (T, U) components."""
        m_new = min(problem.m * factor, self.oo.max_segments)
        U = float(pt.z[-1])
        new_problem, x = problem.resegment(pt.z[:-1], U, m_new)
        cont = Continuer(new_problem, self.co, T_scale)
        R, DF, info = new_problem.linearize(x, U)
        hint = np.zeros(x.size + 1)
        hint[-2:] = pt.tangent[-2:]
        tan = cont.null_tangent(DF, hint)
        z = np.append(x, U)
        quasi, full = pt.iterations
        return new_problem, cont, cont.analyse(z, R, DF, info, (quasi, full + 1), tan)

    def returned_to_start(self, problem, branch, new) -> bool:
        """A cycle branch that shrinks to an equilibrium (another Hopf point): |f(x_0)| T,
        the size of the orbit, down to 1e-7 (1 + |x_0|)."""
        if problem.kind != CYCLE or len(branch.points) < 3:
            return False
        seg, T = problem.split(new.z[:-1])
        size = float(np.max(np.abs(new.info["f0"]))) * T
        return size < 1e-7 * (1.0 + float(np.max(np.abs(seg[0]))))

    def detect(self, cont, problem, a: Point, b: Point, ds, branch: Branch):
        """Every bifurcation kind between a and b (kinds.between), located, recorded as a
        point labelled with its kind, and queued for switching where its kind starts a
        branch."""
        for kind in kinds.between(problem.kind, a, b):
            value = kind.on(problem.kind).locate
            if self.co.locate:
                at, crit = locate(cont, a, float((b.z - a.z) @ (cont.W2 * a.tangent)), b, value)
            else:
                at, crit = b, value(b)[1]
            U = float(at.z[-1])
            period = float(at.z[-2]) if problem.kind == CYCLE else None
            y0 = at.z[: problem.n].copy()
            self.record(problem, at, branch, label=kind.name)
            bif = Bifurcation(kind.name, U, branch.id, len(branch.points) - 1, period, crit, y0)
            branch.bifurcations.append(bif)
            if kind.switch is not None and self.co.switches(kind.name):
                self.queue.append(kinds.Switch(kind, problem, at, branch.id))

    def new_branch(self, kind: str, parent=None, origin: str = "", multiple: int = 1) -> Branch:
        b = Branch(len(self.branches), kind, [], [], parent, origin, "", multiple)
        self.branches.append(b)
        return b

    # starting points ------------------------------------------------------------------
    def first_equilibrium(self, U0, y, direction) -> tuple:
        problem = Equilibria(self.sys, self.oo)
        eq = equilibrium(self.sys, U0, y, options=self.oo)
        z = np.append(eq.y, U0)
        R, DF, info = problem.linearize(eq.y, U0)
        cont = Continuer(problem, self.co)
        hint = np.zeros(z.size)
        hint[-1] = direction
        tan = cont.null_tangent(DF, hint)
        return problem, cont.analyse(z, R, DF, info, (0, eq.iterations), tan)

    def first_cycle_from_hopf(self, h: Hopf):
        """The first cycle off a Hopf point: the amplitude direction Re(q) is the branch's
        tangent there; the predictor is the normal-form guess at hopf_amplitude, corrected
        with the arclength condition along Re(q). One shooting segment (near a Hopf point
        the flow does not grow; the branch re-segments where it does)."""
        problem = Cycles(self.sys, 1, self.oo)
        T0 = 2.0 * math.pi / h.frequency
        cont = Continuer(problem, self.co, T0)
        tau = np.concatenate([h.q.real, [0.0, 0.0]])
        tau /= math.sqrt(float(tau @ (cont.W2 * tau)))
        if abs(h.l1) > 0 and h.criticality != DEGENERATE:
            y0, T, U = h.guess(amplitude=self.co.hopf_amplitude)
        else:
            r = self.co.hopf_amplitude / (2.0 * float(np.real(self.sys.section @ h.q)))
            y0, T, U = h.y + 2 * r * h.q.real, T0, h.U
        z_pred = np.concatenate([y0, [T, U]])
        res = cont.correct(z_pred, tau, None)
        if res is None:
            raise OrbitError("no cycle found off the Hopf point")
        z, R, DF, info, it = res
        return problem, cont.analyse(z, R, DF, info, it, tau), T0

    def cycle_from_orbit(self, orbit: Orbit, direction: float):
        m = orbit.segments.shape[0]
        problem = Cycles(self.sys, m, self.oo)
        x = np.concatenate([orbit.segments.ravel(), [orbit.period]])
        R, DF, info = problem.linearize(x, orbit.U)
        cont = Continuer(problem, self.co, orbit.period)
        z = np.append(x, orbit.U)
        hint = np.zeros(z.size)
        hint[-1] = direction
        tan = cont.null_tangent(DF, hint)
        return problem, cont.analyse(z, R, DF, info, (orbit.broyden, orbit.iterations + 1), tan)

    def doubled_from(self, problem: Cycles, at: Point):
        """The first point of the period-doubled branch from a PD point: the eigenvector v of
        the multiplier -1, predictor (x + eps v, 2T, U_PD) with the arclength condition along
        v, on the problem of period 2T (twice the segments)."""
        fl = at.data["floquet"]
        k = int(np.argmin(np.abs(fl.multipliers + 1.0)))
        v = np.real(fl.vectors[:, k])
        seg, T = problem.split(at.z[:-1])
        U = float(at.z[-1])
        m2 = 2 * problem.m
        new = Cycles(self.sys, m2, self.oo)
        # segment starts of the doubled orbit: the old ones twice, the perturbation carried
        # along by the segment monodromies (v -> -v after one period)
        pts = np.concatenate([seg, seg])
        vs = [v]
        M_seg = []
        for k2 in range(problem.m):
            _, Phi, _ = self.sys.variational(seg[k2], T / problem.m, U, self.oo, param=False)
            M_seg.append(Phi)
        for j in range(1, m2):
            vs.append(M_seg[(j - 1) % problem.m] @ vs[-1])
        dv = np.concatenate(vs)
        x0 = np.concatenate([pts.ravel(), [2.0 * T]])
        cont = Continuer(new, self.co, 2.0 * T)
        tau = np.concatenate([dv, [0.0, 0.0]])
        tau /= math.sqrt(float(tau @ (cont.W2 * tau)))
        z0 = np.append(x0, U)
        z_pred = z0 + self.co.switch_amplitude * tau
        res = cont.correct(z_pred, tau, None)
        if res is None:
            raise OrbitError(f"no period-doubled cycle found at U = {U}")
        z, R, DF, info, it = res
        return new, cont.analyse(z, R, DF, info, it, tau), 2.0 * T
