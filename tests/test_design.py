"""Design of the magnetization (hmspipe.design, issue 22): the exact gradients of U_cr
and of its P dependence against finite differences of values refined far below their steps;
the family against closed forms; the optimum's U_cr against the independent w-form with the
same polynomial lam; the KKT certificate on a problem with known multipliers; the optimum
against feasible points it must beat; windows of flutter against the eigenvalues; the
command and its store. The cycle designs' checks come last (the heaviest)."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from wform_reference import critical_flow_velocity as wform_ucr

from hmspipe import Field, Numerics, Pattern, Pipe
from hmspipe.cli import main
from hmspipe.design import (
    Bernstein,
    Bound,
    CycleFigure,
    Space,
    evaluate,
    kkt_residual,
    optimize,
    truncation_of,
)
from hmspipe.stability import LinearStability

NUM = Numerics(modes=8, basis="legendre")


def test_the_bernstein_family_against_closed_forms():
    fam = Bernstein(5)
    s = np.linspace(0.0, 1.0, 11)
    B = fam.basis(s)
    assert np.allclose(B.sum(axis=0), 1.0, atol=1e-14)  # a partition of unity
    assert np.allclose(fam.tail_integral(np.zeros(1))[:, 0], 1.0 / 6.0)
    c = np.array([0.2, 0.9, 0.4, 1.0, 0.0, 0.7])
    pat = fam.pattern(c)
    assert np.allclose(pat.values(s), c @ B, atol=1e-14)
    assert np.allclose(pat.integral_from(s), c @ fam.tail_integral(s), atol=1e-13)
    assert fam.mean(c) == pytest.approx(pat.integral_from(np.zeros(1))[0], abs=1e-14)
    # 1 - s^3 is in the family of degree 5 exactly: its coefficients 1 - C(k,3)/C(5,3)
    exact = np.array([1.0 - (k * (k - 1) * (k - 2) / 6.0) / 10.0 for k in range(6)])
    assert np.allclose(fam.coefficients_of(lambda x: 1.0 - x**3), exact, atol=1e-12)


def _ucr(c, fam, field):
    """U_cr of family(c), refined by Brent's method to 1e-14 (far below the steps below)."""
    ls = LinearStability(Pipe(), field, fam.pattern(c), NUM)
    u = ls.critical_flow_velocity().U_cr
    return brentq(ls.growth_rate, u - 1e-3, u + 1e-3, xtol=1e-14, rtol=1e-15)


@pytest.mark.parametrize("P", [0.0, 40.0])
def test_the_exact_gradient_of_u_cr_against_central_differences(P):
    fam = Bernstein(5)
    field = Field(P=P)
    c = np.random.default_rng(3).uniform(0.3, 0.9, fam.size)
    e = evaluate(Pipe(), field, NUM, fam, c)
    h = 1e-4
    for k in range(fam.size):
        d = np.zeros(fam.size)
        d[k] = h
        fd = (_ucr(c + d, fam, field) - _ucr(c - d, fam, field)) / (2.0 * h)
        assert abs(e.gradient[k] - fd) <= 1e-6 * max(abs(fd), 1e-2 * np.max(np.abs(e.gradient)))
    fd_P = (_ucr(c, fam, Field(P=P + 1e-3)) - _ucr(c, fam, Field(P=P - 1e-3))) / 2e-3
    assert e.dU_dP == pytest.approx(fd_P, rel=1e-6)


def _ucr_at(pattern, pipe, field):
    """U_cr refined by Brent's method to 1e-14, for any pipe and field."""
    ls = LinearStability(pipe, field, pattern, NUM)
    u = ls.critical_flow_velocity().U_cr
    return brentq(ls.growth_rate, u - 1e-3, u + 1e-3, xtol=1e-14, rtol=1e-15)


def test_the_gradient_in_phi0_and_p_as_design_variables_against_central_differences():
    """A design that also moves phi0 (at fixed groups) and P: x = (c, phi0, P); the last two
    components of U_cr's exact gradient against central differences of U_cr refined by
    Brent's method. Uniform lam is the limit case: J = Gam = 1 whatever phi0, so U_cr does
    not move with phi0 and its gradient there is 0."""
    space = Space(Bernstein(5), ("P", "phi0"))  # given in any order, held in FREE's
    assert space.free == ("phi0", "P") and space.labels[-2:] == ["phi0", "P"]
    c = np.random.default_rng(5).uniform(0.3, 0.9, 6)
    x = np.concatenate([c, [0.25, 40.0]])
    e = evaluate(Pipe(), Field(), NUM, space, x)
    pat = Bernstein(5).pattern(c)
    assert e.U_cr == pytest.approx(_ucr_at(pat, Pipe(phi0=0.25), Field(P=40.0)), abs=1e-9)
    h = 1e-4
    fd_phi0 = (_ucr_at(pat, Pipe(phi0=0.25 + h), Field(P=40.0))
               - _ucr_at(pat, Pipe(phi0=0.25 - h), Field(P=40.0))) / (2.0 * h)  # fmt: skip
    fd_P = (_ucr_at(pat, Pipe(phi0=0.25), Field(P=40.0 + 1e-3))
            - _ucr_at(pat, Pipe(phi0=0.25), Field(P=40.0 - 1e-3))) / 2e-3  # fmt: skip
    assert abs(fd_phi0) > 1e-2  # the grading's contrast matters here
    assert e.gradient[-2] == pytest.approx(fd_phi0, rel=1e-6)
    assert e.gradient[-1] == pytest.approx(fd_P, rel=1e-6)
    assert e.gradient[-1] == pytest.approx(e.dU_dP, rel=1e-12)
    # the magnet material used, relative to the scene's phi0 (0.2): phi0 mean(lam) / 0.2
    assert space.mean(x, 0.2) == pytest.approx(0.25 * np.mean(c) / 0.2, rel=1e-14)
    g = space.mean_gradient(x, 0.2)
    for k in (0, 6, 7):
        d = np.zeros(x.size)
        d[k] = 1e-6
        fd = (space.mean(x + d, 0.2) - space.mean(x - d, 0.2)) / 2e-6
        assert g[k] == pytest.approx(fd, rel=1e-8, abs=1e-12)
    uniform = evaluate(Pipe(), Field(P=40.0), NUM, Space(Bernstein(5), ("phi0",)),
                       np.concatenate([np.ones(6), [0.3]]))  # fmt: skip
    assert abs(uniform.gradient[-1]) <= 1e-9 * np.max(np.abs(uniform.gradient[:-1]))
    u1 = LinearStability(Pipe(phi0=0.05), Field(P=40.0), Pattern(), NUM).critical_flow_velocity()
    u2 = LinearStability(Pipe(phi0=0.4), Field(P=40.0), Pattern(), NUM).critical_flow_velocity()
    assert u1.U_cr == pytest.approx(u2.U_cr, abs=1e-10)


def _bernstein_polynomial(fam, c):
    """lam = sum c_k b_k as a numpy Polynomial in s (for the w-form)."""
    s, one = np.polynomial.Polynomial([0.0, 1.0]), np.polynomial.Polynomial([1.0])
    m = fam.degree
    return sum((ck * math.comb(m, k) * s**k * (one - s) ** (m - k) for k, ck in enumerate(c)),
               np.polynomial.Polynomial([0.0]))  # fmt: skip


@pytest.mark.parametrize("P", [0.0, 40.0])
def test_u_cr_of_a_bernstein_pattern_against_the_w_form(P):
    """The family's lam through hmspipe's Galerkin model (Legendre N = 16) and through the
    independent Chebyshev w-form with the same polynomial: U_cr to 1e-6."""
    fam = Bernstein(7)
    c = np.array([0.3, 1.0, 1.0, 0.8, 1.0, 0.6, 0.2, 0.0])
    fine = Numerics(modes=16, basis="legendre")
    mine = LinearStability(Pipe(), Field(P=P), fam.pattern(c), fine).critical_flow_velocity()
    ref, omega = wform_ucr(0.142, P=P, n=_bernstein_polynomial(fam, c), n_cheb=48)
    assert mine.U_cr == pytest.approx(ref, abs=1e-6)
    assert mine.frequency == pytest.approx(omega, rel=1e-5)
    # the design's truncation estimate at a coarse N covers its true error (the w-form)
    for n in (6, 8):
        values, _, est = truncation_of(Pipe(), Field(P=P), Numerics(modes=n, basis="legendre"),
                                       fam, "U_cr", None, c, 40.0)  # fmt: skip
        assert abs(values[0] - ref) <= est, (n, values[0], ref, est)


def test_no_estimate_at_the_cap_of_n_and_a_failed_check_is_reported_not_crashed():
    """At N + 4 past schema.MAX_MODES the design's truncation is not estimated (inf, never a
    0 from runs at one N); the text of a cycle design whose settled check failed says so."""
    from hmspipe import schema
    from hmspipe.design import described

    fam = Bernstein(3)
    n = schema.MAX_MODES - 2
    _, _, est = truncation_of(Pipe(), Field(), Numerics(modes=n, basis="legendre"), fam,
                              "U_cr", None, np.ones(4), 40.0)  # fmt: skip
    assert est == math.inf
    doc = {"objective": "sigma_max", "U": 9.0, "value": 1.5, "U_cr": 7.0, "kind": "flutter",
           "coefficients": [1.0] * 4, "mean_lam": 1.0, "constraints": [], "certificate": 0.0,
           "active": {}, "baselines": {"uniform": {"value": 2.0},
                                       "best_power": {"n": 3.0, "U_cr": 6.9}},
           "starts": [], "evaluations": 0, "finer": [], "U_cr_error": math.inf,
           "crossings": [], "target": 1e-3, "cycle_stable": False,
           "stages": [{"modes": 38, "value": 1.5, "estimate": math.inf}],
           "steady": {"optimum": {"status": "failed", "sigma_max": None,
                                  "error_estimate": None, "modes": 38}}}  # fmt: skip
    text = "\n".join(described(doc))
    assert "failed" in text and "NOT CONVERGED" in text and "unstable" in text


def test_the_kkt_certificate_on_a_problem_with_known_multipliers():
    """min |x - a|^2 / 2 over 0 <= x <= 1 at x = clip(a): the multipliers of the active
    bounds are |x - a| there; a point that is not stationary has a residual."""
    a = np.array([1.5, 0.3, -0.4])
    x = np.clip(a, 0.0, 1.0)
    grad = x - a
    active = {"upper 0": np.array([1.0, 0, 0]), "lower 2": np.array([0, 0, -1.0])}
    res, mu = kkt_residual(grad, active)
    assert res < 1e-14 and mu == pytest.approx({"upper 0": 0.5, "lower 2": 0.4})
    res, _ = kkt_residual(grad + np.array([0.0, 0.1, 0.0]), active)
    assert res == pytest.approx(0.1 / 0.5)


def _fd4(f, x, k, h):
    """Fourth-order central difference of f along coordinate k."""
    e = np.zeros(x.size)
    e[k] = h
    return (8.0 * (f(x + e) - f(x - e)) - (f(x + 2 * e) - f(x - 2 * e))) / (12.0 * h)


def test_a_design_over_p_too_is_at_least_the_design_at_the_scenes_p():
    """P free in [30, 50] with 3 coefficients (N = 6): the optimum's P lies in the range, its
    KKT residual vanishes (an interior P has dU_cr/dP = 0 there, a P at a bound the sign
    that bound needs), and its U_cr is not below the design at P = 40 alone (a subset of its
    feasible set), which it re-checks at its own P."""
    num = Numerics(modes=6, basis="legendre")
    fixed = optimize(Pipe(), Field(P=40.0), num, 3, starts=1)
    free = optimize(Pipe(), Field(P=40.0), num, 3, starts=1, free={"P": (30.0, 50.0)})
    assert 30.0 <= free.free["P"] <= 50.0 and free.certificate < 1e-6
    assert free.value >= fixed.value - 1e-9
    pipe, field = free.at(Pipe(), Field(P=40.0))
    again = LinearStability(pipe, field, free.pattern, num).critical_flow_velocity().U_cr
    assert again == pytest.approx(free.value, abs=1e-9)
    g = evaluate(Pipe(), field, num, Space(Bernstein(2), ("P",)), free.x).gradient[-1]
    P = free.free["P"]
    if 30.0 + 1e-6 < P < 50.0 - 1e-6:
        assert abs(g) < 1e-5
    else:
        assert g * (1.0 if P >= 50.0 - 1e-6 else -1.0) > 0


@pytest.mark.slow
def test_the_optimum_beats_every_feasible_point_it_must_and_is_stationary():
    """P = 40, 8 coefficients: the optimum's U_cr is not below uniform's nor 1 - s^6's (both
    in the family), its KKT residual vanishes, and no feasible step from it along a random
    direction raises U_cr beyond second order."""
    fam = Bernstein(7)
    field = Field(P=40.0)
    d = optimize(Pipe(), field, NUM, coefficients=8, starts=2)
    u6 = LinearStability(Pipe(), field, Pattern(6.0), NUM).critical_flow_velocity().U_cr
    assert d.value >= max(d.baselines["uniform"]["value"], u6) - 1e-9
    assert d.certificate < 1e-6
    rng = np.random.default_rng(0)
    for _ in range(4):
        step = rng.normal(size=fam.size)
        step[d.c <= 1e-7] = np.abs(step[d.c <= 1e-7])
        step[d.c >= 1 - 1e-7] = -np.abs(step[d.c >= 1 - 1e-7])
        step *= 1e-3 / np.linalg.norm(step)
        moved = evaluate(Pipe(), field, NUM, fam, np.clip(d.c + step, 0.0, 1.0)).U_cr
        assert moved <= d.value + 1e-5


def test_the_design_command_and_its_store(tmp_path, capsys):
    out = tmp_path / "d.h5"
    assert main(["design", "--P", "0", "--coefficients", "4", "--starts", "1", "--modes", "8",
                 "--basis", "legendre", "--json", "-o", str(out),
                 "--post-flutter", "5,9"]) == 0  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert doc["U_cr"] >= doc["baselines"]["uniform"]["value"] - 1e-9
    assert len(doc["coefficients"]) == 4 and all(0.0 <= c <= 1.0 for c in doc["coefficients"])
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.attrs["hmspipe_kind"] == "design"
        assert ds["U_cr"].values[0] == pytest.approx(doc["U_cr"], abs=0)
        lam = ds["lam"].values[0]
        fam = Bernstein(3)
        assert np.allclose(lam, np.array(doc["coefficients"]) @ fam.basis(ds["s"].values))
        # the loci cross Re = 0 where U_cr says: the optimum's growth rate changes sign there
        re = ds["loci_real"].sel(pattern="optimum").values.max(axis=1)
        U = ds["U"].values
        assert np.all(re[U < doc["U_cr"] - 0.05] < 0) and np.any(re[U > doc["U_cr"]] > 0)
        # the post-flutter lines by physics: below every pattern's U_cr (uniform's is 6.2,
        # the others' higher) the hanging state, above them all a sustained cycle
        status = ds["post_status"].values.astype(str)
        tip = ds["post_theta_tip_max_deg"].values
        assert all(st != "periodic" for st in status[:, 0]) and np.all(np.abs(tip[:, 0]) < 1e-3)
        assert all(st == "periodic" for st in status[:, 1]) and np.all(tip[:, 1] > 1.0)
    png = tmp_path / "d.png"
    assert main(["plot", str(out), "-o", str(png)]) == 0 and png.stat().st_size > 0
    from hmspipe import plot
    from hmspipe.store import open_store

    fig = plot.figure(open_store(out), "design")  # lam against uniform and the paper's 1 - s^5
    assert any(ln.get_gid() == "lam:1 - s^5" for ax in fig.axes for ln in ax.lines)


def test_the_design_command_over_phi0_and_p_stores_the_pipe_it_found(tmp_path, capsys):
    """--phi0-range and --P-range: the optimum's phi0 and P in their ranges, in the JSON and
    the store, and the stored pipe (pattern, phi0, P) has the U_cr reported."""
    import xarray as xr

    out = tmp_path / "free.h5"
    assert main(["design", "--P", "40", "--phi0-range", "0.1:0.3", "--P-range", "30:50",
                 "--coefficients", "3", "--starts", "1", "--modes", "6", "--basis", "legendre",
                 "--no-loci", "--json", "-o", str(out)]) == 0  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert 0.1 <= doc["phi0"] <= 0.3 and 30.0 <= doc["P"] <= 50.0
    assert doc["free"] == {"phi0": doc["phi0"], "P": doc["P"]}
    with xr.open_dataset(out) as ds:
        phi0, P = float(ds["phi0"].values[0]), float(ds["P"].values[0])
        lam = str(ds["design_json"].values[0])
    assert (phi0, P) == (doc["phi0"], doc["P"])
    pattern = Pattern(lam=json.loads(lam)["pattern"])
    num = Numerics(modes=6, basis="legendre")
    again = LinearStability(Pipe(phi0=phi0), Field(P=P), pattern, num).critical_flow_velocity()
    assert again.U_cr == pytest.approx(doc["U_cr"], abs=1e-9)


def test_a_design_never_overwrites_a_file_it_did_not_write(tmp_path, capsys):
    """-o onto a file that is not an hmspipe store: one line, exit 2, before any computing,
    and the file untouched (with or without --force)."""
    foreign = tmp_path / "notes.h5"
    foreign.write_bytes(b"my own data, not hmspipe's")
    for extra in ([], ["--force"]):
        assert main(["design", "--coefficients", "2", "-o", str(foreign), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert str(foreign) in err and "\n" not in err
        assert foreign.read_bytes() == b"my own data, not hmspipe's"


@pytest.mark.parametrize("args, key", [
    (["--coefficients", "1"], "--coefficients"),
    (["--coefficients", "8,x"], "--coefficients"),
    (["--objective", "sigma_max"], "--at"),
    (["--stress-max", "3"], "--at"),
    (["--lam-min", "0.8", "--lam-max", "0.5"], "--lam-min"),
    (["--ucr-min", "fast"], "--ucr-min"),
    (["--phi0-range", "0.1"], "--phi0-range"),
    (["--phi0-range", "0.1:0.5"], "--phi0-range"),
    (["--phi0-range", "0.3:0.1"], "--phi0-range"),
    (["--P-range", "a:40"], "--P-range"),
])  # fmt: skip
def test_bad_design_input_is_one_line_exit_2(args, key, capsys):
    assert main(["design", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert key in err and "\n" not in err and "Traceback" not in err


def test_the_modes_and_the_touch_that_bound_u_cr_are_where_they_say():
    """The non-smooth places of U_cr a design meets. A graded pipe at P = 100 with a second
    flutter mode near the axis at U_cr: each mode's own crossing has that pair on the axis
    (eigenvalues of the pencil, not the Newton that found it). The classical pipe just past
    the fold of its S-shaped curve (beta 0.298, gamma = alpha = 0), whose growth rate has a
    maximum just below the axis at U* < U_cr: the touch is that maximum, and its gradient in
    the coefficients matches central differences of the refined maximum."""
    from hmspipe.design.linear import growth_maxima

    fam = Bernstein(11)
    c = np.array([1.0] * 9 + [0.46, 0.0264, 0.0])
    num = Numerics(modes=10, basis="legendre")
    field = Field(P=100.0)
    e = evaluate(Pipe(), field, num, fam, c)
    assert len(e.modes) >= 2 and len({round(m[2], 6) for m in e.modes}) == len(e.modes)
    ls = LinearStability(Pipe(), field, fam.pattern(c), num)
    for Uj, _, wj in e.modes:
        ev = np.ravel(ls.eigenvalues(Uj))
        z = ev[np.argmin(np.abs(ev - 1j * wj))]
        assert abs(z.real) <= 1e-8 * wj and z.imag == pytest.approx(wj, rel=1e-5)

    fam = Bernstein(2)
    pipe = Pipe(beta=0.298, gamma=0.0, alpha=0.0)
    c = np.array([0.99, 0.97, 0.99])
    e = evaluate(pipe, Field(), num, fam, c)
    ((re, g, Us, _),) = e.touches
    ls = LinearStability(pipe, Field(), fam.pattern(c), num)
    assert Us < e.U_cr and -1.0 < re < 0.0
    assert ls.growth_rate(Us) >= max(ls.growth_rate(Us - 1e-4), ls.growth_rate(Us + 1e-4))

    def top(x):
        lx = LinearStability(pipe, Field(), fam.pattern(x), num)
        u_cr = lx.critical_flow_velocity().U_cr
        return max(float(np.ravel(lx.eigenvalues(u)).real.max()) for u, *_ in
                   growth_maxima(lx, u_cr))  # fmt: skip

    for k in range(fam.size):
        d = np.zeros(fam.size)
        d[k] = 1e-4
        fd = (top(c + d) - top(c - d)) / 2e-4
        assert g[k] == pytest.approx(fd, rel=1e-5, abs=1e-6 * np.max(np.abs(g)))


def test_a_window_of_flutter_thinner_than_the_scan_is_the_design_s_u_cr():
    """P = 100, 8 coefficients near the design's optimum, moved so that a second pair's
    growth maximum (at U* ~ 14.772) pokes 0.009 above the axis: a window of flutter about
    0.014 wide that the U_cr scan steps over (it reports the later crossing, 14.781). The
    design's U_cr is the window's loss: checked by the eigenvalues themselves (stable just
    below, unstable inside), by Brent's method on the growth rate, and its gradient against
    central differences of that Brent root."""
    fam = Bernstein(7)
    c = np.array([0.0764932573, 1.0, 1.0, 0.999999885, 0.999994782, 0.999992365, 0.187321373,
                  1.43981044e-05])  # fmt: skip
    field = Field(P=100.0)
    e = evaluate(Pipe(), field, NUM, fam, c)
    ls = LinearStability(Pipe(), field, fam.pattern(c), NUM)
    scan = ls.critical_flow_velocity().U_cr
    assert scan > e.U_cr + 5e-3
    assert ls.growth_rate(e.U_cr * (1.0 - 1e-6)) < 0.0 < ls.growth_rate(e.U_cr + 5e-3)
    assert ls.growth_rate(e.U_cr - 0.5) < 0.0

    def loss(x):
        lx = LinearStability(Pipe(), field, fam.pattern(x), NUM)
        return brentq(lx.growth_rate, e.U_cr - 2e-3, e.U_cr + 3e-3, xtol=1e-14, rtol=1e-15)

    # growth_rate subtracts a round-off allowance (1e-10 |Omega| ~ 5e-9), which moves its
    # root by about 2e-9 at this slope
    assert loss(c) == pytest.approx(e.U_cr, abs=1e-8)
    for k in (0, 6):
        d = np.zeros(fam.size)
        d[k] = 1e-6
        fd = (loss(c + d) - loss(c - d)) / 2e-6
        assert e.gradient[k] == pytest.approx(fd, rel=1e-4)


def test_a_window_between_two_points_of_the_touch_scan_is_found_by_the_finer_scan():
    """P = 150, 8 coefficients near the design's optimum: a pair at Im 66 is above the axis
    on [17.102, 17.126] only (growth rate at most 3.5e-3), narrower than the U_cr scan's
    step and than the touch scan's: the finer scan near the axis finds it. Checked by the
    eigenvalues themselves: stable just below the design's U_cr, unstable inside."""
    fam = Bernstein(7)
    c = np.array([0.6905529753, 1.0, 1.0, 1.0, 0.9999999994, 0.9999999995, 0.2895238393, 0.0])
    field = Field(P=150.0)
    e = evaluate(Pipe(), field, NUM, fam, c)
    ls = LinearStability(Pipe(), field, fam.pattern(c), NUM)
    assert ls.critical_flow_velocity().U_cr > e.U_cr + 0.02
    assert ls.growth_rate(e.U_cr * (1.0 - 1e-6)) < 0.0 < ls.growth_rate(e.U_cr + 0.01)
    assert np.all([ls.growth_rate(u) < 0.0 for u in np.linspace(0.5, e.U_cr - 1e-3, 200)])


@pytest.mark.slow
def test_the_exact_gradient_of_a_cycle_figure_against_finite_differences():
    """The stress maximum and the tip rotation of the cycle at U = 14, P = 40 (N = 4) as
    functions of (c, phi0, P): the linearized shooting system's gradient (the coefficients'
    and phi0's material derivatives, P's direction through the kernel's arguments) against
    fourth-order differences of the figure (step 2e-3: their truncation ~1e-11, the orbit's
    noise / h ~5e-8; 0.1 in P), to 1e-6 relative; both figures on one cycle (the tip's
    started from the stress's), each kind of variable checked in one of them."""
    space = Space(Bernstein(3), ("phi0", "P"))
    x = np.array([0.95, 0.9, 0.8, 0.6, 0.2, 40.0])
    num = Numerics(modes=4, basis="legendre")
    stress = CycleFigure(Pipe(), Field(), num, space, 14.0, "sigma_max")
    tip = CycleFigure(Pipe(), Field(), num, space, 14.0, "theta_tip_max_deg")
    for cf, parts in ((stress, ((0, 2e-3), (4, 2e-3), (5, 0.1))), (tip, ((3, 2e-3),))):
        if cf is tip:
            tip.start = stress.start
        e = cf(x)
        assert e.stable and e.value > 0
        scale = np.max(np.abs(e.gradient[:4]))
        for k, h in parts:
            fd = _fd4(lambda y, cf=cf: cf(y, gradient=False).value, x, k, h)
            assert abs(e.gradient[k] - fd) <= 1e-6 * max(abs(fd), scale), (cf.figure, k, fd)


@pytest.mark.slow
def test_a_stress_design_is_feasible_better_than_uniform_and_seen_by_a_settled_simulation():
    """The least stress of the cycle at U = 14 (P = 40, N = 4, 4 coefficients) at a U_cr of
    at least uniform's: feasible, KKT, below uniform's, and the settled simulation of
    hmspipe.steady (no shooting) finds the same stress maximum to its settling tolerance."""
    from hmspipe.steady import simulate

    num = Numerics(modes=4, basis="legendre")
    field = Field(P=40.0)
    u0 = LinearStability(Pipe(), field, Pattern(), num).critical_flow_velocity().U_cr
    d = optimize(Pipe(), field, num, 4, objective="sigma_max", U=14.0,
                 bounds=[Bound("U_cr", u0, upper=False)], starts=2)  # fmt: skip
    ((b, ucr),) = d.constraints
    assert ucr >= u0 - 1e-6 * u0 and d.certificate < 1e-5
    assert d.value < d.baselines["uniform"]["value"]
    settled = simulate(Pipe(), field, d.pattern, num, U=14.0)
    assert settled.status == "periodic"
    assert settled.values["sigma_max"] == pytest.approx(d.value, rel=1e-5)
