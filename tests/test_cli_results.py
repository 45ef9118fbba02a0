"""What the commands print and store says what was computed (issue 11's list)."""

import json

import pytest
import xarray as xr

from hmspipe.cli import main


def one_line_exit_2(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("Error: ") and "Traceback" not in err + out
    return err


def test_simulate_takes_one_value_per_flag(capsys):
    err = one_line_exit_2(["simulate", "--U", "10,12"], capsys)
    assert "--U" in err and "one value" in err
    err = one_line_exit_2(["simulate", "--U", "12", "--P", "0:40:3"], capsys)
    assert "--P" in err


def test_the_error_estimate_is_printed_and_stored(tmp_path, capsys):
    out = tmp_path / "case.h5"
    assert main(["simulate", "--U", "12", "--modes", "3", "--json", "-o", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["error_estimate"] is not None
    parts = [printed[k] for k in ("settle_error", "closure_error", "truncation_error")]
    assert printed["error_estimate"] == pytest.approx(sum(parts), rel=1e-12)
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert float(ds.error_estimate) == pytest.approx(printed["error_estimate"], rel=1e-12)
    assert main(["simulate", "--U", "12", "--modes", "3"]) == 0
    assert "error estimate" in capsys.readouterr().out


def test_after_a_target_everything_says_the_modes_used(tmp_path, capsys):
    out = tmp_path / "case.h5"
    args = ["simulate", "--U", "12", "--modes", "2", "--target", "0.05", "--no-truncation"]
    assert main([*args, "--json", "-o", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    used = printed["modes_used"]
    assert used > 2
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert int(ds.modes_used) == used and json.loads(ds.attrs["inputs"])["modes"] == used
    assert main(args) == 0
    assert f"N = {used} " in capsys.readouterr().out.splitlines()[0]


@pytest.mark.slow
def test_the_ucr_truncation_estimate_never_compares_n_with_itself(capsys):
    assert main(["stability", "--modes", "40"]) == 0
    text = capsys.readouterr().out
    assert "U_cr(40) - U_cr(40)" not in text and "U_cr(80)" not in text
    assert "not estimated" in text
    assert main(["stability", "--modes", "30"]) == 0
    assert "|U_cr(40) - U_cr(30)|" in capsys.readouterr().out
