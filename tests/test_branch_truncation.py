"""Every bifurcation with its truncation error (orbits.truncation, orbits.continue_converged):
the estimate against the true error where the truth is known independently (a sequence of
known limit, the w-form U_cr), and the N = 4 torus of the uniform pipe at P = 40 reported as
vanishing at the finer N."""

from __future__ import annotations

import math

import numpy as np
import pytest
import wform_reference

from hmspipe.orbits import Branches
from hmspipe.orbits.truncation import LOCATED, VANISHING, annotate, estimate

SCALES = {"period": (), "theta_tip_max_deg": ("theta_tip_min_deg",),
          "theta_tip_min_deg": ("theta_tip_max_deg",)}  # fmt: skip


def _run(modes: int, hopf_U: float, bifs: list, amp) -> Branches:
    """A diagram of a cycle branch off a Hopf point at hopf_U whose figures at U are given
    by amp(U) (the tip rotation) and a period of 1/U."""
    pts = [{"U": hopf_U, "kind": "hopf", "branch": 1, "stable": True, "period": 1 / hopf_U}]
    for k in range(1, 61):
        u = hopf_U + 0.1 * k
        a = amp(u)
        pts.append({"U": u, "kind": "cycle", "branch": 1, "stable": True, "period": 1 / u,
                    "theta_tip_max_deg": a, "theta_tip_min_deg": -a})  # fmt: skip
    return Branches(
        hopf={"U": hopf_U, "criticality": "supercritical"},
        bifurcations=[{"kind": k, "U": u, "branch": 1} for k, u in bifs],
        points=pts,
        branches=[{"id": 0, "kind": "equilibrium"}, {"id": 1, "kind": "cycle"}],
        modes=modes,
    )


def test_the_estimate_of_a_geometric_series_is_not_below_its_true_error():
    """q_N = q_inf + c rho^N (spectral convergence, the Legendre basis): the error of the
    reported value is known exactly; the estimate covers it, at a fixed N and with a target."""
    q_inf, c, rho = 10.2559, 0.8, 0.55
    modes = [8, 10, 12]
    values = [q_inf + c * rho**n for n in modes]
    fixed = estimate(values, modes, fixed=True)
    assert fixed.error >= abs(values[0] - q_inf)
    target = estimate(values, modes, fixed=False)
    assert abs(values[-1] - q_inf) <= target.error < 20 * abs(values[-1] - q_inf)
    # algebraic convergence (the cantilever basis under a tip field): q_N = q_inf + c N^-2
    values = [q_inf + c * n**-2.0 for n in (4, 6, 8)]
    assert estimate(values, [4, 6, 8], fixed=True).error >= abs(values[0] - q_inf)
    assert estimate(values, [4, 6, 8], fixed=False).error >= abs(values[-1] - q_inf)
    assert math.isinf(estimate([1.0, None, 1.0], [4, 6, 8], fixed=True).error)


def test_a_bifurcation_only_the_coarse_run_has_is_vanishing_with_the_motion_there():
    modes = [4, 6, 8]
    hopfs = [10.3092, 10.2746, 10.2648]
    runs = [
        _run(n, h, [("torus", 14.87)] if n == 4 else [("fold", 13.0 + 0.1 * (n == 6))],
             lambda u, h=h: 30.0 * math.sqrt(u - h))
        for n, h in zip(modes, hopfs, strict=True)
    ]  # fmt: skip
    summary = annotate(runs, modes, fixed=True, scales=SCALES)
    (torus,) = runs[0].bifurcations
    assert torus["status"] == VANISHING and math.isinf(torus["U_error"])
    assert torus["instead"] == f"a stable cycle (period {1 / 14.87:.4g})"  # the finest's there
    assert torus["U_by_modes"] == [14.87, None, None]
    assert runs[0].hopf["U_error"] >= abs(hopfs[0] - hopfs[-1])
    assert summary["estimate"] >= max(runs[0].hopf["U_error"] / hopfs[0], 0.0)
    # with a target the finest run is reported, the coarse torus listed as vanished
    summary = annotate(runs, modes, fixed=False, scales=SCALES)
    (fold,) = runs[-1].bifurcations
    assert fold["status"] == LOCATED and math.isinf(fold["U_error"])  # N = 4 lacks it
    assert [v["kind"] for v in summary["vanished"]] == ["torus"]
    assert summary["vanished"][0]["modes"] == 4


def test_cycle_figures_carry_an_estimate_that_covers_their_true_error():
    """Figures converging geometrically in N at every U: the estimate of the reported run's
    cycles (shot nowhere: the cubic through the other runs' points) covers the known error."""
    modes = [10, 12, 14]

    def amp(n):
        return lambda u: 40.0 * math.sqrt(u - 10.0) * (1.0 + 0.3 * 0.5**n)

    runs = [_run(n, 10.0, [], amp(n)) for n in modes]
    annotate(runs, modes, fixed=False, scales=SCALES)
    checked = [p for p in runs[-1].points if "truncation_error" in p]
    assert len(checked) >= 10
    for p in checked:
        true = 0.3 * 0.5**14 / (1.0 + 0.3 * 0.5**14)
        assert p["truncation_error"] >= true


@pytest.mark.slow
def test_the_n4_torus_at_p40_vanishes_and_the_hopf_estimate_covers_the_w_form():
    """The uniform pipe at P = 40 at the paper's N = 4: its torus bifurcation (U = 14.869) is
    not on the branches at N = 6 and 8, where the cycle there is stable, and the Hopf point's
    estimate is not below its distance from the w-form U_cr (independent collocation)."""
    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.orbits import continue_converged

    br = continue_converged(Pipe(), Field(P=40.0), Pattern(), Numerics(modes=4),
                            U_range=(14.5, 15.0))  # fmt: skip
    assert br.modes == 4 and br.truncation["modes"] == [4, 6, 8]
    (torus,) = [b for b in br.bifurcations if b["kind"] == "torus"]
    assert 14.8 < torus["U"] < 14.95
    assert torus["status"] == VANISHING and torus["instead"].startswith("a stable cycle")
    ref = wform_reference.critical_flow_velocity(0.142, P=40.0)[0]
    assert br.hopf["U_error"] >= abs(br.hopf["U"] - ref) > 1e-2
    assert not br.truncation["estimate"] <= 1e-2  # N = 4 is not converged here


def test_a_ladder_whose_finer_run_fails_ends_there_with_its_target_not_met_and_why(
    monkeypatch,
):
    """A finer run of a target's ladder that raises (at P = 40 the N = 22 Hopf secant once
    did) ends the ladder: the finest run that worked is reported, its summary says the target
    was not met and why, and nothing raises. The runs, their checks and their estimate are
    stand-ins (what is checked is the ladder's control, not a number): an estimate that never
    meets the target, and whole runs that fail past the first two."""
    from types import SimpleNamespace

    import hmspipe.orbits.checks as checks
    import hmspipe.orbits.ladder as ladder
    import hmspipe.orbits.truncation as truncation
    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.orbits import OrbitError

    made: list = []
    checked: list = []

    def run_at(pipe, field, pattern, num, *args):
        if len(made) == 2:
            raise OrbitError("the Hopf point's secant iteration did not converge")
        made.append(num.modes)
        return SimpleNamespace(modes=num.modes, wall_s=0.0, truncation=None)

    def stand_in(pipe, field, pattern, num, rep, *args):
        checked.append((num.modes, rep.modes))
        return SimpleNamespace(modes=num.modes, wall_s=0.0)

    def annotate(runs, modes, fixed, scales, cycle_at=None):
        return {"modes": list(modes), "fixed": fixed, "vanished": [], "estimate": 1.0}

    monkeypatch.setattr(ladder, "run_at", run_at)
    monkeypatch.setattr(checks, "checks", stand_in)
    monkeypatch.setattr(truncation, "annotate", annotate)
    monkeypatch.setattr(truncation, "check_points", lambda rep: [])
    br = ladder.continue_converged(Pipe(), Field(), Pattern(), Numerics(), (6.3, 6.5),
                                     target=1e-3)  # fmt: skip
    assert br.modes == made[-1] and len(made) == 2 and made[1] == made[0] + 2
    # each whole run checked at N - 4 and N - 2, nothing else made
    assert checked == [(m + k, m) for m in made for k in (-4, -2)]
    assert br.truncation["met"] is False
    assert f"N = {made[-1] + 2} failed" in br.truncation["stopped"]


def test_a_check_at_another_n_is_the_cycle_the_whole_run_there_has():
    """orbits.checks against the whole continuation at the same N: the Hopf point, and each
    checked cycle (Newton from the reported orbit resized, on a carried Broyden Jacobian)
    against the cycle shot at the same U from the whole run's own points with a full Newton.
    They agree to the solvers' precision, far below the change with N they measure."""
    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.orbits.checks import _on_whole, checks
    from hmspipe.orbits.ladder import run_at
    from hmspipe.orbits.pipe import pipe_system
    from hmspipe.orbits.truncation import check_points

    field, rng = Field(P=40.0), (10.3, 11.5)
    coarse, finer = (Numerics(modes=n, basis="legendre") for n in (8, 10))
    rep = run_at(Pipe(), field, Pattern(), coarse, rng)
    pts = check_points(rep)
    got = checks(Pipe(), field, Pattern(), finer, rep, rng, pts)
    assert got.whole is None and len(pts) >= 6 and None not in got.cycles  # 9 on Newton's steps
    whole = run_at(Pipe(), field, Pattern(), finer, rng)
    assert got.hopf["U"] == pytest.approx(whole.hopf["U"], rel=1e-9)
    system = pipe_system(Pipe(), field, Pattern(), finer)
    names = ("theta_tip_max_deg", "theta_tip_min_deg", "period")
    worst_change = 0.0
    for p, seen in zip(pts, got.cycles, strict=True):
        ref = _on_whole(system, whole, p)
        for k in names:
            assert seen[k] == pytest.approx(ref[k], rel=1e-6)
            worst_change = max(worst_change, abs(p[k] - ref[k]) / abs(ref[k]))
    assert worst_change > 1e-4  # what the checks measure is far above their agreement


def test_a_bifurcation_is_found_again_in_its_window():
    """orbits.checks' window search at the reported run's own N: the continuation from the
    branch's point a window before the bifurcation finds it where the whole run did (the
    torus of the paper's N = 4 at P = 40, U = 14.869), to the locator's tolerance."""
    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.orbits.base import ContinuationOptions, default_options
    from hmspipe.orbits.checks import _bifurcations
    from hmspipe.orbits.ladder import run_at
    from hmspipe.orbits.pipe import pipe_system

    field, num, rng = Field(P=40.0), Numerics(modes=4), (14.5, 15.0)
    rep = run_at(Pipe(), field, Pattern(), num, rng)
    (torus,) = [b for b in rep.bifurcations if b["kind"] == "torus"]
    system = pipe_system(Pipe(), field, Pattern(), num)
    found, missing = _bifurcations(system, rep, rng, 4, default_options(system), None)
    assert not missing
    (again,) = [b for b in found if b["kind"] == "torus"]
    tol = ContinuationOptions().locate_tol * (1.0 + torus["U"])  # each located to this
    assert again["U"] == pytest.approx(torus["U"], abs=2 * tol)


def test_a_check_that_lands_far_from_its_start_is_not_taken_and_the_whole_run_decides():
    """The guard of orbits.checks: the paper's N = 4 cycle just past its Hopf point (U =
    10.3098, 6e-4 above it) as the start of the N = 6 check, whose own Hopf point lies
    0.035 lower and whose cycle there is several times larger. Newton from the small orbit
    converges, onto the equilibrium (it solves the shooting equations too: a change of the
    figures of 100 %, not the truncation's); the check does not take it, and the whole run
    at N = 6 is made and gives that cycle's figures instead, the same as a full Newton from
    its own points. At N = 4 itself the same start is the cycle it came from."""
    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.orbits.base import default_options
    from hmspipe.orbits.checks import _cycles, _on_whole, checks, resized
    from hmspipe.orbits.continuer import ExtendedSystem, quasi_newton
    from hmspipe.orbits.ladder import run_at
    from hmspipe.orbits.pipe import pipe_system
    from hmspipe.orbits.shooting import Cycles

    field, rng = Field(P=40.0), (10.3, 10.32)
    rep = run_at(Pipe(), field, Pattern(), Numerics(modes=4), rng)
    cycles = [p for p in rep.points if p["kind"] == "cycle" and p["U"] > rep.hopf["U"] + 3e-4]
    p = cycles[0]
    assert p["U"] - rep.hopf["U"] < 2e-3
    coarse = pipe_system(Pipe(), field, Pattern(), Numerics(modes=4))
    (same,) = _cycles(coarse, [p], 4, default_options(coarse))
    assert same["theta_tip_max_deg"] == pytest.approx(p["theta_tip_max_deg"], rel=1e-6)
    finer = pipe_system(Pipe(), field, Pattern(), Numerics(modes=6))
    oo = default_options(finer)
    z = np.concatenate([resized(p["y0"], 6), [p["period"], p["U"]]])
    ext = ExtendedSystem(Cycles(finer, 1, oo), None, z, None, U_fixed=p["U"],
                         final_linearization=False)  # fmt: skip
    landed = quasi_newton(ext, None)
    # the equilibrium p = 0, to 10 times the accepted step (stall_tol); the cycle is 1e-2
    assert landed is not None and np.max(np.abs(landed[0][:12])) < 10 * oo.stall_tol
    assert _cycles(finer, [p], 6, oo) == [None]
    made = []

    def whole(num):
        made.append(num.modes)
        return run_at(Pipe(), field, Pattern(), num, rng)

    got = checks(Pipe(), field, Pattern(), Numerics(modes=6), rep, rng, [p], run_whole=whole)
    assert made == [6] and got.complete
    ref = _on_whole(finer, got.whole, p)
    assert got.cycles[0]["theta_tip_max_deg"] == pytest.approx(ref["theta_tip_max_deg"])
    assert ref["theta_tip_max_deg"] > 2 * p["theta_tip_max_deg"]  # the N = 6 cycle is larger


def test_a_bifurcation_a_partial_check_lacks_is_unconfirmed_not_vanishing():
    """A finest run that is a Checks whose whole run could not be made (complete False)
    is no evidence that a bifurcation is absent from the range: the coarse torus is then
    located with an infinite error, not vanishing; with its whole run it is vanishing."""
    from hmspipe.orbits.checks import Checks

    modes = [4, 6, 8]
    rep = _run(4, 10.3092, [("torus", 14.87)], lambda u: 30.0 * math.sqrt(u - 10.3092))
    pts_of = [p for p in rep.points if p["kind"] == "cycle"][1:-1]

    def partial(n, whole=None):
        from hmspipe.orbits.truncation import check_points

        cyc = [{"theta_tip_max_deg": p["theta_tip_max_deg"] * 0.9,
                "theta_tip_min_deg": p["theta_tip_min_deg"] * 0.9, "period": p["period"]}
               for p in check_points(rep)]  # fmt: skip
        assert len(cyc) <= len(pts_of)
        return Checks(n, {"U": 10.27}, [], cyc, whole=whole)

    runs = [rep, partial(6), partial(8)]
    annotate(runs, modes, fixed=True, scales=SCALES)
    (torus,) = rep.bifurcations
    assert torus["status"] == LOCATED and math.isinf(torus["U_error"])
    whole8 = _run(8, 10.2648, [], lambda u: 27.0 * math.sqrt(u - 10.2648))
    runs = [rep, partial(6), partial(8, whole=whole8)]
    annotate(runs, modes, fixed=True, scales=SCALES)
    assert torus["status"] == VANISHING and torus["instead"].startswith("a stable cycle")


def test_checks_made_elsewhere_give_the_same_estimates():
    """The checks of a ladder made through map_runs (as runner.Pool.results makes them in
    worker processes: every job and result pickled) give the same estimates as made here,
    the fallback's whole runs included (the paper's N = 4 just past its Hopf point, whose
    checks at N = 6 and 8 make their whole runs)."""
    import pickle

    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.orbits import continue_converged

    def elsewhere(fn, jobs):
        return [pickle.loads(pickle.dumps(fn(*pickle.loads(pickle.dumps(job)))))
                for job in jobs]  # fmt: skip

    case = (Pipe(), Field(P=40.0), Pattern(), Numerics(modes=4), (10.3, 10.33))
    here = continue_converged(*case)
    there = continue_converged(*case, map_runs=elsewhere)
    assert there.hopf["U_by_modes"] == here.hopf["U_by_modes"]
    errors = [[p.get("truncation_error") for p in br.points] for br in (here, there)]
    assert errors[0] == errors[1] and any(e is not None for e in errors[0])


def test_a_buckled_pipe_is_continued_from_the_deflected_state_it_rests_in():
    """P = -20 (the field opposing the magnetization): the hanging state diverges at U = 0 (a
    real eigenvalue in the right half plane) and never flutters from stability, so the
    cycles off its Hopf points are all unstable. The continuation starts where the pipe
    settles instead: the deflected state of simulate, its equilibria continued in U, each
    checked one with its truncation error (N = 8, from N = 10 and 12). Against simulate at
    the same N at the far end
    (a time integration from the perturbed rest there, not the continuation's Newton: to its
    settle tolerance, 1e-6), and each estimate against the true error (the same states at
    N = 24, the largest change of a figure measured as the estimate measures it)."""
    from hmspipe import Field, Numerics, Pattern, Pipe, schema, simulate
    from hmspipe.orbits import continue_converged
    from hmspipe.orbits.checks import resized
    from hmspipe.orbits.equilibria import equilibrium
    from hmspipe.orbits.pipe import pipe_system
    from hmspipe.steady import FIGURES

    field = Field(P=-20.0)
    hanging = equilibrium(pipe_system(Pipe(), field, Pattern(), Numerics()), 0.0)
    real = hanging.eigenvalues[np.abs(hanging.eigenvalues.imag) == 0.0]
    assert np.any(real.real > 0.0)  # the premise: divergent at rest
    num = Numerics(modes=8, basis="legendre")  # checked at N = 10 and 12
    br = continue_converged(Pipe(), field, Pattern(), num, (0.0, 1.0))
    assert br.branches[0]["origin"] == "deflected equilibrium at U = 0"
    pts = br.branch_points(0)
    assert pts[-1]["U"] == pytest.approx(1.0) and all(p["stable"] for p in pts)
    far = pts[-1]
    rest = simulate(Pipe(), field, Pattern(), num, U=far["U"])
    assert rest.status == "static"
    for k in ("theta_tip_max_deg", "eta_tip_max", "sigma_max"):
        assert getattr(rest, k) == pytest.approx(far[k], rel=1e-6)
    assert far["theta_tip_max_deg"] > 90.0  # deflected far past the hanging state
    fine = pipe_system(Pipe(), field, Pattern(), Numerics(modes=24, basis=br.basis))
    scales = {k: schema.OUTPUT[k].scale for k in FIGURES}
    checked = [p for p in pts if p.get("truncation_error") is not None]
    assert checked
    for p in checked:
        truth = equilibrium(fine, p["U"], resized(p["y0"], 24)).figures
        error = max(abs(p[k] - truth[k]) / max(abs(truth[o]) for o in (k, *scales[k]))
                    for k in FIGURES if truth.get(k) is not None)  # fmt: skip
        assert error <= p["truncation_error"]


def test_an_inclined_field_is_continued_to_the_target_with_every_estimate_covering_its_error():
    """A field inclined by 30 deg has no linear U_cr about theta = 0 (LinearStability
    refuses it), so the ladder's N comes from the steady states alone (it raised before).
    The Hopf point of the deflected equilibria, the checked equilibria and cycles each carry
    an estimate not below their true error: the same Hopf point, states and cycles at N = 24
    (Newton and shooting from the reported ones resized), the figures' change measured as
    the estimate measures it."""
    import math

    from hmspipe import Field, Numerics, Pattern, Pipe, schema
    from hmspipe.orbits import continue_converged, pipe_system, shoot
    from hmspipe.orbits.checks import resized
    from hmspipe.orbits.equilibria import equilibrium
    from hmspipe.orbits.hopf_point import hopf
    from hmspipe.steady import FIGURES

    field = Field(P=20.0, angle=math.radians(30.0))
    br = continue_converged(Pipe(), field, Pattern(), Numerics(), (7.5, 9.0), target=1e-3)
    assert br.truncation["met"] and br.hopf is not None
    fine = pipe_system(Pipe(), field, Pattern(), Numerics(modes=24, basis=br.basis))
    at = min(br.points, key=lambda p: abs(p["U"] - br.hopf["U"]))
    h = hopf(fine, br.hopf["U"], resized(at["y0"], 24))
    assert abs(br.hopf["U"] - h.U) <= br.hopf["U_error"]
    scales = {k: schema.OUTPUT[k].scale for k in FIGURES}
    checked = [p for p in br.points if p.get("truncation_error") is not None]
    kinds = {p["kind"] for p in checked}
    assert kinds == {"equilibrium", "cycle"}
    for kind in kinds:
        mine = [p for p in checked if p["kind"] == kind]
        for p in (mine[0], mine[len(mine) // 2], mine[-1]):
            y = resized(p["y0"], 24)
            if kind == "equilibrium":
                truth = equilibrium(fine, p["U"], y).figures
            else:
                orbit = shoot(fine, y, p["period"], p["U"])
                truth = orbit.figures | {"period": orbit.period}
            error = max(abs(p[k] - truth[k]) / max(abs(truth[o]) for o in (k, *scales[k]))
                        for k in FIGURES if truth.get(k) is not None)  # fmt: skip
            assert error <= p["truncation_error"]
