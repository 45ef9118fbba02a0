"""Periodic orbits by (multiple) shooting: the problem, the orbit, and `shoot`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .base import CYCLE, OrbitOptions, default_options
from .continuer import newton
from .spectra import Floquet, floquet
from .system import System


class Cycles:
    """The periodic-orbit equations with m shooting segments.

    x = [x_0, ..., x_{m-1}, T]; R_k = phi_{T/m}(x_k) - x_{k+1 mod m}, R_m n = c . f(x_0).
    """

    kind = CYCLE

    def __init__(self, system: System, m: int, opts: OrbitOptions):
        self.sys, self.m, self.opts = system, int(m), opts
        self.n = system.n
        self.dim = self.m * self.n + 1

    @property
    def newton_corrector(self) -> bool:
        """A continuation corrector is better off with Newton than with Broyden where a
        linearization costs a few flows (System.cheap_variational)."""
        return self.sys.cheap_variational

    def split(self, x):
        return x[: self.m * self.n].reshape(self.m, self.n), float(x[-1])

    def residual(self, x, U):
        seg, T = self.split(x)
        n, m = self.n, self.m
        R = np.empty(self.dim)
        dt = T / m
        for k in range(m):
            end = self.sys.flow(seg[k], np.array([0.0, dt]), U, self.opts)[1]
            R[k * n : (k + 1) * n] = end - seg[(k + 1) % m]
        R[-1] = self.sys.section @ self.sys.f(seg[0], U)
        return R

    def linearize(self, x, U):
        """(R, DF = [dR/dx, dR/dU], info) from the variational equations."""
        seg, T = self.split(x)
        n, m, sysm = self.n, self.m, self.sys
        R = np.empty(self.dim)
        DF = np.zeros((self.dim, self.dim + 1))
        dt = T / m
        Phis = []
        for k in range(m):
            end, Phi, psi = sysm.variational(seg[k], dt, U, self.opts)
            rows = slice(k * n, (k + 1) * n)
            nxt = (k + 1) % m
            R[rows] = end - seg[nxt]
            DF[rows, k * n : (k + 1) * n] += Phi
            DF[rows, nxt * n : (nxt + 1) * n] -= np.eye(n)
            DF[rows, -2] = sysm.f(end, U) / m
            DF[rows, -1] = psi
            Phis.append(Phi)
        f0 = sysm.f(seg[0], U)
        R[-1] = sysm.section @ f0
        DF[-1, :n] = sysm.section @ sysm.jacobian(seg[0], U, self.opts.fd_step)
        DF[-1, -1] = sysm.section @ sysm.f_U(seg[0], U, self.opts.param_step)
        M = Phis[0]
        for P in Phis[1:]:
            M = P @ M
        growth = max(float(np.max(np.abs(P))) for P in Phis)
        return R, DF, {"monodromy": M, "f0": f0, "growth": growth}

    def error(self, R, x):
        seg, T = self.split(x)
        scale = 1.0 + np.max(np.abs(seg))
        return float(np.max(np.abs(R[:-1])) / scale)

    def weights(self):
        w = np.tile(self.sys.weights / math.sqrt(self.m), self.m)
        return w

    def resegment(self, x, U, m_new: int):
        """The same orbit with m_new segments (states sampled from the old segments)."""
        seg, T = self.split(x)
        new = Cycles(self.sys, m_new, self.opts)
        t = T * np.arange(m_new) / m_new
        pts = np.empty((m_new, self.n))
        for j, tj in enumerate(t):
            k = min(int(tj * self.m / T), self.m - 1)
            local = tj - k * T / self.m
            pts[j] = seg[k] if local <= 0.0 else self.sys.flow(seg[k], [0.0, local], U,
                                                                self.opts)[1]  # fmt: skip
        return new, np.concatenate([pts.ravel(), [T]])


@dataclass
class Orbit:
    """A periodic orbit: its start y0 on the section (an extremum of c . y, the maximum of
    the tip rotation for the pipe), period, multipliers and figures."""

    U: float
    y0: np.ndarray
    period: float
    floquet: Floquet
    monodromy: np.ndarray
    segments: np.ndarray
    figures: dict
    residual: float
    iterations: int  # linearizations (variational integrations) of the Newton iteration
    broyden: int  # its quasi-Newton steps (one plain integration of the orbit each)
    evaluations: int = 0
    wall_s: float = 0.0

    @property
    def multipliers(self) -> np.ndarray:
        return self.floquet.multipliers

    @property
    def stable(self) -> bool:
        return self.floquet.stable

    @property
    def trivial_error(self) -> float:
        return self.floquet.trivial_error


def auto_segments(growth: float, opts: OrbitOptions) -> int:
    if growth <= opts.growth_limit:
        return 1
    m = int(math.ceil(math.log(growth) / math.log(opts.growth_limit)))
    return min(max(m, 2), opts.max_segments)


def orient_section(system: System, y0, T, U, opts):
    """Move y0 along its orbit to the nearest maximum of c . y (the section of
    hmspipe.steady): sample one period finely and refine the extremum by a parabola."""
    t = T * np.arange(65) / 64
    Y = system.flow(y0, t, U, opts)
    e = Y[:-1] @ system.section
    k = int(np.argmax(e))
    a, b, c = e[k - 1], e[k], e[(k + 1) % 64]
    den = a - 2 * b + c
    shift = 0.5 * (a - c) / den if den < 0 else 0.0
    tk = t[k] + shift * T / 64
    if tk < 0:
        tk += T
    return y0 if tk <= 0 else system.flow(y0, [0.0, tk], U, opts)[1]


def shoot(
    system: System,
    y0,
    T: float,
    U: float,
    *,
    options: OrbitOptions | None = None,
    to_maximum: bool = True,
    figures: bool = True,
) -> Orbit:
    """The periodic orbit near (y0, T) at parameter U by (multiple) shooting with Newton.

    y0 need not be on the section: with to_maximum it is first moved along its approximate
    orbit to a maximum of c . y. Raises OrbitError if Newton fails."""
    opts = options or default_options(system)
    t0 = time.perf_counter()
    ev0 = system.evaluations
    y0 = np.asarray(y0, dtype=float)
    if to_maximum:
        y0 = orient_section(system, y0, T, U, opts)
    m = opts.segments or 1
    problem = Cycles(system, m, opts)
    x = np.concatenate([y0, [T]])
    if m > 1:
        problem, x = Cycles(system, 1, opts).resegment(x, U, m)
    DF0 = first = None
    if opts.segments is None:
        R0, DF0, info = problem.linearize(x, U)
        first = (R0, DF0, info)
        m_auto = auto_segments(info["growth"], opts)
        if m_auto > 1:
            problem, x = problem.resegment(x, U, m_auto)
            DF0 = first = None
    x, R, DF, info, it = newton(problem, x, U, DF0, first)
    it = (it[0], it[1] + (DF0 is not None))
    return make_orbit(problem, x, U, R, info, it, figures, t0, ev0)


def make_orbit(problem, x, U, R, info, it, figures, t0, ev0) -> Orbit:
    seg, T = problem.split(x)
    fl = floquet(info["monodromy"], info["f0"])
    figs = problem.sys.figures(seg, T, U, problem.opts) if figures else {}
    return Orbit(
        U=float(U), y0=seg[0].copy(), period=T, floquet=fl, monodromy=info["monodromy"],
        segments=seg.copy(), figures=figs, residual=problem.error(R, x), iterations=it[1],
        broyden=it[0],
        evaluations=problem.sys.evaluations - ev0, wall_s=time.perf_counter() - t0,
    )  # fmt: skip
