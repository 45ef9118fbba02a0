"""hmspipe.motion: independent frequencies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lines import Lines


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
