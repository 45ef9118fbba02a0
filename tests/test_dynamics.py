"""The nonlinear core against references that do not come from the code under test:
quadrature refinement, the linear problem, energy conservation, linear growth rates and the
paper's qualitative results (Sec. 5)."""

import dataclasses

import numpy as np
import pytest

from hmspipe import kernels
from hmspipe.galerkin import PipeModel
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability
from hmspipe.steady import SettleOptions, simulate


def model_with_grid(pipe, field, pattern, modes, points):
    return PipeModel(pipe, field, pattern, Numerics(modes=modes, quadrature=points))


def shape_with_tip_rotation(model, deg):
    """A post-flutter-like shape: first mode dominant, decaying higher modes."""
    n = model.modes
    p = (-0.4) ** np.arange(n) / np.arange(1, n + 1)
    return p * np.deg2rad(deg) / (p @ model.tip.phi[:, 0])


@pytest.mark.parametrize("modes", [4, 8])
@pytest.mark.parametrize("pattern", [Pattern(None), Pattern(5.0)])
def test_mass_matrix_and_force_converge_to_round_off(modes, pattern):
    """M(p) and f(p) at the default grid against a grid 8x finer: 1e-10 relative up to 120 deg."""
    pipe, field = Pipe(), Field(P=40.0)
    default = PipeModel(pipe, field, pattern, Numerics(modes=modes))
    fine = model_with_grid(pipe, field, pattern, modes, 8 * default.grid.size)
    for deg in (30.0, 60.0, 90.0, 120.0):
        p = shape_with_tip_rotation(default, deg)
        M, Mf = default.mass_matrix(p), fine.mass_matrix(p)
        f, ff = default.force(p, 12.0), fine.force(p, 12.0)
        assert np.max(np.abs(M - Mf)) <= 1e-10 * np.max(np.abs(Mf))
        assert np.max(np.abs(f - ff)) <= 1e-10 * np.max(np.abs(ff))


@pytest.mark.parametrize("modes", [8, 16, 24, 32])
def test_the_legendre_grid_resolves_rough_shapes_and_smooth_ones_to_round_off(modes):
    """The Legendre basis's own grid (galerkin.default_quadrature, about 3N / 2 + 16 points)
    against one 8 times finer: M(p) and f(p) to 1e-12 for smooth shapes up to 120 deg and
    to 2e-10 for rough ones (coefficients decaying like 0.9^k, 240 deg of tip rotation),
    uniform, graded and exponential magnetization."""
    pipe, field = Pipe(), Field(P=40.0)
    for pattern in (Pattern(None), Pattern(5.0), Pattern(lam="exp(-3*s)")):
        default = PipeModel(pipe, field, pattern, Numerics(modes=modes, basis="legendre"))
        fine = PipeModel(
            pipe,
            field,
            pattern,
            Numerics(modes=modes, basis="legendre", quadrature=8 * default.grid.size),
        )
        assert default.grid.size <= 64  # one panel: spectral in s
        for deg, decay, bound in ((30.0, 0.4, 1e-12), (120.0, 0.4, 1e-12), (240.0, 0.9, 2e-10)):
            p = (-decay) ** np.arange(modes) / np.arange(1, modes + 1)
            p *= np.deg2rad(deg) / (p @ default.tip.phi[:, 0])
            M, Mf = default.mass_matrix(p), fine.mass_matrix(p)
            f, ff = default.force(p, 12.0), fine.force(p, 12.0)
            assert np.max(np.abs(M - Mf)) <= bound * np.max(np.abs(Mf)), (deg, decay)
            assert np.max(np.abs(f - ff)) <= bound * np.max(np.abs(ff)), (deg, decay)


@pytest.mark.parametrize("points", [None, 160])
def test_kernel_matches_the_numpy_forms(points):
    """The numba kernel's acceleration equals M^-1 (-(q + g + D p' + K p + f)) assembled in numpy
    from the formulas of docs/MODEL.md (Sec. 3.4) on the same grid: the default one-panel grid
    (dense cumulative product) and a 10-panel grid past FULL_CUMULATIVE_MAX (panel-by-panel
    integration)."""
    m = PipeModel(Pipe(), Field(P=40.0), Pattern(5.0), Numerics(modes=5, quadrature=points))
    U = 11.0
    rng = np.random.default_rng(3)
    p = shape_with_tip_rotation(m, 75.0)
    pd = rng.normal(size=5)
    dy = kernels.rhs_value(0.0, np.concatenate([p, pd]), m.rhs_args(U))
    g = m.grid
    th, tht = m.theta(p), m.theta(pd)
    C = g.cumulative_integral(m.values.phi * np.cos(th))
    S = g.cumulative_integral(m.values.phi * np.sin(th))
    a = g.cumulative_integral(tht**2 * np.cos(th))
    b = g.cumulative_integral(tht**2 * np.sin(th))
    q = (S * a - C * b) @ (g.w * m.mat.mu)
    cor = 2 * U * np.sqrt(m.pipe.beta) * ((np.cos(th) * C + np.sin(th) * S) * tht) @ g.w
    lin = m.linear
    rhs = -(q + cor + lin.D @ pd + lin.K @ p + m.force(p, U))
    np.testing.assert_allclose(dy[5:], np.linalg.solve(m.mass_matrix(p), rhs), rtol=1e-11)
    np.testing.assert_array_equal(dy[:5], pd)


def _realigned(a, offset):
    """A copy of a whose data start `offset` doubles past a 64-byte boundary."""
    buf = np.empty(a.size + 16)
    start = (-buf.ctypes.data // 8) % 8 + offset
    out = buf[start : start + a.size].reshape(a.shape)
    out[...] = a
    return out


@pytest.mark.parametrize("modes", [3, 4, 7])
def test_kernel_result_does_not_depend_on_array_alignment(modes):
    """Bit for bit the same acceleration whatever the alignment of the arrays numpy hands out:
    what makes a sweep reproducible between processes and executors."""
    m = PipeModel(Pipe(), Field(P=40.0), Pattern(None), Numerics(modes=modes))
    args = m.rhs_args(11.0)
    y = np.concatenate([0.8 * (-0.3) ** np.arange(modes), 3.0 * (-0.3) ** np.arange(modes)])
    ref = kernels.rhs_value(0.0, y, args)
    for offset in range(1, 8):
        moved = tuple(_realigned(a, offset) for a in args)
        np.testing.assert_array_equal(kernels.rhs_value(0.0, _realigned(y, offset), moved), ref)


def test_mass_matrix_is_spd_and_reduces_to_the_linear_one():
    m = PipeModel(Pipe(), Field(), Pattern(2.0), Numerics(modes=6))
    rng = np.random.default_rng(0)
    for _ in range(5):
        M = m.mass_matrix(rng.normal(size=6))
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0
    np.testing.assert_allclose(m.mass_matrix(np.zeros(6)), m.linear.Mbar, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("P", "n", "U"), [(0.0, None, 5.0), (40.0, None, 9.0), (40.0, 5.0, 12.0)])
def test_jacobian_at_rest_equals_the_linear_matrices(P, n, U):
    """Central differences of the nonlinear kernel at p = p' = 0 against the companion matrix
    of the stability module, built from the linear matrices of Eqs. (24)-(25)."""
    pipe, field, pattern, num = Pipe(), Field(P=P), Pattern(n), Numerics(modes=4)
    m = PipeModel(pipe, field, pattern, num)
    args = m.rhs_args(U)
    J = np.empty((8, 8))
    for j in range(8):
        e = np.zeros(8)
        e[j] = 1e-6
        J[:, j] = (kernels.rhs_value(0.0, e, args) - kernels.rhs_value(0.0, -e, args)) / 2e-6
    A = LinearStability(pipe, field, pattern, num)._companion(U)[0]
    np.testing.assert_allclose(J, A, rtol=1e-6, atol=1e-6 * np.abs(A).max())


@pytest.mark.parametrize(("P", "angle"), [(0.0, 0.0), (40.0, 0.0), (10.0, -np.pi / 6)])
def test_energy_is_conserved_without_flow_and_damping(P, angle):
    """U = 0, alpha = 0, 60 deg start: E of docs/MODEL.md (Sec. 6.3) drifts < 1e-7 over
    tau = 50 at rtol 1e-10, for the parallel and for an inclined field."""
    m = PipeModel(Pipe(alpha=0.0), Field(P=P, angle=angle), Pattern(), Numerics(modes=4))
    p0 = shape_with_tip_rotation(m, 60.0)
    y0 = np.concatenate([p0, np.zeros(4)])
    t = np.linspace(0.0, 50.0, 201)
    Y = np.zeros((t.size, 8))
    status = kernels.solve(m.rhs_args(0.0), 0.0, y0, t, 1e-10, 1e-12, 0.5, 10**7, Y, np.zeros(5))
    assert status == 0
    E = np.array([m.energy(y) for y in Y])
    assert np.max(np.abs(E - E[0])) < 1e-7 * abs(E[0])
    assert np.ptp(Y[:, 0]) > 0.5 * abs(p0[0])  # it really moved


def _tip_peaks(t, theta):
    i = np.nonzero((theta[1:-1] > theta[:-2]) & (theta[1:-1] >= theta[2:]))[0] + 1
    return t[i], theta[i]


def test_growth_rate_just_above_flutter_matches_the_eigenvalue():
    """Small motion along the critical eigenvector grows like exp(Re(Omega) tau), 1 %."""
    pipe, field, pattern, num = Pipe(), Field(), Pattern(), Numerics(modes=4)
    ls = LinearStability(pipe, field, pattern, num)
    U = ls.critical_flow_velocity().U_cr + 0.3
    om, vec = np.linalg.eig(ls._companion(U)[0])
    k = np.argmax(om.real)
    rate = om[k].real
    assert rate > 0
    m = PipeModel(pipe, field, pattern, num)
    y0 = np.real(vec[:, k])
    y0 *= 1e-6 / abs(y0[:4] @ m.tip.phi[:, 0])
    t = np.linspace(0.0, 6.0 / rate, 6001)
    Y = np.zeros((t.size, 8))
    kernels.solve(m.rhs_args(U), 0.0, y0, t, 1e-10, 1e-16, 0.05, 10**7, Y, np.zeros(5))
    tp, vp = _tip_peaks(t, Y[:, :4] @ m.tip.phi[:, 0])
    fit = np.polyfit(tp, np.log(vp), 1)[0]
    assert abs(fit - rate) < 0.01 * rate
    assert vp[-1] < 1e-2  # still in the linear range


def test_just_below_flutter_the_motion_decays():
    r0 = LinearStability(Pipe(), Field(), Pattern(), Numerics(modes=4)).critical_flow_velocity()
    res = simulate(U=r0.U_cr - 0.2, numerics=Numerics(modes=4, t_max=3000.0))
    assert res.status == "stable", res.reason
    assert abs(res.theta_tip_max_deg) < 1e-6


@pytest.fixture(scope="module")
def paper_cases():
    """Steady states at U = 14 for uniform / graded (n = 5), P = 0 / 40 (Figs. 6-11)."""
    out = {}
    for P in (0.0, 40.0):
        for n in (None, 5.0):
            out[P, n] = simulate(
                Pipe(), Field(P=P), Pattern(n), Numerics(modes=4), U=14.0,
                outputs=("traces", "stress_field", "envelope"),
            )  # fmt: skip
    return out


def test_paper_cases_settle(paper_cases):
    for key, r in paper_cases.items():
        assert r.status == "periodic", (key, r.reason)
        assert r.settle_error < 1e-5
        assert r.closure_error < 1e-5
        for k, v in r.summary().items():
            if isinstance(v, float):
                assert np.isfinite(v), k


def test_longitudinal_motion_has_half_the_period(paper_cases):
    """Sec. 5.2 (and Chen et al. [12]): zeta repeats twice per period of theta and eta."""
    for r in paper_cases.values():
        z, e = r.series["zeta_tip"], r.series["eta_tip"]
        half = z.size // 2
        np.testing.assert_allclose(z[half:], z[:half], atol=1e-6 * np.ptp(z))
        np.testing.assert_allclose(e[half:], -e[:half], atol=1e-6 * np.ptp(e))
        spec = np.abs(np.fft.rfft(z - z.mean()))
        assert np.argmax(spec) == 2 and np.argmax(np.abs(np.fft.rfft(e))) == 1


def test_stress_vanishes_at_the_tip(paper_cases):
    for r in paper_cases.values():
        assert r.s[-1] == 1.0
        sig = r.series["sigma"]
        assert np.max(np.abs(sig[:, -1])) < 1e-10 * np.max(np.abs(sig))
        assert np.max(np.abs(sig)) > 0.1


def test_field_lengthens_the_uniform_pipe_period_more(paper_cases):
    """Fig. 7: with P = 40 the uniform pipe's period grows more than the graded one's."""
    grow_uniform = paper_cases[40.0, None].period / paper_cases[0.0, None].period
    grow_graded = paper_cases[40.0, 5.0].period / paper_cases[0.0, 5.0].period
    assert grow_uniform > grow_graded > 0


@pytest.mark.parametrize("explicit", ["dopri5", "dop853"])
def test_radau_path_agrees_with_the_explicit_methods(explicit):
    base = dict(pipe=Pipe(), field=Field(), pattern=Pattern(), U=12.0)
    a = simulate(numerics=Numerics(modes=4, rtol=1e-9, integrator=explicit), **base)
    b = simulate(numerics=Numerics(modes=4, rtol=1e-9, integrator="radau"), **base)
    assert a.status == b.status == "periodic"
    assert (a.integrator, b.integrator) == (explicit, "radau")
    for k in ("period", "theta_tip_max_deg", "eta_tip_max", "zeta_tip_min", "sigma_max"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-5), k


def test_dopri5_and_dop853_agree_to_their_tolerance():
    """Two explicit methods of different order on the same kernel: the same limit cycle to
    about the settling rule's floor."""
    base = dict(pipe=Pipe(), field=Field(P=40.0), pattern=Pattern(5.0), U=12.0)
    a = simulate(numerics=Numerics(modes=4, rtol=1e-10, integrator="dopri5"), **base)
    b = simulate(numerics=Numerics(modes=4, rtol=1e-10, integrator="dop853"), **base)
    assert a.status == b.status == "periodic"
    assert b.evaluations < a.evaluations
    for k in ("period", "theta_tip_max_deg", "eta_tip_max", "zeta_tip_min", "sigma_max"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-7), k


def test_a_case_that_cannot_finish_fails_with_a_reason():
    opts = dataclasses.replace(SettleOptions(), wall_limit=1e-3, chunk=50)
    r = simulate(U=12.0, settle=opts)
    assert r.status == "failed" and "wall-time" in r.reason
    assert r.theta_tip_max_deg is None


def test_a_transient_turning_a_third_per_cycle_is_not_a_longer_cycle():
    """A cycle with three maxima per period (as the uniform pipe's at P = 40 above U = 12),
    closed in on as e_j = eps r^j cos(2 pi j rho) per cycle j with rho near 1/3 (multipliers
    at a third of the circle, as before its torus bifurcation): every third cycle repeats
    to 1e-7 while successive cycles differ by 1.4e-4. The settling rule must not call that a
    cycle of nine maxima (it reported the pipe at U = 14.75 with nine maxima and three
    times its period); once the transient has decayed it settles with three maxima and the
    true period."""
    from hmspipe.integrate import sections

    T, eps, r, rho = 0.25, 6e-5, 0.9998, 1.0 / 3.0 + 3e-5
    peaks, troughs = np.array([1.0, 0.6, 0.8]), np.array([-1.0, -0.7, -0.9])

    def table(j0, cycles):
        k = np.arange(3 * j0, 3 * (j0 + cycles))
        j = k // 3
        e = eps * r**j * np.cos(2 * np.pi * j * rho)
        return np.column_stack([k * T / 3, peaks[k % 3] + e, troughs[k % 3] - e])

    out = np.zeros(5)
    ev = table(0, 31)
    k = ev.shape[0] - 1
    assert sections.cycle_change(ev, k, 3) > 1e-6 > 10 * sections.cycle_change(ev, k, 9)
    assert sections.check_events(ev, k + 1, 1e-6, 6, 1e-4, out) == sections.RUNNING
    late = table(40000, 31)  # r^j: the transient has decayed far below tol
    assert sections.check_events(late, k + 1, 1e-6, 6, 1e-4, out) == sections.PERIODIC
    assert out[0] == 3 and out[1] == pytest.approx(T, rel=1e-9)


def test_a_cycle_with_a_shallow_bump_settles_above_its_noise():
    """The uniform pipe's cycle at P = 40, U = 12.125 (N = 4): three maxima per period, one
    of them a bump 0.26 deg above the minimum before it. The integration noise at rtol 1e-8
    alternates from period to period by 2.5e-9 rad on every event (the step pattern repeats
    every two periods). Against the size of the cycle (1.3 rad) that is 2e-9, far below tol;
    measured against the bump's own rise it was 1.1e-6, just above tol = 1e-6, forever, and
    the cycle of six maxima was (rightly) refused as long as three only just failed: warm
    started, the case ran to tau = 2000 and was stored not_settled."""
    from hmspipe.integrate import sections

    deg = np.pi / 180.0
    peaks = np.array([43.1127, 74.8309, -42.8558]) * deg
    troughs = np.array([-74.8309, 42.8558, -43.1127]) * deg
    times = np.array([0.0, 0.0799, 0.1586])
    T, noise = 0.2983, 2.5e-9
    k = np.arange(60)
    flip = noise * (-1.0) ** (k // 3)
    ev = np.column_stack([(k // 3) * T + times[k % 3] + 1e-3 * flip,
                          peaks[k % 3] + flip, troughs[k % 3] - flip])  # fmt: skip
    out = np.zeros(5)
    assert sections.check_events(ev, ev.shape[0], 1e-6, 6, 1e-4, out) == sections.PERIODIC
    assert out[0] == 3 and out[1] == pytest.approx(T, rel=1e-6)
    assert out[2] < 1e-8
