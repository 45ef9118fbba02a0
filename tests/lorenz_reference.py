"""The Lorenz system, the tests' chaotic case with a known largest Lyapunov exponent: the flow
in numba (classical RK4, with its tangent-linear flow), Benettin's method on it as a fast path
of hmspipe.motion's Lyapunov estimators, and a plain-Python tangent RK4 for any f and J.
Reference code for tests/test_motion.py, not part of the package."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from hmspipe.motion import Lyapunov, block_statistics


def tangent_rk4(
    f: Callable[[np.ndarray], np.ndarray],
    jac: Callable[[np.ndarray], np.ndarray],
    h: float,
) -> Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]]:
    """advance_tangent for `largest_lyapunov_tangent` from an autonomous f(y) and its Jacobian
    J(y): classical RK4 with steps <= h on (y' = f(y), v' = J(y) v). Plain Python: for
    prototypes; a production caller integrates the variational system in its own solver."""

    def advance(y, v, dt):
        n = max(1, int(math.ceil(dt / h - 1e-9)))
        s = dt / n
        for _ in range(n):
            k1, l1 = f(y), jac(y) @ v
            y2, v2 = y + 0.5 * s * k1, v + 0.5 * s * l1
            k2, l2 = f(y2), jac(y2) @ v2
            y3, v3 = y + 0.5 * s * k2, v + 0.5 * s * l2
            k3, l3 = f(y3), jac(y3) @ v3
            y4, v4 = y + s * k3, v + s * l3
            k4, l4 = f(y4), jac(y4) @ v4
            y = y + s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            v = v + s / 6.0 * (l1 + 2 * l2 + 2 * l3 + l4)
        return y, v

    return advance


# --- the Lorenz system in numba: the fast path of the chaotic test case ----------------------

LORENZ = (10.0, 28.0, 8.0 / 3.0)
# largest exponent for sigma = 10, rho = 28, beta = 8/3 (J. C. Sprott, Chaos and Time-Series
# Analysis, Oxford 2003, Table A.1; the spectrum is 0.9056, 0, -14.5723)
LORENZ_EXPONENT = 0.9056


@njit(cache=True)
def _lorenz_f(y, p, out):
    out[0] = p[0] * (y[1] - y[0])
    out[1] = y[0] * (p[1] - y[2]) - y[1]
    out[2] = y[0] * y[1] - p[2] * y[2]


@njit(cache=True)
def _lorenz_jv(y, v, p, out):
    """J(y) v of the Lorenz field."""
    out[0] = p[0] * (v[1] - v[0])
    out[1] = (p[1] - y[2]) * v[0] - v[1] - y[0] * v[2]
    out[2] = y[1] * v[0] + y[0] * v[1] - p[2] * v[2]


@njit(cache=True)
def lorenz_rk4(y, v, h, n, p, tangent):
    """n classical RK4 steps of size h of the Lorenz flow from y (copied), with the tangent
    vector v if `tangent` (else v is returned unchanged). Returns (y, v)."""
    y = y.copy()
    v = v.copy()
    k1, k2, k3, k4 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    l1, l2, l3, l4 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    ys, vs = np.empty(3), np.empty(3)
    for _ in range(n):
        _lorenz_f(y, p, k1)
        if tangent:
            _lorenz_jv(y, v, p, l1)
        for i in range(3):
            ys[i] = y[i] + 0.5 * h * k1[i]
            vs[i] = v[i] + 0.5 * h * l1[i] if tangent else 0.0
        _lorenz_f(ys, p, k2)
        if tangent:
            _lorenz_jv(ys, vs, p, l2)
        for i in range(3):
            ys[i] = y[i] + 0.5 * h * k2[i]
            vs[i] = v[i] + 0.5 * h * l2[i] if tangent else 0.0
        _lorenz_f(ys, p, k3)
        if tangent:
            _lorenz_jv(ys, vs, p, l3)
        for i in range(3):
            ys[i] = y[i] + h * k3[i]
            vs[i] = v[i] + h * l3[i] if tangent else 0.0
        _lorenz_f(ys, p, k4)
        if tangent:
            _lorenz_jv(ys, vs, p, l4)
        for i in range(3):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if tangent:
                v[i] += h / 6.0 * (l1[i] + 2.0 * l2[i] + 2.0 * l3[i] + l4[i])
    return y, v


@njit(cache=True)
def lorenz_trajectory(y0, h, n_out, stride, p):
    """States every `stride` RK4 steps of size h: (n_out, 3), the first at y0."""
    Y = np.empty((n_out, 3))
    y = y0.copy()
    v = np.zeros(3)
    for i in range(n_out):
        Y[i] = y
        y, v = lorenz_rk4(y, v, h, stride, p, False)
    return Y


@njit(cache=True)
def _lorenz_log_growth(y0, v0, h, stride, n_transient, n_steps, d0, tangent, p):
    """log(d / d0) per renormalisation interval (stride RK4 steps) after n_transient ones."""
    y = y0.copy()
    v = v0 / np.sqrt(np.sum(v0 * v0))
    z = y + d0 * v
    zero = np.zeros(3)
    logs = np.empty(n_steps)
    for i in range(n_transient + n_steps):
        if tangent:
            y, v = lorenz_rk4(y, v, h, stride, p, True)
            d = np.sqrt(np.sum(v * v))
            v = v / d
            g = math.log(d)
        else:
            y, _ = lorenz_rk4(y, zero, h, stride, p, False)
            z, _ = lorenz_rk4(z, zero, h, stride, p, False)
            dv = z - y
            d = np.sqrt(np.sum(dv * dv))
            z = y + dv * (d0 / d)
            g = math.log(d / d0)
        if i >= n_transient:
            logs[i - n_transient] = g
    return logs


def lorenz_lyapunov(
    duration: float,
    *,
    y0=(1.0, 1.0, 20.0),
    dt: float = 0.1,
    h: float = 0.005,
    transient: float = 50.0,
    method: str = "benettin",
    d0: float = 1e-8,
    n_blocks: int = 20,
    params=LORENZ,
    seed: int = 0,
) -> Lyapunov:
    """Largest exponent of the Lorenz system by Benettin's method in numba (RK4, step h,
    renormalised every dt, after `transient` time units of alignment): the same algorithm as
    `largest_lyapunov` / `largest_lyapunov_tangent` (method "tangent"), ~1e6 steps / s."""
    stride = max(1, round(dt / h))
    dt = stride * h
    n_steps = int(round(duration / dt))
    n_tr = int(round(transient / dt))
    v0 = np.random.default_rng(seed).standard_normal(3)
    logs = _lorenz_log_growth(
        np.asarray(y0, float), v0, h, stride, n_tr, n_steps, d0, method == "tangent",
        np.asarray(params, float),
    )  # fmt: skip
    rate, half, se, blocks = block_statistics(logs, dt, n_blocks)
    return Lyapunov(rate, half, se, blocks, n_steps * dt, n_steps, method)


def lorenz_advance(h: float = 0.005, params=LORENZ) -> Callable[[np.ndarray, float], np.ndarray]:
    """advance(y, dt) of the Lorenz flow (numba RK4 with steps <= h) for `largest_lyapunov`."""
    p = np.asarray(params, float)
    zero = np.zeros(3)

    def advance(y, dt):
        n = max(1, int(math.ceil(dt / h - 1e-9)))
        return lorenz_rk4(np.asarray(y, float), zero, dt / n, n, p, False)[0]

    return advance
