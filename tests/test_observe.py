"""The statistics of hmspipe.observe on samples whose figures are known in closed form, and
the relations every figure of a real cycle must satisfy."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hmspipe import Field, Numerics, Pattern, Pipe, observe, steady


def stats(kind, theta):
    tip = {"theta_tip": theta, "eta_tip": theta, "zeta_tip": theta}
    sig = np.outer(np.atleast_1d(theta), np.linspace(0.0, 1.0, 5))
    out, _ = observe.STATISTICS[kind](tip, sig, SimpleNamespace(s=np.linspace(0, 1, 5)), ())
    return out


def test_rms_of_a_band_limited_cycle_is_parseval_s():
    """a + b cos t + c sin 3t over one period: rms^2 = a^2 + b^2 / 2 + c^2 / 2 from 16
    equally spaced samples (the closing one excluded)."""
    t = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    a, b, c = 0.3, 1.2, -0.4
    out = stats(observe.CYCLE, a + b * np.cos(t) + c * np.sin(3 * t))
    assert out["theta_tip", "rms"] == pytest.approx(np.sqrt(a * a + (b * b + c * c) / 2), rel=1e-14)
    assert out["theta_tip", "mean"] == pytest.approx(a, rel=1e-14)


def test_rms_of_an_equilibrium_is_its_size_and_of_a_motion_its_sample_rms():
    assert stats(observe.EQUILIBRIUM, np.array([-0.7]))["theta_tip", "rms"] == 0.7
    v = np.array([1.0, -2.0, 2.0, 0.0])
    assert stats(observe.MOTION, v)["theta_tip", "rms"] == pytest.approx(1.5, rel=1e-15)


def test_the_tip_figures_of_a_pipe_cycle_are_ordered():
    """|mean| <= rms <= max(|max|, |min|) for any signal; the paper's cycle at U = 12."""
    res = steady.simulate(Pipe(), Field(), Pattern(), Numerics(), U=12.0)
    assert res.status == "periodic"
    lo, hi = res.theta_tip_min_deg, res.theta_tip_max_deg
    assert abs(res.theta_tip_mean_deg) <= res.theta_tip_rms_deg <= max(abs(lo), abs(hi))
    assert res.theta_tip_rms_deg > 0.5 * max(abs(lo), abs(hi)) / np.sqrt(2)
