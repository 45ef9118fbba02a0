"""hmspipe.motion against systems with known answers, not against snapshots of itself.

- a two-frequency torus observed through a polynomial (exact frequencies 1 and sqrt 2, with
  combination lines), and the attracting torus of a forced van der Pol oscillator, whose
  second frequency is measured independently by the winding of its phase over 20 000 time
  units;
- the Lorenz system, largest exponent 0.9056 (Sprott 2003);
- a weakly damped oscillator (exact decay rate) and the van der Pol limit cycle approached
  slowly, whose Floquet exponent is (1 / T) * integral of the divergence mu (1 - x^2) over
  one period (Liouville: the product of the multipliers is exp of that integral);
- the van der Pol cycle, mu = 1, period 6.66328685932313 (test_dop853);
- a series decayed to rest.
"""

import math

import lorenz_reference as lr
import numpy as np
import pytest
from numba import njit

from hmspipe import motion as mo

VDP_PERIOD = 6.66328685932313  # mu = 1 (scipy DOP853 at rtol 1e-13, as in test_dop853)
SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def _vdp_field(mu, F, Om, t, x, v):
    return v, mu * (1.0 - x * x) * v - x + F * math.cos(Om * t)


@njit(cache=True)
def vdp_rk4(mu, F, Om, x, v, t, h, n_out, stride):
    """x'' - mu (1 - x^2) x' + x = F cos(Om t) by classical RK4 (step h), sampled every
    `stride` steps: columns t, x, v, the unwrapped phase atan2(-v, x) and the integral of
    the divergence mu (1 - x^2)."""
    out = np.empty((n_out, 5))
    ph = math.atan2(-v, x)
    div = 0.0
    for i in range(n_out):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = t, x, v, ph, div
        for _ in range(stride):
            k1x, k1v = _vdp_field(mu, F, Om, t, x, v)
            k2x, k2v = _vdp_field(mu, F, Om, t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = _vdp_field(mu, F, Om, t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = _vdp_field(mu, F, Om, t + h, x + h * k3x, v + h * k3v)
            d1 = mu * (1.0 - x * x)
            d4 = mu * (1.0 - (x + h * k3x) ** 2)
            d2 = mu * (1.0 - (x + 0.5 * h * k1x) ** 2)
            d3 = mu * (1.0 - (x + 0.5 * h * k2x) ** 2)
            div += h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            t += h
            d = math.atan2(-v, x) - ph
            d -= 2.0 * math.pi * math.floor((d + math.pi) / (2.0 * math.pi))
            ph += d
    return out


def vdp_series(mu, duration, *, F=0.0, Om=0.0, x0=2.0, v0=0.0, skip=0.0, h=0.005, stride=10):
    """Samples (every h * stride) of the (forced) van der Pol oscillator after `skip`."""
    if skip > 0:
        n = int(round(skip / (h * stride)))
        x0, v0 = vdp_rk4(mu, F, Om, x0, v0, 0.0, h, n + 1, stride)[-1, 1:3]
    n = int(round(duration / (h * stride)))
    return vdp_rk4(mu, F, Om, x0, v0, skip, h, n, stride)


# --- spectral lines -----------------------------------------------------------------------


def torus_signal(periods, a=0.3, dt=0.05):
    t = np.arange(0.0, periods, dt)
    u = np.cos(2 * np.pi * t + 0.3) + a * np.cos(2 * np.pi * SQRT2 * t + 1.1)
    return t, u + 0.3 * u**2 + 0.1 * u**3


def test_naff_finds_the_lines_of_a_torus_to_a_tiny_fraction_of_the_resolution():
    """300 periods (resolution 1/300): the bases 1 and sqrt 2 to 1e-9, and every strong line
    is an integer combination of them (the polynomial makes 2 f1, f2 - f1, 3 f2, ...)."""
    t, x = torus_signal(300)
    lines = mo.frequencies(t, x)
    assert lines.broadband < 1e-12
    bases = mo.independent_frequencies(lines)
    assert bases.n == 2
    assert np.abs(bases.frequencies - [1.0, SQRT2]).max() < 1e-9
    assert bases.explained.all() and bases.unexplained_power < 1e-12
    # the strongest combination lines, with their integer coordinates
    for k1, k2 in ((2, 0), (1, -1), (0, 2), (1, 1)):
        j = np.argmin(np.abs(lines.frequencies - abs(k1 + k2 * SQRT2)))
        assert abs(lines.frequencies[j] - abs(k1 + k2 * SQRT2)) < 1e-8
        assert np.allclose(np.abs(bases.coordinates[j]), [abs(k1), abs(k2)])
    assert abs(bases.modulation[0] - (SQRT2 - 1.0)) < 1e-9


def test_independent_frequencies_sees_harmonics_and_subharmonics_as_one():
    """A cycle whose second harmonic is its strongest line, plus a subharmonic (period
    doubling): one base, the fundamental f / 2."""
    t = np.arange(0.0, 200.0, 0.02)
    x = (
        0.5 * np.cos(2 * np.pi * 1.3 * t)
        + np.cos(2 * np.pi * 2.6 * t)
        + 0.2 * np.cos(np.pi * 1.3 * t)
    )
    bases = mo.independent_frequencies(mo.frequencies(t, x))
    assert bases.n == 1
    assert abs(bases.frequencies[0] - 0.65) < 1e-9


def test_torus_is_quasi_periodic_with_the_window_the_rule_asks_for():
    """Without a Lyapunov exponent: confident from 100 periods, not from 30."""
    m = mo.classify(*torus_signal(100))
    assert m.kind == "quasi_periodic" and m.confident, m.evidence
    assert m.n_frequencies == 2 and np.abs(m.frequencies - [1.0, SQRT2]).max() < 1e-6
    assert m.recurrence.multiplicity == 0 and abs(m.recurrence.divergence) < 0.05
    assert m.broadband < 1e-10
    short = mo.classify(*torus_signal(30))
    assert not short.confident


def birkhoff_frequency(S, mu, F, Om):
    """The mean rate of the phase atan2(-v, x) by a weighted Birkhoff average (Das, Saiki,
    Sander and Yorke, Nonlinearity 30 (2017) 4111): with the bump weight exp(-1 / (s (1 - s))) the
    average over a quasi-periodic orbit converges faster than any power of T, here to ~1e-12
    from 5000 time units. Independent of any Fourier analysis."""
    t, x, v = S[:, 0], S[:, 1], S[:, 2]
    acc = mu * (1.0 - x * x) * v - x + F * np.cos(Om * t)
    rate = (v * v - x * acc) / (x * x + v * v)
    s = (np.arange(t.size) + 0.5) / t.size
    w = np.exp(-1.0 / (s * (1.0 - s)))
    return float((w * rate).sum() / w.sum() / (2.0 * np.pi))


FVDP = (1.0, 1.0, 1.7)  # mu, F, Om: outside the locking tongues, f2 / f_forcing = 0.5582


def test_forced_van_der_pol_torus():
    """The attracting torus of x'' - mu (1 - x^2) x' + x = F cos(Om t): the forcing frequency
    Om / 2 pi (exact) and the self-oscillation's frequency (weighted Birkhoff average of the
    phase rate over 5000 time units); 300 periods of the latter for the spectrum. With the
    largest Lyapunov exponent (Benettin, through the generic flow-map interface) it is
    consistent with 0 and the torus stays confident."""
    mu, F, Om = FVDP
    ref = vdp_series(mu, 5000.0, F=F, Om=Om, skip=500.0, stride=20)
    f2 = birkhoff_frequency(ref, mu, F, Om)
    f_forcing = Om / (2 * np.pi)
    S = ref[: int(300 / f2 / 0.1)]
    m = mo.classify(S[:, 0], S[:, 1])
    assert m.kind == "quasi_periodic" and m.confident, m.evidence
    assert m.n_frequencies == 2
    err = np.abs(m.frequencies - [f2, f_forcing])
    assert err.max() < 1e-8, err  # the brief asks 1e-4; measured 2e-11

    h = 0.005

    def advance(y, dt):  # state (x, v, t): time rides along, unperturbed and unweighted
        o = vdp_rk4(mu, F, Om, y[0], y[1], y[2], h, 2, int(round(dt / h)))[-1]
        return np.array([o[1], o[2], o[0]])

    y0 = np.array([S[0, 1], S[0, 2], S[0, 0]])
    lyap = mo.largest_lyapunov(
        advance, y0, 1.0, 1000, weights=np.array([1.0, 1.0, 0.0]), v0=np.array([1.0, 0.3, 0.0])
    )
    assert abs(lyap.exponent) <= lyap.error < 0.01 * f2
    m = mo.classify(S[:, 0], S[:, 1], lyapunov=lyap)
    assert m.kind == "quasi_periodic" and m.confident, m.evidence


# --- Lyapunov exponents ----------------------------------------------------------------------

LORENZ_TOL = 0.02 * lr.LORENZ_EXPONENT


@pytest.mark.parametrize("method", ["benettin", "tangent"])
def test_lorenz_largest_exponent_within_2_percent_and_inside_its_error_bar(method):
    lyap = lr.lorenz_lyapunov(2000.0, method=method)
    true_error = abs(lyap.exponent - lr.LORENZ_EXPONENT)
    assert true_error < LORENZ_TOL, lyap
    assert lyap.error >= true_error, lyap
    assert lyap.error < LORENZ_TOL  # and the bar is informative


def test_lorenz_error_bar_covers_the_truth_over_many_runs():
    """The 95 % half-width is no decoration: over 40 independent runs of 200 time units it
    covers the published exponent in at least 85 % of them (measured ~95 %), and it is not
    inflated either (mean bar < 3 x the spread of the estimates)."""
    runs = [
        lr.lorenz_lyapunov(200.0, y0=(1.0 + 0.01 * i, 1.0, 20.0), seed=i, method="tangent")
        for i in range(40)
    ]
    est = np.array([r.exponent for r in runs])
    bar = np.array([r.error for r in runs])
    assert np.mean(np.abs(est - lr.LORENZ_EXPONENT) <= bar) >= 0.85
    assert bar.mean() < 3.0 * 1.96 * est.std()


def test_generic_flow_map_interfaces_agree_with_the_numba_path():
    """largest_lyapunov with a caller's advance(y, dt) (two trajectories), and the tangent
    variant with a caller's f and Jacobian in plain Python (tangent_rk4)."""
    lyap = mo.largest_lyapunov(lr.lorenz_advance(), np.array([1.0, 1.0, 20.0]), 0.1, 5000)
    assert abs(lyap.exponent - lr.LORENZ_EXPONENT) <= max(lyap.error, LORENZ_TOL)
    s, r, b = lr.LORENZ

    def f(y):
        return np.array([s * (y[1] - y[0]), y[0] * (r - y[2]) - y[1], y[0] * y[1] - b * y[2]])

    def jac(y):
        return np.array([[-s, s, 0.0], [r - y[2], -1.0, -y[0]], [y[1], y[0], -b]])

    adv = lr.tangent_rk4(f, jac, 0.01)
    lyap = mo.largest_lyapunov_tangent(adv, np.array([-7.0, -7.0, 26.0]), 0.2, 500)
    assert abs(lyap.exponent - lr.LORENZ_EXPONENT) <= lyap.error < 0.3


def test_lorenz_is_chaotic():
    """z(t) over 300 time units: broadband spectrum, neighbours of the z-maxima map diverge,
    and with the exponent the verdict is confident; without it, the same kind but not
    confident (the rule wants the exponent for chaos)."""
    p = np.array(lr.LORENZ)
    Y = lr.lorenz_trajectory(np.array([1.0, 1.0, 20.0]), 0.005, 7000, 10, p)[1000:]
    t = np.arange(Y.shape[0]) * 0.05
    lyap = lr.lorenz_lyapunov(300.0)
    m = mo.classify(t, Y[:, 2], lyapunov=lyap)
    assert m.kind == "chaotic" and m.confident, m.evidence
    assert m.broadband > 0.1
    assert m.recurrence.divergence > 0.3 > m.recurrence.prediction_error
    assert m.lyapunov == lyap.exponent and m.lyapunov_error == lyap.error
    bare = mo.classify(t, Y[:, 2])
    assert bare.kind == "chaotic" and not bare.confident


# --- transients, cycles, rest --------------------------------------------------------------


@pytest.mark.parametrize("rate", [0.01, 0.002])
def test_weakly_damped_oscillator_is_a_transient_with_its_decay_rate(rate):
    t = np.arange(0.0, 30 * 2 * np.pi, 0.05)
    x = np.exp(-rate * t) * np.cos(t + 0.4)
    m = mo.classify(t, x)
    assert m.kind == "transient" and m.confident, m.evidence
    assert abs(m.decay_rate / rate - 1.0) < 1e-6  # maxima of e^{-rt} cos t decay exactly at r
    assert abs(m.envelope.limit) < 1e-6


def test_slow_approach_to_the_van_der_pol_cycle_has_its_floquet_exponent():
    """mu = 0.05 from inside the cycle: the maxima converge at the nontrivial Floquet exponent,
    sigma = (1 / T) * integral over the cycle of the divergence mu (1 - x^2) (~ -mu), here
    averaged over 15 periods of the settled cycle."""
    mu = 0.05
    cyc = vdp_series(mu, 100.0, skip=2000.0, stride=1)
    tm, _, _ = mo.section_maxima(cyc[:, 0], cyc[:, 1])
    i, j = np.searchsorted(cyc[:, 0], tm[[0, -1]])
    sigma = (cyc[j, 4] - cyc[i, 4]) / (cyc[j, 0] - cyc[i, 0])
    assert -0.0505 < sigma < -0.0495
    S = vdp_series(mu, 400.0, x0=1.0)
    sel = (S[:, 0] >= 100.0) & (S[:, 0] < 250.0)  # past the nonlinear growth; ends 1e-5 away
    m = mo.classify(S[sel, 0], S[sel, 1])
    assert m.kind == "transient" and m.confident, m.evidence
    assert abs(m.decay_rate / -sigma - 1.0) < 0.02  # measured 6e-3
    assert 0 < m.envelope.time_to_settle < 100.0
    assert abs(m.envelope.limit - 2.0) < 0.01  # the cycle's amplitude, 2 + O(mu^2)
    # the same approach 50 time units after the predicted settling: the trend is over
    late = S[:, 0] >= 300.0
    assert mo.classify(S[late, 0], S[late, 1]).kind == "periodic"


def test_envelope_of_an_approach_through_a_flip_multiplier():
    k = np.arange(60)
    t = 2.0 * k
    x = 1.5 + 0.01 * (-1.0) ** k * np.exp(-0.03 * t)
    env = mo.envelope_trend(t, x)
    assert env.alternating and abs(env.rate / 0.03 - 1) < 1e-6 and abs(env.limit - 1.5) < 1e-9


def test_van_der_pol_cycle_is_periodic():
    S = vdp_series(1.0, 50 * VDP_PERIOD, skip=100.0)
    m = mo.classify(S[:, 0], S[:, 1])
    assert m.kind == "periodic" and m.confident, m.evidence
    assert m.n_frequencies == 1
    assert abs(m.frequencies[0] - 1.0 / VDP_PERIOD) < 1e-4  # measured ~3e-10
    assert m.recurrence.multiplicity == 1 and m.recurrence.repeat_error < 1e-6


@pytest.mark.parametrize("q", [2, 7])
def test_locked_and_period_doubled_cycles_are_periodic_with_the_long_period(q):
    """A subharmonic 1/2 (period doubling) and a 3:7 locking (q = 7 is beyond the spectral
    test's denominators, the section sees the 7 clusters)."""
    t = np.arange(0.0, 40.0 * q, 0.01)
    x = np.cos(2 * np.pi * t) + 0.3 * np.cos(2 * np.pi * (1 if q == 2 else 3) / q * t + 0.2)
    m = mo.classify(t, x)
    assert m.kind == "periodic" and m.confident, m.evidence
    assert m.recurrence.multiplicity == q
    assert abs(m.frequencies[0] - 1.0 / q) < 1e-6


def test_decayed_to_rest_is_static():
    t = np.arange(0.0, 500.0, 0.05)
    x = 0.3 + 1e-9 * np.exp(-0.01 * t) * np.cos(t)
    m = mo.classify(t, x)
    assert m.kind == "static" and m.confident
    assert set(m.as_dict()) >= {"motion", "motion_confident", "motion_f1", "motion_broadband"}
