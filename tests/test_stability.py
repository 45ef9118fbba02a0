"""Linear stability (paper Sec. 3.2, Eqs. 23-27): U_cr, flutter frequency and kind.

Every test compares hmspipe against something that does not come from the code under test:

* the independent w-form reference, tests/wform_reference.py (Chebyshev collocation of the
  classical transverse-displacement equation, docs/MODEL.md Sec. 4.3, sharing no code with
  hmspipe);
* published values for the classical cantilevered pipe: M. P. Paidoussis, Fluid-Structure
  Interactions: Slender Structures and Axial Flow, vol. 1, Academic Press, 1998, Ch. 3
  (Sec. 3.5, cantilevered pipes; Table 3.4 for hanging pipes), after Gregory and Paidoussis
  (Proc. R. Soc. A 293, 1966);
* the claims of the paper itself (its Figs. 4 and 5, Sec. 5);
* closed-form limits (the cantilever frequencies l_n^2, the static buckling criterion).

"Converged" Galerkin values use N = 12 modes.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import brentq

import hmspipe
from hmspipe import Field, LinearStability, Numerics, Pattern, Pipe, stability_map
from hmspipe.cli import main
from hmspipe.store import write_dataset

CONVERGED = 12  # Galerkin modes for "converged" values


def _load_reference():
    """Import tests/wform_reference.py by path (works under any pytest import mode)."""
    path = Path(__file__).with_name("wform_reference.py")
    spec = importlib.util.spec_from_file_location("wform_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


wform_reference = _load_reference()


def solve(beta=0.142, gamma=18.9, alpha=0.0018, P=0.0, n=None, modes=CONVERGED, **kw):
    """One hmspipe U_cr search (paper defaults where not given)."""
    ls = LinearStability(
        Pipe(beta=beta, gamma=gamma, alpha=alpha), Field(P=P), Pattern(n), Numerics(modes=modes)
    )
    return ls.critical_flow_velocity(**kw)


@pytest.fixture(scope="module")
def wform():
    """(U_cr, frequency) of the independent w-form reference, cached for the module.

    Each call costs ~0.5-1 s, so every case is computed at most once.
    """

    @functools.cache
    def reference(gamma=18.9, P=0.0, n=None, beta=0.142, alpha=0.0018):
        return wform_reference.critical_flow_velocity(beta, gamma=gamma, alpha=alpha, P=P, n=n)

    return reference


# --- the Galerkin theta-form against the independent w-form ------------------------------

PAPER_CASES = [
    pytest.param(gamma, P, n, id=f"gamma{gamma:g}-P{P:g}-{'uniform' if n is None else f'n{n}'}")
    for gamma in (0.0, 18.9)
    for P in (0.0, 40.0)
    for n in (None, 5)
]


@pytest.mark.parametrize(("gamma", "P", "n"), PAPER_CASES)
def test_galerkin_matches_wform(wform, gamma, P, n):
    """U_cr of the Galerkin theta-form (N = 12) equals the Chebyshev w-form to 0.1 %.

    Reference: tests/wform_reference.py, an independent discretization of the linear w-form
    (docs/MODEL.md, Sec. 4.3: the linear theta-form is equivalent to it). The frequency is
    compared too (0.5 %): it is the same eigenvalue at the same crossing.
    """
    U_ref, f_ref = wform(gamma=gamma, P=P, n=n)
    r = solve(gamma=gamma, P=P, n=n)
    assert r.kind == "flutter"
    assert r.U_cr == pytest.approx(U_ref, rel=1e-3)
    assert r.frequency == pytest.approx(f_ref, rel=5e-3)


@pytest.mark.parametrize(
    "case",
    [
        {},
        {"P": 40.0},
        {"n": 5},
        {"P": 40.0, "n": 5},
        {"gamma": 0.0, "P": 40.0, "n": 5},
        {"beta": 0.2, "gamma": 0.0, "alpha": 0.0},
        {"beta": 0.65, "gamma": 10.0, "alpha": 0.0189},
    ],
    ids=["paper", "P40", "n5", "P40-n5", "gamma0-P40-n5", "classical", "hanging"],
)
def test_modal_convergence(case):
    """U_cr at N = 10 and N = 12 agree to 0.05 %.

    The paper (Sec. 5) settles on N = 4 for its nonlinear runs; docs/MODEL.md (Sec. 3.1) notes
    that the cantilever basis converges slowly where P lam(1) != 0 (every term has phi'' (1) = 0). A
    modal-truncation check: the change from N = 10 to 12 must be below 0.05 %.
    """
    U10 = solve(modes=10, **case).U_cr
    U12 = solve(modes=12, **case).U_cr
    assert abs(U10 - U12) <= 5e-4 * U12


# --- published results for the classical (uniform, P = 0) cantilever ------------------------


@pytest.mark.parametrize(("beta", "expected"), [(0.2, 5.6), (1e-4, 4.2)])
def test_horizontal_cantilever_published(beta, expected):
    """gamma = 0, alpha = 0: U_cr(beta = 0.2) ~ 5.6 and U_cr(beta = 1e-4) ~ 4.2 (1 %).

    Paidoussis (1998), vol. 1, Sec. 3.5 (U_cr against beta, after Gregory and Paidoussis 1966).
    Beck's column value 4.48 (U^2 = 20.05) holds at beta = 0 exactly; for beta -> 0+ the
    vanishing Coriolis (gyroscopic) term still destabilizes the pipe, as small damping does in
    Ziegler's paradox, and U_cr tends to ~4.19 instead (the limit is singular). So beta = 1e-4
    is compared with 4.2, not with 4.48.
    """
    r = solve(beta=beta, gamma=0.0, alpha=0.0)
    assert r.kind == "flutter"
    assert r.U_cr == pytest.approx(expected, rel=1e-2)


@pytest.mark.parametrize(("lo", "hi"), [(0.29, 0.30), (0.69, 0.70), (0.92, 0.93)])
def test_s_shaped_jumps(lo, hi):
    """U_cr(beta) of the horizontal cantilever jumps near beta = 0.295, 0.695, 0.925.

    The S-shaped segments of U_cr(beta) (Gregory and Paidoussis 1966; Paidoussis 1998, vol. 1,
    Sec. 3.5): across each, U_cr jumps by more than 0.8 within a step of 0.01 in beta (the
    w-form reference gives 7.036 -> 8.270, 10.930 -> 12.769, 14.642 -> 17.443).
    """
    U_lo = solve(beta=lo, gamma=0.0, alpha=0.0).U_cr
    U_hi = solve(beta=hi, gamma=0.0, alpha=0.0).U_cr
    assert U_hi - U_lo > 0.8


def test_hanging_undamped_published():
    """Hanging pipe beta = 0.65, gamma = 10, alpha = 0: U_cr = 12.88 to the quoted digits.

    Paidoussis (1998), vol. 1, Ch. 3 (hanging cantilever). |U_cr - 12.88| <= 0.005 at N = 12
    (N = 16 gives 12.8805, the w-form 12.8797: the quoted figure is the converged value).
    """
    r = solve(beta=0.65, gamma=10.0, alpha=0.0)
    assert r.kind == "flutter"
    assert abs(r.U_cr - 12.88) <= 0.005


def test_hanging_damped_published():
    """Hanging pipe beta = 0.65, gamma = 10, alpha = 0.0189: U_cr ~ 9.85 (0.15 %).

    Paidoussis (1998), vol. 1, Ch. 3 quotes 9.85. Two independent discretizations, this Galerkin
    form (N = 12..16) and the Chebyshev w-form (tests/wform_reference.py), both converge to
    9.861: the published figure is 0.11 % below both, hence the 0.15 % tolerance here.
    """
    r = solve(beta=0.65, gamma=10.0, alpha=0.0189)
    assert r.kind == "flutter"
    assert r.U_cr == pytest.approx(9.85, rel=1.5e-3)


@pytest.mark.parametrize(
    ("beta", "gamma", "U_pub", "f_pub"),
    [(0.23e-3, 61.1, 6.15, 21.3), (2.03e-3, 42.4, 5.62, 19.5)],
)
def test_table_3_4(beta, gamma, U_pub, f_pub):
    """Paidoussis (1998), vol. 1, Table 3.4 (hanging pipes, alpha = 0): U_cr and frequency.

    The converged values (Galerkin N = 12..16 and the w-form agree) are U_cr = 6.1447,
    Omega = 21.294 and U_cr = 5.6235, Omega = 19.508. The published 6.15 is 0.09 % above the
    converged 6.1447, which would round to 6.14, not 6.15: the book's figure is not the converged
    value of this model to its last digit (the cause, e.g. the truncation used in the book, is
    not known here). U_cr is therefore asserted to 0.1 % only; the frequency to its quoted
    digits (|Omega - f| <= 0.05).
    """
    r = solve(beta=beta, gamma=gamma, alpha=0.0)
    assert r.kind == "flutter"
    assert r.U_cr == pytest.approx(U_pub, rel=1e-3)
    assert abs(r.frequency - f_pub) <= 0.05


# --- the paper's claims (Figs. 4 and 5) --------------------------------------------------


@pytest.mark.parametrize("beta", [0.05, 0.142, 0.25, 0.35])
def test_fig4_ucr_rises_with_P(beta):
    """Fig. 4a (Sec. 5.1): for the uniform pipe, U_cr increases with P on 0 <= P <= 40."""
    U = [solve(beta=beta, P=P).U_cr for P in np.linspace(0.0, 40.0, 9)]
    assert np.all(np.isfinite(U))
    assert np.all(np.diff(U) > 0.0), U


@pytest.mark.parametrize("P", [0.0, 40.0])
def test_fig4_ucr_rises_with_beta(P):
    """Fig. 4a (Sec. 5.1): at gamma = 18.9, U_cr increases with beta on (0, 0.35]."""
    U = [solve(beta=b, P=P).U_cr for b in np.linspace(0.01, 0.35, 35)]
    assert np.all(np.isfinite(U))
    assert np.all(np.diff(U) > 0.0), U


@pytest.mark.parametrize("P", [0.0, 40.0])
@pytest.mark.parametrize("n", [1, 2, 5, 10, 20])
def test_fig5_graded_pipe_flutters(n, P):
    """Fig. 5 (Sec. 5.2): the graded pipe lam = 1 - s^n has a finite flutter U_cr."""
    r = solve(P=P, n=n)
    assert r.kind == "flutter"
    assert np.isfinite(r.U_cr) and 0.0 < r.U_cr < 30.0
    assert r.frequency > 0.0


# --- divergence and the closed-form limit -------------------------------------------------


def test_strongly_compressive_field_diverges():
    """P = -60 (field antiparallel to the magnetization): static buckling, kind 'divergence'.

    Independent checks of the static criterion: the symmetric stiffness K + K_gamma + P K_m at
    U = 0 has a negative eigenvalue (buckling of a conservative system), and the w-form
    reference has a real positive Omega at U = 0.
    """
    P = -60.0
    ls = LinearStability(Pipe(), Field(P=P), Pattern(), Numerics(modes=10))
    r = ls.critical_flow_velocity()
    assert r.kind == "divergence"
    assert r.U_cr == 0.0
    lin = ls.lin
    K = lin.K + lin.K_gamma + P * lin.K_m1
    np.testing.assert_allclose(K, K.T, atol=1e-10 * np.abs(K).max())
    assert np.linalg.eigvalsh(0.5 * (K + K.T)).min() < 0.0
    om = wform_reference.eigenvalues(0.0, 0.142, P=P)
    top = om[np.argmax(om.real)]
    assert top.real > 0.0 and abs(top.imag) < 1e-8 * abs(top)


def test_the_converged_summary_of_a_pipe_unstable_at_rest(capsys):
    """`hmspipe stability` at its default target where the hanging state buckles already at
    U = 0 (P = -60: the stiffness at rest is not positive definite, as the test above shows
    independently): U_cr = 0 with every N agreeing, said in words, not a division by it."""
    assert main(["stability", "--P=-60"]) == 0
    out = capsys.readouterr().out
    assert "divergence" in out and "already at U = 0" in out
    assert "NOT CONVERGED" not in out


def test_the_converged_summary_gives_the_relative_error_and_a_stable_pipe_its_runs(capsys):
    """The target is relative and the estimate of U_cr absolute: the summary gives both,
    the relative one as the JSON's truncation over U_cr (beta 0.99, where U_cr is 15);
    a pipe stable up to U_max (P = 1000; test_extreme: the nonlinear pipe comes to rest at
    U = 12 there) has no U_cr to estimate, and says which N agree on that, not 'error nan'."""
    assert main(["stability", "--beta", "0.99", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert main(["stability", "--beta", "0.99"]) == 0
    out = capsys.readouterr().out
    rel = got["truncation"] / got["U_cr"]
    assert f"{got['truncation']:.2e}, {rel:.1e} relative" in out and rel < 1e-3
    assert main(["stability", "--P", "1000"]) == 0
    out = capsys.readouterr().out
    assert "stable at N = " in out and "nan" not in out


def test_mildly_compressive_field_still_flutters():
    """P = -5: the stiffness at U = 0 is positive definite, so no divergence; flutter as in
    the w-form reference (to 0.5 %: convergence is slow where P lam(1) != 0, docs/MODEL.md
    Sec. 2.3)."""
    P = -5.0
    ls = LinearStability(Pipe(), Field(P=P), Pattern(), Numerics(modes=CONVERGED))
    lin = ls.lin
    assert np.linalg.eigvalsh(lin.K + lin.K_gamma + P * lin.K_m1).min() > 0.0
    r = ls.critical_flow_velocity()
    assert r.kind == "flutter"
    U_ref, _ = wform_reference.critical_flow_velocity(0.142, P=P, dU=0.05)
    assert r.U_cr == pytest.approx(U_ref, rel=5e-3)


def test_cantilever_frequencies():
    """gamma = P = alpha = U = 0: Omega = i l_n^2, l_n the roots of 1 + cos l cosh l = 0.

    The Euler-Bernoulli cantilever (e.g. Paidoussis 1998, vol. 1, Sec. 3.5, U = 0): with the
    uniform pipe (J = mu = 1) the dimensionless frequencies are l_n^2 (3.5160, 22.0345, 61.6972).
    The roots are found here, independently of hmspipe.basis. Lowest three modes at N = 10.
    """
    roots = [
        brentq(
            lambda l: 1.0 + math.cos(l) * math.cosh(l),
            (k - 0.5) * math.pi - 1.2,
            k * math.pi,
            xtol=1e-14,
        )
        for k in (1, 2, 3)
    ]
    ls = LinearStability(Pipe(gamma=0.0, alpha=0.0), Field(), Pattern(), Numerics(modes=10))
    om = ls.eigenvalues([0.0])[0]
    upper = om[om.imag > 0]
    upper = upper[np.argsort(upper.imag)][:3]
    np.testing.assert_allclose(upper, 1j * np.square(roots), rtol=0, atol=1e-6)


# --- input validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"beta": 1.5}, "beta"),
        ({"beta": 0.0}, "beta"),
        ({"gamma": -1.0}, "gamma"),
        ({"alpha": -1.0}, "alpha"),
        ({"phi0": 0.5}, "phi0"),
        ({"beta": float("nan")}, "beta"),
    ],
)
def test_library_rejects_bad_pipe(kwargs, name):
    """Out-of-range parameters (Eq. 16 ranges, docs/MODEL.md Sec. 1.2) raise ParameterError by
    name."""
    with pytest.raises(hmspipe.ParameterError) as exc:
        Pipe(**kwargs)
    assert isinstance(exc.value, ValueError)
    assert exc.value.name == name and name in str(exc.value)


BAD_ARGS = [
    (["--beta", "1.5"], "--beta"),
    (["--beta", "abc"], "--beta"),
    (["--n", "-1"], "--n"),
    (["--modes", "0"], "--modes"),
    (["--phi0", "0.5"], "--phi0"),
    (["--alpha", "-1"], "--alpha"),
    (["--gamma", "-1"], "--gamma"),
    (["--beta", "nan"], "--beta"),
    (["--P", "0:40"], "--P"),
    (["--beta", "0.1:0.3:two"], "--beta"),
]


@pytest.mark.parametrize(("args", "flag"), BAD_ARGS, ids=[" ".join(a) for a, _ in BAD_ARGS])
def test_cli_rejects_bad_input(capsys, args, flag):
    """Each bad value: non-zero exit, one stderr line 'Error: ...' naming the flag, no
    traceback (the contract of hmspipe.cli.main: intended errors become one line)."""
    code = main(["stability", *args])
    out, err = capsys.readouterr()
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("Error:")
    assert flag in lines[0]
    assert "Traceback" not in err + out


# --- the store ----------------------------------------------------------------------------


def test_map_store_roundtrip(tmp_path):
    """A beta x P map written by hmspipe.store and read back by plain xarray (h5netcdf).

    Checks the layout (dims, coordinates, units and long_name) and that every cell equals the
    single-case result for the same parameters.
    """
    betas, Ps = [0.1, 0.142, 0.3], [0.0, 40.0]
    ds = stability_map({"beta": betas, "P": Ps}, Pipe(), Field(), Pattern(), Numerics())
    path = write_dataset(ds, tmp_path / "map.h5")
    with xr.open_dataset(path, engine="h5netcdf") as back:
        back = back.load()
    assert back.attrs["hmspipe_kind"] == "stability_map"
    for name in ("U_cr", "frequency", "kind", "mode"):
        assert back[name].dims == ("beta", "P")
        assert back[name].shape == (3, 2)
        assert back[name].attrs["long_name"]
        assert "units" in back[name].attrs
    assert back.U_cr.attrs["units"] == "1"
    for name in ("beta", "P"):
        assert back[name].attrs["units"] == "1" and back[name].attrs["long_name"]
    np.testing.assert_array_equal(back.beta.values, betas)
    np.testing.assert_array_equal(back.P.values, Ps)
    for i, b in enumerate(betas):
        for j, P in enumerate(Ps):
            r = solve(beta=b, P=P, modes=4)
            assert back.U_cr.values[i, j] == pytest.approx(r.U_cr, rel=1e-12)
            assert back.frequency.values[i, j] == pytest.approx(r.frequency, rel=1e-12)
            assert str(back.kind.values[i, j]) == r.kind
            assert int(back["mode"].values[i, j]) == r.mode


def test_map_n_inf_is_uniform():
    """n = inf on a map axis is the uniform pattern (1 - s^n -> 1, docs/MODEL.md Sec. 1.4)."""
    ds = stability_map({"n": [5.0, math.inf]}, Pipe(), Field(P=40.0), Pattern(), Numerics())
    assert ds.U_cr.sel(n=math.inf).item() == pytest.approx(solve(P=40.0, modes=4).U_cr)
    assert ds.U_cr.sel(n=5.0).item() == pytest.approx(solve(P=40.0, n=5, modes=4).U_cr)


def test_cli_argand_store(tmp_path, capsys, wform):
    """--argand writes Omega_real/Omega_imag on (U, mode); the growth rate changes sign
    between U = 6.0 and 6.5, bracketing the w-form's U_cr = 6.199 (tests/wform_reference.py)."""
    path = tmp_path / "loci.h5"
    code = main(
        ["stability", "--beta", "0.142", "--argand", "--U-range", "0:12:25", "-o", str(path)]
    )
    capsys.readouterr()
    assert code == 0
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    assert ds.attrs["hmspipe_kind"] == "eigenvalue_loci"
    for name in ("Omega_real", "Omega_imag"):
        assert ds[name].dims == ("U", "mode")
        assert ds[name].shape == (25, 4)
        assert ds[name].attrs["units"] == "1" and ds[name].attrs["long_name"]
    np.testing.assert_allclose(ds.U.values, np.linspace(0.0, 12.0, 25))
    U_ref, _ = wform()
    assert 6.0 < U_ref < 6.5
    growth = ds.Omega_real.max("mode")
    assert float(growth.sel(U=6.0)) < 0.0 < float(growth.sel(U=6.5))
    assert np.all(ds.Omega_imag.values[0] > 0.0)  # upper half plane at U = 0


def test_cli_subprocess_json(wform):
    """The installed `hmspipe` command, cold: one JSON object whose U_cr, converged by default
    (the target 1e-3 on the Legendre basis), is within the target of the w-form reference
    (tests/wform_reference.py) and whose estimate is not below its true error."""
    exe = Path(sys.executable).with_name("hmspipe")
    cmd = str(exe) if exe.exists() else shutil.which("hmspipe")
    assert cmd, "the hmspipe entry point is not installed"
    proc = subprocess.run(
        [cmd, "stability", "--beta", "0.142", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["kind"] == "flutter" and out["converged"] and out["basis"] == "legendre"
    U_ref, f_ref = wform()
    assert abs(out["U_cr"] - U_ref) <= min(out["truncation"], 1e-3 * U_ref)
    assert out["frequency"] == pytest.approx(f_ref, rel=1e-3)


def test_cli_map_json_is_strict_json(capsys):
    """--json on a map should print standard JSON (RFC 8259 has no NaN or Infinity), as the
    single-case --json does (StabilityResult.to_dict maps NaN to null)."""
    code = main(["stability", "--beta", "0.1,0.2", "--n", "5,uniform", "--json"])
    out, _ = capsys.readouterr()
    assert code == 0

    def reject(token):
        raise ValueError(f"non-standard JSON token {token}")

    json.loads(out, parse_constant=reject)
