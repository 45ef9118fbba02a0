"""A figure of the limit cycle at a flow U above onset (the stress maximum, or the tip
rotation's) as a function of the pattern's coefficients, with its exact gradient from the
linearized shooting system.

The figure is F(c) = max over the cycle of a function g(x; c) of the state (sigma = J theta_s
+ alpha theta_st at its worst point s*, Eq. 28, or the tip rotation theta(1)). At the
maximum dg/dt = 0 (and dg/ds = 0 inside the pipe), so by the envelope theorem only the
motion of the point of the cycle at the maximum counts: dF/dc_k = grad_x g . dx*/dc_k +
dg/dc_k, whatever phase condition fixes that point. With the cycle started at x* (its
maximum), the periodicity phi_T(x*; c) = x* and the phase condition f(x*) . dx* = 0 give the
linearized shooting system

    [[M - I, f(x*)], [f(x*)^T, 0]] [dx*; dT] = [-psi_k; 0],

M the monodromy from x* and psi_k = d phi_T / dc_k at fixed x*, both from the variational
equations of orbits.System (psi' = J psi + df/dc_k, psi(0) = 0). The kernel's arguments are
linear in the material laws (galerkin.PipeModel.rhs_args), so df/dc_k is the derivative along
the exact material derivative of linear.material_derivatives, by the kernels' central
differences (O(h^2) with h ~ 6e-6: 1e-10 relative); the rest is exact to the orbit's
tolerances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Field, Material, Numerics, Pipe, material
from ..schema import DESIGN_FIGURES as CYCLE_FIGURES
from .family import Bernstein, Space, as_space
from .linear import DesignError, directions

SAMPLES = 256  # phases of one period sampled to find the maximum
WARM_START = 0.1  # a cycle starts from the last one when no coefficient moved further
CYCLE_FLOOR = 1e-3  # rad: a smaller tip rotation is the hanging state, not a cycle
NEWTON_STEP = 1e-5  # relative step of the derivatives that locate it (error ~1e-10 h^2)


@dataclass
class CycleEvaluation:
    """A figure of the cycle of family(c) at U, its gradient in c, where its maximum lies
    (s*, t* after the tip-rotation maximum), the period and the cycle's stability."""

    c: np.ndarray
    value: float
    gradient: np.ndarray
    s: float
    t: float
    period: float
    stable: bool
    y0: np.ndarray


def along(m: Material, dm: Material, t: float) -> Material:
    """The material laws m + t dm (the kernel's arguments are linear in them)."""
    return Material(s=m.s, J=m.J + t * dm.J, Gam=m.Gam + t * dm.Gam, mu=m.mu + t * dm.mu,
                    T=m.T + t * dm.T, lam=m.lam + t * dm.lam)  # fmt: skip


class CycleFigure:
    """F(c) of one figure at flow U for the patterns of a family (the module): each call
    solves the cycle by shooting from the last call's (from a settled simulation the first
    time), so that a design's evaluations, which move c a little, stay on one cycle."""

    def __init__(self, pipe: Pipe, field_: Field, numerics: Numerics,
                 family: Bernstein | Space, U: float, figure: str = "sigma_max",
                 options=None):  # fmt: skip
        if figure not in CYCLE_FIGURES:
            raise DesignError(f"unknown cycle figure {figure!r}; choose from "
                              f"{', '.join(CYCLE_FIGURES)}")  # fmt: skip
        self.pipe, self.field, self.numerics = pipe, field_, numerics
        self.space = as_space(family)
        self.U, self.figure, self.options = float(U), figure, options
        self.start: tuple | None = None  # (y0, T, c) of the last cycle

    def _start(self, pipe, field_, pattern, c) -> tuple[np.ndarray, float]:
        """The last cycle, where the last variables are near c (relative to 1 or to their
        size); else a settled one."""
        if self.start is not None and np.max(np.abs(c - self.start[2]) / np.maximum(
                1.0, np.abs(c))) <= WARM_START:  # fmt: skip
            return self.start[:2]
        from ..steady import simulate

        res = simulate(pipe, field_, pattern, self.numerics, U=self.U)
        period = res.values.get("period")
        if res.status != "periodic" or res.state is None or not period:
            raise DesignError(f"no limit cycle at U = {self.U:g} to start from "
                              f"({res.status}): the flow must be above onset")  # fmt: skip
        return res.state, float(period)

    def __call__(self, c, gradient: bool = True) -> CycleEvaluation:
        """The figure at c (with its gradient unless gradient is False); DesignError where
        the cycle cannot be solved, followed or differentiated."""
        from ..orbits import OrbitError

        try:
            return self._evaluate(np.asarray(c, dtype=float), gradient)
        except OrbitError as e:
            raise DesignError(f"the cycle at U = {self.U:g}: {e}") from None

    def _evaluate(self, c, gradient: bool) -> CycleEvaluation:
        from ..orbits import OrbitError, pipe_system, shoot
        from ..orbits.base import default_options

        pipe, field_, pattern = self.space.at(c, self.pipe, self.field)
        system = pipe_system(pipe, field_, pattern, self.numerics, linear=False)
        opts = self.options or default_options(system)
        y0, T = self._start(pipe, field_, pattern, c)
        try:
            orbit = shoot(system, y0, T, self.U, options=opts, figures=False)
        except OrbitError as e:
            raise DesignError(f"the cycle at U = {self.U:g} is lost: {e}") from None
        amplitude = np.max(np.abs(system.samples(orbit.segments, orbit.period, self.U, opts, 16)
                                  [:, : system.half] @ system.model.tip.phi[:, 0]))  # fmt: skip
        if not amplitude > CYCLE_FLOOR:
            raise DesignError(f"the cycle at U = {self.U:g} collapsed onto the hanging state")
        self.start = (orbit.y0.copy(), orbit.period, c.copy())
        Y = system.samples(orbit.segments, orbit.period, self.U, opts, SAMPLES)
        g = _Figure(self.figure, system.model, pipe, pattern, Y, orbit.period)
        s_star, t_star, value = g.maximum()
        x = orbit.y0 if t_star == 0.0 else system.flow(orbit.y0, [0.0, t_star], self.U, opts)[1]
        grad = np.full(self.space.size, np.nan)
        if gradient:
            grad = self._gradient(system, pipe, opts, x, orbit.period, g, s_star)
        return CycleEvaluation(c=c, value=value, gradient=grad, s=s_star, t=t_star,
                               period=orbit.period, stable=orbit.stable,
                               y0=orbit.y0.copy())  # fmt: skip

    def _gradient(self, system, pipe, opts, x, T, g, s_star) -> np.ndarray:
        from ..orbits import System

        model = system.model
        n = system.n
        f = system.f(x, self.U)
        grad_x, grad_c = g.derivatives(x, s_star, self.space)
        out = np.empty(self.space.size)
        P = model.field.P
        for k, (dm, dP) in enumerate(directions(model, pipe, self.space)):
            direction = System(system.rhs, (lambda t, dm=dm, dP=dP: model.rhs_args(
                self.U, None if dm is None else along(model.mat, dm, t), P + t * dP)), n,
                section=system.section, half=system.half, weights=system.weights,
                name="design direction", kernels=system.kernels)  # fmt: skip
            direction.implicit = system.implicit
            _, M, psi = direction.variational(x, T, 0.0, opts, param=True)
            A = np.zeros((n + 1, n + 1))
            A[:n, :n] = M - np.eye(n)
            A[:n, n] = f
            A[n, :n] = f
            try:
                dx = np.linalg.solve(A, np.concatenate([-psi, [0.0]]))[:n]
            except np.linalg.LinAlgError:
                raise DesignError(
                    "the linearized shooting system is singular (a fold of "
                    "cycles or a multiplier at 1)"
                ) from None
            out[k] = grad_x @ dx + grad_c[k]
        return out


class _Figure:
    """g(x; c) of the module on one sampled period Y (rows at equally spaced phases), its
    maximum over (s, t) by the trigonometric interpolant, and its derivatives at a state."""

    def __init__(self, name, model, pipe, pattern, Y, T):
        self.name, self.model, self.pipe, self.pattern = name, model, pipe, pattern
        self.n, self.T, self.K = model.modes, T, Y.shape[0]
        self.Yhat = np.fft.rfft(Y, axis=0) / self.K
        self.Y = Y

    def _state_at(self, t: float) -> np.ndarray:
        """The trigonometric interpolant of the samples at time t."""
        k = np.arange(self.Yhat.shape[0])
        wk = np.where((k == 0) | ((self.K % 2 == 0) & (k == self.K // 2)), 1.0, 2.0)
        e = np.exp(2j * np.pi * k * t / self.T) * wk
        return (e @ self.Yhat).real

    def _sigma(self, s: float, y: np.ndarray) -> float:
        v = self.model.basis(np.array([s]))
        J = material(self.pipe, self.pattern, np.array([s])).J[0]
        n = self.n
        return float(J * (v.dphi[:, 0] @ y[:n]) + self.pipe.alpha * (v.dphi[:, 0] @ y[n:]))

    def value_at(self, s: float, t: float) -> float:
        y = self._state_at(t)
        if self.name == "theta_tip_max_deg":
            return float(np.degrees(self.model.tip.phi[:, 0] @ y[: self.n]))
        return self._sigma(s, y)

    def maximum(self) -> tuple[float, float, float]:
        """(s*, t*, g at its maximum): the largest sample, refined by Newton's method on the
        interpolant with central-difference derivatives (in t alone for the tip, and where
        the stress peaks at an end of the pipe; in s and t inside it)."""
        n = self.n
        t = self.T * np.arange(self.K) / self.K
        if self.name == "theta_tip_max_deg":
            k = int(np.argmax(self.Y[:, :n] @ self.model.tip.phi[:, 0]))
            z = _newton_max(lambda z: self.value_at(1.0, z[0]), np.array([t[k]]),
                            np.array([NEWTON_STEP * self.T]))  # fmt: skip
            return 1.0, float(z[0]) % self.T, self.value_at(1.0, z[0])
        s = np.linspace(0.0, 1.0, 201)
        v = self.model.basis(s)
        J = material(self.pipe, self.pattern, s).J
        sig = J * (self.Y[:, :n] @ v.dphi) + self.pipe.alpha * (self.Y[:, n:] @ v.dphi)
        kt, ks = np.unravel_index(int(np.argmax(sig)), sig.shape)
        if 0 < ks < s.size - 1:
            z = _newton_max(lambda z: self.value_at(z[0], z[1]), np.array([s[ks], t[kt]]),
                            np.array([NEWTON_STEP, NEWTON_STEP * self.T]))  # fmt: skip
            if 0.0 < z[0] < 1.0:
                return float(z[0]), float(z[1]) % self.T, self.value_at(z[0], z[1])
        end = float(s[ks] >= 0.5)
        z = _newton_max(lambda z: self.value_at(end, z[0]), np.array([t[kt]]),
                        np.array([NEWTON_STEP * self.T]))  # fmt: skip
        return end, float(z[0]) % self.T, self.value_at(end, z[0])

    def derivatives(self, x, s_star: float, space: Space):
        """(dg/dx at x, dg/dc_k at x): the second from J's dependence on the variables (the
        stress; P does not enter J)."""
        n = self.n
        if self.name == "theta_tip_max_deg":
            gx = np.zeros(2 * n)
            gx[:n] = np.degrees(self.model.tip.phi[:, 0])
            return gx, np.zeros(space.size)
        s = np.array([s_star])
        v = self.model.basis(s).dphi[:, 0]
        J = material(self.pipe, self.pattern, s).J[0]
        gx = np.concatenate([J * v, self.pipe.alpha * v])
        dJ = np.array([0.0 if dm is None else dm.J[0]
                       for dm, _ in directions(self.model, self.pipe, space, s)])  # fmt: skip
        return gx, dJ * float(v @ x[:n])


def _newton_max(g, z, h, iterations: int = 20) -> np.ndarray:
    """The maximum of a smooth g near z by Newton's method, its gradient and Hessian by
    central differences with steps h (a 3^d stencil); stops when the step is below 1e-3 h."""
    d = z.size
    for _ in range(iterations):
        grid = {}
        for off in np.ndindex(*(3,) * d):
            o = np.array(off) - 1
            grid[tuple(o)] = g(z + o * h)
        grad = np.empty(d)
        H = np.empty((d, d))
        for i in range(d):
            e = np.zeros(d, dtype=int)
            e[i] = 1
            grad[i] = (grid[tuple(e)] - grid[tuple(-e)]) / (2.0 * h[i])
            H[i, i] = (grid[tuple(e)] - 2.0 * grid[(0,) * d] + grid[tuple(-e)]) / h[i] ** 2
            for j in range(i + 1, d):
                f = np.zeros(d, dtype=int)
                f[j] = 1
                H[i, j] = H[j, i] = (grid[tuple(e + f)] - grid[tuple(e - f)]
                                     - grid[tuple(f - e)] + grid[tuple(-e - f)]) / (
                    4.0 * h[i] * h[j])  # fmt: skip
        if np.any(np.linalg.eigvalsh(H) >= 0.0):
            break  # not near a maximum
        step = -np.linalg.solve(H, grad)
        z = z + step
        if np.all(np.abs(step) <= 1e-3 * h):
            break
    return z
