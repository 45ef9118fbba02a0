"""Every loss and regain of stability of the hanging state over a U range (issue 21, item 4).

The first crossing (U_cr) is not the whole story: a cantilevered pipe conveying fluid can lose
stability, regain it at a higher flow and lose it again (the S-shaped curves of Gregory and
Paidoussis), and a pipe buckled by an antiparallel field can be restabilized by the flow
before it flutters. The state is unstable where any eigenvalue Omega of Eq. (27) has
Re(Omega) > 0; it loses stability where the first eigenvalue enters the right half-plane and
regains it where the last one leaves. The kind of a crossing is that of the eigenvalue that
makes it: flutter through a complex pair (frequency |Im Omega|), divergence through Omega = 0.

The eigenvalues are followed one by one over the U grid of the U_cr search (matched between
samples by optimal assignment), so that where two modes take turns (the S-curve: one mode
restabilizes just before another destabilizes) the window between them is found even when it
is narrower than the grid step; each eigenvalue's zero of Re(Omega) is refined by Brent's
method on that eigenvalue. One eigenvalue that enters the right half-plane and leaves it
again between two samples (or leaves and comes back), as near the fold in q of an S-shaped
boundary, shows as a sampled local extremum of its real part near zero and is resolved there
by bounded optimization (_between_samples). What is still missed: such an excursion whose
extremum the samples do not show (two or more extrema between two samples).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .scipy_core import brentq, linear_sum_assignment

LOSS, REGAIN = "loss", "regain"
FLUTTER, DIVERGENCE = "flutter", "divergence"  # the kinds of instability (stability's too)
NOISE = 1e-10  # relative size of round-off in Re(Omega) (eigenvalues on the imaginary axis)


@dataclass(frozen=True)
class Crossing:
    """One loss or regain of stability: U, direction, kind (flutter or divergence) and the
    frequency |Im Omega| of the eigenvalue that makes it (0 for divergence)."""

    U: float
    direction: str
    kind: str
    frequency: float

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        what = (f"flutter, frequency {self.frequency:.6f}" if self.kind == FLUTTER
                else DIVERGENCE)  # fmt: skip
        return f"{self.direction} at U = {self.U:.6f} ({what})"


def _excess(omega) -> np.ndarray:
    """Re(Omega) less its round-off allowance (> 0: growing)."""
    return omega.real - NOISE * (1.0 + np.abs(omega))


def scan_grid(U_max: float, dU: float) -> np.ndarray:
    """The U samples of a scan over [0, U_max] with step at most dU (the U_cr search's)."""
    return np.linspace(0.0, U_max, max(3, int(np.ceil(U_max / dU)) + 1))


def tracked(om: np.ndarray) -> np.ndarray:
    """The eigenvalues om (len(U), 2N) reordered so that column j is one eigenvalue followed
    continuously over U: each matched to its nearest neighbour at the next sample, by
    optimal assignment where nearest neighbours are not one to one."""
    m = om.shape[1]
    if om.shape[0] < 2:
        return om.copy()
    dist = np.abs(om[1:, :, None] - om[:-1, None, :])  # [i, r, c]: r at i + 1 from c at i
    follow = np.argmin(dist, axis=1)
    for i in np.nonzero(~(np.sort(follow, axis=1) == np.arange(m)).all(axis=1))[0]:
        rows, cols = linear_sum_assignment(dist[i])
        follow[i, cols] = rows
    idx = np.empty(om.shape, dtype=np.intp)
    idx[0] = np.arange(m)
    for i in range(om.shape[0] - 1):
        idx[i + 1] = follow[i, idx[i]]
    return np.take_along_axis(om, idx, axis=1)


def every_crossing(stability, U, om, xtol: float) -> list[Crossing]:
    """The losses and regains of stability over the samples U (om: the eigenvalues there,
    stability.eigenvalues(U)) in order of U; stability is read through eigenvalues(u) to
    refine each. Unstable at U[0] = 0 is a loss at U = 0."""
    track = tracked(om)
    grows = _excess(track) > 0.0
    events = []  # (U, +1 entering / -1 leaving, eigenvalue there)
    refined: dict = {}  # (k, eigenvalue at U[k]) -> event: a conjugate pair is refined once
    for j in range(track.shape[1]):
        for k in np.nonzero(grows[1:, j] != grows[:-1, j])[0]:
            twin = refined.get((k, np.conj(track[k, j])))
            if twin is not None:
                events.append((twin[0], twin[1], np.conj(twin[2])))
                continue
            event = _refine(stability, U[k], U[k + 1], track[k, j], track[k + 1, j], xtol)
            refined[(k, track[k, j])] = event
            events.append(event)
    events += _between_samples(stability, U, track, xtol)
    events.sort(key=lambda e: e[0])
    unstable = int(grows[0].sum())
    out = []
    if unstable:
        out.append(_crossing(float(U[0]), LOSS, track[0][grows[0]]))
    for u, step, omega in events:
        before = unstable
        unstable += step
        if before == 0 and unstable > 0:
            out.append(_crossing(u, LOSS, [omega]))
        elif before > 0 and unstable == 0:
            out.append(_crossing(u, REGAIN, [omega]))
    return _merge_pairs(out, xtol)


def peak_may_reach_zero(lo, mid, hi):
    """Where mid is a sampled local maximum between lo and hi (equally spaced samples) whose
    parabola through the three comes within their spread of zero: where the maximum between
    the samples may lie above zero (the parabola's error is of the order of that spread), and
    a bounded search of it is worth its evaluations. Elementwise on arrays."""
    lo, mid, hi = np.asarray(lo, float), np.asarray(mid, float), np.asarray(hi, float)
    curv = lo - 2.0 * mid + hi
    bend = np.where(curv < 0.0, curv, -1.0)
    vertex = np.where(curv < 0.0, mid - (hi - lo) ** 2 / (8.0 * bend), mid)
    return (mid >= lo) & (mid >= hi) & (vertex >= -(np.abs(lo - mid) + np.abs(hi - mid)))


def _nearest(stability, u: float, guess: complex) -> complex:
    """The eigenvalue at u nearest `guess` (how one eigenvalue is followed off the samples)."""
    om = stability.eigenvalues(u)[0]
    return om[int(np.argmin(np.abs(om - guess)))]


def _between_samples(stability, U, track, xtol) -> list:
    """The events of an eigenvalue that crosses Re(Omega) = 0 and back between two samples
    of its sign (near the fold of an S-shaped boundary the window is arbitrarily narrow):
    where a followed eigenvalue has a sampled local maximum below zero (a minimum above it)
    whose parabola through the three samples reaches within their spread of zero, its
    extremum is found by bounded optimization on that eigenvalue, and where it lies beyond
    zero the two crossings on either side are refined. One of a conjugate pair is searched,
    and its events are given for both."""
    e = _excess(track)
    lo, mid, hi = e[:-2], e[1:-1], e[2:]
    peak = peak_may_reach_zero(lo, mid, hi) & (np.maximum(lo, hi) <= 0.0) & (mid <= 0.0)
    dip = peak_may_reach_zero(-lo, -mid, -hi) & (np.minimum(lo, hi) > 0.0) & (mid > 0.0)
    sign = np.where(peak, 1.0, -1.0)
    near = (peak | dip) & (track[1:-1].imag >= 0.0)
    out = []
    for k1, j in zip(*np.nonzero(near), strict=True):
        from scipy.optimize import minimize_scalar  # rare: an extremum near zero (0.4 s)

        k = int(k1) + 1
        om = track[k - 1 : k + 2, j]
        sgn = float(sign[k1, j])

        def pick(u, om=om, k=k):
            guess = np.interp(u, U[k - 1 : k + 2], om.real) + 1j * np.interp(
                u, U[k - 1 : k + 2], om.imag)  # fmt: skip
            return _nearest(stability, u, guess)

        res = minimize_scalar(lambda u, pick=pick, sgn=sgn: -sgn * _excess(
                                  np.array([pick(u)]))[0],
                              bounds=(U[k - 1], U[k + 1]), method="bounded",
                              options={"xatol": 1e-10})  # fmt: skip
        if -res.fun <= 0.0:
            continue
        um = float(res.x)
        at = pick(um)
        for a_, b_, om_a, om_b in ((U[k - 1], um, om[0], at), (um, U[k + 1], at, om[2])):
            event = _refine(stability, a_, b_, om_a, om_b, xtol)
            out.append(event)
            if abs(event[2].imag) > 0.0:
                out.append((event[0], event[1], np.conj(event[2])))
    return out


def _refine(stability, lo, hi, om_lo, om_hi, xtol):
    """(U, +1 or -1, Omega) where the eigenvalue followed from om_lo at lo to om_hi at hi
    crosses Re(Omega) = 0: at each trial u, the eigenvalue nearest the straight line between
    them."""

    def pick(u):
        return _nearest(stability, u, om_lo + (om_hi - om_lo) * (u - lo) / (hi - lo))

    def f(u):
        return float(_excess(np.array([pick(u)]))[0])

    a, b = f(lo), f(hi)
    if (a > 0.0) == (b > 0.0):  # the pick jumped: keep the bracket's midpoint
        u = 0.5 * (lo + hi)
    else:
        u = brentq(f, lo, hi, xtol=xtol, rtol=1e-15)
    return u, (1 if b > 0.0 else -1), pick(u)


def _crossing(U: float, direction: str, omegas) -> Crossing:
    om = complex(omegas[int(np.argmax(np.abs(np.imag(omegas))))])
    if abs(om.imag) <= 1e-6 * (1.0 + abs(om)) or abs(om) < 1e-6:
        return Crossing(float(U), direction, DIVERGENCE, 0.0)
    return Crossing(float(U), direction, FLUTTER, abs(om.imag))


def _merge_pairs(out: list[Crossing], xtol: float) -> list[Crossing]:
    """A regain and a loss closer than the refinement's tolerance are one mode handing over
    to another at one U, not a window of stability: both go."""
    merged: list[Crossing] = []
    for c in out:
        if merged and abs(c.U - merged[-1].U) <= 10.0 * xtol * (1.0 + c.U):
            if c.direction != merged[-1].direction:
                merged.pop()
            continue
        merged.append(c)
    return merged
