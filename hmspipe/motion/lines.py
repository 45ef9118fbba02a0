"""hmspipe.motion: spectral lines (NAFF)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits


@dataclass(frozen=True)
class Lines:
    """Spectral lines of a real series x(t) ~ mean + sum_j A_j cos(2 pi f_j (t - t_mid) + phi_j).

    Sorted by amplitude, largest first. `sigma` is a Cramer-Rao-type standard error of each
    frequency from the residual power (exact for white noise; an indicator otherwise).
    `power` is each line's share of the window-weighted variance of x, `broadband` the share
    of that variance left after all the lines.
    """

    frequencies: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    sigma: np.ndarray
    power: np.ndarray
    mean: float
    broadband: float
    total_power: float
    duration: float
    n_samples: int

    @property
    def resolution(self) -> float:
        """The Fourier resolution 1 / T (in the series' frequency unit)."""
        return 1.0 / self.duration

    @property
    def n(self) -> int:
        return int(self.frequencies.size)


def cosine_window(n: int, order: int = 2) -> np.ndarray:
    """Laskar's window chi_p(tau) = (1 + cos(pi tau))^p on tau in [-1, 1], mean 1.

    p = 1 is the Hann window. Larger p trades a wider main lobe (+-(p+1) bins) for side lobes
    decaying as Delta^-(2p+1), i.e. less bias from neighbouring lines.
    """
    tau = np.linspace(-1.0, 1.0, n)
    w = (1.0 + np.cos(np.pi * tau)) ** order
    return w / w.mean()


@njit(cache=True)
def _dtft3(aw, tau0, dt, omega):
    """F(w) = sum_n aw_n e^{-i w tau_n}, and the same sums weighted by tau_n and tau_n^2.

    The phasor is advanced by multiplication and recomputed every 256 samples, so that the
    rounding drift stays at ~1e-14 whatever the length."""
    n = aw.size
    F = 0j
    F1 = 0j
    F2 = 0j
    rot = complex(math.cos(omega * dt), -math.sin(omega * dt))
    for start in range(0, n, 256):
        tau = tau0 + start * dt
        ph = complex(math.cos(omega * tau), -math.sin(omega * tau))
        stop = min(n, start + 256)
        for i in range(start, stop):
            ti = tau0 + i * dt
            v = aw[i] * ph
            F += v
            F1 += ti * v
            F2 += ti * ti * v
            ph *= rot
    return F, F1, F2


@njit(cache=True)
def _refine_peak(aw, tau0, dt, lo, hi, omega):
    """The maximum of g(w) = |F(w)|^2 in [lo, hi]: Newton on g' = 2 Im(conj(F) F1) with
    g'' = 2 (|F1|^2 - Re(conj(F) F2)), bisection on the sign of g' when a step leaves the
    bracket or g is not concave. Converges quadratically from the FFT bin."""
    for _ in range(60):
        F, F1, F2 = _dtft3(aw, tau0, dt, omega)
        g1 = 2.0 * (F.real * F1.imag - F.imag * F1.real)
        g2 = 2.0 * (abs(F1) ** 2 - (F.real * F2.real + F.imag * F2.imag))
        if g1 > 0.0:
            lo = omega
        else:
            hi = omega
        if g2 < 0.0:
            new = omega - g1 / g2
        else:
            new = 0.5 * (lo + hi)
        if not (lo < new < hi):
            new = 0.5 * (lo + hi)
        if abs(new - omega) <= 1e-15 * max(abs(omega), 1e-300) or hi - lo <= 1e-15 * abs(omega):
            return new
        omega = new
    return omega


def _fit_pair(r, w, tau, omega):
    """Weighted least squares of r on (1, cos w tau, sin w tau): returns (c0, a, b)."""
    c, s = np.cos(omega * tau), np.sin(omega * tau)
    ws, wc, wsn = w.sum(), (w * c).sum(), (w * s).sum()
    M = np.array(
        [
            [ws, wc, wsn],
            [wc, (w * c * c).sum(), (w * c * s).sum()],
            [wsn, (w * c * s).sum(), (w * s * s).sum()],
        ]
    )
    rhs = np.array([(w * r).sum(), (w * r * c).sum(), (w * r * s).sum()])
    try:
        return np.linalg.solve(M, rhs), c, s
    except np.linalg.LinAlgError:
        return np.zeros(3), c, s


def frequencies(
    t: np.ndarray,
    x: np.ndarray,
    *,
    max_lines: int = 60,
    window_order: int = 2,
    min_amplitude: float = 1e-7,
    refine_passes: int = 1,
) -> Lines:
    """The dominant spectral lines of a uniformly sampled real series, by NAFF.

    Laskar's frequency analysis (Icarus 88 (1990) 266; Physica D 67 (1993) 257): weight by
    the cosine window of `window_order` p, take the largest peak of the FFT of the residual,
    refine its frequency to the maximum of |<r chi_p, e^{i w t}>| (a continuous variable, so
    the precision is not the bin width 1/T but ~1e-4/T or better for a line well above the
    residual), fit its cosine and sine by weighted least squares and subtract; repeat until
    `max_lines`, or the next line is below `min_amplitude` times the largest, or nothing is
    left (peaks within a bin of a found line are its leakage and are skipped, which keeps the
    joint fit well conditioned). Then `refine_passes` Gauss-Seidel sweeps re-refine each line
    on the residual with that line added back (removing the bias of the lines found after
    it), and a joint fit of all amplitudes gives the residual: `broadband` is its share of
    the window-weighted variance, i.e. the power in neither the lines nor their combinations
    among them.

    Sampling: at least ~4 samples per period of the highest line of interest; lines closer
    than ~(p + 1) / T merge. Cost O(N) per line (numba); BLAS is held to one thread (the
    small dense solves only lose to thread start-up on a loaded machine).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _frequencies(t, x, max_lines, window_order, min_amplitude, refine_passes)


@dataclass(frozen=True)
class _WindowedGrid:
    """The sample grid of a NAFF analysis: times tau centred on the window, its first time
    tau0 and step dt, the cosine window w and its sum, and the FFT bin width 2 pi / T."""

    tau: np.ndarray
    tau0: float
    dt: float
    w: np.ndarray
    wsum: float
    bin_w: float


def _uniform_series(t, x):
    """t and x as float arrays, and the step dt, after checking that t is a uniform grid."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    n = t.size
    if n < 16 or x.shape != t.shape:
        raise ValueError("frequencies needs matching 1-d t and x of at least 16 samples")
    dt = (t[-1] - t[0]) / (n - 1)
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError("frequencies needs uniformly sampled, increasing t")
    return t, x, dt


def _strongest_peak(grid: _WindowedGrid, r, omegas):
    """The angular frequency of the largest line of the residual r that is not leakage of a
    line already found: the FFT peak refined to the maximum of |<r chi_p, e^{i w t}>|; None
    if no peak is left."""
    w, bin_w = grid.w, grid.bin_w
    spec = np.abs(np.fft.rfft(w * r))
    spec[0] = 0.0
    spec[-2:] = 0.0  # no line at the Nyquist frequency: its sine column vanishes
    for om in omegas:  # a peak within a bin of a found line is its leakage
        kk = om / bin_w
        spec[max(int(math.ceil(kk - 1.0)), 0) : int(math.floor(kk + 1.0)) + 1] = 0.0
    k = int(np.argmax(spec))
    if spec[k] == 0.0:
        return None
    if 0 < k < spec.size - 1:  # parabolic start inside the bin
        y0, y1, y2 = spec[k - 1], spec[k], spec[k + 1]
        den = y0 - 2.0 * y1 + y2
        dk = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    else:
        dk = 0.0
    om0 = (k + dk) * bin_w
    lo, hi = max((k - 1) * bin_w, 0.0), (k + 1) * bin_w
    return float(_refine_peak(w * r, grid.tau0, grid.dt, lo, hi, min(max(om0, lo), hi)))


def _extract_lines(grid: _WindowedGrid, r, total, max_lines, min_amplitude):
    """Laskar's successive extraction: find the strongest line, fit it, subtract it, repeat.
    Returns the residual, the angular frequencies and the (cos, sin) amplitudes."""
    w, wsum, tau = grid.w, grid.wsum, grid.tau
    omegas: list[float] = []
    coefs: list[np.ndarray] = []
    a_max = 0.0
    for _ in range(max_lines):
        om = _strongest_peak(grid, r, omegas)
        if om is None:
            break
        (c0, a, b), c, s = _fit_pair(r, w, tau, om)
        amp = math.hypot(a, b)
        a_max = max(a_max, amp)
        if amp < min_amplitude * a_max:
            break
        r = r - c0 - a * c - b * s
        omegas.append(om)
        coefs.append(np.array([a, b]))
        if (w * r * r).sum() / wsum < 1e-28 * total:
            break
    return r, omegas, coefs


def _refine_lines(grid: _WindowedGrid, r, omegas, coefs):
    """One Gauss-Seidel pass: each line re-refined and re-fitted with all the others removed
    (which removes the bias of the lines found after it). Updates omegas and coefs in place
    and returns the residual."""
    w, tau, bin_w = grid.w, grid.tau, grid.bin_w
    for j, om in enumerate(omegas):
        a, b = coefs[j]
        r = r + a * np.cos(om * tau) + b * np.sin(om * tau)
        lo, hi = max(om - 0.5 * bin_w, 0.0), om + 0.5 * bin_w
        om = float(_refine_peak(w * r, grid.tau0, grid.dt, lo, hi, om))
        (c0, a, b), c, s = _fit_pair(r, w, tau, om)
        r = r - c0 - a * c - b * s
        omegas[j] = om
        coefs[j] = np.array([a, b])
    return r


def _joint_fit(grid: _WindowedGrid, x, om_arr, total, mean):
    """Joint weighted fit of the mean and all amplitudes at the refined frequencies, which
    gives the residual (the broadband power): returns the mean, the cos and sin amplitudes and
    the residual."""
    if not om_arr.size:
        a_c = b_s = np.zeros(0)
        return mean, a_c, b_s, x - mean
    tau = grid.tau
    sw = np.sqrt(grid.w)
    A = np.empty((tau.size, 2 * om_arr.size + 1))
    A[:, 0] = 1.0
    A[:, 1::2] = np.cos(np.outer(tau, om_arr))
    A[:, 2::2] = np.sin(np.outer(tau, om_arr))
    Aw = A * sw[:, None]
    G = Aw.T @ Aw  # normal equations: the columns are distinct frequencies >= a bin apart
    rhs = Aw.T @ (x * sw)
    try:
        sol = np.linalg.solve(G, rhs)
    except np.linalg.LinAlgError:
        sol = None
    ceiling = 10.0 * math.sqrt(2.0 * total) + abs(mean)  # no line outweighs the series
    if sol is None or not np.all(np.abs(sol[1:]) < ceiling):
        sol = np.linalg.lstsq(Aw, x * sw, rcond=1e-10)[0]
    return float(sol[0]), sol[1::2], sol[2::2], x - A @ sol


def _frequencies(t, x, max_lines, window_order, min_amplitude, refine_passes) -> Lines:
    t, x, dt = _uniform_series(t, x)
    n = t.size
    duration = n * dt  # the span each sample represents, T = N dt
    tau = t - 0.5 * (t[0] + t[-1])
    w = cosine_window(n, window_order)
    wsum = w.sum()
    grid = _WindowedGrid(tau, float(tau[0]), dt, w, wsum, 2.0 * np.pi / duration)
    mean = float((w * x).sum() / wsum)
    r = x - mean
    total = float((w * r * r).sum() / wsum)
    omegas: list[float] = []
    coefs: list[np.ndarray] = []
    if total > 0.0:
        r, omegas, coefs = _extract_lines(grid, r, total, max_lines, min_amplitude)
        for _ in range(refine_passes):
            r = _refine_lines(grid, r, omegas, coefs)
    K = len(omegas)
    om_arr = np.array(omegas)
    mean_fit, a_c, b_s, r = _joint_fit(grid, x, om_arr, total, mean)
    amps = np.hypot(a_c, b_s)
    phases = np.arctan2(-b_s, a_c)
    res_var = float((w * r * r).sum() / wsum)
    broadband = res_var / total if total > 0 else 0.0
    # Cramer-Rao bound of a sinusoid's frequency in white noise (var(w) = 24 s^2 / (A^2 N T^2)),
    # inflated by (1 + p) for the window's loss of effective length
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = (
            math.sqrt(24.0 * (1.0 + window_order) / n)
            * math.sqrt(res_var)
            / (np.maximum(amps, 1e-300) * 2.0 * np.pi * duration)
        )
    power = 0.5 * amps**2 / total if total > 0 else np.zeros(K)
    order = np.argsort(-amps)
    return Lines(
        frequencies=om_arr[order] / (2.0 * np.pi),
        amplitudes=amps[order],
        phases=phases[order],
        sigma=np.asarray(sigma)[order],
        power=np.asarray(power)[order],
        mean=mean_fit,
        broadband=float(min(max(broadband, 0.0), 1.0)),
        total_power=total,
        duration=float(duration),
        n_samples=n,
    )
