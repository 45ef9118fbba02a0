"""Limit cycles computed directly: shooting, Floquet multipliers, the Hopf point and its
criticality, and pseudo-arclength continuation in U with bifurcation detection.

Where hmspipe.steady integrates until the motion settles (slowly near the onset, where the
cycle attracts at the rate of the growth rate), this module solves for the periodic orbit
itself. Everything works for any autonomous system y' = f(y; U) given as a numba kernel
`rhs(t, y, args, dy) -> bool` with an argument tuple per parameter value (`System`); the pipe
is one such system (`pipe_system`), with the kernel of hmspipe.rhs.

Method (after the shooting and Floquet code of BifurcationKit.jl and AUTO; Kuznetsov,
Elements of Applied Bifurcation Theory, 3rd ed., Secs. 3.5, 10.2 and 10.6; Doedel's lecture
notes on numerical continuation):

- Flow and variational equations (hmspipe.orbit_kernels): DOP853 on Y = [y, Phi, psi],
  Phi' = J(y) Phi, psi' = J(y) psi + df/dU, with J applied column by column by central
  differences of the kernel (exact top half [0, I] for the pipe's y = [p, p']).
- Shooting: unknowns (y0, T) (or m segments x_0..x_{m-1} and T), residual
  [phi_{T/m}(x_k) - x_{k+1}, c . f(x_0)] with the phase condition c . f(x_0) = 0: the section
  at an extremum of the functional c . y, for the pipe the tip rotation theta_tip (the section
  hmspipe.steady uses; the start is put at a maximum). Newton with the bordered Jacobian
  [[M - I, f(y(T))], [c^T J(y0), 0]] from the variational equations, with backtracking.
- Floquet multipliers: eig(M); the trivial one is the eigenvalue closest to 1 (its distance
  from 1 measures the accuracy); the n - 1 others are computed from the Poincare map
  (I - f f^T / |f|^2) M restricted to f's orthogonal complement, so that a second multiplier
  near 1 (at a fold) is not confused with the trivial one.
- Hopf point: the equilibrium's critical pair on the imaginary axis by the secant method in U;
  the first Lyapunov coefficient l1 by Kuznetsov's formula (3.20) with the multilinear forms
  B, C of f at the equilibrium from fourth-order central differences of the kernel, evaluated
  at two step sizes (their difference is reported as l1_error).
- Continuation: pseudo-arclength in (x, U) in a weighted norm, tangent predictor (the null
  vector of [DF_x, DF_U]), quasi-Newton corrector (Broyden's update of the previous point's
  Jacobian; each step one plain integration of the orbit), a fresh linearization where it
  fails to contract and always one at the converged point, which gives the multipliers and
  the next tangent; step size from the corrector's work, the turn of the tangent and the
  change of the period; re-segmentation where the flow grows (multiple shooting). Shooting
  at fixed U uses the same corrector. Test functions between points: the U component of the
  tangent (folds), prod(mu - 1) (a real multiplier through +1), prod(mu + 1) (through -1:
  period doubling) and prod_{i<j}(mu_i mu_j - 1) (a complex pair through |mu| = 1: torus),
  each located by the Illinois method along the arclength on log |mu| of the critical
  multiplier (or the tangent's U component at a fold); at a period doubling the doubled
  branch is started from the eigenvector of the multiplier -1 with period 2T. Equilibria are
  continued the same way (f(y; U) = 0), with folds, branch points (det J) and Hopf points
  (prod_{i<j}(lambda_i + lambda_j)).

Nothing here writes files or builds xarray objects: results are plain dataclasses, dicts and
numpy arrays.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from . import orbit_kernels
from .basis import stiff_space
from .integrate import base
from .observe import Observer, observe, periodic_extrema

EPS = float(np.finfo(float).eps)
FD_STEP = EPS ** (1.0 / 3.0)  # central differences of first derivatives: ~6e-6

CYCLE, EQUILIBRIUM, HOPF_POINT = "cycle", "equilibrium", "hopf"
FOLD, BRANCH_POINT, PERIOD_DOUBLING, TORUS, HOPF = (
    "fold",
    "branch_point",
    "period_doubling",
    "torus",
    "hopf",
)
SUPERCRITICAL, SUBCRITICAL, DEGENERATE = "supercritical", "subcritical", "degenerate"

__all__ = [
    "Bifurcation",
    "Branch",
    "Branches",
    "ContinuationOptions",
    "Equilibrium",
    "Floquet",
    "Hopf",
    "Orbit",
    "OrbitError",
    "OrbitOptions",
    "System",
    "continuation",
    "continue_branch",
    "equilibrium",
    "floquet",
    "hopf",
    "pipe_system",
    "shoot",
]


class OrbitError(RuntimeError):
    """A computation of this module that did not converge (the message says which)."""


# --- options -------------------------------------------------------------------------------


@dataclass(frozen=True)
class OrbitOptions:
    """Tolerances of the orbit computations.

    rtol, atol: DOP853 tolerances of the flow and of the variational equations.
    tol: Newton convergence: every component of the Newton step below tol (1 + |x_i|), and
        the scaled residual below 1e3 tol; an iteration that stalls at the noise floor of
        the integration is accepted when its step is below stall_tol.
    segments: shooting segments; None chooses them from the growth of the fundamental
        matrix (one segment unless |M| exceeds growth_limit, then enough segments that each
        grows by about growth_limit).
    fd_step: relative step of the central differences of J v (in the natural units of the
        state, System.weights).
    param_step: relative step of the central differences of df/dU.
    n_phase: samples of one period for the figures (those of hmspipe.steady).
    """

    rtol: float = 1e-10
    atol: float = 1e-12
    tol: float = 1e-10
    max_iter: int = 25
    stall_tol: float = 1e-7
    segments: int | None = None
    growth_limit: float = 1e3
    max_segments: int = 64
    fd_step: float = FD_STEP
    param_step: float = FD_STEP
    n_phase: int = 256
    max_steps: int = 10**6


IMPLICIT_TOL = 1e-8  # rtol = atol of the orbit computations of a stiff space by default


def default_options(system) -> OrbitOptions:
    """The orbit tolerances when none are given: OrbitOptions() on the explicit path; in a
    stiff space (System.implicit) rtol = atol = IMPLICIT_TOL, since Radau IIA at rtol 1e-10
    and atol 1e-12 on the small high-mode amplitudes costs three to four times the steps
    for figures that move by 2e-8 (`hmspipe continue --P 40 --basis legendre --modes 16
    --U 10:16`: 146 s against 39 s; at U = 14 the trivial multiplier is within 1.5e-8 of 1
    at either)."""
    if getattr(system, "implicit", False):
        return OrbitOptions(rtol=IMPLICIT_TOL, atol=IMPLICIT_TOL)
    return OrbitOptions()


@dataclass(frozen=True)
class ContinuationOptions:
    """Pseudo-arclength continuation: step sizes (in the weighted norm of the unknowns, which
    is U itself where the branch runs along U), the step-size control and the detection.

    fast_iter / slow_iter: corrector (Broyden) iterations at or below which the step grows by
        `grow` (if the only linearization was the final one), at or above which it shrinks
        by `shrink` (as it does after three linearizations).
    max_angle_deg: largest turn of the tangent between two points (a larger turn redoes the
        step with half the size).
    max_period_change: largest relative change of the period between two points.
    locate_tol: a bifurcation is located when its U is known to locate_tol (1 + |U|).
    hopf_amplitude: amplitude of c . y of the first cycle off a Hopf point.
    switch_amplitude: distance (weighted norm) of the first point of a doubled branch.
    max_branches: branches in all (the first included) before branch switching stops.
    """

    ds: float = 0.05
    ds_min: float = 1e-6
    ds_max: float = 1.0
    max_points: int = 400
    fast_iter: int = 10
    slow_iter: int = 16
    grow: float = 1.6
    shrink: float = 0.6
    max_angle_deg: float = 20.0
    max_period_change: float = 0.2
    detect: bool = True
    locate: bool = True
    locate_tol: float = 1e-7
    locate_iter: int = 30
    hopf_amplitude: float = 1e-2
    switch_period_doubling: bool = True
    switch_amplitude: float = 2e-2
    max_branches: int = 4


# --- the system ----------------------------------------------------------------------------


def _generic_observe(system, Y, T, U) -> dict:
    """Figures of a generic system: the extrema of c . y over one period (Fourier-refined)."""
    e = Y @ system.section
    hi, lo = periodic_extrema(e)
    return {"period": T, "max": float(hi), "min": float(lo), "amplitude": 0.5 * float(hi - lo)}


class System:
    """An autonomous system y' = f(y; U) given by a numba kernel.

    rhs: the kernel rhs(t, y, args, dy) -> bool (False: f cannot be evaluated at y).
    args_of: U -> the kernel's argument tuple at parameter value U (a fresh tuple: any
        scratch arrays in it are the kernel's own).
    n: the state size.
    section: the vector c of the phase condition c . f(y0) = 0 (and of the figures of a
        generic system); default e_0.
    half: for a second-order system y = [q, q'] with f[:half] = y[half:2 half] exactly
        (the pipe: half = N), the top half of J is set to [0, I] exactly; 0 otherwise.
    weights: w, the inverse natural units of the state components (default 1): the
        arclength norm weighs component i by w_i, and the difference steps of J are
        fd_step (1 + |w y|_inf) / w_i (so that components of very different sizes, such as
        the pipe's p and p' = omega p, are perturbed alike).
    observe: (system, Y, T, U) -> dict of figures from n_phase samples Y of one period
        (T None for an equilibrium, Y its state repeated).
    """

    def __init__(
        self,
        rhs,
        args_of: Callable[[float], tuple],
        n: int,
        *,
        section=None,
        half: int = 0,
        weights=None,
        observe=None,
        name: str = "system",
        kernels: orbit_kernels.Kernels | None = None,
    ):
        self.rhs = rhs
        self.args_of = args_of
        self.n = int(n)
        c = np.zeros(self.n)
        if section is None:
            c[0] = 1.0
        else:
            c[:] = np.asarray(section, dtype=float)
        self.section = c
        self.half = int(half)
        self.weights = np.ones(self.n)
        if weights is not None:
            self.weights = np.ascontiguousarray(weights, dtype=float)
        self.observe = observe or _generic_observe
        self.name = name
        self.kernels = kernels or orbit_kernels.make_kernels(rhs)
        self._args: dict = {}
        self.evaluations = 0  # kernel evaluations counted by the integrations
        self.implicit = False  # the flow and its variational equations by Radau IIA (stiff)
        self.linear_hopf: Callable | None = None  # U -> (U_cr, omega) guess, where known

    # the argument tuples, cached per U (a continuation asks for the same few values)
    def args(self, U: float) -> tuple:
        U = float(U)
        a = self._args.get(U)
        if a is None:
            if len(self._args) > 32:
                self._args.clear()
            a = self._args[U] = self.args_of(U)
        return a

    def param_step(self, U: float, rel: float) -> float:
        return rel * (1.0 + abs(U))

    def f(self, y, U: float) -> np.ndarray:
        return self.kernels.rhs_value(0.0, np.ascontiguousarray(y, dtype=float), self.args(U))

    def jacobian(self, y, U: float, step: float = FD_STEP) -> np.ndarray:
        y = np.ascontiguousarray(y, dtype=float)
        J = np.empty((self.n, self.n))
        if not self.kernels.jacobian(0.0, y, self.args(U), self.half, step, self.weights, J):
            J[:] = np.nan
        return J

    def jacobian4(self, y, U: float) -> np.ndarray:
        """J by fourth-order central differences (h ~ eps^(1/5)): for the Hopf point, where
        the O(h^2) error of `jacobian` would show in U_cr."""
        y = np.asarray(y, dtype=float)
        delta = EPS**0.2 * (1.0 + float(np.max(np.abs(y) * self.weights)))
        J = np.empty((self.n, self.n))
        for j in range(self.n):
            e = np.zeros(self.n)
            h = delta / self.weights[j]
            e[j] = h
            J[:, j] = (8.0 * (self.f(y + e, U) - self.f(y - e, U))
                       - (self.f(y + 2 * e, U) - self.f(y - 2 * e, U))) / (12.0 * h)  # fmt: skip
        for i in range(self.half):
            J[i] = 0.0
            J[i, self.half + i] = 1.0
        return J

    def f_U(self, y, U: float, rel: float = FD_STEP) -> np.ndarray:
        h = self.param_step(U, rel)
        return (self.f(y, U + h) - self.f(y, U - h)) / (2.0 * h)

    def flow(self, y0, t, U: float, opts: OrbitOptions) -> np.ndarray:
        """States at the times t (t[0] is y0's time 0; t increasing); raises OrbitError."""
        t = np.asarray(t, dtype=float)
        Y = np.zeros((t.size, self.n))
        st = np.zeros(5)
        y0 = np.ascontiguousarray(y0, dtype=float)
        h_max = max(float(t[-1]), 1e-300)
        solve = self.kernels.solve_implicit if self.implicit else self.kernels.solve
        status = solve(self.args(U), 0.0, y0, t, opts.rtol, opts.atol, h_max, opts.max_steps, Y,
                       st)  # fmt: skip
        self.evaluations += int(st[2])
        if status != base.OK:
            raise OrbitError(f"flow failed: {base.STATUS_TEXT.get(status, status)}")
        return Y

    def variational(self, y0, t_end: float, U: float, opts: OrbitOptions, param: bool = True):
        """(y(t_end), Phi(t_end), psi(t_end)) from the variational equations (psi = dy/dU,
        None without param); raises OrbitError."""
        n = self.n
        ncol = n + (1 if param else 0)
        sig = opts.atol / opts.rtol  # see orbit_kernels: Phi's own absolute tolerance
        Y0 = np.zeros(n + n * ncol)
        Y0[:n] = y0
        for k in range(n):
            Y0[n + k * n + k] = sig
        dpar = self.param_step(U, opts.param_step)
        a = self.args(U)
        ap, am = (self.args(U + dpar), self.args(U - dpar)) if param else (a, a)
        ctl = np.zeros(orbit_kernels.CTL_SIZE)
        ctl[orbit_kernels.C_HALF] = self.half
        ctl[orbit_kernels.C_STEP] = opts.fd_step
        ctl[orbit_kernels.C_DPAR] = dpar
        ctl[orbit_kernels.C_NPAR] = 1.0 if param else 0.0
        ctl[orbit_kernels.C_SCALE] = sig
        if self.implicit:
            return self._variational_implicit(y0, t_end, opts, (a, ap, am, ctl, self.weights),
                                              ncol, param)  # fmt: skip
        vargs = (a, ap, am, ctl, self.weights, *(np.zeros(n) for _ in range(6)))
        Y = np.zeros((2, Y0.size))
        st = np.zeros(5)
        status = self.kernels.var_solve(
            vargs, 0.0, Y0, np.array([0.0, t_end]), opts.rtol, opts.atol, max(t_end, 1e-300),
            opts.max_steps, Y, st,
        )  # fmt: skip
        self.evaluations += int(st[2]) * (1 + 2 * ncol + (2 if param else 0))
        if status != base.OK:
            raise OrbitError(f"variational equations failed: {base.STATUS_TEXT.get(status)}")
        out = Y[1]
        Phi = out[n : n + n * n].reshape(n, n).T / sig  # column k is block k
        psi = out[n + n * n :] / sig if param else None
        return out[:n].copy(), Phi, psi

    def _variational_implicit(self, y0, t_end, opts, vargs, ncol, param):
        """variational() by Radau IIA and the derivative of its steps (orbit_kernels)."""
        n = self.n
        S = np.zeros((n, ncol))
        S[:, :n] = np.eye(n)
        y = np.array(y0, dtype=float)
        st = np.zeros(5)
        status = self.kernels.var_solve_implicit(vargs, 0.0, y, float(t_end), opts.rtol,
                                                 opts.atol, max(t_end, 1e-300), opts.max_steps,
                                                 S, st)  # fmt: skip
        self.evaluations += int(st[2])
        if status != base.OK:
            raise OrbitError(f"variational equations failed: {base.STATUS_TEXT.get(status)}")
        return y, S[:, :n].copy(), (S[:, n].copy() if param else None)

    def figures(self, segments: np.ndarray, T: float, U: float, opts: OrbitOptions) -> dict:
        """Figures of the periodic orbit through the segment starts (m, n) with period T: one
        period sampled at n_phase equally spaced phases, each from its own segment's start."""
        m = segments.shape[0]
        t = T * np.arange(opts.n_phase) / opts.n_phase
        seg = np.minimum((t * m / T).astype(int), m - 1)
        Y = np.empty((t.size, self.n))
        for k in range(m):
            pick = np.nonzero(seg == k)[0]
            if pick.size == 0:
                continue
            local = np.concatenate([[0.0], t[pick] - k * T / m])
            Y[pick] = self.flow(segments[k], local, U, opts)[1:]
        return self.observe(self, Y, T, U)

    def equilibrium_figures(self, y, U: float) -> dict:
        return self.observe(self, np.repeat(np.asarray(y, dtype=float)[None, :], 4, axis=0),
                            None, U)  # fmt: skip


def pipe_system(pipe=None, field=None, pattern=None, numerics=None) -> System:
    """The pipe of hmspipe.galerkin as a System: y = [p, p'] (half = N), U the flow velocity,
    the section the tip rotation theta_tip = phi(1) . p (the one hmspipe.steady uses), the
    figures those of hmspipe.steady (computed by its observer), and the arclength weights 1
    for p and 1 / omega for p', omega the flutter frequency of hmspipe.stability (the
    lowest natural frequency at rest where there is none). For a parallel field the linear
    U_cr (stability.py) is the starting guess of hopf(). In a stiff space (stiff_space) the
    flow and the variational equations are integrated by Radau IIA."""
    from .galerkin import PipeModel
    from .params import Field, Numerics, Pattern, Pipe

    pipe, field = pipe or Pipe(), field or Field()
    pattern, numerics = pattern or Pattern(), numerics or Numerics()
    model = PipeModel(pipe, field, pattern, numerics)
    n = model.modes
    c = np.concatenate([model.tip.phi[:, 0], np.zeros(n)])
    sysm = System(
        orbit_kernels.pipe_rhs,
        model.rhs_args,
        2 * n,
        section=c,
        half=n,
        observe=_pipe_observe,
        name="pipe",
        kernels=orbit_kernels.PIPE,
    )
    sysm.model = model
    sysm.implicit = stiff_space(numerics)
    omega = None
    if field.angle == 0.0:
        from .stability import FLUTTER, LinearStability

        linear = LinearStability(pipe, field, pattern, numerics).critical_flow_velocity()
        if linear.kind == FLUTTER:
            sysm.linear_hopf = lambda: (linear.U_cr, linear.frequency)
            omega = linear.frequency
    if omega is None:  # the lowest natural frequency of the pipe at rest
        lin = model.linear
        K = lin.stiffness(0.0, field.P)
        lam = np.linalg.eigvals(np.linalg.solve(lin.Mbar, K))
        omega = float(np.sqrt(np.min(np.abs(lam))))
    sysm.weights = np.concatenate([np.ones(n), np.full(n, 1.0 / max(omega, 1e-3))])
    return sysm


def _pipe_observe(system, Y, T, U) -> dict:
    """The figures of hmspipe.steady (hmspipe.observe) from samples of one period, or of an
    equilibrium (T None: its state, repeated)."""
    obs = Observer.of(system.model)
    if T is None:
        return observe(obs, Y[:1], EQUILIBRIUM).figures | {"period": None}
    seen = observe(obs, Y, CYCLE)
    if not seen.finite:
        raise OrbitError("non-finite figures")
    return seen.figures | {"period": T}


# --- Floquet multipliers -------------------------------------------------------------------


@dataclass
class Floquet:
    """Floquet multipliers of a periodic orbit.

    multipliers: the n eigenvalues of the monodromy matrix, by decreasing modulus.
    trivial: the one closest to 1; trivial_error = |trivial - 1| (the accuracy check).
    nontrivial: the n - 1 multipliers of the Poincare map, by decreasing modulus.
    stable: every non-trivial |mu| < 1.
    """

    multipliers: np.ndarray
    trivial: complex
    trivial_error: float
    nontrivial: np.ndarray
    stable: bool
    vectors: np.ndarray | None = None  # eigenvectors of M, columns in the order of multipliers

    @property
    def max_modulus(self) -> float:
        return float(np.max(np.abs(self.nontrivial))) if self.nontrivial.size else 0.0


def _by_modulus(z: np.ndarray) -> np.ndarray:
    return np.lexsort((-z.imag, -np.abs(z)))


def floquet(monodromy, f0=None) -> Floquet:
    """Floquet multipliers of the monodromy matrix M; with f0 = f(y0) (the flow direction at
    the orbit's start), the non-trivial ones come from the Poincare map
    (I - f0 f0^T / |f0|^2) M on f0's orthogonal complement (exact in the presence of a
    second multiplier near 1); without it, they are eig(M) less the one closest to 1."""
    M = np.asarray(monodromy, dtype=float)
    n = M.shape[0]
    mu, V = np.linalg.eig(M)
    order = _by_modulus(mu)
    mu, V = mu[order], V[:, order]
    k = int(np.argmin(np.abs(mu - 1.0)))
    trivial = complex(mu[k])
    if f0 is not None and np.linalg.norm(f0) > 0.0:
        f0 = np.asarray(f0, dtype=float)
        u = f0 / np.linalg.norm(f0)
        Q = np.linalg.svd(np.eye(n) - np.outer(u, u))[0][:, : n - 1]
        P = M - np.outer(u, u @ M)
        nontriv = np.linalg.eigvals(Q.T @ P @ Q)
    else:
        nontriv = np.delete(mu, k)
    nontriv = nontriv[_by_modulus(nontriv)]
    stable = bool(np.all(np.abs(nontriv) < 1.0))
    return Floquet(mu, trivial, float(abs(trivial - 1.0)), nontriv, stable, V)


# --- shooting ------------------------------------------------------------------------------


class _Cycles:
    """The periodic-orbit equations with m shooting segments.

    x = [x_0, ..., x_{m-1}, T]; R_k = phi_{T/m}(x_k) - x_{k+1 mod m}, R_m n = c . f(x_0).
    """

    kind = CYCLE

    def __init__(self, system: System, m: int, opts: OrbitOptions):
        self.sys, self.m, self.opts = system, int(m), opts
        self.n = system.n
        self.dim = self.m * self.n + 1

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
        new = _Cycles(self.sys, m_new, self.opts)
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


def _auto_segments(growth: float, opts: OrbitOptions) -> int:
    if growth <= opts.growth_limit:
        return 1
    m = int(math.ceil(math.log(growth) / math.log(opts.growth_limit)))
    return min(max(m, 2), opts.max_segments)


def _solve(A, b):
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, b, rcond=None)[0]


def _orient_section(system: System, y0, T, U, opts):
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
        y0 = _orient_section(system, y0, T, U, opts)
    m = opts.segments or 1
    problem = _Cycles(system, m, opts)
    x = np.concatenate([y0, [T]])
    if m > 1:
        problem, x = _Cycles(system, 1, opts).resegment(x, U, m)
    DF0 = None
    if opts.segments is None:
        _, DF0, info = problem.linearize(x, U)
        m_auto = _auto_segments(info["growth"], opts)
        if m_auto > 1:
            problem, x = problem.resegment(x, U, m_auto)
            DF0 = None
    x, R, DF, info, it = _newton(problem, x, U, DF0)
    it = (it[0], it[1] + (DF0 is not None))
    return _make_orbit(problem, x, U, R, info, it, figures, t0, ev0)


def _newton(problem, x, U, DF0=None):
    """problem(x; U) = 0 at fixed U: quasi-Newton (Broyden) steps from the Jacobian DF0 (or a
    linearization at x), fresh linearizations where they fail to contract and at the
    solution (see _Continuer.correct). Returns (x, R, DF, info, (broyden, linearizations));
    raises OrbitError."""
    cont = _Continuer(problem, ContinuationOptions())
    res = cont.correct(np.append(x, U), None, DF0, U_fixed=U)
    if res is None:
        raise OrbitError(f"Newton did not converge ({problem.kind} at U = {U:g})")
    z, R, DF, info, it = res
    return z[:-1], R, DF, info, it


def _make_orbit(problem, x, U, R, info, it, figures, t0, ev0) -> Orbit:
    seg, T = problem.split(x)
    fl = floquet(info["monodromy"], info["f0"])
    figs = problem.sys.figures(seg, T, U, problem.opts) if figures else {}
    return Orbit(
        U=float(U), y0=seg[0].copy(), period=T, floquet=fl, monodromy=info["monodromy"],
        segments=seg.copy(), figures=figs, residual=problem.error(R, x), iterations=it[1],
        broyden=it[0],
        evaluations=problem.sys.evaluations - ev0, wall_s=time.perf_counter() - t0,
    )  # fmt: skip


# --- equilibria ----------------------------------------------------------------------------


class _Equilibria:
    """The equilibrium equations f(y; U) = 0."""

    kind = EQUILIBRIUM

    def __init__(self, system: System, opts: OrbitOptions):
        self.sys, self.opts = system, opts
        self.n = self.dim = system.n

    def residual(self, x, U):
        return self.sys.f(x, U)

    def linearize(self, x, U):
        J = self.sys.jacobian(x, U, self.opts.fd_step)
        DF = np.empty((self.n, self.n + 1))
        DF[:, :-1] = J
        DF[:, -1] = self.sys.f_U(x, U, self.opts.param_step)
        return self.sys.f(x, U), DF, {"jacobian": J}

    def error(self, R, x):
        return float(np.max(np.abs(R)) / (1.0 + np.max(np.abs(x))))

    def weights(self):
        return self.sys.weights.copy()


@dataclass
class Equilibrium:
    """An equilibrium: state, eigenvalues of J (by decreasing real part) and stability."""

    U: float
    y: np.ndarray
    eigenvalues: np.ndarray
    stable: bool
    figures: dict
    residual: float
    iterations: int


def _eigen(J):
    lam = np.linalg.eigvals(J)
    return lam[np.lexsort((-lam.imag, -lam.real))]


def equilibrium(
    system: System, U: float, y=None, *, options: OrbitOptions | None = None, figures=True
) -> Equilibrium:
    """The equilibrium near y (default 0) at parameter U, by Newton; raises OrbitError."""
    opts = options or default_options(system)
    problem = _Equilibria(system, opts)
    x = np.zeros(system.n) if y is None else np.asarray(y, dtype=float).copy()
    x, R, DF, info, it = _newton(problem, x, U)
    lam = _eigen(info["jacobian"])
    return Equilibrium(
        float(U), x, lam, bool(np.all(lam.real < 0)),
        system.equilibrium_figures(x, U) if figures else {}, problem.error(R, x), sum(it),
    )  # fmt: skip


# --- the Hopf point and its criticality ----------------------------------------------------


@dataclass
class Hopf:
    """A Hopf point: U, the frequency omega of the critical pair, its crossing slope
    dRe(lambda)/dU, the first Lyapunov coefficient l1 (Kuznetsov's normalization <q, q> = 1,
    <p, q> = 1; l1 < 0 supercritical) with the change between two difference steps, the
    equilibrium and the eigenvector q, its phase turned so that c . q is real and positive
    (then y_e + eps Re(q e^{i omega t}) starts at a maximum of c . y)."""

    U: float
    frequency: float
    slope: float
    l1: float
    l1_error: float
    criticality: str
    y: np.ndarray
    q: np.ndarray
    p: np.ndarray
    eigenvalues: np.ndarray
    section: np.ndarray = field(default=None, repr=False)

    def to_dict(self) -> dict:
        return {
            "U": self.U, "frequency": self.frequency, "criticality": self.criticality,
            "l1": self.l1, "l1_error": self.l1_error, "slope": self.slope,
            "period": 2.0 * math.pi / self.frequency,
        }  # fmt: skip

    def radius(self, U: float) -> float:
        """Normal-form radius |z| of the cycle at U: |z|^2 = -slope (U - U_H) / (omega l1)."""
        r2 = -self.slope * (U - self.U) / (self.frequency * self.l1)
        return math.sqrt(r2) if r2 > 0 else math.nan

    def guess(self, U: float | None = None, amplitude: float | None = None):
        """(y0, T, U) of the cycle near the Hopf point: y0 = y_e + 2 |z| Re(q), T = 2 pi /
        omega, either at the given U (|z| from the normal form) or for the given amplitude
        of c . y (and U from the normal form)."""
        c_q = float(np.real(self.section @ self.q))
        if amplitude is not None:
            r = amplitude / (2.0 * c_q)
            U = self.U - r * r * self.frequency * self.l1 / self.slope
        else:
            r = self.radius(U)
            if not math.isfinite(r):
                raise OrbitError(f"no cycle at U = {U} on this side of the {self.criticality} "
                                 f"Hopf point at U = {self.U}")  # fmt: skip
        return self.y + 2.0 * r * self.q.real, 2.0 * math.pi / self.frequency, float(U)


class _Forms:
    """The multilinear forms B(x, y), C(x, y, z) of f at y_e by fourth-order central
    differences along unit directions (polarization for mixed arguments, complex arguments
    by linearity): h2 ~ eps^(1/6) and h3 ~ eps^(1/7) balance truncation and round-off."""

    def __init__(self, system: System, y_e, U, scale: float = 1.0):
        self.sys, self.y, self.U = system, np.asarray(y_e, float), U
        s = 1.0 + float(np.max(np.abs(self.y)))
        self.h2 = scale * EPS ** (1.0 / 6.0) * s
        self.h3 = scale * EPS ** (1.0 / 7.0) * s
        self.f0 = system.f(self.y, U)

    def _f(self, v):
        return self.sys.f(self.y + v, self.U)

    def d2(self, v):
        s = np.linalg.norm(v)
        if s == 0.0:
            return np.zeros_like(self.y)
        u, h = v / s, self.h2
        f = self._f
        val = -f(2 * h * u) + 16 * f(h * u) - 30 * self.f0 + 16 * f(-h * u) - f(-2 * h * u)
        return val / (12 * h * h) * s * s

    def d3(self, v):
        s = np.linalg.norm(v)
        if s == 0.0:
            return np.zeros_like(self.y)
        u, h = v / s, self.h3
        f = self._f
        val = (-f(3 * h * u) + 8 * f(2 * h * u) - 13 * f(h * u) + 13 * f(-h * u)
               - 8 * f(-2 * h * u) + f(-3 * h * u))  # fmt: skip
        return val / (8 * h**3) * s**3

    def B_real(self, u, v):
        return 0.25 * (self.d2(u + v) - self.d2(u - v))

    def B(self, x, y):
        xr, xi, yr, yi = x.real, x.imag, y.real, y.imag
        re = self.B_real(xr, yr) - (self.B_real(xi, yi) if np.any(xi) and np.any(yi) else 0.0)
        im = (self.B_real(xr, yi) if np.any(yi) else 0.0) + (
            self.B_real(xi, yr) if np.any(xi) else 0.0
        )
        return re + 1j * im

    def C_qqqbar(self, q):
        """C(q, q, conj q) = C(a,a,a) + C(a,b,b) + i (C(a,a,b) + C(b,b,b)), q = a + i b."""
        a, b = q.real, q.imag
        Da, Db, Dp, Dm = self.d3(a), self.d3(b), self.d3(a + b), self.d3(a - b)
        Caab = (Dp - Dm - 2 * Db) / 6.0
        Cabb = (Dp + Dm - 2 * Da) / 6.0
        return Da + Cabb + 1j * (Caab + Db)


def first_lyapunov(system: System, y_e, U, A, omega, q, p, scale: float = 1.0) -> float:
    """Kuznetsov's l1 = Re[<p, C(q,q,qb)> - 2 <p, B(q, A^-1 B(q,qb))>
    + <p, B(qb, (2 i omega - A)^-1 B(q,q))>] / (2 omega), with A q = i omega q,
    A^T p = -i omega p, <p, q> = p^H q = 1 (Elements of Applied Bifurcation Theory, (3.20))."""
    F = _Forms(system, y_e, U, scale)
    n = A.shape[0]
    qb = q.conj()
    h11 = np.linalg.solve(A, F.B(q, qb).real)
    h20 = np.linalg.solve(2j * omega * np.eye(n) - A, F.B(q, q))
    val = np.vdot(p, F.C_qqqbar(q)) - 2 * np.vdot(p, F.B(q, h11)) + np.vdot(p, F.B(qb, h20))
    return float(val.real / (2.0 * omega))


def _critical_pair(J, near=None):
    lam = np.linalg.eigvals(J)
    cplx = lam[lam.imag > 1e-8 * (1.0 + np.abs(lam))]
    if cplx.size == 0:
        return None
    if near is None:
        return cplx[np.argmin(np.abs(cplx.real))]
    return cplx[np.argmin(np.abs(cplx - near))]


def hopf(
    system: System,
    U: float | None = None,
    y=None,
    *,
    options: OrbitOptions | None = None,
    xtol: float = 1e-13,
) -> Hopf:
    """The Hopf point near U on the branch of equilibria through y (default 0): the critical
    pair's real part is driven to zero by the secant method in U (from the linear U_cr where
    the system knows it), then the first Lyapunov coefficient at two difference steps.
    Raises OrbitError where no complex pair or no crossing is found."""
    opts = options or default_options(system)
    if U is None:
        if system.linear_hopf is None:
            raise OrbitError("hopf() needs a starting U for this system")
        guess = system.linear_hopf()
        if guess is None:
            raise OrbitError("no flutter found by the linear analysis")
        U = guess[0]
    y_e = np.zeros(system.n) if y is None else np.asarray(y, dtype=float)
    state = {"y": y_e, "lam": None}

    def growth(u):
        eq = equilibrium(system, u, state["y"], options=opts, figures=False)
        lam = _critical_pair(system.jacobian4(eq.y, u), state["lam"])
        if lam is None:
            raise OrbitError(f"no complex pair of eigenvalues at U = {u}")
        state["y"], state["lam"] = eq.y, lam
        return float(lam.real)

    u0, g0 = float(U), growth(float(U))
    u1 = u0 + 1e-4 * (1.0 + abs(u0))
    g1 = growth(u1)
    for _ in range(60):
        if g1 == g0:
            break
        u2 = u1 - g1 * (u1 - u0) / (g1 - g0)
        u0, g0 = u1, g1
        u1, g1 = u2, growth(u2)
        if abs(u1 - u0) <= xtol * (1.0 + abs(u1)) or g1 == 0.0:
            break
    else:
        raise OrbitError("the Hopf point's secant iteration did not converge")
    Uc = u1
    y_e = state["y"]
    d = 1e-5 * (1.0 + abs(Uc))
    slope = (growth(Uc + d) - growth(Uc - d)) / (2.0 * d)
    growth(Uc)  # leave state at U_c
    A = system.jacobian4(y_e, Uc)
    lam, V = np.linalg.eig(A)
    k = int(np.argmin(np.abs(lam - state["lam"])))
    omega = float(lam[k].imag)
    q = V[:, k] / np.linalg.norm(V[:, k])
    lamT, W = np.linalg.eig(A.T)
    j = int(np.argmin(np.abs(lamT - lam[k].conj())))
    p = W[:, j]
    p = p / np.conj(np.vdot(p, q))
    cq = system.section @ q
    if abs(cq) > 0:
        rot = np.conj(cq) / abs(cq)
        q, p = q * rot, p * rot
    l1 = first_lyapunov(system, y_e, Uc, A, omega, q, p)
    l1b = first_lyapunov(system, y_e, Uc, A, omega, q, p, scale=2.0)
    err = abs(l1 - l1b)
    crit = DEGENERATE if abs(l1) <= 10 * err else (SUBCRITICAL if l1 > 0 else SUPERCRITICAL)
    return Hopf(Uc, omega, slope, l1, err, crit, y_e.copy(), q, p, _eigen(A), system.section)


# --- continuation --------------------------------------------------------------------------


@dataclass
class _Pt:
    """A converged point of a branch (internal)."""

    z: np.ndarray
    DF: np.ndarray
    info: dict
    tangent: np.ndarray
    iterations: tuple  # (Broyden iterations, linearizations) of its corrector
    data: dict  # floquet / eigenvalues and the tests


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


def _weights(problem, T_scale):
    w = problem.weights()
    if problem.kind == CYCLE:
        w = np.concatenate([w, [1.0 / max(T_scale, 1e-12)]])
    return np.concatenate([w, [1.0]])


class _Continuer:
    """Pseudo-arclength continuation of one problem (cycles or equilibria)."""

    def __init__(self, problem, opts: ContinuationOptions, T_scale: float = 1.0):
        self.p, self.o = problem, opts
        self.sys = problem.sys
        self.W2 = _weights(problem, T_scale) ** 2

    # the tangent: null vector of DF, oriented along `prev`
    def tangent(self, DF, prev):
        A = np.vstack([DF, prev * self.W2])
        b = np.zeros(A.shape[0])
        b[-1] = 1.0
        t = _solve(A, b)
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

    def analyse(self, z, R, DF, info, it, prev_tangent) -> _Pt:
        tan = self.tangent(DF, prev_tangent)
        data = {}
        if self.p.kind == CYCLE:
            fl = floquet(info["monodromy"], info["f0"])
            data["floquet"] = fl
            data["tests"] = _cycle_tests(fl, tan[-1])
            data["stable"] = fl.stable
        else:
            lam = _eigen(info["jacobian"])
            data["eigenvalues"] = lam
            data["tests"] = _equilibrium_tests(lam, tan[-1], info["jacobian"])
            data["stable"] = bool(np.all(lam.real < 0))
        return _Pt(z.copy(), DF, info, tan, it, data)

    def correct(self, z_pred, tau, DF0, U_fixed=None):
        """Newton on G(z) = [F(z); tau . W (z - z_pred)] = 0 (or U = U_fixed) with Broyden's
        update of the extended Jacobian, starting from DF0 (the previous point's; None: a
        linearization at z_pred), and a fresh linearization (variational equations) whenever
        an iteration fails to contract and at the converged point, so that the point's DF
        and multipliers are its own. Returns (z, R, DF, info, (quasi, full)) or None."""
        p, opts = self.p, self.p.opts
        z = z_pred.copy()
        if U_fixed is None:
            row = tau * self.W2
        else:
            row = np.zeros(z.size)
            row[-1] = 1.0

        def extended(R, z):
            g = float(row @ (z - z_pred)) if U_fixed is None else z[-1] - U_fixed
            return np.append(R, g)

        quasi = full = 0
        DF = info = None

        def linearize(z):
            nonlocal full
            full += 1
            R, DF, info = p.linearize(z[:-1], z[-1])
            return R, DF, info, np.vstack([DF, row])

        try:
            if DF0 is None:
                R, DF, info, A = linearize(z)
                exact = True
            else:
                R = p.residual(z[:-1], z[-1])
                quasi += 1
                A = np.vstack([DF0, row])
                exact = False
        except OrbitError:
            return None
        G = extended(R, z)
        prev_step = math.inf
        since = 0  # quasi-Newton steps since the last linearization
        while quasi + full < opts.max_iter + 15:
            if not np.all(np.isfinite(G)):
                return None
            dz = _solve(A, -G)
            step = float(np.max(np.abs(dz) / (1.0 + np.abs(z))))
            small = step <= opts.tol and p.error(R, z[:-1]) <= 1e3 * opts.tol
            stalled = exact and step <= opts.stall_tol and step > 0.5 * prev_step
            if small or stalled:
                if exact:
                    return z, R, DF, info, (quasi, full)
                try:
                    R, DF, info, A = linearize(z)
                except OrbitError:
                    return None
                G, exact = extended(R, z), True
                prev_step = step
                continue
            norm = float(np.linalg.norm(G))
            lam = 1.0
            for _ in range(5 if exact else 1):
                z_new = z + lam * dz
                try:
                    R_new = p.residual(z_new[:-1], z_new[-1])
                    G_new = extended(R_new, z_new)
                except OrbitError:
                    G_new = None
                quasi += 1
                if G_new is not None and np.all(np.isfinite(G_new)):
                    if np.linalg.norm(G_new) <= 0.9 * norm or step < 1e-7:
                        break
                G_new = None
                lam *= 0.5
            since += 1
            if G_new is None or (not exact and since > 12):
                if exact:
                    return None  # even damped Newton steps do not reduce G
                try:
                    R, DF, info, A = linearize(z)  # Broyden failed: a fresh Jacobian
                except OrbitError:
                    return None
                G, exact = extended(R, z), True
                since = 0
                continue
            s_vec = z_new - z
            A = A + np.outer((G_new - G) - A @ s_vec, s_vec) / float(s_vec @ s_vec)
            z, R, G, exact = z_new, R_new, G_new, False
            prev_step = step
        return None

    def step(self, pt: _Pt, ds: float, U_fixed=None):
        z_pred = pt.z + ds * pt.tangent
        res = self.correct(z_pred, pt.tangent, pt.DF, U_fixed)
        if res is None:
            return None
        z, R, DF, info, it = res
        return self.analyse(z, R, DF, info, it, pt.tangent)


def _phase_sign(z: np.ndarray) -> float:
    """Sign of a product of factors z_i (real or in conjugate pairs) from their phases."""
    if z.size == 0:
        return 1.0
    ph = np.prod(z / np.maximum(np.abs(z), 1e-300))
    return 1.0 if ph.real >= 0 else -1.0


def _cycle_tests(fl: Floquet, tangent_U: float) -> dict:
    mu = fl.nontrivial
    iu = np.triu_indices(mu.size, 1)
    return {
        "fold": tangent_U,
        "plus": _phase_sign(mu - 1.0),
        "minus": _phase_sign(mu + 1.0),
        "ns": _phase_sign(mu[iu[0]] * mu[iu[1]] - 1.0),
        "complex_out": int(np.sum((np.abs(mu) > 1.0) & (np.abs(mu.imag) > 1e-6))),
    }


def _equilibrium_tests(lam, tangent_U: float, J) -> dict:
    iu = np.triu_indices(lam.size, 1)
    return {
        "fold": tangent_U,
        "det": float(np.sign(np.linalg.det(J))),
        "hopf": _phase_sign(lam[iu[0]] + lam[iu[1]]),
        "complex_unstable": int(np.sum((lam.real > 0) & (np.abs(lam.imag) > 1e-8))),
    }


def _events(kind, a: dict, b: dict) -> list[str]:
    """Bifurcations between two points from their test functions."""
    out = []
    fold = a["fold"] * b["fold"] < 0
    if fold:
        out.append(FOLD)
    if kind == CYCLE:
        if a["plus"] != b["plus"] and not fold:
            out.append(BRANCH_POINT)
        if a["minus"] != b["minus"]:
            out.append(PERIOD_DOUBLING)
        if a["ns"] != b["ns"] and a["complex_out"] != b["complex_out"]:
            out.append(TORUS)
    else:
        if a["det"] != b["det"] and not fold:
            out.append(BRANCH_POINT)
        if a["hopf"] != b["hopf"] and a["complex_unstable"] != b["complex_unstable"]:
            out.append(HOPF)
    return out


def _test_value(kind: str, pt: _Pt) -> tuple[float, complex]:
    """The continuous test function that locates a bifurcation of `kind`, and the critical
    multiplier or eigenvalue."""
    if kind == FOLD:
        crit = None
        if "floquet" in pt.data:
            mu = pt.data["floquet"].nontrivial
            crit = complex(mu[np.argmin(np.abs(mu - 1.0))]) if mu.size else None
        else:
            lam = pt.data["eigenvalues"]
            crit = complex(lam[np.argmin(np.abs(lam))])
        return float(pt.tangent[-1]), crit
    if "floquet" in pt.data:
        # the multiplier of the right kind nearest the unit circle on a log scale (a
        # multiplier that crossed it has moved on, the others may be far inside); the test
        # is log |mu|
        mu = pt.data["floquet"].nontrivial
        real = np.abs(mu.imag) <= 1e-6 * (1.0 + np.abs(mu))
        if kind == PERIOD_DOUBLING:
            pick = np.nonzero(real & (mu.real < 0))[0]
        elif kind == BRANCH_POINT:
            pick = np.nonzero(real & (mu.real > 0))[0]
        else:
            pick = np.nonzero(~real)[0]
        if pick.size == 0:
            return math.nan, complex(math.nan)
        logs = np.log(np.maximum(np.abs(mu[pick]), 1e-300))
        k = pick[int(np.argmin(np.abs(logs)))]
        return float(np.log(abs(mu[k]))), complex(mu[k])
    lam = pt.data["eigenvalues"]
    if kind == BRANCH_POINT:
        real = np.nonzero(np.abs(lam.imag) <= 1e-8 * (1 + np.abs(lam)))[0]
        k = real[np.argmin(np.abs(lam[real]))] if real.size else int(np.argmin(np.abs(lam)))
        return float(lam[k].real), complex(lam[k])
    cplx = np.nonzero(lam.imag > 1e-8 * (1 + np.abs(lam)))[0]
    if cplx.size == 0:
        return math.nan, complex(math.nan)
    k = cplx[np.argmin(np.abs(lam[cplx].real))]
    return float(lam[k].real), complex(lam[k])


def _locate(cont: _Continuer, a: _Pt, ds_b: float, b: _Pt, kind: str):
    """The point between a and b (at arclength ds_b from a) where the test function of
    `kind` vanishes: Illinois iterations on the arclength from a. Returns (point, critical)."""
    ga, _ = _test_value(kind, a)
    gb, crit_b = _test_value(kind, b)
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
        g, c = _test_value(kind, pt)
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


class _Run:
    """Continuation of one or more branches (branch switching at period doublings)."""

    def __init__(self, system: System, U_range, orbit_opts, cont_opts, progress=None):
        self.sys = system
        self.lo, self.hi = min(U_range), max(U_range)
        self.U_range = U_range
        self.oo, self.co = orbit_opts, cont_opts
        self.branches: list[Branch] = []
        self.queue: list = []
        self.progress = progress  # called with each point recorded

    def record(self, problem, pt: _Pt, branch: Branch, label: str | None = None) -> dict:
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

    def run_branch(self, problem, first: _Pt, branch: Branch, ds0: float, T_scale: float):
        """Continue from `first` (already analysed, tangent set) until U leaves the range."""
        co = self.co
        cont = _Continuer(problem, co, T_scale)
        cont.W2 = _weights(problem, T_scale) ** 2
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
                factor = _auto_segments(new.info["growth"], self.oo)
                if factor > 1 and problem.m < self.oo.max_segments:
                    problem, cont, new = self.resegment(problem, new, factor, T_scale)
            quasi, full = new.iterations
            if full <= 1 and quasi <= co.fast_iter:
                ds = min(ds * co.grow, co.ds_max)
            elif full >= 3 or quasi >= co.slow_iter:
                ds = max(ds * co.shrink, co.ds_min)
            pt = new

    def resegment(self, problem, pt: _Pt, factor: int, T_scale: float):
        """Continue with `factor` times the segments from pt on (the fundamental matrix of a
        segment grew past growth_limit): the orbit resampled, linearized and its tangent
        oriented along pt's (T, U) components."""
        m_new = min(problem.m * factor, self.oo.max_segments)
        U = float(pt.z[-1])
        new_problem, x = problem.resegment(pt.z[:-1], U, m_new)
        cont = _Continuer(new_problem, self.co, T_scale)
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

    def detect(self, cont, problem, a: _Pt, b: _Pt, ds, branch: Branch):
        events = _events(problem.kind, a.data["tests"], b.data["tests"])
        for kind in events:
            if self.co.locate:
                at, crit = _locate(cont, a, float((b.z - a.z) @ (cont.W2 * a.tangent)), b, kind)
            else:
                at, crit = b, _test_value(kind, b)[1]
            U = float(at.z[-1])
            period = float(at.z[-2]) if problem.kind == CYCLE else None
            y0 = at.z[: problem.n].copy()
            self.record(problem, at, branch, label=kind)
            bif = Bifurcation(kind, U, branch.id, len(branch.points) - 1, period, crit, y0)
            branch.bifurcations.append(bif)
            if kind == PERIOD_DOUBLING and problem.kind == CYCLE and self.co.switch_period_doubling:
                self.queue.append(("pd", problem, at, branch.id))
            if kind == HOPF and problem.kind == EQUILIBRIUM:
                self.queue.append(("hopf", problem, at, branch.id))

    # starting points ------------------------------------------------------------------
    def first_equilibrium(self, U0, y, direction) -> tuple:
        problem = _Equilibria(self.sys, self.oo)
        eq = equilibrium(self.sys, U0, y, options=self.oo)
        z = np.append(eq.y, U0)
        R, DF, info = problem.linearize(eq.y, U0)
        cont = _Continuer(problem, self.co)
        hint = np.zeros(z.size)
        hint[-1] = direction
        tan = cont.null_tangent(DF, hint)
        return problem, cont.analyse(z, R, DF, info, (0, eq.iterations), tan)

    def first_cycle_from_hopf(self, h: Hopf):
        """The first cycle off a Hopf point: the amplitude direction Re(q) is the branch's
        tangent there; the predictor is the normal-form guess at hopf_amplitude, corrected
        with the arclength condition along Re(q). One shooting segment (near a Hopf point
        the flow does not grow; the branch re-segments where it does)."""
        problem = _Cycles(self.sys, 1, self.oo)
        T0 = 2.0 * math.pi / h.frequency
        cont = _Continuer(problem, self.co, T0)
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
        problem = _Cycles(self.sys, m, self.oo)
        x = np.concatenate([orbit.segments.ravel(), [orbit.period]])
        R, DF, info = problem.linearize(x, orbit.U)
        cont = _Continuer(problem, self.co, orbit.period)
        z = np.append(x, orbit.U)
        hint = np.zeros(z.size)
        hint[-1] = direction
        tan = cont.null_tangent(DF, hint)
        return problem, cont.analyse(z, R, DF, info, (orbit.broyden, orbit.iterations + 1), tan)

    def doubled_from(self, problem: _Cycles, at: _Pt):
        """The first point of the period-doubled branch from a PD point: the eigenvector v of
        the multiplier -1, predictor (x + eps v, 2T, U_PD) with the arclength condition along
        v, on the problem of period 2T (twice the segments)."""
        fl = at.data["floquet"]
        k = int(np.argmin(np.abs(fl.multipliers + 1.0)))
        v = np.real(fl.vectors[:, k])
        seg, T = problem.split(at.z[:-1])
        U = float(at.z[-1])
        m2 = 2 * problem.m
        new = _Cycles(self.sys, m2, self.oo)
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
        cont = _Continuer(new, self.co, 2.0 * T)
        tau = np.concatenate([dv, [0.0, 0.0]])
        tau /= math.sqrt(float(tau @ (cont.W2 * tau)))
        z0 = np.append(x0, U)
        z_pred = z0 + self.co.switch_amplitude * tau
        res = cont.correct(z_pred, tau, None)
        if res is None:
            raise OrbitError(f"no period-doubled cycle found at U = {U}")
        z, R, DF, info, it = res
        return new, cont.analyse(z, R, DF, info, it, tau), 2.0 * T


@dataclass
class Branches:
    """What a continuation found.

    hopf: the Hopf point the cycles start from (dict: U, frequency, criticality, l1, l1_error,
        slope, period), or None.
    bifurcations: dicts kind (fold, branch_point, period_doubling, torus, hopf), U, branch,
        index (of its record in that branch's points), period, critical (multiplier or
        eigenvalue), y0.
    points: the points of every branch, branch after branch and in order along each; every
        one has the keys U, period (None for equilibria), the figures (hmspipe.steady's
        FIGURES for the pipe: theta_tip_max_deg ... sigma_min; max, min, amplitude of c . y
        for a generic system), stable, multipliers (the n - 1 non-trivial ones; None for
        equilibria), trivial_error, eigenvalues (equilibria and the Hopf point), y0 (the
        orbit's start on the section, or the equilibrium), segments, kind ('cycle',
        'equilibrium', or 'hopf' for the Hopf point that opens a cycle branch), branch,
        label (the bifurcation a point is, else ''), iterations.
    branches: dicts id, kind, parent, origin, stop, period_multiple, points, rejected.
    """

    hopf: dict | None
    bifurcations: list
    points: list
    branches: list
    wall_s: float = 0.0
    evaluations: int = 0

    def branch_points(self, branch: int) -> list:
        return [p for p in self.points if p["branch"] == branch]

    def cycles_at(self, system: System, U: float, options: OrbitOptions | None = None):
        """The cycles of the continued branches at exactly U: wherever two consecutive cycle
        points of a branch bracket U, the orbit shot at U (Newton at fixed U) from their
        interpolated start and period. A list of (branch id, both neighbours stable,
        Orbit), one per bracket where Newton converged (a branch that folds back gives
        several)."""
        found = []
        by_branch: dict = {}
        for p in self.points:
            if p["kind"] == CYCLE:
                by_branch.setdefault(p["branch"], []).append(p)
        for bid, pts in by_branch.items():
            for a, b in zip(pts, pts[1:], strict=False):
                if a["U"] == b["U"] or not min(a["U"], b["U"]) <= U <= max(a["U"], b["U"]):
                    continue
                w = (U - a["U"]) / (b["U"] - a["U"])
                y0 = (1.0 - w) * a["y0"] + w * b["y0"]
                T = (1.0 - w) * a["period"] + w * b["period"]
                try:
                    orbit = shoot(system, y0, T, U, options=options)
                except OrbitError:
                    continue
                found.append((bid, bool(a["stable"] and b["stable"]), orbit))
        return found


def continuation(
    system: System,
    U_range,
    *,
    start=None,
    y_eq=None,
    kind: str = CYCLE,
    options: OrbitOptions | None = None,
    continuation_options: ContinuationOptions | None = None,
    progress=None,
) -> Branches:
    """Continue a branch of cycles or equilibria of `system` over U_range = (U0, U1);
    progress (optional) is called with every point as it is recorded.

    kind 'cycle' with start None: from the Hopf point (hopf(system, ...), near the system's
    linear U_cr or found on the branch of equilibria through y_eq from U0), first its branch
    of equilibria from U0 to the Hopf point, then the cycles off it; start an Orbit (from
    shoot) or a Hopf: from there, towards U1. kind 'equilibrium': the equilibria through
    y_eq (or start, an Equilibrium) from U0 to U1, and the cycles off its first Hopf point
    if any (and kind == 'cycle'). Period doublings start the doubled branch (up to
    max_branches branches)."""
    t0 = time.perf_counter()
    ev0 = system.evaluations
    oo = options or default_options(system)
    co = continuation_options or ContinuationOptions()
    U0, U1 = float(U_range[0]), float(U_range[1])
    direction = 1.0 if U1 >= U0 else -1.0
    run = _Run(system, (U0, U1), oo, co, progress)
    h = None

    def new_branch(kind_, parent=None, origin="", multiple=1):
        b = Branch(len(run.branches), kind_, [], [], parent, origin, "", multiple)
        run.branches.append(b)
        return b

    def equilibria(first, last, y, detect):
        sub = _Run(system, (first, last), oo, replace(co, detect=detect), progress)
        sub.branches = run.branches
        problem, pt = sub.first_equilibrium(first, y, 1.0 if last >= first else -1.0)
        b = new_branch(EQUILIBRIUM, origin=f"equilibrium at U = {first:g}")
        sub.run_branch(problem, pt, b, co.ds_max, 1.0)
        return sub

    if isinstance(start, Hopf):
        h = start
    elif isinstance(start, Orbit):
        problem, pt = run.cycle_from_orbit(start, direction)
        b = new_branch(CYCLE, origin=f"orbit at U = {start.U:g}")
        run.run_branch(problem, pt, b, co.ds, start.period)
    elif kind == EQUILIBRIUM or isinstance(start, Equilibrium) or system.linear_hopf is None:
        y = start.y if isinstance(start, Equilibrium) else y_eq
        sub = equilibria(U0, U1, y, co.detect)
        hops = [q for q in sub.queue if q[0] == "hopf"]
        if kind == CYCLE and hops:
            at = hops[0][2]
            h = hopf(system, float(at.z[-1]), at.z[:-1], options=oo)
    else:
        h = hopf(system, None, y_eq, options=oo)
        if min(U0, U1) < h.U:  # the hanging state up to the Hopf point, for the diagram
            equilibria(min(U0, U1), h.U, h.y, False)
    if h is not None and kind == CYCLE:
        # a Hopf point outside the range: the cycles are followed from it into the range
        run.lo, run.hi = min(run.lo, h.U), max(run.hi, h.U)
        problem, pt, T0 = run.first_cycle_from_hopf(h)
        b = new_branch(CYCLE, origin=f"{h.criticality} Hopf point at U = {h.U:.9g}")
        hrec = _hopf_record(system, h, b.id)
        b.points.append(hrec)
        run.run_branch(problem, pt, b, co.ds, T0)
    # branch switching at period doublings
    while run.queue and len(run.branches) < co.max_branches:
        what, problem, at, parent = run.queue.pop(0)
        if what != "pd":
            continue
        try:
            new, pt, T2 = run.doubled_from(problem, at)
        except OrbitError:
            continue
        b = new_branch(CYCLE, parent, f"period doubling at U = {at.z[-1]:.9g}",
                       run.branches[parent].period_multiple * 2)  # fmt: skip
        run.run_branch(new, pt, b, co.ds, T2)
    points = [p for br in run.branches for p in br.points]
    bifs = [bf.to_dict() for br in run.branches for bf in br.bifurcations]
    summary = [
        {"id": br.id, "kind": br.kind, "parent": br.parent, "origin": br.origin,
         "stop": br.stop, "period_multiple": br.period_multiple, "points": len(br.points),
         "rejected": dict(br.rejected)}
        for br in run.branches
    ]  # fmt: skip
    return Branches(
        hopf=h.to_dict() if h is not None else None, bifurcations=bifs, points=points,
        branches=summary, wall_s=time.perf_counter() - t0,
        evaluations=system.evaluations - ev0,
    )  # fmt: skip


def _hopf_record(system: System, h: Hopf, branch: int) -> dict:
    T = 2.0 * math.pi / h.frequency
    figs = system.equilibrium_figures(h.y, h.U) | {"period": T}
    mu = np.exp(h.eigenvalues * T)
    k = int(np.argmin(np.abs(h.eigenvalues - 1j * h.frequency)))
    mu = np.delete(mu, k)
    mu = mu[_by_modulus(mu)]
    return {"U": h.U} | figs | {
        "stable": h.criticality == SUPERCRITICAL, "multipliers": mu, "trivial_error": 0.0,
        "y0": h.y.copy(), "kind": HOPF_POINT, "branch": branch, "label": HOPF, "iterations": 0,
        "segments": 1, "eigenvalues": h.eigenvalues.copy(),
    }  # fmt: skip


def continue_branch(
    pipe=None,
    field=None,
    pattern=None,
    numerics=None,
    U_range=(6.0, 16.0),
    *,
    start=None,
    kind: str = CYCLE,
    options: OrbitOptions | None = None,
    continuation_options: ContinuationOptions | None = None,
    progress=None,
) -> Branches:
    """The bifurcation diagram of one pipe over U_range by continuation: the hanging state up
    to the Hopf point (U_cr of hmspipe.stability, refined on the nonlinear kernel), the
    cycles off it (or off `start`: an Orbit, or a periodic hmspipe.steady.SteadyState), and
    the branches that period doublings on them start. kind 'equilibrium' continues the
    equilibria (start: a state y, e.g. a deflected one of P < 0 or an inclined field). A
    branch that starts at a Hopf point outside U_range keeps its points on the way into it.
    For an inclined field (no linear U_cr) the Hopf point is found on the continued branch
    of deflected equilibria from U_range[0]."""
    system = pipe_system(pipe, field, pattern, numerics)
    oo = options or default_options(system)
    if start is not None and hasattr(start, "status"):  # a SteadyState
        if start.status != "periodic" or start.state is None:
            raise OrbitError(f"a periodic steady state is needed, not {start.status!r}")
        start = shoot(system, start.state, start.period, start.U, options=oo)
    if kind == EQUILIBRIUM and start is not None and not isinstance(start, Equilibrium):
        start = equilibrium(system, U_range[0], start, options=oo)
    return continuation(
        system,
        U_range,
        start=start,
        kind=kind,
        options=oo,
        continuation_options=continuation_options,
        progress=progress,
    )
