"""hmspipe.motion: the Poincare section, its maxima, their recurrence and their envelope."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

# the quartic through 5 equally spaced samples at u = -2..2: coefficients (u^0..u^4) = _Q4 @ y
_Q4 = np.linalg.inv(np.vander(np.arange(-2.0, 3.0), 5, increasing=True))


def _refine_extrema(t, x, idx, sign):
    """Times and values of the extrema of sign * x at the discrete extrema idx, on the quartic
    through the 5 samples around each (Newton on its derivative, |u| <= 1 sample)."""
    dt = (t[-1] - t[0]) / (t.size - 1)
    lo = np.clip(idx - 2, 0, x.size - 5)
    c = (sign * x[lo[:, None] + np.arange(5)]) @ _Q4.T  # (k, 5), increasing powers
    u = (idx - lo - 2).astype(float)  # the discrete extremum on the local grid
    u0 = u.copy()
    for _ in range(8):
        d1 = c[:, 1] + u * (2 * c[:, 2] + u * (3 * c[:, 3] + 4 * u * c[:, 4]))
        d2 = 2 * c[:, 2] + u * (6 * c[:, 3] + 12 * u * c[:, 4])
        step = np.where(d2 < 0, -d1 / np.where(d2 < 0, d2, 1.0), 0.0)
        u = np.clip(u + step, u0 - 1.0, u0 + 1.0)
    val = c[:, 0] + u * (c[:, 1] + u * (c[:, 2] + u * (c[:, 3] + u * c[:, 4])))
    return t[lo + 2] + u * dt, sign * val


def section_maxima(
    t: np.ndarray, x: np.ndarray, *, primary: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local maxima of a sampled series: (times, values, minima before each maximum).

    The discrete maxima are refined on the quartic through the 5 samples around them (error
    O(h^5) in time and value, as a dense output would give); the minimum between successive
    maxima likewise (the first maximum gets the minimum of the samples before it).

    primary: only the largest maximum between successive upward crossings of the mean, one
    point per oscillation. A torus whose observable has secondary maxima in some cycles and
    not in others gives a discontinuous section map; the primary maxima keep it a curve.
    (A caller with the integrator's own section events may pass those to `classify`.)
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    inner = np.arange(2, x.size - 2)
    idx = inner[(x[inner] > x[inner - 1]) & (x[inner] >= x[inner + 1])]
    if primary and idx.size:
        s = x - x.mean()
        up = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0] + 1
        seg = np.searchsorted(up, idx, side="right")  # which crossing interval each max is in
        keep = []
        for g in np.unique(seg):
            members = idx[seg == g]
            if 0 < g < up.size:  # complete oscillations only
                keep.append(members[np.argmax(x[members])])
        idx = np.array(keep, dtype=int)
    if idx.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    tm, xm = _refine_extrema(t, x, idx, 1.0)
    starts = np.concatenate([[0], idx[:-1]])
    jmin = np.array([a + int(np.argmin(x[a : b + 1])) for a, b in zip(starts, idx, strict=True)])
    xn = x[jmin].copy()
    ok = (jmin >= 2) & (jmin < x.size - 2)
    if ok.any():
        xn[ok] = _refine_extrema(t, x, jmin[ok], -1.0)[1]
    return tm, xm, xn


@dataclass(frozen=True)
class Recurrence:
    """How the section points recur.

    - multiplicity: smallest m <= max_multiplicity with repeat_error(m) <= tol (points on m
      clusters: a cycle with m maxima per period), else 0;
    - repeat_error: min over m of max_k |p_{k+m} - p_k| / scale over the second half;
    - spread: std of the values / scale (0: a fixed point of the section, i.e. no motion);
    - prediction_error: RMS error of predicting x_{k+1} by the successor of the nearest
      neighbour of the delay vector (x_{k-d+1} .. x_k), relative to std(x): small on a curve
      (a torus, or low-dimensional chaos), ~1 for scattered points;
    - divergence, divergence_error: mean growth rate of the separation of nearest neighbours
      per iterate (Rosenstein et al. 1993, slope of <ln d(h)> over h = 1..horizon) and its
      standard error: ~0 on a torus (the rotation is an isometry up to the embedding's
      distortion), the Lyapunov exponent of the section map (> 0) for chaos.
    """

    n_points: int
    multiplicity: int
    repeat_error: float
    spread: float
    prediction_error: float
    divergence: float
    divergence_error: float


def poincare_recurrence(
    section_values: np.ndarray,
    section_times: np.ndarray | None = None,
    *,
    tol: float = 1e-6,
    max_multiplicity: int = 32,
    dim: int = 3,
    horizon: int = 5,
    max_points: int = 1000,
) -> Recurrence:
    """Recurrence of the Poincare-section points (see `Recurrence` for the numbers).

    `section_values` are the successive maxima x_k; with `section_times` the return times
    T_k = t_k - t_{k-1} join them as a second coordinate (both scaled by their spread). The
    delay embedding of dimension `dim` (3 by default: the generic embedding of a closed curve,
    where 2 may self-intersect and make false neighbours) serves the prediction and divergence
    tests. O(M^2) in the number of points M (at most the last `max_points`).
    """
    x = np.asarray(section_values, float)[-max_points:]
    M = x.size
    scale = max(float(np.max(np.abs(x))) if M else 0.0, 1e-300)
    coords = [x]
    if section_times is not None:
        T = np.diff(np.asarray(section_times, float)[-max_points - 1 :])
        x, coords = x[-T.size :], [x[-T.size :], T]
        M = x.size
    nan = float("nan")
    if M < 4:
        return Recurrence(M, 0, nan, nan, nan, nan, nan)
    spread = float(np.std(x) / scale)
    # repeats: compare each coordinate relative to its own scale (values: max |x|; times: mean T)
    rep = np.inf
    mult = 0
    half = M // 2
    for m in range(1, max_multiplicity + 1):
        if M - m <= half + 2:
            break
        err = 0.0
        for c in coords:
            sc = max(float(np.max(np.abs(c))), 1e-300)
            err = max(err, float(np.max(np.abs(c[half + m :] - c[half:-m]))) / sc)
        if err < rep:
            rep = err
        if err <= tol and mult == 0:
            mult = m
    if mult or spread == 0.0:
        return Recurrence(M, mult, float(rep), spread, 0.0, 0.0, 0.0)
    # delay embedding, each coordinate scaled by its standard deviation
    scaled = [(c - c.mean()) / (c.std() if c.std() > 0 else 1.0) for c in coords]
    n_vec = M - dim + 1
    V = np.concatenate(
        [np.stack([c[i : i + n_vec] for i in range(dim)], axis=1) for c in scaled], 1
    )
    usable = n_vec - horizon
    if usable < 8:
        return Recurrence(M, 0, float(rep), spread, nan, nan, nan)
    P = V[:usable]
    D = np.sqrt(np.maximum(((P[:, None, :] - P[None, :, :]) ** 2).sum(-1), 0.0))
    np.fill_diagonal(D, np.inf)
    nn = np.argmin(D, axis=1)
    k = np.arange(usable)
    # one-step prediction of the newest value of the delay vector
    xs = scaled[0]
    pred = xs[nn + dim]
    true = xs[k + dim]
    prediction_error = float(np.sqrt(np.mean((pred - true) ** 2)))
    # divergence of neighbour pairs over h = 0..horizon
    floor = 1e-12
    logd = np.empty((usable, horizon + 1))
    for h in range(horizon + 1):
        logd[:, h] = np.log(np.maximum(np.linalg.norm(V[k + h] - V[nn + h], axis=1), floor))
    hs = np.arange(1, horizon + 1, dtype=float)
    hc = hs - hs.mean()
    slopes = (logd[:, 1:] - logd[:, 1:].mean(axis=1, keepdims=True)) @ hc / (hc @ hc)
    div = float(np.mean(slopes))
    div_err = float(np.std(slopes, ddof=1) / math.sqrt(usable))
    return Recurrence(M, 0, float(rep), spread, prediction_error, div, div_err)


@dataclass(frozen=True)
class Envelope:
    """Fit of the maxima x_k to a + b exp(-r t_k) (or a + (-1)^k b exp(-r t_k)).

    rate r (> 0 decay toward `limit`, < 0 growth; ~0 a linear drift), rate_error its standard
    error; drift the change of the fitted trend across the window and residual the RMS scatter
    about the fit, both relative to the scale max |x|; significance = drift / residual;
    distance the remaining |x - limit| at the end (decay only, relative); time_to_settle the
    time until that distance falls below `tol` (0 if already, inf without decay).
    """

    rate: float
    rate_error: float
    limit: float
    drift: float
    residual: float
    significance: float
    distance: float
    time_to_settle: float
    alternating: bool
    n_points: int


def _phi(s, rho):
    """(1 - e^{-rho s}) / rho, continuous at rho = 0 (= s)."""
    if abs(rho) < 1e-8:
        return s * (1.0 - 0.5 * rho * s)
    return -np.expm1(-rho * s) / rho


def envelope_trend(
    section_times: np.ndarray,
    section_values: np.ndarray,
    *,
    tol: float = 1e-6,
    max_rate_windows: float = 40.0,
) -> Envelope:
    """The slow drift of the maxima: a transient's signature and rate.

    The maxima of a motion still approaching its attractor converge geometrically,
    x_k = a + b exp(-r t_k) (through a flip multiplier, with a sign (-1)^k); they decay to the
    equilibrium of a weakly damped oscillation the same way. With s = (t - t_end) / T_w in
    [-1, 0] the model is x = c0 + c1 (1 - e^{-rho s}) / rho, linear in (c0, c1) for each
    rho = r T_w, which is found by a scan of |rho| <= `max_rate_windows` and Brent's method on
    the residual; both sign patterns are fitted and the better kept. rate_error is from the
    curvature of the residual sum of squares, sigma^2 = 2 s^2 / RSS''(rho): statistical only;
    the nonlinear part of an approach biases the rate beyond it (van der Pol mu = 0.05, from
    1e-3 to 1e-5 off the cycle: 0.6 % off the Floquet exponent where rate_error said 0.04 %).
    """
    t = np.asarray(section_times, float)
    x = np.asarray(section_values, float)
    n = t.size
    nan = float("nan")
    if n < 5:
        return Envelope(nan, nan, nan, nan, nan, 0.0, nan, nan, False, n)
    scale = max(float(np.max(np.abs(x))), 1e-300)
    Tw = float(t[-1] - t[0])
    s = (t - t[-1]) / Tw
    sign_alt = np.where((np.arange(n) - (n - 1)) % 2 == 0, 1.0, -1.0)

    def fit(rho, alt):
        if alt:  # x_k = a + (-1)^k b e^{-rho s}: a flip multiplier
            col = sign_alt * np.exp(np.clip(-rho * s, -700.0, 700.0))
        else:  # x = c0 + c1 (1 - e^{-rho s}) / rho: c0 the value at the end
            col = _phi(s, rho)
        A = np.stack([np.ones(n), col], axis=1)
        c, *_ = np.linalg.lstsq(A, x, rcond=None)
        res = x - A @ c
        return float(res @ res), c

    best = None
    for alt in (False, True):
        grid = np.linspace(-max_rate_windows, max_rate_windows, 161)
        rss = np.array([fit(r, alt)[0] for r in grid])
        i = int(np.argmin(rss))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        if hi > lo:
            opt = optimize.minimize_scalar(
                lambda r, alt=alt: fit(r, alt)[0], bounds=(lo, hi), method="bounded",
                options={"xatol": 1e-10 * max(1.0, abs(grid[i]))},
            )  # fmt: skip
            rho = float(opt.x)
        else:
            rho = float(grid[i])
        r0, c = fit(rho, alt)
        if best is None or r0 < best[0] * (1.0 - 1e-9):
            best = (r0, rho, c, alt)
    rss, rho, c, alt = best
    dof = max(n - 3, 1)
    s2 = rss / dof
    hstep = 1e-3 * max(1.0, abs(rho))
    curv = (fit(rho + hstep, alt)[0] - 2.0 * rss + fit(rho - hstep, alt)[0]) / hstep**2
    rho_err = math.sqrt(2.0 * s2 / curv) if curv > 0 else float("inf")
    rate = rho / Tw
    if alt:
        drift = abs(c[1] * math.expm1(rho)) / scale  # change of the alternation across the window
        limit, distance = float(c[0]), abs(c[1]) / scale
    else:
        drift = abs(c[1] * float(_phi(np.array([-1.0]), rho)[0])) / scale
        limit = float(c[0] + c[1] / rho) if rho > 1e-8 else nan
        distance = abs(c[1] / rho) / scale if rho > 1e-8 else nan
    residual = math.sqrt(s2) / scale
    significance = drift / max(residual, 1e-15)
    if rho > 1e-8:
        tts = 0.0 if distance <= tol else math.log(distance / tol) / rate
    else:
        tts = float("inf")
    return Envelope(
        rate=float(rate),
        rate_error=float(rho_err / Tw),
        limit=limit,
        drift=float(drift),
        residual=float(residual),
        significance=float(significance),
        distance=float(distance),
        time_to_settle=float(tts),
        alternating=bool(alt),
        n_points=n,
    )
