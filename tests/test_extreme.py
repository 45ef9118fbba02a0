"""A small version of scripts/extreme_cases.py: stiff and extreme inputs give a checked
result or a clear status and reason, never NaN, never a hang (issue 6)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability
from hmspipe.steady import SettleOptions, simulate

FIGURES = ("period", "theta_tip_max_deg", "eta_tip_max", "zeta_tip_min", "sigma_max")
LIMIT = SettleOptions(wall_limit=60.0)


def finite_or_none(res):
    for k, v in res.summary().items():
        assert not (isinstance(v, float) and math.isnan(v)), k


def test_stiff_damping_switches_to_the_implicit_path_and_agrees_with_the_explicit_one():
    pipe = replace(Pipe(), alpha=0.1)
    auto = simulate(pipe, Field(), Pattern(), Numerics(modes=8), U=12.0, settle=LIMIT)
    assert auto.stiff_switch and auto.integrator == "dop853+radau"
    explicit = simulate(pipe, Field(), Pattern(), Numerics(modes=8, integrator="dopri5"),
                        U=12.0, settle=LIMIT)  # fmt: skip
    assert not explicit.stiff_switch and explicit.steps > auto.steps
    assert auto.status == explicit.status == "periodic"
    for k in FIGURES:
        assert getattr(auto, k) == pytest.approx(getattr(explicit, k), rel=1e-6), k


def test_strong_field_is_stable_as_the_linear_problem_says():
    field = Field(P=1000.0)
    lin = LinearStability(Pipe(), field, Pattern(), Numerics(modes=8, basis="legendre"))
    assert lin.critical_flow_velocity(U_max=60.0).U_cr > 12.0
    res = simulate(Pipe(), field, Pattern(), Numerics(), U=12.0, settle=LIMIT)
    assert res.status == "stable"
    finite_or_none(res)


def test_antiparallel_field_buckles_to_a_checked_equilibrium():
    """P = -60: divergence already at U = 0 (linear), and the motion settles on a deflected
    equilibrium at which the acceleration vanishes."""
    from hmspipe import kernels
    from hmspipe.galerkin import PipeModel

    field = Field(P=-60.0)
    lin = LinearStability(Pipe(), field, Pattern(), Numerics()).critical_flow_velocity()
    assert lin.kind == "divergence" and lin.U_cr == 0.0
    res = simulate(Pipe(), field, Pattern(), Numerics(), U=3.0, settle=LIMIT)
    assert res.status == "static" and abs(res.theta_tip_max_deg) > 30
    m = PipeModel(Pipe(), field, Pattern(), Numerics())
    acc = kernels.rhs_value(0.0, res.state, m.rhs_args(3.0))
    assert np.max(np.abs(acc)) < 1e-7


@pytest.mark.parametrize(
    ("pipe", "field", "pattern", "U"),
    [
        (replace(Pipe(), alpha=0.0), Field(), Pattern(), 12.0),
        (replace(Pipe(), gamma=0.0), Field(), Pattern(), 8.0),
        (Pipe(), Field(P=40.0), Pattern(0.2), 14.0),
        (Pipe(), Field(P=40.0), Pattern(50.0), 14.0),
    ],
)
def test_extreme_parameters_agree_between_explicit_and_implicit_paths(pipe, field, pattern, U):
    a = simulate(pipe, field, pattern, Numerics(), U=U, settle=LIMIT)
    b = simulate(pipe, field, pattern, Numerics(integrator="radau"), U=U, settle=LIMIT)
    assert a.status == b.status == "periodic", (a.reason, b.reason)
    for k in FIGURES:
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-5), k


def test_far_past_flutter_never_nan_and_ends_in_time():
    """U = 25: the tip swings past 90 degrees; within a short t_max the case ends with a
    status (periodic or not_settled) and finite figures."""
    res = simulate(Pipe(), Field(), Pattern(), Numerics(t_max=40.0), U=25.0, settle=LIMIT)
    assert res.status in ("periodic", "not_settled")
    assert res.theta_tip_max_deg > 90.0
    finite_or_none(res)


def test_an_absurd_flow_is_refused_and_an_extreme_one_fails_within_its_limit():
    """U = 22449 (what YAML 1.1 makes of '6:14:9') is refused as a parameter; U = 1000, the
    largest allowed, outruns any integration (its time scale is 10^4 times the pipe's) and
    is recorded failed, with the wall-time limit as its reason, not left running."""
    from hmspipe.errors import ParameterError

    with pytest.raises(ParameterError, match="0 <= U <= 1000"):
        simulate(Pipe(), Field(), Pattern(), Numerics(), U=22449.0, settle=LIMIT)
    res = simulate(Pipe(), Field(), Pattern(), Numerics(), U=1000.0,
                   settle=replace(LIMIT, wall_limit=1.0))  # fmt: skip
    assert res.status == "failed" and "wall-time limit" in res.reason
    finite_or_none(res)


def test_a_ladder_shares_its_cases_wall_time_limit(monkeypatch):
    """settle.wall_limit is what a case may take: a target's finer runs get what the runs
    before them left, and none starts once it is spent (a chaotic motion's ladder would
    otherwise climb to MAX_MODES at the limit per run: U = 60 took more than 6 min).
    The clock is made to jump past the limit as the first run ends, so no finer run may
    start, and the result says why its target is not met."""
    import time as _time

    from hmspipe import steady

    offset = {"s": 0.0}
    real = _time.perf_counter
    monkeypatch.setattr(steady.time, "perf_counter", lambda: real() + offset["s"])
    runs = []

    def seen(res):
        runs.append(res.modes)
        offset["s"] += 2.0 * LIMIT.wall_limit

    res = simulate(Pipe(), Field(), Pattern(), Numerics(), U=12.0, target=1e-3, settle=LIMIT,
                   progress=seen)  # fmt: skip
    assert runs == [4]
    assert res.status == "periodic" and res.modes == 4
    assert "wall-time limit 60 s was spent by N = 4" in res.reason
    assert "target 0.001 not met" in res.reason


@pytest.mark.parametrize(("P", "modes"), [(-40.0, 6), (-40.0, 4), (40.0, 6), (0.0, 5)])
def test_without_flow_a_damped_pipe_comes_to_rest(P, modes):
    """U = 0 and alpha > 0: the energy of docs/MODEL.md (Sec. 6.3) only decreases, so no
    motion is sustained; a small oscillation about a buckled state (178 deg at P = -40) must
    not pass for a cycle because it is small next to its offset."""
    res = simulate(Pipe(), Field(P=P), Pattern(), Numerics(modes=modes), U=0.0, settle=LIMIT)
    assert res.status in ("stable", "static"), (res.status, res.reason, res.closure_error)
    assert res.period is None


def test_without_flow_and_damping_a_motion_neither_decays_nor_settles():
    """U = 0, alpha = 0: E of docs/MODEL.md (Sec. 6.3) is conserved (test_dynamics checks the
    integration keeps it), so a start off the hanging state has no steady state: not
    'stable' (the decay test once read the beating of the modes and Radau's damping of the
    stiff ones as a decay, after 100 s of steps), and no figures; a start at rest is static."""
    pipe = Pipe(alpha=0.0)
    for numerics, target in ((Numerics(), 1e-3), (Numerics(), None)):
        res = simulate(pipe, Field(P=40.0), Pattern(), numerics, U=0.0, target=target)
        assert res.status == "not_settled" and "no dissipation" in res.reason, res.reason
        assert res.theta_tip_max_deg is None and res.error_estimate is None
    rest = simulate(pipe, Field(), Pattern(), Numerics(), U=0.0, initial=np.zeros(8))
    assert rest.status in ("stable", "static") and rest.theta_tip_max_deg == 0.0
    damped = simulate(replace(pipe, alpha=0.05), Field(), Pattern(), Numerics(), U=0.0)
    assert damped.status in ("stable", "static")


def test_a_targets_finer_rung_started_on_a_cycle_integrates_a_bounded_time(monkeypatch):
    """A target's rung started on the coarser cycle runs RUNG_PERIODS of its periods at
    most (P = 0, U = 25: the rung N = 10 had integrated all of t_max = 2000, 264 s, to end
    between cycles of 1 and 30 maxima). Where the rung settles within them the cap changes
    nothing (P = 40, U = 14: the same figures bit for bit); where it does not, the rung
    ends at the cap, not settled."""
    from hmspipe import steady

    pipe, field = Pipe(), Field(P=40.0)
    num = steady.numerics_for_target(Numerics(), 1e-3)
    opts = steady.settle_above_noise(SettleOptions(), num.rtol)
    coarse = steady._run_once(pipe, field, Pattern(), num, 14.0, None, (), opts)
    assert coarse.status == "periodic"
    runs = [steady._finer(coarse, pipe, field, Pattern(), num, 14.0, (), opts, capped=c)[1]
            for c in (False, True)]  # fmt: skip
    assert runs[0].status == runs[1].status == "periodic"
    assert all(getattr(runs[0], k) == getattr(runs[1], k) for k in FIGURES)
    monkeypatch.setattr(steady, "RUNG_PERIODS", 1.5)
    short = steady._finer(coarse, pipe, field, Pattern(), num, 14.0, (), opts, capped=True)[1]
    assert short.status == "not_settled" and short.t_end <= 1.5 * coarse.period * (1 + 1e-9)
