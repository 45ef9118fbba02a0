"""hmspipe.motion: the largest Lyapunov exponent (Benettin et al. 1980)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Lyapunov:
    """Largest Lyapunov exponent (1 / time) with a 95 % error bar.

    `error` is the 95 % half-width and `stderr` the standard error of `block_statistics`
    (a variogram of the log growth); `blocks` are the means over n_blocks contiguous blocks.
    The error bar covers the statistical (finite-time) error only; the bias from d0 or from
    the integrator is the caller's to keep below it.
    """

    exponent: float
    error: float
    stderr: float
    blocks: np.ndarray
    duration: float
    n_renormalizations: int
    method: str


def block_statistics(log_growth: np.ndarray, dt: float, n_blocks: int = 20) -> tuple:
    """(rate, 95 % half-width, standard error, block means) of per-interval log growths g_i.

    S(t) = sum g_i - lambda t, the log-norm of the perturbation less its trend, is a diffusion
    (the finite-time exponents decorrelate, variance D tau over a time tau) plus a bounded,
    stationary part b(t) (the angle of the perturbation to the unstable direction: a
    coboundary, whose sum telescopes). Naive standard errors of block means count b once per
    block and so overstate the error n_blocks-fold in variance (the block means of
    Lorenz at T = 100 are 5x too dispersed); the variogram V(tau) = <(S(t + tau) - S(t))^2>
    over all (overlapping) windows, fitted as a + D tau on lags T / 40 .. T / 4, separates the
    two, and var(lambda) = (a + D T) / T^2. The half-width is Student-t with 6 degrees of
    freedom (the few independent windows at the longest lags make D uncertain); on 100
    Lorenz runs each it covered the true exponent in 92-99 % of them for T = 30..2000 (and
    was 2-3x the ensemble's standard deviation, i.e. not inflated). The block
    means (n_blocks contiguous blocks) are returned for plots and running averages.
    """
    g = np.asarray(log_growth, dtype=float)
    n = g.size
    T = n * dt
    rate = float(g.sum() / T)
    nb = min(n_blocks, n)
    m = max(n // nb, 1)
    blocks = g[: m * nb].reshape(nb, m).sum(axis=1) / (m * dt)
    if n < 40:
        return rate, math.inf, math.inf, blocks
    S = np.concatenate([[0.0], np.cumsum(g - rate * dt)])
    lags = np.unique(np.round(np.geomspace(n / 40.0, n / 4.0, 8)).astype(int))
    V = np.array([np.mean((S[L:] - S[:-L]) ** 2) for L in lags])
    tau = lags * dt
    wv = 1.0 / np.maximum(V, 1e-300)  # relative errors: V is chi-square-like
    A = np.stack([np.ones_like(tau), tau], axis=1)
    a, D = np.linalg.lstsq(A * wv[:, None], V * wv, rcond=None)[0]
    if D < 0.0:
        a, D = float(np.sum(wv * wv * V) / np.sum(wv * wv)), 0.0
    if a < 0.0:
        a, D = 0.0, float(np.sum(wv * wv * V * tau) / np.sum(wv * wv * tau * tau))
    se = math.sqrt(max(a + D * T, 0.0)) / T
    return rate, float(stats.t.ppf(0.975, 6) * se), se, blocks


def largest_lyapunov(
    advance: Callable[[np.ndarray, float], np.ndarray],
    y0: np.ndarray,
    dt: float,
    n_steps: int,
    *,
    d0: float | None = None,
    n_transient: int | None = None,
    n_blocks: int = 20,
    weights: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    seed: int = 0,
) -> Lyapunov:
    """Largest Lyapunov exponent of the flow `advance(y, dt) -> y(t + dt)`, by Benettin's
    two-trajectory method (Benettin, Galgani, Giorgilli and Strelcyn, Meccanica 15 (1980) 9).

    A companion trajectory starts at y0 + d0 v0 (|v0| = 1 in the norm weighted by `weights`);
    after every interval dt both are advanced, the log of the separation growth d / d0 is
    recorded and the companion is pulled back to distance d0 along the separation. The first
    `n_transient` intervals (default n_steps // 10) let the separation align with the most
    unstable direction and are not averaged; the exponent is the mean log growth of the next
    `n_steps` intervals per unit time, its error from `block_statistics`.

    d0 (default 1e-7 |y0|, or 1e-7 if y0 = 0) must stay in the linear range over dt
    (d0 e^{lambda dt} small against the attractor) and far above the integrator's error in y
    (the two trajectories are integrated independently): with an adaptive integrator use
    rtol <= 1e-3 d0 / |y|. dt should be a fraction of the period (a few renormalisations per
    e-folding). `advance` must be a pure function of (y, dt), e.g. a DOP853 solve over dt.
    Components with weight 0 (e.g. the time of a forced system carried in y) must not be
    perturbed: give a v0 that is zero there.
    """
    y = np.array(y0, dtype=float)
    wts = np.ones_like(y) if weights is None else np.asarray(weights, dtype=float)

    def norm(v):
        return math.sqrt(float(np.sum(wts * v * v)))

    if d0 is None:
        d0 = 1e-7 * (norm(y) if norm(y) > 0 else 1.0)
    if v0 is None:
        v0 = np.random.default_rng(seed).standard_normal(y.size)
    v = np.asarray(v0, dtype=float)
    z = y + d0 * v / norm(v)
    n_transient = n_steps // 10 if n_transient is None else n_transient
    logs = np.empty(n_steps)
    for i in range(n_transient + n_steps):
        y = advance(y, dt)
        z = advance(z, dt)
        dv = z - y
        d = norm(dv)
        if not (np.isfinite(d) and d > 0):
            raise FloatingPointError(f"the companion trajectory was lost (d = {d!r})")
        if i >= n_transient:
            logs[i - n_transient] = math.log(d / d0)
        z = y + dv * (d0 / d)
    rate, half, se, blocks = block_statistics(logs, dt, n_blocks)
    return Lyapunov(rate, half, se, blocks, n_steps * dt, n_steps, "benettin")


def largest_lyapunov_tangent(
    advance_tangent: Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, np.ndarray]],
    y0: np.ndarray,
    dt: float,
    n_steps: int,
    *,
    n_transient: int | None = None,
    n_blocks: int = 20,
    weights: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    seed: int = 0,
) -> Lyapunov:
    """The variational form of Benettin's method: `advance_tangent(y, v, dt)` returns y(t + dt)
    and the tangent vector D phi_dt(y) v (the flow and its linearisation, i.e. y' = f(y) with
    v' = J(y) v); v is renormalised every dt. No d0 to choose and no loss of digits in a
    difference, at the cost of a Jacobian."""
    y = np.array(y0, dtype=float)
    wts = np.ones_like(y) if weights is None else np.asarray(weights, dtype=float)
    if v0 is None:
        v0 = np.random.default_rng(seed).standard_normal(y.size)
    v = np.asarray(v0, dtype=float)
    v = v / math.sqrt(float(np.sum(wts * v * v)))
    n_transient = n_steps // 10 if n_transient is None else n_transient
    logs = np.empty(n_steps)
    for i in range(n_transient + n_steps):
        y, v = advance_tangent(y, v, dt)
        d = math.sqrt(float(np.sum(wts * v * v)))
        if not (np.isfinite(d) and d > 0):
            raise FloatingPointError(f"the tangent vector was lost (|v| = {d!r})")
        if i >= n_transient:
            logs[i - n_transient] = math.log(d)
        v = v / d
    rate, half, se, blocks = block_statistics(logs, dt, n_blocks)
    return Lyapunov(rate, half, se, blocks, n_steps * dt, n_steps, "tangent")
