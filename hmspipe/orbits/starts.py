"""The first point of a branch (after BifurcationKit's branch switching): on the equilibria
through a state, on the cycles off a Hopf point, through a shot orbit or of twice the period
at a period doubling, and the same cycle on more shooting segments. Each is analysed (its
tangent, multipliers or eigenvalues, and test functions) and returned with its problem."""

from __future__ import annotations

import math

import numpy as np

from .base import DEGENERATE, OrbitError
from .continuer import Continuer, Point
from .equilibria import Equilibria, equilibrium
from .hopf_point import Hopf
from .shooting import Cycles, Orbit
from .system import System


def carried_along(system: System, problem: Cycles, seg, T: float, U: float, v, opts):
    """The perturbation v of the orbit's start carried along to the 2m segment starts of the
    doubled orbit by the segment monodromies (v -> -v after one period)."""
    vs = [v]
    M_seg = []
    for k2 in range(problem.m):
        _, Phi, _ = system.variational(seg[k2], T / problem.m, U, opts, param=False)
        M_seg.append(Phi)
    for j in range(1, 2 * problem.m):
        vs.append(M_seg[(j - 1) % problem.m] @ vs[-1])
    return np.concatenate(vs)


class Starts:
    """The first points of a Run's branches (its base class): how a branch starts, apart
    from how it is followed (Run.run_branch); each start builds its own problem."""

    def __init__(self, system: System, orbit_opts, cont_opts):
        self.sys = system
        self.oo, self.co = orbit_opts, cont_opts

    def first_equilibrium(self, U0, y, direction) -> tuple:
        """The equilibrium at U0 by Newton from y, its tangent pointing along `direction`."""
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
        """The shot orbit as a first point, its tangent pointing along `direction` in U."""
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
        pts = np.concatenate([seg, seg])  # segment starts of the doubled orbit
        dv = carried_along(self.sys, problem, seg, T, U, v, self.oo)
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
