"""--target keeps its word: the true error is below the target and the estimate is not below
the true error, against references independent of the estimate (issue 11; the full matrix of
17 cases is scripts/converged_accuracy.py, docs/converged_accuracy.md)."""

import numpy as np
import pytest
import wform_reference

from hmspipe import Field, LinearStability, Numerics, Pattern, Pipe, simulate
from hmspipe.steady import figure_change

TARGET = 1e-3
REF_MODES = 20  # the reference: Legendre N = 20 is within 1e-5 of N = 24 on these cases


@pytest.mark.slow
@pytest.mark.parametrize(("P", "n", "U"), [(0.0, None, 16.0), (40.0, 5.0, 14.0)])
def test_a_converged_steady_state_meets_its_target_and_its_estimate_covers_it(P, n, U):
    """Reference: the Legendre basis at N = REF_MODES on the implicit path (converged: it
    moves by about 1e-5 from N = 20 to 24 in these cases, see docs/converged_accuracy.md)."""
    pipe, field, pattern = Pipe(), Field(P=P), Pattern(n)
    res = simulate(pipe, field, pattern, Numerics(), U=U, target=TARGET)
    ref = simulate(pipe, field, pattern, Numerics(modes=REF_MODES, basis="legendre",
                                                  integrator="radau"), U=U)  # fmt: skip
    true = figure_change(res, ref)
    assert res.status == ref.status == "periodic"
    assert true < TARGET
    assert res.error_estimate >= true


@pytest.mark.parametrize(("P", "n"), [(0.0, None), (40.0, None), (40.0, 5.0)])
def test_a_converged_ucr_meets_its_target_against_the_wform(P, n):
    r = LinearStability(Pipe(), Field(P=P), Pattern(n), Numerics()).converged(TARGET)
    ref = wform_reference.critical_flow_velocity(0.142, P=P, n=n)[0]
    true = abs(r.U_cr - ref) / ref
    assert true < TARGET
    assert r.truncation / r.U_cr >= true


def test_one_step_is_not_the_estimate_where_the_series_converges_slowly():
    """The uniform pipe under the field converges algebraically in the paper's basis: the
    change N -> N + 2 alone undersells the error; the estimate from three N does not."""
    pipe, field, pattern = Pipe(), Field(P=40.0), Pattern()
    ls = LinearStability(pipe, field, pattern, Numerics(modes=8))
    u = [LinearStability(pipe, field, pattern, Numerics(modes=m)).critical_flow_velocity().U_cr
         for m in (8, 10, 12)]  # fmt: skip
    ref = wform_reference.critical_flow_velocity(0.142, P=40.0)[0]
    true = abs(u[2] - ref)
    assert abs(u[2] - u[1]) < true  # one step undersells
    from hmspipe.convergence import tail_estimate

    assert tail_estimate(abs(u[1] - u[0]), abs(u[2] - u[1]), 10, 12) >= true
    assert ls.model.modes == 8


def test_a_targets_time_tolerances_cost_less_and_change_nothing_it_can_see():
    """With a target and no tolerances given, rtol = atol = target / 1000: the figures move
    from those at the default tolerances (rtol 1e-8, atol 1e-10) by far less than the target
    (the time-integration error is not what a target buys), for fewer kernel evaluations.
    The converged uniform pipe under the field, where the default atol costs the most."""
    pipe, field, pattern = Pipe(), Field(P=40.0), Pattern()
    loose = simulate(pipe, field, pattern, Numerics(), U=14.0, target=TARGET)
    tight = simulate(pipe, field, pattern, Numerics(rtol=1e-8, atol=1e-10), U=14.0,
                     target=TARGET)  # fmt: skip
    assert loose.modes_used == tight.modes_used and loose.basis_used == "legendre"
    assert figure_change(loose, tight) < 1e-2 * TARGET
    assert loose.evaluations < 0.6 * tight.evaluations


def test_the_resolved_scene_records_the_tolerances_that_ran():
    from hmspipe.config import parse_scene

    def tolerances(numerics: str) -> tuple:
        sc = parse_scene(f"numerics: {{{numerics}}}\nsweep: {{U: [12]}}\n")
        return sc.config["numerics"]["rtol"], sc.config["numerics"]["atol"]

    assert tolerances("modes: 4") == (1e-8, 1e-10)
    assert tolerances("target: 1.0e-3") == (1e-6, 1e-6)
    assert tolerances("target: 1.0e-3, rtol: 1.0e-9") == (1e-9, 1e-9)
    assert tolerances("target: 1.0e-3, rtol: 1.0e-8, atol: 1.0e-10") == (1e-8, 1e-10)


def test_a_target_that_cannot_be_met_says_so(monkeypatch):
    """With N capped at 8 the uniform pipe at P = 40, U = 14 cannot meet 1e-3 (its Legendre
    N = 8 figures are 2e-2 off the converged ones, docs/work_precision.md, case D): the
    result says the target was not met instead of passing as converged, and its estimate
    is above the target; the same case without the cap meets it and says nothing."""
    from hmspipe import schema

    case = (Pipe(), Field(P=40.0), Pattern(), Numerics())
    ok = simulate(*case, U=14.0, target=TARGET)
    assert ok.error_estimate <= TARGET and "not met" not in ok.reason
    monkeypatch.setattr(schema, "MAX_MODES", 8)
    res = simulate(*case, U=14.0, target=TARGET)
    assert res.status == "periodic" and res.modes_used == 8
    assert res.error_estimate > TARGET
    assert "target 0.001 not met" in res.reason


def test_the_defaults_resolve_to_the_target_unless_n_is_fixed():
    from hmspipe import schema
    from hmspipe.config import ConfigError, parse_scene

    def numerics(text: str) -> dict:
        return parse_scene(text + "sweep: {U: [12]}\n").config["numerics"]

    assert numerics("")["target"] == schema.DEFAULT_TARGET
    assert numerics("numerics: {modes: 6}\n")["target"] is None
    assert numerics("numerics: {target: 1.0e-4}\n")["target"] == 1e-4
    assert parse_scene("sweep: {U: [12], modes: [2, 4]}\n").config["numerics"]["target"] is None
    paper = numerics("numerics: paper\n")
    assert (paper["modes"], paper["basis"], paper["target"]) == (4, "cantilever", None)
    for bad, key in (("numerics: {preset: paper, target: 1.0e-3}\n", "numerics.target"),
                     ("numerics: {preset: paper, basis: legendre}\n", "numerics.basis"),
                     ("numerics: papr\n", "numerics.preset")):  # fmt: skip
        with pytest.raises(ConfigError, match=key):
            numerics(bad)


@pytest.mark.slow
def test_a_ladder_started_from_its_neighbour_gives_the_converged_answer_of_a_cold_one():
    """A line along U with a target (runner.run_task): the second case starts its ladder from
    the first's N and cycle (runner.neighbour_start) and still meets the target against the
    cold ladder of the same case, and the Legendre reference at N = REF_MODES (independent of
    both ladders and of the estimate; started from the cold cycle, so that it settles in a
    few cycles) is within its estimate."""
    from hmspipe.config import case_objects, parse_scene
    from hmspipe.runner.results import neighbour_start, steady_result

    sc = parse_scene("field: {P: 40}\npattern: {n: 5}\nsweep: {U: [13.5, 14]}\n"
                     "continuation: {direction: up}\n")  # fmt: skip
    first = steady_result(sc.config, {"U": 13.5})
    state, modes = neighbour_start(first, sc.config)
    assert modes == first.modes - 4 and state.size == 2 * modes
    warm = steady_result(sc.config, {"U": 14.0}, initial=state, first_modes=modes)
    cold = steady_result(sc.config, {"U": 14.0})
    assert warm.status == cold.status == "periodic"
    assert figure_change(warm, cold) < 2 * TARGET
    pipe, field, pattern, _, _ = case_objects(sc.config, {"U": 14.0})
    n = cold.modes
    start = np.zeros(2 * REF_MODES)
    start[:n], start[REF_MODES : REF_MODES + n] = cold.state[:n], cold.state[n:]
    ref = simulate(pipe, field, pattern, Numerics(modes=REF_MODES, basis="legendre",
                                                  integrator="radau", rtol=1e-8, atol=1e-8),
                   U=14.0, initial=start)  # fmt: skip
    assert ref.status == "periodic"
    assert figure_change(warm, ref) <= warm.error_estimate < TARGET


def test_a_hopf_point_converged_to_round_off_has_a_finite_estimate_that_covers_the_wform():
    """A ladder started past the point where the Hopf point's U stops changing (Legendre
    N = 14, 16, 18 at P = 40: changes of about 1e-10, the solvers' noise, which need not
    shrink) is converged, not unconfirmed: its estimate is finite and not below its true
    error against the w-form's U_cr (independent: Chebyshev collocation of the linear
    equation); and above the noise floor changes that do not shrink are still inf."""
    from hmspipe import orbits
    from hmspipe.convergence import tail_estimate
    from hmspipe.orbits.truncation import U_NOISE, estimate

    modes = [14, 16, 18]
    us = [orbits.hopf(orbits.pipe_system(Pipe(), Field(P=40.0), Pattern(),
                                         Numerics(modes=n, basis="legendre"))).U
          for n in modes]  # fmt: skip
    e = estimate(us, modes, fixed=False)
    ref = wform_reference.critical_flow_velocity(0.142, P=40.0)[0]
    assert np.isfinite(e.error) and e.error <= U_NOISE * max(us)
    assert e.error >= abs(us[-1] - ref)
    assert tail_estimate(2e-3, 3e-3, 10, 12, floor=U_NOISE * ref) == np.inf
    # noise that happens to shrink a little (p < 1: the algebraic model's tail is inf) is
    # noise all the same
    assert tail_estimate(4e-11, 3.9e-11, 16, 18, floor=U_NOISE * ref) == U_NOISE * ref


def test_a_hopf_point_whose_last_change_is_below_the_noise_has_the_noise_as_its_estimate():
    """The graded pipe (n = 5) at P = 40 on Legendre N = 12, 14, 16: the first change of its
    Hopf point's U is above the solvers' noise, the second far below it, and the geometric
    tail of the two fell under the true error against the w-form (7e-10 against 1.1e-9,
    found by scripts/branch_truncation.py). The tail is never below the noise of the values."""
    from hmspipe import orbits
    from hmspipe.orbits.truncation import U_NOISE, estimate

    modes = [12, 14, 16]
    us = [orbits.hopf(orbits.pipe_system(Pipe(), Field(P=40.0), Pattern(5.0),
                                         Numerics(modes=n, basis="legendre"))).U
          for n in modes]  # fmt: skip
    changes = np.abs(np.diff(us))
    assert changes[0] > U_NOISE * us[-1] > changes[1]  # the case the floor is for
    ref = wform_reference.critical_flow_velocity(0.142, P=40.0, n=5.0)[0]
    e = estimate(us, modes, fixed=False)
    assert e.error >= abs(us[-1] - ref)
    assert e.error >= U_NOISE * max(us)


def test_a_sudden_drop_of_the_change_is_not_extrapolated():
    """The graded pipe (n = 5) at P = 40, U = 15.9332 on Legendre N = 12, 14, 16: the change
    of the figures falls 37 times from one step to the next, and the one after is as large
    again. The tail extrapolated from that drop (the last change itself, 2.8e-5) fell below
    the true error of N = 16 against N = 24 (3.8e-5, found by scripts/branch_truncation.py);
    a drop that sudden is not a rate, and the tail is SAFETY times the last change."""
    from hmspipe.convergence import RHO_UNTRUSTED, SAFETY, tail_estimate
    from hmspipe.steady import figure_change

    def at(n):
        num = Numerics(modes=n, basis="legendre", integrator="radau", rtol=1e-9, atol=1e-9)
        return simulate(Pipe(), Field(P=40.0), Pattern(5.0), num, U=15.9332)

    runs = {n: at(n) for n in (12, 14, 16, 24)}
    d1, d2 = figure_change(runs[12], runs[14]), figure_change(runs[14], runs[16])
    assert d2 < RHO_UNTRUSTED * d1  # the case
    true = figure_change(runs[16], runs[24])
    assert true > d2  # the next changes add up to more than the last one
    tail = tail_estimate(d1, d2, 14, 16)
    assert tail == pytest.approx(SAFETY * d2) and tail >= true


def test_a_ucr_ladder_started_where_u_cr_is_converged_stops_after_its_two_changes():
    """A neighbour's start can put the U_cr ladder past the N where U_cr stops changing
    (P = 40 from N = 16: changes of about 1e-10, which need not shrink). It ends after the
    two changes its estimate needs, at N + 4, instead of climbing to the largest N, with an
    estimate not below its true error against the w-form."""
    r = LinearStability(Pipe(), Field(P=40.0), Pattern(), Numerics()).converged(
        TARGET, first_modes=16
    )
    ref = wform_reference.critical_flow_velocity(0.142, P=40.0)[0]
    assert r.truncation_modes == 20
    assert abs(r.U_cr - ref) <= r.truncation <= TARGET * ref
