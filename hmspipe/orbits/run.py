"""A continuation run: its branches, the points recorded on them, the bifurcations located
between points (hmspipe.orbits.kinds) and the branches they start."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import kinds
from .base import CYCLE
from .continuer import Continuer, Point, locate, weights_of
from .shooting import auto_segments
from .starts import Starts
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


def point_record(system: System, problem, pt: Point, opts) -> dict:
    """What is recorded of a point: its figures and stability (Run.record adds the
    branch's bookkeeping)."""
    z = pt.z
    U = float(z[-1])
    if problem.kind == CYCLE:
        seg, T = problem.split(z[:-1])
        fl = pt.data["floquet"]
        figs = system.figures(seg, T, U, opts)
        rec = {"U": U, "period": T} | figs | {
            "stable": fl.stable, "multipliers": fl.nontrivial.copy(),
            "trivial_error": fl.trivial_error, "y0": seg[0].copy(), "segments": problem.m,
            "eigenvalues": None,
        }  # fmt: skip
    else:
        lam = pt.data["eigenvalues"]
        figs = system.equilibrium_figures(z[:-1], U)
        rec = {"U": U} | figs | {
            "period": None, "stable": bool(np.all(lam.real < 0)), "eigenvalues": lam.copy(),
            "multipliers": None, "y0": z[:-1].copy(), "trivial_error": None, "segments": None,
        }  # fmt: skip
    rec["kind"] = problem.kind
    return rec


def period_capped(problem, pt: Point, ds: float, co) -> float:
    """ds capped so that the period may change by max_period_change along pt's tangent."""
    if problem.kind == CYCLE and pt.tangent[-2] != 0.0:
        cap = 0.8 * co.max_period_change * abs(pt.z[-2] / pt.tangent[-2])
        ds = max(min(ds, cap), co.ds_min)
    return ds


def turn_capped(ds_next: float, ds: float, a: Point, b: Point, cont: Continuer, co) -> float:
    """ds_next capped so that the tangent turns by 0.8 max_angle_deg at the rate it turned
    from a to b over ds: a step past the turn limit is corrected, then redone (rejection)."""
    cos = min(max(float(b.tangent @ (cont.W2 * a.tangent)), -1.0), 1.0)
    angle = math.degrees(math.acos(cos))
    if angle > 0.0:
        ds_next = max(min(ds_next, 0.8 * co.max_angle_deg * ds / angle), co.ds_min)
    return ds_next


MULTIPLIERS_LOST = 0.1  # |trivial multiplier - 1| at which a cycle's multipliers say nothing


def multipliers_lost(problem, pt: Point, first: Point) -> str:
    """Why a branch of cycles ends at pt ('' where it does not): its trivial multiplier is off
    1 by MULTIPLIERS_LOST or more, so its Floquet multipliers, and with them its stability
    and the test function of every bifurcation kind, are round-off. The monodromy, a product
    of the segments' fundamental matrices, grew past what double precision resolves; it does
    where a cycle nears a saddle, its period growing while U stands still (a homoclinic
    orbit: the buckled pipe at P = -20, U = 2.92678, period 5.4 and growing, the largest
    multiplier 3e15, the trivial one off by 1.0, where every step had 'found' a branch point
    and a period doubling before: hundreds of them). The shot cycle itself may be right;
    nothing said about its stability would be. first: the branch's first point."""
    if problem.kind != CYCLE:
        return ""
    fl = pt.data["floquet"]
    if not fl.trivial_error >= MULTIPLIERS_LOST:
        return ""
    big = float(np.max(np.abs(fl.multipliers)))
    grown = pt.z[-2] / first.z[-2]
    return (f"the Floquet multipliers are lost to round-off at U = {pt.z[-1]:.6g} (the "
            f"trivial one off 1 by {fl.trivial_error:.2g}, the largest {big:.2g}; period "
            f"{pt.z[-2]:.4g}, {grown:.2g} times the branch's first)")  # fmt: skip


def rejection(problem, cont: Continuer, pt: Point, new, cos_max: float, co) -> str:
    """Why the step from pt to new is redone with half the size ('' where it is not): the
    corrector failed, the tangent turned too far, or the period changed too much."""
    if new is None:
        return "corrector"
    if float(new.tangent @ (cont.W2 * pt.tangent)) < cos_max:
        return "turn"
    if problem.kind == CYCLE:
        T0, T1 = pt.z[-2], new.z[-2]
        if abs(T1 - T0) > co.max_period_change * abs(T0):
            return "period"
    return ""


def next_step(ds: float, iterations: tuple, co, newton: bool = False) -> float:
    """The step after an accepted one, from its corrector's work: larger after a fast
    corrector that linearized at most once, smaller after a slow one; for Newton's
    corrector (continuer.newton_iteration) by its linearizations alone."""
    quasi, full = iterations
    if newton:
        if full <= co.fast_newton:
            return min(ds * co.grow, co.ds_max)
        if full >= co.slow_newton:
            return max(ds * co.shrink, co.ds_min)
        return ds
    if full <= 1 and quasi <= co.fast_iter:
        return min(ds * co.grow, co.ds_max)
    if full >= 3 or quasi >= co.slow_iter:
        return max(ds * co.shrink, co.ds_min)
    return ds


def heads_out(first: Point, lo: float, hi: float) -> bool:
    """A branch's first point at an end of the U range with its tangent pointing out."""
    U, tU = float(first.z[-1]), float(first.tangent[-1])
    tol = 1e-10 * (1.0 + abs(U))
    return (U >= hi - tol and tU > 0) or (U <= lo + tol and tU < 0)


def clipped(cont: Continuer, pt: Point, new: Point, ds: float, lo: float, hi: float):
    """(new, None) inside the U range; past one of its ends, (the step from pt redone at
    fixed U = end, or new where that does not converge; end)."""
    Un = new.z[-1]
    end = None
    if Un > hi or Un < lo:
        end = hi if Un > hi else lo
        last = cont.step(pt, ds, U_fixed=end)
        if last is not None:
            new = last
    return new, end


def edge_at(U: float, lo: float, hi: float):
    """The end of the U range that U is on (to 1e-10 relative), else None."""
    for edge in (lo, hi):
        if abs(U - edge) <= 1e-10 * (1.0 + abs(edge)):
            return edge
    return None


def returned_to_start(problem, branch: Branch, new: Point) -> bool:
    """A cycle branch that shrinks to an equilibrium (another Hopf point): |f(x_0)| T,
    the size of the orbit, down to 1e-7 (1 + |x_0|)."""
    if problem.kind != CYCLE or len(branch.points) < 3:
        return False
    seg, T = problem.split(new.z[:-1])
    size = float(np.max(np.abs(new.info["f0"]))) * T
    return size < 1e-7 * (1.0 + float(np.max(np.abs(seg[0]))))


class Run(Starts):
    """Continuation of one or more branches (branch switching at period doublings); how
    each branch starts is the base class's (hmspipe.orbits.starts)."""

    def __init__(self, system: System, U_range, orbit_opts, cont_opts, progress=None):
        super().__init__(system, orbit_opts, cont_opts)
        self.lo, self.hi = min(U_range), max(U_range)
        self.U_range = U_range
        self.branches: list[Branch] = []
        self.queue: list[kinds.Switch] = []  # located points that start other branches
        self.progress = progress  # called with each point recorded

    def record(self, problem, pt: Point, branch: Branch, label: str | None = None) -> dict:
        """Record pt on branch (point_record and the branch's bookkeeping) and report it."""
        rec = point_record(self.sys, problem, pt, self.oo)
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
        if heads_out(pt, self.lo, self.hi):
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
            ds = period_capped(problem, pt, ds, co)
            new = cont.step(pt, ds)
            why = rejection(problem, cont, pt, new, cos_max, co)
            if why:
                branch.rejected[why] = branch.rejected.get(why, 0) + 1
                ds *= 0.5
                if ds < co.ds_min:
                    branch.stop = "step size below ds_min"
                    return
                continue
            if lost := multipliers_lost(problem, new, first):
                branch.stop = lost
                return
            new, end = clipped(cont, pt, new, ds, self.lo, self.hi)
            if co.detect:
                self.detect(cont, problem, pt, new, ds, branch)
            self.record(problem, new, branch)
            if end is None:
                end = edge_at(float(new.z[-1]), self.lo, self.hi)
            if end is not None:
                branch.stop = f"reached U = {end:g}"
                return
            if returned_to_start(problem, branch, new):
                branch.stop = "shrank to an equilibrium"
                return
            ds_next = next_step(ds, new.iterations, co, cont.newton)
            if cont.newton:  # Newton's steps: by the turn too, from a predictor on the bend
                ds_next = turn_capped(ds_next, ds, pt, new, cont, co)
                new.bend = (new.tangent - pt.tangent) / ds
            if problem.kind == CYCLE and self.oo.segments is None:
                factor = auto_segments(new.info["growth"], self.oo)
                if factor > 1 and problem.m < self.oo.max_segments:
                    problem, cont, new = self.resegment(problem, new, factor, T_scale)
            ds, pt = ds_next, new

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
