"""hmspipe continue and scenes with method: continuation (issue 12's interfaces)."""

import json
from pathlib import Path

import numpy as np
import pytest

from hmspipe import Field, LinearStability, Numerics, Pattern, Pipe
from hmspipe.cli import main
from hmspipe.orbits import continue_branch, pipe_system
from hmspipe.steady import simulate
from hmspipe.store import open_store


def test_continue_starts_at_the_linear_onset_and_prints_the_branch(capsys):
    assert main(["continue", "--U", "6:8", "--json", "--paper", "--no-truncation"]) == 0
    out = json.loads(capsys.readouterr().out)
    ucr = LinearStability(Pipe(), Field(), Pattern(), Numerics()).critical_flow_velocity()
    assert out["hopf"]["U"] == pytest.approx(ucr.U_cr, abs=1e-7)
    assert out["hopf"]["frequency"] == pytest.approx(ucr.frequency, rel=1e-6)
    assert out["hopf"]["criticality"] == "supercritical"
    cycles = [p for p in out["points"] if p["period"] is not None and p["U"] > ucr.U_cr + 1e-3]
    assert cycles and all(p["stable"] for p in cycles)
    U = [p["U"] for p in cycles]
    assert U == sorted(U) and U[-1] == pytest.approx(8.0)
    for p in cycles:  # the non-trivial multipliers of a stable cycle lie inside the circle
        assert max(abs(complex(*m)) for m in p["multipliers"]) < 1.0


def test_continue_writes_a_branches_store(tmp_path, capsys):
    out = tmp_path / "br.h5"
    assert main(["continue", "--U", "6:7", "-o", str(out), "--paper", "--no-truncation"]) == 0
    ds = open_store(out, kind="branches")
    assert {"point", "multiplier"} <= set(ds.sizes)
    assert float(ds.hopf_U) == pytest.approx(6.2049701, abs=1e-6)
    assert np.isfinite(ds.theta_tip_max_deg.values).any()
    assert "long_name" in ds.multiplier_real.attrs
    cyc = ds.branch_kind.values == "cycle"
    assert np.nanmax(ds.trivial_error.values[cyc]) < 1e-8  # the trivial multiplier is 1


@pytest.mark.parametrize("bad", ["6", "8:6", "a:b", "-1:4"])
def test_a_bad_range_is_one_line(capsys, bad):
    code = main(["continue", "--U", bad])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--U" in err


def test_a_scene_continued_line_by_line(tmp_path):
    scene = tmp_path / "c.yaml"
    scene.write_text("method: continuation\nnumerics: {modes: 3, truncation: false}\n"
                     "sweep: {U: [6, 7], P: [0, 10]}\n")  # fmt: skip
    assert main(["sweep", str(scene), "-o", str(tmp_path / "c.h5"), "--workers", "1",
                 "--quiet"]) == 0  # fmt: skip
    ds = open_store(tmp_path / "c.h5", kind="branches")
    assert ds.hopf_U.dims == ("P",)
    for P in (0.0, 10.0):
        ucr = LinearStability(Pipe(), Field(P=P), Pattern(), Numerics(modes=3))
        assert float(ds.hopf_U.sel(P=P)) == pytest.approx(
            ucr.critical_flow_velocity().U_cr, abs=1e-6
        )


@pytest.mark.slow
def test_hysteresis_sweeps_jump_at_the_continued_hopf_point_and_fold(tmp_path):
    """The uniform pipe at P = 80 has a subcritical onset (configs/hysteresis.yaml): the
    continued unstable cycles fold back at U_fold < U_cr. Warm-started integrations, an
    independent method, must show it: sweeping up the pipe leaves the hanging state at the
    first U above the Hopf point, sweeping down it keeps its cycle down to the first U above
    the fold; both within the sweep's step."""
    from hmspipe import orbits
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep

    br = orbits.continue_branch(Pipe(), Field(P=80.0), Pattern(), Numerics(), (12.0, 12.6))
    assert br.hopf["criticality"] == "subcritical"
    folds = [b["U"] for b in br.bifurcations if b["kind"] == "fold"]
    assert len(folds) == 1 and folds[0] < br.hopf["U"]
    U_fold, U_hopf = folds[0], br.hopf["U"]
    scene = load_scene(Path(__file__).resolve().parents[1] / "configs" / "hysteresis.yaml")
    store = tmp_path / "hyst.h5"
    run_sweep(scene, store, workers=1, quiet=True)
    ds = open_store(store)
    step = 0.02
    for direction, edge in (("up", U_hopf), ("down", U_fold)):
        s = ds.sel(direction=direction)
        moving = s.U.values[s.status.values == "periodic"]
        resting = s.U.values[s.status.values == "stable"]
        assert moving.size and resting.size
        assert resting.max() < moving.min()  # one jump
        assert edge - step <= resting.max() < edge <= moving.min() < edge + step


def test_after_the_flow_restabilizes_a_buckled_pipe_its_flutter_starts_the_cycles(capsys):
    """P = -10: the antiparallel field buckles the hanging state at U = 0, the flow
    restabilizes it and it flutters at a higher U (the independent w-form: a complex pair
    crosses between 3.25 and 3.35 with nothing else in the right half plane). A branch over
    U 6 to 12 starts its cycles at that Hopf point (it had none, and a branch of the
    unstable hanging state alone); its cycle at U = 10 is the one brute-force integration
    settles on."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    import wform_reference

    def rhp(U):
        om = wform_reference.eigenvalues(U, 0.142, P=-10.0)
        return om[om.real > 0.0]

    assert rhp(3.25).size == 0 and rhp(3.35).size == 2 and np.all(rhp(3.35).imag != 0.0)
    numerics = Numerics(modes=8, basis="legendre")
    br = continue_branch(Pipe(), Field(P=-10.0), Pattern(), numerics, (6.0, 12.0))
    assert 3.25 < br.hopf["U"] < 3.35 and br.hopf["criticality"] == "supercritical"
    (_, _, orbit), *_ = br.cycles_at(pipe_system(Pipe(), Field(P=-10.0), Pattern(), numerics),
                                     10.0)  # fmt: skip
    res = simulate(Pipe(), Field(P=-10.0), Pattern(), numerics, U=10.0)
    assert orbit.stable and res.status == "periodic"
    assert abs(orbit.period - res.period) < 1e-5 * res.period


def test_a_branch_with_nothing_stable_says_the_motion_is_elsewhere(capsys):
    """P = -20: a real eigenvalue of the hanging state stays in the right half plane over
    U 0 to 3 (the w-form), where a complex pair crosses too (U = 1.386): continued from the
    hanging state, the Hopf point there is of an unstable state, not stable, its cycles are
    unstable, and the text says that the motion is elsewhere rather than leaving '0 stable'
    alone. `hmspipe continue` itself starts from the deflected state the pipe rests in
    (orbits.branches.deflected_start), stable over the range."""
    import sys

    from hmspipe import texts
    from hmspipe.orbits.equilibria import equilibrium

    sys.path.insert(0, str(Path(__file__).parent))
    import wform_reference

    for U in (0.5, 1.4, 2.9):
        om = wform_reference.eigenvalues(U, 0.142, P=-20.0)
        assert np.max(om.real) > 1.0
    num = Numerics(modes=8, basis="legendre")
    field = Field(P=-20.0)
    hanging = equilibrium(pipe_system(Pipe(), field, Pattern(), num), 0.0)
    br = continue_branch(Pipe(), field, Pattern(), num, (0.0, 3.0), start=hanging)
    out = texts.describe_branches(br)
    assert f"Hopf point at U = {br.hopf['U']:.7f}" in out and abs(br.hopf["U"] - 1.386) < 1e-3
    assert "(0 stable)" in out and "nothing stable on these branches" in out
    assert main(["continue", "--P=-20", "--U", "0:3", "--modes", "8", "--basis", "legendre",
                 "--no-truncation"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "branch 0: from the deflected equilibrium at U = 0" in out
    assert "Hopf point" not in out and "nothing stable" not in out


def test_a_cycle_branch_ends_where_its_multipliers_are_lost():
    """The buckled pipe at P = -20, from its deflected state: its equilibria fold twice and
    lose stability at a subcritical Hopf point (U = 2.636), whose cycles grow towards a
    saddle, their period rising from 0.84 while U stands near 2.927. There the monodromy,
    a product of the segments' fundamental matrices, outgrows double precision: its trivial
    multiplier, 1 for every cycle of an autonomous system, is off by 0.1 or more, and the
    test functions are noise (before, the branch crept on at one U recording hundreds of
    branch points and period doublings). The branch ends there and says why; every point
    it keeps has its trivial multiplier within 0.1 of 1, and no kind is found twice at one
    U."""
    from hmspipe.orbits import ContinuationOptions

    br = continue_branch(
        Pipe(),
        Field(P=-20.0),
        Pattern(),
        Numerics(modes=8, basis="legendre"),
        (2.0, 15.0),
        continuation_options=ContinuationOptions(max_branches=2),
    )
    cycles = [b for b in br.branches if b["kind"] == "cycle"]
    assert br.branches[0]["origin"] == "deflected equilibrium at U = 2" and len(cycles) == 1
    assert br.hopf["criticality"] == "subcritical" and abs(br.hopf["U"] - 2.636) < 1e-3
    assert cycles[0]["stop"].startswith("the Floquet multipliers are lost to round-off")
    pts = [p for p in br.branch_points(cycles[0]["id"]) if p["kind"] == "cycle"]
    assert all(p["trivial_error"] < 0.1 for p in pts)
    assert pts[-1]["period"] > 3.0 * pts[0]["period"]
    seen = [(b["kind"], round(b["U"], 7)) for b in br.bifurcations if b["branch"] == 1]
    assert len(seen) == len(set(seen)) and len(seen) < 10


def test_a_buckled_pipe_the_flow_restabilizes_rests_deflected_until_it_does():
    """P = -10 from U = 0: the pipe rests deflected (the hanging state diverges there), and
    that branch of deflected equilibria comes back to the hanging state where the flow
    restabilizes it: its turning point in U is where the independent w-form's real
    eigenvalue crosses zero (U = 2.075). The hanging state's branch and the cycles off its
    Hopf point follow, as from U = 6."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    import wform_reference

    def real_rhp(U):
        om = wform_reference.eigenvalues(U, 0.142, P=-10.0)
        om = om[np.abs(om) < 1e4]  # the pencil's spurious infinite ones
        return np.any((om.real > 0.0) & (om.imag == 0.0))

    lo, hi = 2.0, 2.2  # the w-form's regain, by bisection
    assert real_rhp(lo) and not real_rhp(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if real_rhp(mid) else (lo, mid)
    num = Numerics(modes=8, basis="legendre")
    br = continue_branch(Pipe(), Field(P=-10.0), Pattern(), num, (0.0, 4.0))
    kinds = [b["kind"] for b in br.branches]
    assert br.branches[0]["origin"] == "deflected equilibrium at U = 0"
    assert kinds == ["equilibrium", "equilibrium", "cycle"]
    bent = br.branch_points(0)
    turn = max(p["U"] for p in bent)
    assert abs(turn - lo) < 1e-3 * lo  # N = 8 against the w-form's converged one
    # the turning point is the hanging state's pitchfork, not a fold of its own (its
    # located U, singular there, was 4e-5 off the w-form's: without_pitchforks)
    assert not [b for b in br.bifurcations if b["branch"] == 0]
    assert bent[0]["stable"] and abs(bent[0]["theta_tip_max_deg"]) > 90.0
    assert abs(br.hopf["U"] - 3.3037) < 1e-3
