"""hmspipe continue and scenes with method: continuation (issue 12's interfaces)."""

import json
from pathlib import Path

import numpy as np
import pytest

from hmspipe import Field, LinearStability, Numerics, Pattern, Pipe
from hmspipe.cli import main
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
