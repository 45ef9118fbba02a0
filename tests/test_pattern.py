"""The magnetization pattern lam(s) as one object (hmspipe.pattern): its parser against numpy's
closed forms, its checks, its integral against closed forms, and its physics against the
same function written another way (the paper's 1 - s^5 as an expression, uniform as '1', an
expression as ever finer tables)."""

import math

import numpy as np
import pytest
import xarray as xr
from store_checks import one_line_exit_2, write

from hmspipe import Field, Numerics, Pipe, critical_flow_velocity, simulate
from hmspipe.cli import main
from hmspipe.config import parse_scene
from hmspipe.errors import ParameterError
from hmspipe.pattern import Pattern, table_code
from hmspipe.store import open_store

S = np.linspace(0.0, 1.0, 1001)
FORMS = {
    "1 - s^5": 1.0 - S**5,
    "-s^2 + 1": 1.0 - S**2,  # unary minus binds looser than ^
    "1 - 2^-1*s": 1.0 - 0.5 * S,
    "(1 - s)**2": (1.0 - S) ** 2,
    "exp(-3*s)": np.exp(-3.0 * S),
    "min(1, 2*(1-s))": np.minimum(1.0, 2.0 * (1.0 - S)),
    "max(0, 1 - 2*s, s - 0.5)": np.maximum(np.maximum(0.0, 1.0 - 2.0 * S), S - 0.5),
    "abs(s - 0.5)": np.abs(S - 0.5),
    "sqrt(1 - s)": np.sqrt(1.0 - S),
    "cos(pi*s/2)": np.cos(np.pi * S / 2.0),
    "0.5*(1 + cos(pi*s))": 0.5 * (1.0 + np.cos(np.pi * S)),
    "tanh(1 - s)": np.tanh(1.0 - S),
    "e^(-s)": np.exp(-S),
    "log(e - s*(e - 1))": np.log(np.e - S * (np.e - 1.0)),
    "sin(pi*s)^2": np.sin(np.pi * S) ** 2,
    "1": np.ones_like(S),
    ".25 + 0.5e0*s/2": 0.25 + 0.25 * S,
}


@pytest.mark.parametrize("text", list(FORMS))
def test_an_expression_is_the_function_it_writes(text):
    assert np.allclose(Pattern(lam=text).values(S), FORMS[text], rtol=0, atol=1e-15)


@pytest.mark.parametrize("text, why", [
    ("__import__('os').system('true')", "not part of an expression"),
    ("s.real", "not part of an expression"), ("lambda: 1", "not part of an expression"),
    ("lambda", "not known"),
    ("exec(s)", "not known"), ("1 +", "expected at the end"), ("(s", "')' expected"),
    ("s)", "was not expected"), ("2 s", "was not expected"), ("sin()", "a number, s or"),
    ("min(s)", "two or more"), ("exp(s, s)", "1 argument"), ("foo(s)", "not known"),
    ("s;1", "not part of an expression"), ("", "empty"), ("1" + "+s" * 300, "longer than"),
    ("(" * 60 + "s" + ")" * 60, "nested deeper"),
])  # fmt: skip
def test_what_is_not_an_expression_is_refused_and_never_run(text, why):
    with pytest.raises(ParameterError, match="does not parse") as err:
        Pattern(lam=text)
    assert why in str(err.value)


@pytest.mark.parametrize("text, where", [
    ("2*s", "lam(0.500244) = 1.00049"), ("s - 0.5", "lam(0) = -0.5"),
    ("log(s)", "lam(0) = -inf"), ("1/(s - 0.5)", "lam(0) = -2"),
    ("table:0,1;0.5,1.2;1,0", "lam(0.000244141) = 1.0001"),
])  # fmt: skip
def test_a_pattern_outside_zero_to_one_is_refused_where_it_fails(text, where):
    with pytest.raises(ParameterError, match="0 <= lam") as err:
        Pattern(lam=text)
    assert where in str(err.value)


def test_its_integral_is_the_closed_form():
    """int_s^1 lam: of an expression by Gauss-Legendre pieces, of a table exactly (its
    linear interpolant), both against closed forms."""
    s = np.sort(np.concatenate([np.random.default_rng(3).random(50), [0.0, 0.5, 1.0]]))
    got = Pattern(lam="exp(-3*s)").integral_from(s)
    assert np.allclose(got, (np.exp(-3 * s) - np.exp(-3.0)) / 3.0, rtol=0, atol=1e-15)
    kink = Pattern(lam="min(1, 2*(1-s))").integral_from(s)
    exact = np.where(s < 0.5, 0.5 - s + 0.25, (1.0 - s) ** 2)
    assert np.allclose(kink, exact, rtol=0, atol=2e-6)  # the kink at 0.5 inside a piece
    table = Pattern(lam="table:0,1;0.25,0.8;0.75,0.1;1,0.3")
    x, y = np.array([0, 0.25, 0.75, 1]), np.array([1, 0.8, 0.1, 0.3])

    def linear_integral(a):  # int_a^1 of the interpolant, segment by segment
        total = 0.0
        for k in range(3):
            lo, hi = max(a, x[k]), x[k + 1]
            if hi > lo:
                v_lo, v_hi = np.interp([lo, hi], x, y)
                total += 0.5 * (v_lo + v_hi) * (hi - lo)
        return total

    assert np.allclose(table.integral_from(s), [linear_integral(a) for a in s], atol=1e-15)
    assert Pattern(5.0).integral_from(0.0) == pytest.approx(5.0 / 6.0, abs=1e-16)


@pytest.mark.parametrize("modes", [4, 10])
def test_the_paper_s_family_written_as_an_expression_is_the_same_pipe(modes):
    """1 - s^5 as an expression against n = 5, and '1' against uniform: U_cr and a steady
    state's figures to 1e-12 (their material laws differ only by rounding: the closed-form
    integral against quadrature)."""
    field, num = Field(P=40.0), Numerics(modes=modes)
    for closed, written in ((Pattern(5.0), Pattern(lam="1 - s^5")), (Pattern(), Pattern(lam="1"))):
        a = critical_flow_velocity(Pipe(), field, closed, num)
        b = critical_flow_velocity(Pipe(), field, written, num)
        assert abs(a.U_cr - b.U_cr) <= 1e-12 * a.U_cr and a.kind == b.kind
        if modes == 4:
            x = simulate(Pipe(), field, closed, num, U=14.0)
            y = simulate(Pipe(), field, written, num, U=14.0)
            assert x.status == y.status == "periodic"
            for k in ("period", "theta_tip_max_deg", "eta_tip_min", "sigma_max"):
                assert getattr(x, k) == pytest.approx(getattr(y, k), rel=1e-12, abs=0), k


def test_a_table_converges_to_its_expression_at_second_order():
    """exp(-3 s) tabulated at 11 to 161 points (linear interpolation): U_cr approaches the
    expression's monotonically, and by about h^2 (256 times from 11 to 161 points; 64 is
    asked, the quadrature's own treatment of the kinks costing some)."""
    num, field = Numerics(modes=6), Field(P=40.0)
    ref = critical_flow_velocity(Pipe(), field, Pattern(lam="exp(-3*s)"), num).U_cr
    errors = []
    for k in (11, 21, 41, 81, 161):
        s = np.linspace(0.0, 1.0, k)
        p = Pattern(lam=table_code(s, np.exp(-3.0 * s)))
        errors.append(abs(critical_flow_velocity(Pipe(), field, p, num).U_cr - ref))
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False)), errors
    assert errors[-1] < errors[0] / 64.0, errors


def test_a_csv_table(tmp_path):
    csv = tmp_path / "lam.csv"
    csv.write_text("# a graded pipe\ns, lam\n0, 1\n0.5; 0.6\n1 0.3\n")
    p = Pattern(lam=str(csv))
    assert p.kind == "table" and p.label == "table lam.csv (3 points)"
    assert Pattern.parse(p.code) == p  # the code carries the points
    assert p.values([0.25]) == pytest.approx([0.8])
    csv.write_text("s,lam\n0,1\n0.5,x\n1,0\n")
    with pytest.raises(ParameterError, match="lam.csv:3"):
        Pattern(lam=str(csv))
    csv.write_text("0.1,1\n1,0\n")
    with pytest.raises(ParameterError, match="from 0 to 1"):
        Pattern(lam=str(csv))


def test_scenes_sweep_patterns_and_their_stores_label_them(tmp_path, capsys):
    """A sweep over two expressions and a table beside the scene: the store's pattern axis
    holds each pattern's code, which plain xarray reads, with n (NaN outside the paper's
    family) beside it; the scene's identity changes with the table's content."""
    (tmp_path / "lam.csv").write_text("0,1\n0.5,0.6\n1,0.3\n")
    text = ("numerics: {modes: 2, truncation: false}\n"
            "sweep:\n  U: [4]\n  pattern: ['exp(-3*s)', 'min(1, 2*(1-s))', lam.csv]\n")  # fmt: skip
    scene = write(tmp_path, text)
    store = tmp_path / "p.h5"
    assert main(["sweep", str(scene), "-o", str(store), "--workers", "1", "--quiet"]) == 0
    raw = xr.open_dataset(store, engine="h5netcdf")
    codes = list(raw.pattern.values.astype(str))
    assert codes[:2] == ["exp(-3*s)", "min(1, 2*(1-s))"] and codes[2].startswith("table(lam.csv)")
    assert np.isnan(raw.n.values).all()
    ds = open_store(store)
    assert ds.sel(pattern="exp(-3*s)").status.size == 1
    first = parse_scene(text, str(scene)).hash()
    (tmp_path / "lam.csv").write_text("0,1\n0.5,0.5\n1,0.3\n")
    assert parse_scene(text, str(scene)).hash() != first
    for bad, piece in (
        ("pattern: {n: 5, lam: 'exp(-s)'}\nsweep: {U: [4]}\n", "n and lam"),
        ("sweep: {U: [4], n: [5], pattern: ['exp(-s)']}\n", "both axes"),
        ("sweep:\n  U: [4]\n  pattern: ['exp(-s)', 'exp(3*s)']\n", "sweep.pattern[1]"),
        ("pattern: 'exp(-s'\nsweep: {U: [4]}\n", ":1: pattern.lam"),
    ):
        err = one_line_exit_2(main, ["sweep", str(write(tmp_path, bad, "bad.yaml"))], capsys)
        assert piece in err, err


def test_every_command_takes_a_pattern(tmp_path, capsys):
    """--pattern on stability, simulate and continue, the same pipe as the library's."""
    lib = critical_flow_velocity(Pipe(), Field(P=40.0), Pattern(lam="exp(-3*s)"), Numerics())
    assert main(["stability", "--P", "40", "--pattern", "exp(-3*s)", "--json", "--paper"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["U_cr"] == lib.U_cr and out["pattern"] == "exp(-3*s)"
    assert main(["simulate", "--U", "9", "--P", "40", "--pattern", "exp(-3*s)", "--modes", "2",
                 "--no-truncation"]) == 0  # fmt: skip
    assert "lam = exp(-3*s)" in capsys.readouterr().out
    err = one_line_exit_2(main, ["continue", "--U", "6:8", "--pattern", "2*s"], capsys)
    assert "--pattern" in err and "0 <= lam" in err
    assert math.isinf(Pattern().degree) and math.isnan(Pattern(lam="s^0").degree)
