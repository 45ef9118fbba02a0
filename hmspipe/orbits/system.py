"""An autonomous system y' = f(y; U) given by a numba kernel: its right-hand side and the
derivatives at a point (VectorField), and its flow (System)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import orbit_kernels
from ..integrate import base
from ..observe import periodic_extrema
from .base import EPS, FD_STEP, OrbitError, OrbitOptions


def generic_observe(system, Y, T, U) -> dict:
    """Figures of a generic system: the extrema of c . y over one period (Fourier-refined)."""
    e = Y @ system.section
    hi, lo = periodic_extrema(e)
    return {"period": T, "max": float(hi), "min": float(lo), "amplitude": 0.5 * float(hi - lo)}


def section_of(n: int, section) -> np.ndarray:
    """The vector c of the phase condition: `section` as n floats, e_0 where it is None."""
    c = np.zeros(n)
    if section is None:
        c[0] = 1.0
    else:
        c[:] = np.asarray(section, dtype=float)
    return c


class VectorField:
    """The right-hand side f(y; U) of a System given by a numba kernel, and its derivatives
    at a point (no integration: what the equilibria and the Hopf point need).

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
        self.section = section_of(self.n, section)
        self.half = int(half)
        self.weights = np.ones(self.n)
        if weights is not None:
            self.weights = np.ascontiguousarray(weights, dtype=float)
        self.observe = observe or generic_observe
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
        """J to fourth order at least, for the Hopf point, where the O(h^2) error of central
        differences would show in U_cr: the kernel's own where it has one, else fourth-order
        central differences (h ~ eps^(1/5))."""
        if self.kernels.exact_jacobian:
            return self.jacobian(y, U)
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


class System(VectorField):
    """An autonomous system y' = f(y; U) given by a numba kernel (its arguments: see
    VectorField), and its flow: the trajectories, the variational equations that give the
    monodromy, and the figures of an orbit or an equilibrium."""

    @property
    def cheap_variational(self) -> bool:
        """The variational equations cost a few flows: on the implicit path with the kernel's
        own Jacobian (three Jacobians and an LU of size 3 half a Radau step: about 3 flows
        for the pipe at N = 20). DOP853 on the variational system costs about 7 flows for
        the paper's pipe (N = 4), and difference Jacobians cost 2n evaluations a stage."""
        return self.implicit and self.kernels.exact_jacobian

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
        """Figures of the periodic orbit through the segment starts (m, n) with period T, from
        its samples at n_phase equally spaced phases (samples)."""
        return self.observe(self, self.samples(segments, T, U, opts), T, U)

    def samples(self, segments: np.ndarray, T: float, U: float, opts: OrbitOptions,
                count: int | None = None) -> np.ndarray:  # fmt: skip
        """One period of the orbit through the segment starts (m, n) with period T at
        `count` (default n_phase) equally spaced phases, each from its own segment's start."""
        m = segments.shape[0]
        count = opts.n_phase if count is None else count
        t = T * np.arange(count) / count
        seg = np.minimum((t * m / T).astype(int), m - 1)
        Y = np.empty((t.size, self.n))
        for k in range(m):
            pick = np.nonzero(seg == k)[0]
            if pick.size == 0:
                continue
            local = np.concatenate([[0.0], t[pick] - k * T / m])
            Y[pick] = self.flow(segments[k], local, U, opts)[1:]
        return Y

    def equilibrium_figures(self, y, U: float) -> dict:
        return self.observe(self, np.repeat(np.asarray(y, dtype=float)[None, :], 4, axis=0),
                            None, U)  # fmt: skip
