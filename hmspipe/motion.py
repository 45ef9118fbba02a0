"""What a motion that never settles is: periodic, static, quasi-periodic, chaotic or transient.

The settling rule of `integrate.sections` only recognises a limit cycle (max, min and period
repeating to a tolerance); a run that never meets it used to end `not_settled` at t_max, which
costs the whole budget and says nothing. This module tells the alternatives apart from what a
run produces anyway, cheaply enough to be called every few dozen cycles so that the caller
can stop as soon as the evidence is conclusive. It is pure numerics and knows nothing of
pipes; the tests exercise it on systems with known answers.

The evidence, each part a function returning numbers:

- `frequencies`: the spectral lines of a uniformly sampled scalar series to a small fraction
  of the Fourier resolution 1/T, by Laskar's numerical analysis of fundamental frequencies
  (NAFF; J. Laskar, Icarus 88 (1990) 266, and Physica D 67 (1993) 257): the series is
  weighted by the cosine window chi_p(tau) ~ (1 + cos(pi tau))^p, the frequency of the
  largest line is the maximum of |<x chi_p, exp(i w t)>| (located on the FFT and refined by
  safeguarded Newton iterations on the analytic derivatives), the line is fitted and
  subtracted, and so on; one Gauss-Seidel pass then re-refines every line with all the others
  removed. With p = 2 an isolated line is found to ~1/T^6 (Laskar 1993) and a neighbour at
  Delta bins biases it only as Delta^-5. Power left over after the lines is `broadband`.
- `independent_frequencies`: the rank of the lines over the integers: greedy, strongest first,
  a line is new unless m f = k . (bases) for small integers (m <= 4 allows subharmonics)
  within a tolerance propagated from the lines' precision. One base is periodic motion, two
  or more a torus; lines that are not combinations of at most `max_bases` bases are more
  broadband power.
- `largest_lyapunov` / `largest_lyapunov_tangent`: the largest Lyapunov exponent by the
  method of G. Benettin, L. Galgani, A. Giorgilli and J.-M. Strelcyn, Meccanica 15 (1980) 9
  (two nearby trajectories, or the tangent-linear flow, renormalised every dt; the exponent is
  the time average of the log growth), for any flow map the caller supplies. The error bar is
  a 95 % half-width from the variogram of the log growth (diffusive part plus the bounded
  coboundary part, which naive block means overcount; see `block_statistics`).
- `poincare_recurrence`: the geometry of the section points (the maxima). Points that repeat
  with period m are a cycle; points on a closed curve with ordered, isometric rotation are a
  torus (nearest neighbours in a delay embedding stay neighbours: their separation does not
  grow over the iterates); chaos separates neighbours exponentially. The growth rate per
  iterate is M. T. Rosenstein, J. J. Collins and C. J. De Luca, Physica D 65 (1993) 117,
  applied to the section map (for a smooth low-dimensional chaotic map such as Lorenz's
  z-maxima map the one-step prediction is good, so the divergence, not the one-step error,
  is what separates chaos from a torus).
- `envelope_trend`: a fit of the maxima to a + b exp(-r t) (or with an alternating sign, an
  approach through a flip multiplier): a drift that is large compared to the scatter around
  the fit is a transient, with its rate r.
- `classify`: the decision rule combining them into a `Motion` (see its docstring).

All frequencies are in cycles per unit time (the series' time unit), rates in 1 / time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy import optimize, stats
from threadpoolctl import threadpool_limits

KINDS = ("periodic", "static", "quasi_periodic", "chaotic", "transient")

# ---------------------------------------------------------------------------------------------
# spectral lines (NAFF)
# ---------------------------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------------------------
# independent frequencies
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bases:
    """The incommensurate base frequencies of a set of lines.

    `frequencies` are the strongest lines that are not combinations of stronger ones (with one
    base, the fundamental: the largest f0 of which every explained line is a multiple).
    `coordinates[j]` are the (possibly fractional, k / m) coefficients of line j in the bases,
    NaN where line j is no combination; `explained` says which; `unexplained_power` is the
    share of the series' power in lines that are neither bases nor combinations (more than
    `max_bases` independent lines: broadband in disguise). `modulation` are the bases 2..n
    reduced modulo the first into [0, f1 / 2] (the slow frequencies of a torus born from a
    cycle). `margin` is, for each base after the first, the smallest distance to a combination
    of the bases before it in units of the tolerance (> 1 by construction; large is clear-cut).
    """

    frequencies: np.ndarray
    n: int
    coordinates: np.ndarray
    explained: np.ndarray
    unexplained_power: float
    tolerance: np.ndarray
    modulation: np.ndarray
    margin: np.ndarray


def _integer_vectors(n: int, order: int, max_harmonic: int, sideband_order: int) -> np.ndarray:
    """The candidate k of a combination k . B of n bases: every k with |k_i| <= order, and
    the harmonics of one base up to max_harmonic with sidebands |k_j| <= sideband_order of
    the others (the spectrum of a strongly nonlinear cycle modulated by a second frequency)."""
    key = (n, order, max_harmonic, sideband_order)
    if key not in _VECTORS:
        g = np.arange(-order, order + 1)
        sets = [np.stack(np.meshgrid(*([g] * n), indexing="ij"), axis=-1).reshape(-1, n)]
        h = np.arange(-max_harmonic, max_harmonic + 1)
        sb = np.arange(-sideband_order, sideband_order + 1)
        for i in range(n):
            axes = [sb] * n
            axes[i] = h
            sets.append(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n))
        K = np.unique(np.concatenate(sets), axis=0)
        K = K[np.any(K != 0, axis=1)]
        _VECTORS[key] = K.astype(float)
    return _VECTORS[key]


_VECTORS: dict = {}


def _relation(f, tol_f, B, tol_B, vectors, max_denominator):
    """Smallest m, then the k of least deviation, with |m f - k . B| <= m tol_f + |k| . tol_B;
    None if there is none. Also returns the least deviation in units of its tolerance."""
    absK = np.abs(vectors) @ tol_B
    dev0 = vectors @ B
    best_ratio = np.inf
    for m in range(1, max_denominator + 1):
        ratio_all = np.abs(m * f - dev0) / (m * tol_f + absK)
        i = int(np.argmin(ratio_all))
        ratio = float(ratio_all[i])
        best_ratio = min(best_ratio, ratio)
        if ratio <= 1.0:
            return (m, vectors[i].copy()), best_ratio
    return None, best_ratio


def independent_frequencies(
    lines: Lines,
    *,
    order: int = 8,
    max_harmonic: int = 40,
    sideband_order: int = 3,
    max_denominator: int = 4,
    min_amplitude: float = 1e-3,
    tol_resolution: float = 0.01,
    n_sigma: float = 5.0,
    max_bases: int = 4,
) -> Bases:
    """How many incommensurate frequencies generate the lines, and which.

    Greedy in order of amplitude: a line with amplitude >= `min_amplitude` times the largest
    becomes a new base unless it satisfies an integer relation m f = k . B with the bases B so
    far, 1 <= m <= `max_denominator` (subharmonics: period doubling etc.) and |k_i| <= `order`,
    or one |k_i| <= `max_harmonic` with the others <= `sideband_order` (the harmonics of a
    strongly nonlinear cycle and their sidebands; with 3 or more bases the set shrinks to
    |k_i| <= 4, harmonics <= 12, sidebands <= 1). This is the rank of the lines over
    the rationals, the dimension of the torus. The tolerance of line j is
    max(`tol_resolution` / T, `n_sigma` sigma_j) and is propagated: |m f - k . B| <= m tol_f +
    sum |k_i| tol_i. The default 0.01 / T is far above the NAFF precision of a resolved line
    (the combination lines of the forced van der Pol torus of the tests sit within
    ~1e-4 / T (1 + |k|) of k . B over 100 periods), and small enough that an unrelated
    frequency passes for a combination of two bases (1 and sqrt 2, lines in [0, 3]) with a
    probability of 17 % at 50 periods, 8 % at 100 and 3 % at 300 (a third torus frequency may
    go unseen), and for a harmonic of a single base with 0.6 %, 0.3 % and 0.1 %, the
    odds of mistaking a torus for a cycle. Lines below `min_amplitude` are only tested (at most
    `max_bases` bases are accepted); those that are no combination count as broadband.
    With a single base the fundamental is refined: f0 = f1 / lcm(m), fitted to all harmonics.
    """
    f = lines.frequencies
    n_l = f.size
    tol = np.maximum(tol_resolution * lines.resolution, n_sigma * np.nan_to_num(lines.sigma))
    base_idx: list[int] = []
    relations: dict[int, tuple[int, np.ndarray]] = {}
    margins: list[float] = []
    a_max = lines.amplitudes[0] if n_l else 0.0
    for j in range(n_l):
        if f[j] < lines.resolution:  # slower than the window resolves: drift, not a line
            continue
        if not base_idx:
            if lines.amplitudes[j] >= min_amplitude * a_max:
                base_idx.append(j)
            continue
        B = f[base_idx]
        if B.size <= 2:
            K = _integer_vectors(B.size, order, max_harmonic, sideband_order)
        else:  # keep the candidate set small (17^4 vectors would cost seconds per line)
            K = _integer_vectors(B.size, min(order, 4), min(max_harmonic, 12), 1)
        rel, ratio = _relation(f[j], tol[j], B, tol[base_idx], K, max_denominator)
        if rel is not None:
            relations[j] = rel
        elif lines.amplitudes[j] >= min_amplitude * a_max and len(base_idx) < max_bases:
            # the earlier relations were found with fewer bases: keep them (their k has a
            # zero in the new coordinate)
            for i in relations:
                m, k = relations[i]
                relations[i] = (m, np.append(k, 0.0))
            base_idx.append(j)
            margins.append(ratio)
    nb = len(base_idx)
    coords = np.full((n_l, nb), np.nan)
    for i, j in enumerate(base_idx):
        coords[j] = 0.0
        coords[j, i] = 1.0
    for j, (m, k) in relations.items():
        coords[j] = np.pad(k, (0, nb - k.size)) / m
    bases = f[base_idx].copy()
    if nb == 1:  # the fundamental: the largest f0 of which every explained line is a multiple
        strong = lines.amplitudes >= min_amplitude * a_max  # weak lines impose no subharmonic
        denoms = [m for (j, (m, _)) in relations.items() if strong[j]]
        L = int(np.lcm.reduce(np.array(denoms + [1])))
        coords = coords * L
        bases = bases / L
        c = coords[:, 0]
        # weak lines whose subharmonic was not adopted are no multiple of f0
        c[np.abs(c - np.round(c)) > 1e-9] = np.nan
        ok = np.isfinite(c)
        h = np.round(c[ok])
        wts = 1.0 / tol[ok] ** 2
        bases[0] = float((wts * h * f[ok]).sum() / (wts * h * h).sum())
        c[ok] = h
    explained = np.all(np.isfinite(coords), axis=1) if nb else np.zeros(n_l, bool)
    unexplained = float(lines.power[~explained].sum()) if n_l else 0.0
    modulation = np.array([b - bases[0] * round(b / bases[0]) for b in bases[1:]])
    return Bases(
        frequencies=bases,
        n=nb,
        coordinates=coords,
        explained=explained,
        unexplained_power=unexplained,
        tolerance=tol,
        modulation=np.abs(modulation),
        margin=np.array(margins),
    )


# ---------------------------------------------------------------------------------------------
# Lyapunov exponent (Benettin et al. 1980)
# ---------------------------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------------------------
# Poincare section: the maxima, their recurrence and their envelope
# ---------------------------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------------------------
# classification
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Tolerances:
    """Thresholds of `classify` (all dimensionless unless stated).

    static_amplitude: absolute half peak-to-peak amplitude below which the series is at rest.
    periodic_tol: repeat tolerance of the section points (as the settling rule's 1e-6).
    transient_significance / transient_drift: a trend of the maxima is a transient if its
    drift exceeds this many times the scatter about the fit and this fraction of max |x|.
    rate_precision: a transient is confident when its rate is known to this relative error.
    broadband_torus / broadband_chaos: power outside the combination lines below which the
    spectrum is discrete (a torus), above which it is continuous (chaos).
    lyapunov_floor: an exponent below this many e-foldings per period of the dominant line is
    "zero" (a finite run cannot resolve slower divergence), lyapunov_k: a positive exponent
    must exceed lyapunov_k times its 95 % error bar.
    divergence_torus / divergence_chaos: neighbour divergence per section iterate below which
    the section is an isometric curve (torus), above which it is chaotic.
    prediction_torus: one-step nearest-neighbour prediction error (relative) of a curve.
    min_points / min_periods: section points and dominant periods needed for a confident torus.
    min_margin: a confident torus's bases must each be this many tolerances away from any
    combination of the others (unresolved pairs of close lines give spurious bases at ~1-2).
    """

    static_amplitude: float = 1e-8
    periodic_tol: float = 1e-6
    transient_significance: float = 10.0
    transient_drift: float = 1e-6
    rate_precision: float = 0.05
    broadband_torus: float = 1e-3
    broadband_chaos: float = 1e-2
    lyapunov_floor: float = 0.01
    lyapunov_k: float = 2.0
    divergence_torus: float = 0.05
    divergence_chaos: float = 0.1
    prediction_torus: float = 0.3
    min_points: int = 50
    min_periods: float = 50.0
    min_margin: float = 3.0


@dataclass
class Motion:
    """The classification of a motion and the numbers behind it.

    kind: one of KINDS; frequencies: the base frequencies (1 for a cycle, >= 2 for a torus);
    n_frequencies: their number (for chaos: however many independent lines were found, at
    most max_bases); lyapunov, lyapunov_error: largest exponent and 95 % half-width (None if
    not computed); recurrence: the section's `Recurrence`; decay_rate: the envelope's rate
    (> 0 decaying, < 0 growing; NaN if no trend fitted); broadband: power share outside the
    lines that are combinations of the bases; confident: every test of `kind` passed with its
    tolerance (the caller may stop); evidence: a one-line summary.
    """

    kind: str
    frequencies: np.ndarray
    n_frequencies: int
    lyapunov: float | None
    lyapunov_error: float | None
    recurrence: Recurrence | None
    decay_rate: float
    broadband: float
    confident: bool
    evidence: str
    lines: Lines | None = None
    bases: Bases | None = None
    envelope: Envelope | None = None
    details: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Flat scalars for storage (frequencies joined as the first two bases, NaN padded)."""
        f = list(self.frequencies[:2]) + [math.nan] * (2 - min(2, self.frequencies.size))
        rec = self.recurrence
        return {
            "motion": self.kind,
            "motion_confident": bool(self.confident),
            "motion_f1": float(f[0]),
            "motion_f2": float(f[1]),
            "motion_n_frequencies": int(self.n_frequencies),
            "motion_lyapunov": math.nan if self.lyapunov is None else float(self.lyapunov),
            "motion_lyapunov_error": (
                math.nan if self.lyapunov_error is None else float(self.lyapunov_error)
            ),
            "motion_divergence": math.nan if rec is None else float(rec.divergence),
            "motion_repeat_error": math.nan if rec is None else float(rec.repeat_error),
            "motion_decay_rate": float(self.decay_rate),
            "motion_broadband": float(self.broadband),
            "motion_evidence": self.evidence,
        }


@dataclass
class _Evidence:
    """What `classify` has measured so far, in the order of its rules, and the `Motion` it
    makes of it (every Motion carries all the evidence gathered before its rule matched)."""

    lyap: float | None
    lyap_err: float | None
    lines: Lines | None
    notes: list[str] = field(default_factory=list)
    rec: Recurrence | None = None
    env: Envelope | None = None
    bases: Bases | None = None
    decay_rate: float = math.nan
    broadband: float = math.nan
    f_dom: float = math.nan
    periods: float = math.nan
    floor: float = math.nan
    n_f: int = 0
    base_f: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def motion(self, kind, confident, **kw) -> Motion:
        """The Motion of `kind` with all the evidence so far."""
        kw.setdefault("frequencies", np.zeros(0))
        kw.setdefault("n_frequencies", 0)
        return Motion(
            kind=kind,
            lyapunov=self.lyap,
            lyapunov_error=self.lyap_err,
            recurrence=self.rec,
            decay_rate=self.decay_rate,
            broadband=self.broadband,
            confident=bool(confident),
            evidence="; ".join(self.notes),
            lines=self.lines,
            bases=self.bases,
            envelope=self.env,
            details={"f_dom": self.f_dom, "periods": self.periods, "lyapunov_floor": self.floor},
            **kw,
        )


def _lyapunov_pair(lyapunov) -> tuple[float | None, float | None]:
    """(exponent, 95 % half-width) of a `Lyapunov`, a pair, or (None, None)."""
    if isinstance(lyapunov, Lyapunov):
        return lyapunov.exponent, lyapunov.error
    if lyapunov is not None:
        return float(lyapunov[0]), float(lyapunov[1])
    return None, None


def _static_amplitude(have_series, x, sv, section_minima) -> float:
    """Half the peak-to-peak amplitude of rule 1: over the last quarter of x, or of the last
    section maxima and minima; inf if neither is known."""
    if have_series:
        tail = x[-max(x.size // 4, 2) :]
        return 0.5 * float(tail.max() - tail.min())
    if sv.size and section_minima is not None:
        return 0.5 * float(np.max(sv[-4:] - np.asarray(section_minima, float)[-4:]))
    return math.inf


def _spectral_evidence(ev: _Evidence, have_series, t, x, st) -> None:
    """The lines and their bases, the broadband power, the dominant frequency (from the
    section's return times without a spectrum) and the window's length in its periods."""
    if have_series and ev.lines is None:
        ev.lines = frequencies(t, x)
    lines = ev.lines
    if lines is not None and lines.n:
        bases = ev.bases = independent_frequencies(lines)
        ev.broadband = min(lines.broadband + bases.unexplained_power, 1.0)
        ev.f_dom = float(lines.frequencies[0])
        n_f = ev.n_f = bases.n
        ev.notes.append(
            f"{n_f} base frequenc{'y' if n_f == 1 else 'ies'} "
            + ", ".join(f"{v:.6g}" for v in bases.frequencies)
            + f" from {lines.n} lines, broadband {ev.broadband:.2e}"
        )
    else:
        ev.n_f = 0
        ev.f_dom = 1.0 / float(np.mean(np.diff(st))) if st is not None and st.size > 1 else math.nan
    ev.base_f = ev.bases.frequencies if ev.bases is not None else np.zeros(0)
    if lines is not None and lines.n:
        ev.periods = lines.duration * ev.f_dom
    elif st is not None and st.size > 1:
        ev.periods = float(st.size - 1)


def _section_evidence(ev: _Evidence, sv, st, tol: Tolerances) -> None:
    """The recurrence of the section points and the envelope (decay rate) of the maxima."""
    if sv.size >= 4:
        rec = ev.rec = poincare_recurrence(sv, st, tol=tol.periodic_tol)
        if rec.multiplicity:
            ev.notes.append(f"section repeats, m = {rec.multiplicity} ({rec.repeat_error:.1e})")
        else:
            ev.notes.append(
                f"section: repeat {rec.repeat_error:.1e}, prediction {rec.prediction_error:.2g},"
                f" divergence {rec.divergence:.3g} +- {rec.divergence_error:.2g} / iterate"
            )
    if st is not None and sv.size >= 5:
        ev.env = envelope_trend(st, sv, tol=tol.periodic_tol)
        ev.decay_rate = ev.env.rate


def _transient(ev: _Evidence, tol: Tolerances) -> Motion | None:
    """Rule 2: the maxima drift, unless the decay is over (within periodic_tol of its limit
    and the section repeats)."""
    env, rec = ev.env, ev.rec
    settled = (
        env is not None
        and env.rate > 0
        and env.distance <= tol.periodic_tol
        and rec is not None
        and rec.multiplicity > 0
    )
    if (
        env is not None
        and env.significance > tol.transient_significance
        and env.drift > tol.transient_drift
        and not settled
    ):
        ev.notes.append(
            f"maxima drift {env.drift:.2e} = {env.significance:.3g} x scatter, rate "
            f"{env.rate:.5g} +- {env.rate_error:.2g}"
        )
        conf = env.rate_error <= tol.rate_precision * abs(env.rate)
        return ev.motion("transient", conf, frequencies=ev.base_f, n_frequencies=ev.n_f)
    return None


def _lyapunov_tests(ev: _Evidence, tol: Tolerances) -> tuple[bool | None, bool | None]:
    """(exponent positive, exponent consistent with 0) against the floor of lyapunov_floor
    e-foldings per dominant period; (None, None) without an exponent."""
    ev.floor = tol.lyapunov_floor * ev.f_dom if np.isfinite(ev.f_dom) else 0.0
    if ev.lyap is None:
        return None, None
    lyap, lyap_err = ev.lyap, ev.lyap_err
    lyap_pos = lyap > max(tol.lyapunov_k * lyap_err, ev.floor)
    lyap_zero = lyap - lyap_err <= ev.floor
    ev.notes.append(f"lyapunov {lyap:.4g} +- {lyap_err:.2g} (floor {ev.floor:.2g})")
    return lyap_pos, lyap_zero


def _periodic(ev: _Evidence, st, tol: Tolerances) -> Motion:
    """Rule 3, for a repeating section: the period from m returns, confident if the spectrum
    agrees (its lines are harmonics of that period)."""
    m = ev.rec.multiplicity
    lines = ev.lines
    if st is not None and st.size > 2 * m:
        tail = st[-(st.size // 2) :]
        f0 = 1.0 / float(np.mean(tail[m:] - tail[:-m]))  # t_{k+m} - t_k: one period
    elif ev.n_f >= 1:
        f0 = float(ev.base_f[0])
    else:
        f0 = math.nan
    agree = lines is None
    if lines is not None and lines.n and np.isfinite(f0):
        tol_f = np.maximum(ev.bases.tolerance, 1e-3 * lines.resolution)
        h = np.round(lines.frequencies / f0)
        harmonic = np.abs(lines.frequencies - h * f0) <= tol_f * (1.0 + h)
        off = float(lines.power[~harmonic].sum())
        agree = off <= tol.broadband_torus
        ev.notes.append(f"period {1.0 / f0:.8g}: power off its harmonics {off:.1e}")
    return ev.motion("periodic", agree, frequencies=np.array([f0]), n_frequencies=1)


def _section_shape(rec: Recurrence | None, tol: Tolerances) -> tuple[bool, bool]:
    """(the section points lie on an isometric curve, neighbours on it diverge)."""
    on_curve = (
        rec is not None
        and rec.multiplicity == 0
        and rec.prediction_error <= tol.prediction_torus
        and rec.divergence <= max(tol.divergence_torus, 2.0 * rec.divergence_error)
    )
    diverging = (
        rec is not None
        and rec.divergence > tol.divergence_chaos
        and rec.divergence > 3.0 * rec.divergence_error
    )
    return on_curve, diverging


def _chaotic(ev: _Evidence, tol: Tolerances, lyap_pos, diverging) -> Motion | None:
    """Rule 4: broadband power with a positive exponent (or, without one, a diverging
    section), or weak chaos near a torus."""
    bb_known = np.isfinite(ev.broadband)
    if bb_known and ev.broadband > tol.broadband_chaos:
        if lyap_pos or (ev.lyap is None and diverging):
            return ev.motion("chaotic", bool(lyap_pos), frequencies=ev.base_f, n_frequencies=ev.n_f)
    # weak chaos near a torus: little broadband power, but a positive exponent and a section
    # whose neighbours separate are the definition itself
    if bb_known and ev.broadband > tol.broadband_torus and lyap_pos and diverging:
        return ev.motion("chaotic", True, frequencies=ev.base_f, n_frequencies=ev.n_f)
    return None


def _torus_confident(ev: _Evidence, tol: Tolerances) -> bool:
    """Rule 5's confidence: enough section points and periods, and well separated bases."""
    return (
        ev.rec.n_points >= tol.min_points
        and ev.periods >= tol.min_periods
        and bool(np.all(ev.bases.margin >= tol.min_margin))
    )


def _least_contradicted(
    ev: _Evidence, tol: Tolerances, torus_tests, sec_points, lyap_pos, diverging
) -> Motion:
    """Rule 6: no kind passed all of its tests: the one that passes the largest share of
    them, not confident."""
    bb_known = np.isfinite(ev.broadband)
    chaos_tests = [bb_known and ev.broadband > tol.broadband_chaos, bool(lyap_pos) or diverging]
    periodic_tests = [sec_points, ev.n_f == 1]
    score = {
        "quasi_periodic": sum(torus_tests) / len(torus_tests),
        "chaotic": sum(chaos_tests) / len(chaos_tests),
        "periodic": sum(periodic_tests) / len(periodic_tests),
    }
    kind = max(score, key=score.get)
    ev.notes.append("inconclusive: " + ", ".join(f"{k} {v:.2f}" for k, v in score.items()))
    return ev.motion(kind, False, frequencies=ev.base_f, n_frequencies=ev.n_f)


def classify(
    t: np.ndarray | None = None,
    x: np.ndarray | None = None,
    *,
    section_times: np.ndarray | None = None,
    section_values: np.ndarray | None = None,
    section_minima: np.ndarray | None = None,
    lyapunov: Lyapunov | tuple[float, float] | None = None,
    tolerances: Tolerances | None = None,
    lines: Lines | None = None,
) -> Motion:
    """Classify a motion from its series x(t) (uniform samples, for the spectrum), its
    Poincare section (the maxima; found on x if not given) and optionally its largest
    Lyapunov exponent (a `Lyapunov` or (exponent, 95 % half-width)).

    Decision rule (thresholds in `Tolerances`), first match wins:

    1. static: half peak-to-peak amplitude (over the last quarter of x, or of the section
       maxima and minima) <= static_amplitude. Always confident.
    2. transient: the maxima drift (envelope fit) by > transient_significance times their
       scatter and > transient_drift of max |x|. Confident when the rate is known to
       rate_precision. decay_rate is its rate; the envelope's time_to_settle says how much
       longer the settling rule would need. A decay already within periodic_tol of its limit
       by the window's end, with repeating section points, is over: the rules go on.
    3. periodic: the section points repeat with some multiplicity m <= 32 to periodic_tol
       (frequency: 1 / the mean time of m returns). Confident when the spectrum (if given)
       agrees: the lines off the harmonics of that frequency carry <= broadband_torus of the
       power (a cycle locked on a torus at p/q, q > 4, has lines the spectrum alone would
       count as two frequencies; its section repeats after q points).
    4. chaotic: broadband > broadband_chaos and either lyapunov > max(lyapunov_k * error,
       lyapunov_floor * f_dom) or (without a Lyapunov exponent) the section's neighbour
       divergence > divergence_chaos (and > 3 standard errors). Confident only with a
       Lyapunov exponent that passes (the divergence of a few hundred section points is a
       cruder estimate). Weak chaos near a torus, with broadband only above broadband_torus,
       is chaotic and confident when the exponent passes and the section diverges too.
    5. quasi_periodic: >= 2 independent base frequencies, broadband <= broadband_torus, the
       section points on a curve (no repeat, prediction error <= prediction_torus,
       divergence <= max(divergence_torus, 2 standard errors)) and, if given, lyapunov -
       error <= lyapunov_floor * f_dom (consistent with 0). Confident with >= min_points
       section points, >= min_periods periods of the dominant line and every base >=
       min_margin tolerances from a combination of the others. The exponent is not needed:
       the discrete spectrum of incommensurate lines and the isometric section are the torus
       (chaos would show broadband power and divergence); given, it can only veto. (Its
       error bar on a torus shrinks slowly, ~1/T with the slow beats of the torus in the log
       growth: to 1e-2 f_dom took 100-300 periods in the tests.)
    6. otherwise the kind that fails fewest of its tests, not confident.

    Limits: a torus needs the series (its frequencies come from the spectrum; from the
    section alone it is at best an unconfident guess); a modulation slower than the window
    (f_mod T < 1) drifts the maxima like a transient; a cycle locked at p/q with q > 32 looks
    like a torus. Longer windows resolve both. `details` holds f_dom, the window in periods
    of f_dom and the Lyapunov floor.
    """
    tol = tolerances or Tolerances()
    have_series = t is not None and x is not None
    if have_series:
        t = np.asarray(t, float)
        x = np.asarray(x, float)
    if section_values is None and have_series:
        section_times, section_values, section_minima = section_maxima(t, x, primary=True)
    sv = np.zeros(0) if section_values is None else np.asarray(section_values, float)
    st = None if section_times is None else np.asarray(section_times, float)
    lyap, lyap_err = _lyapunov_pair(lyapunov)
    ev = _Evidence(lyap, lyap_err, lines)

    amp = _static_amplitude(have_series, x, sv, section_minima)
    if amp <= tol.static_amplitude:
        ev.notes.append(f"amplitude {amp:.2e} <= {tol.static_amplitude:g}")
        return ev.motion("static", True)
    _spectral_evidence(ev, have_series, t, x, st)
    _section_evidence(ev, sv, st, tol)
    transient = _transient(ev, tol)
    if transient is not None:
        return transient
    lyap_pos, lyap_zero = _lyapunov_tests(ev, tol)
    sec_points = ev.rec is not None and ev.rec.multiplicity > 0
    if sec_points:
        return _periodic(ev, st, tol)
    on_curve, diverging = _section_shape(ev.rec, tol)
    chaotic = _chaotic(ev, tol, lyap_pos, diverging)
    if chaotic is not None:
        return chaotic
    torus_tests = [
        ev.n_f >= 2,
        np.isfinite(ev.broadband) and ev.broadband <= tol.broadband_torus,
        on_curve,
        lyap is None or bool(lyap_zero),
    ]
    if all(torus_tests):
        conf = _torus_confident(ev, tol)
        return ev.motion("quasi_periodic", conf, frequencies=ev.base_f, n_frequencies=ev.n_f)
    return _least_contradicted(ev, tol, torus_tests, sec_points, lyap_pos, diverging)
