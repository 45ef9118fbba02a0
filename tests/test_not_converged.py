"""An answer whose error estimate exceeds 1e-2 says so in words, in the text output, the sweep
summary and its figures (issue 20, item 1), and one within it does not. Each claim is
checked against the truth computed independently of the estimate: the same case at a
converged basis."""

import math

import numpy as np
import pytest

from hmspipe import Field, Numerics, Pattern, Pipe, plot, schema
from hmspipe.cli import main
from hmspipe.stability import critical_flow_velocity as critical_velocity
from hmspipe.store import open_store
from hmspipe.texts import sweep_summary as _sweep_summary


def test_the_words_follow_the_estimate():
    assert schema.not_converged(None) is None
    assert schema.not_converged(math.nan) is None
    assert schema.not_converged(0.5 * schema.NOT_CONVERGED) is None
    words = schema.not_converged(0.74, 4)
    assert words.startswith("NOT CONVERGED at N = 4") and "7.4e-01" in words
    assert "--target" in words
    assert "changes kind" in schema.not_converged(math.inf)


@pytest.fixture(scope="module")
def p40(tmp_path_factory):
    """The paper's discretization at P = 40, U = 14 (estimate 0.74) and the converged case
    (the default)."""
    d = tmp_path_factory.mktemp("p40")
    assert main(["simulate", "--U", "14", "--P", "40", "--paper", "-o", str(d / "n4.h5")]) == 0
    assert main(["simulate", "--U", "14", "--P", "40", "-o", str(d / "target.h5")]) == 0
    return d


def test_the_paper_discretization_at_p40_is_not_converged_and_says_so(p40, capsys):
    """N = 4 misses the converged tip rotation by far more than 1e-2 (95.6 against 73.7 deg),
    so its words are true; the converged case carries none."""
    capsys.readouterr()
    assert main(["simulate", "--U", "14", "--P", "40", "--paper"]) == 0
    assert "NOT CONVERGED at N = 4" in capsys.readouterr().out
    n4, conv = open_store(p40 / "n4.h5"), open_store(p40 / "target.h5")
    a, b = float(n4.theta_tip_max_deg), float(conv.theta_tip_max_deg)
    assert abs(a - b) / abs(b) > 10 * schema.NOT_CONVERGED
    assert main(["simulate", "--U", "14", "--P", "40"]) == 0  # converged by default
    out = capsys.readouterr().out
    assert "NOT CONVERGED" not in out and "legendre" in out


def test_a_figure_of_a_truncated_model_says_so_on_its_face(p40):
    def words(path):
        fig = plot.figure(open_store(path), "traces")
        return [t.get_text() for t in fig.texts if "NOT CONVERGED" in t.get_text()]

    assert len(words(p40 / "n4.h5")) == 1
    assert words(p40 / "target.h5") == []


def test_u_cr_says_so_where_the_kind_changes_with_n(capsys):
    """N = 2 at P = 40 finds a divergence where N = 4 and 8 find flutter: its U_cr is not the
    pipe's. The paper's N = 4 at P = 0 is within 1e-2 of N = 8 and carries no words."""
    assert main(["stability", "--P", "40", "--modes", "2"]) == 0
    assert "NOT CONVERGED at N = 2" in capsys.readouterr().out
    coarse = critical_velocity(Pipe(), Field(P=40.0), Pattern(), Numerics(modes=2))
    fine = critical_velocity(Pipe(), Field(P=40.0), Pattern(), Numerics(modes=8))
    assert coarse.kind != fine.kind
    assert main(["stability", "--beta", "0.142"]) == 0
    assert "NOT CONVERGED" not in capsys.readouterr().out
    n4 = critical_velocity(Pipe(), Field(), Pattern(), Numerics(modes=4)).U_cr
    n8 = critical_velocity(Pipe(), Field(), Pattern(), Numerics(modes=8)).U_cr
    assert abs(n4 - n8) / n8 < schema.NOT_CONVERGED


def test_the_sweep_summary_says_so():
    summary = {"cases": 2, "computed": 2, "counts": {"periodic": 2}, "wall_s": 1.0,
               "store": "s.h5", "complete": True, "truncation_max": 3.61,
               "ucr_truncation_max": 1e-4}  # fmt: skip
    text = _sweep_summary(summary)
    assert text.count("NOT CONVERGED") == 1 and "3.6e+00" in text
    assert "NOT CONVERGED" not in _sweep_summary(summary | {"truncation_max": 1e-4})


def test_the_figures_estimate_is_their_largest():
    """largest_estimate reads the figures' estimate, and U_cr's relative to U_cr."""
    import xarray as xr

    from hmspipe.plot.registry import largest_estimate

    ds = xr.Dataset({"error_estimate": ("U", [1e-4, np.nan, 3e-2])})
    assert largest_estimate(ds) == pytest.approx(3e-2)
    m = xr.Dataset({"U_cr": ("P", [10.0, 0.0]), "U_cr_truncation": ("P", [0.5, 1.0])})
    assert largest_estimate(m) == pytest.approx(0.05)
    assert largest_estimate(xr.Dataset()) is None


def test_the_hanging_state_is_converged_at_every_n(capsys):
    """Below the onset (U = 5 < the linear U_cr 6.205 of the paper's pipe) the motion decays
    to the hanging state, theta = 0, which solves the equations exactly at every N: its
    figures change by nothing but what is left of the transient (2.8e-322 at N = 8), and
    the paper preset's estimate is 0, not a series that fails to converge ("NOT
    CONVERGED ... changes kind with N", as it said before)."""
    assert critical_velocity(Pipe(), Field(), Pattern(), Numerics()).U_cr > 6.0
    assert main(["simulate", "--U", "5", "--paper"]) == 0
    out = capsys.readouterr().out
    assert "decays to the hanging state" in out
    assert "NOT CONVERGED" not in out
    assert "error estimate         0.00e+00" in out
