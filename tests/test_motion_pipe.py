"""Motion that never settles, on the pipe: the watch of hmspipe.steady recognises tori, chaos
and slow transients and stops them early, and leaves every settled result as it was.

References independent of the watch: the linear growth rate of stability.py (a decaying
transient's rate), a separate long integration analysed by NAFF (a torus's frequencies), a
second Lyapunov estimate from other starting separations (chaos), and the same case run with
the watch switched off (settled figures).
"""

import math

import numpy as np
import pytest

from hmspipe import Field, LinearStability, Numerics, Pattern, Pipe, simulate
from hmspipe.params import SettleOptions

FIGURES = ("period", "theta_tip_max_deg", "theta_tip_min_deg", "eta_tip_max", "zeta_tip_min",
           "sigma_max", "sigma_min", "multiplicity", "t_end", "steps")  # fmt: skip


def test_the_watch_leaves_a_settled_result_unchanged():
    """U = 12 settles at tau = 2.1: watched from tau = 0.5 on (its samples come from the
    dense output) it gives the same figures, steps and end time as unwatched."""
    kw = dict(pipe=Pipe(), field=Field(), pattern=Pattern(), numerics=Numerics(), U=12.0)
    watched = simulate(**kw, settle=SettleOptions(classify_after=0.5))
    plain = simulate(**kw, settle=SettleOptions(classify_after=1e9))
    assert watched.status == plain.status == "periodic"
    for k in FIGURES:
        assert getattr(watched, k) == getattr(plain, k), k
    assert watched.motion == "periodic" and watched.motion_f1 == pytest.approx(1 / plain.period)


def test_a_slow_decay_is_a_transient_at_the_linear_rate():
    """Just below flutter (U = 6.2, Re(Omega) = -0.0119) the motion cannot decay to the
    settling threshold by t_max = 300: it is stopped early as a transient, and the decay
    rate of its maxima is the linear growth rate of the least damped mode."""
    pipe, field, pattern = Pipe(), Field(), Pattern()
    rate = -LinearStability(pipe, field, pattern, Numerics()).growth_rate(6.2)
    res = simulate(pipe, field, pattern, Numerics(t_max=300.0), U=6.2)
    assert res.status == "transient" and res.motion_confident
    assert res.t_end < 250.0
    assert res.motion_decay_rate == pytest.approx(rate, rel=0.02)
    assert res.period is None and res.theta_tip_max_deg > 0


def test_a_torus_of_the_pipe_is_recognised_early_with_its_frequencies():
    """Uniform, P = 40, N = 4, U = 14.875: a two-frequency torus. The watch stops it within
    tau = 200 (not t_max = 2000); its two base frequencies are lines of an independent NAFF
    of 400 further time units, to 1e-4."""
    from hmspipe import kernels, motion
    from hmspipe.galerkin import PipeModel

    pipe, field, pattern, num = Pipe(), Field(P=40.0), Pattern(), Numerics()
    res = simulate(pipe, field, pattern, num, U=14.875)
    assert res.status == "quasi_periodic" and res.motion_confident, res.reason
    assert res.t_end < 200.0 and res.period is None
    assert res.motion_n_frequencies == 2
    m = PipeModel(pipe, field, pattern, num)
    c = np.concatenate([m.tip.phi[:, 0], np.zeros(4)])
    t = np.arange(0.0, 400.0, 1.0 / 64)
    Y = np.zeros((t.size, 8))
    st = kernels.solve853(m.rhs_args(14.875), 0.0, res.state, t, 1e-10, 1e-12, 0.5, 10**7, Y,
                          np.zeros(5))  # fmt: skip
    assert st == 0
    lines = motion.frequencies(t, Y @ c).frequencies[:12]
    for f in (res.motion_f1, res.motion_f2):
        assert np.min(np.abs(lines - f)) < 1e-4, (f, lines)


@pytest.mark.slow
def test_chaos_of_the_pipe_has_a_positive_exponent_found_twice():
    """U = 15.75: chaotic, stopped early, with a largest Lyapunov exponent that a second
    estimate (another starting separation and direction) confirms within the error bars."""
    from hmspipe import kernels, motion
    from hmspipe.galerkin import PipeModel

    pipe, field, pattern, num = Pipe(), Field(P=40.0), Pattern(), Numerics()
    res = simulate(pipe, field, pattern, num, U=15.75)
    assert res.status == "chaotic" and res.motion_confident, res.reason
    assert res.t_end < 400.0
    lam, err = res.motion_lyapunov, res.motion_lyapunov_error
    assert lam > 2 * err > 0
    args = PipeModel(pipe, field, pattern, num).rhs_args(15.75)

    def advance(y, dt):
        Y = np.zeros((2, y.size))
        kernels.solve853(args, 0.0, y, np.array([0.0, dt]), 1e-11, 1e-13, 0.5, 10**6, Y,
                         np.zeros(5))  # fmt: skip
        return Y[1]

    other = motion.largest_lyapunov(advance, res.state, 0.1, 600, d0=3e-8, seed=7)
    assert abs(other.exponent - lam) < 1.5 * math.hypot(err, other.error)


@pytest.mark.slow
def test_past_the_paper_no_case_ends_bare():
    """The issue's sweep region (uniform, P = 40, N = 4): every case is periodic, static, or
    classified, none a bare not_settled."""
    for U in (14.875, 15.25, 15.5, 15.75):
        res = simulate(Pipe(), Field(P=40.0), Pattern(), Numerics(), U=U)
        assert res.status in ("periodic", "quasi_periodic", "chaotic", "transient"), (U, res)
        assert res.motion


def test_the_exponent_in_a_stiff_space_is_that_of_a_stable_cycle():
    """The watch's Lyapunov exponent on the Legendre basis (a stiff space: Radau IIA, where
    DOP853's step is bound by stability and the exponent took 294 s of a 308 s chaotic run at
    N = 10) along the settled cycle of P = 40, U = 14 at N = 6: the largest exponent of an
    asymptotically stable cycle is 0 (its flow direction), within the estimate's own error.
    Past the case's wall-time limit it is not computed (None: the run ends there)."""
    from hmspipe.galerkin import PipeModel
    from hmspipe.steady import Watch

    num = Numerics(modes=6, basis="legendre")  # the first stiff space (basis.stiff_space)
    res = simulate(Pipe(), Field(P=40.0), Pattern(), num, U=14.0)
    assert res.status == "periodic"
    model = PipeModel(Pipe(), Field(P=40.0), Pattern(), num)
    watch = Watch(model.rhs_args(14.0), num.with_tolerances(), SettleOptions())
    ly = watch._lyapunov(res.state, res.period)
    assert abs(ly.exponent) <= ly.error and ly.error < 1e-3
    watch.deadline = 0.0
    assert watch._lyapunov(res.state, res.period) is None
