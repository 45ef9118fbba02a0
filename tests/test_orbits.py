"""Limit cycles computed directly (hmspipe.orbits): shooting, Floquet multipliers, the Hopf
point, its criticality and continuation with bifurcation detection.

Each test compares against something that does not come from the code under test:

* for the pipe: finite differences of whole orbits (the monodromy matrix), the brute-force
  steady state of hmspipe.simulate, the linear U_cr of hmspipe.stability (companion matrix of
  the linear Galerkin matrices, not the nonlinear kernel), and the kernel's Jacobian at rest
  against that companion matrix;
* generic systems with closed-form answers, through a numba kernel written here (not the
  pipe's), so that the machinery is exercised on any kernel: the Hopf normal form with a
  quintic term (subcritical Hopf at mu = 0, fold of cycles at mu = -1/4, period 2 pi / w),
  a planar polynomial system embedded orthogonally in 3-D with a coupled stable direction
  (l1 from the planar formula of Guckenheimer and Holmes (3.4.11) and the centre-manifold
  reduction), a cycle whose transverse multipliers are -exp(mu T) and -exp(-T) (period
  doubling at mu = 0, the doubled cycle |w|^2 = mu of period 4 pi / w in closed form), and
  x' = mu - x^2 (a fold of equilibria at mu = 0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy.optimize import linear_sum_assignment

from hmspipe import Field, Numerics, Pattern, Pipe, orbits, steady
from hmspipe.stability import LinearStability, _Companion

NF, PLANAR, PD, FOLD_EQ = 0, 1, 2, 3


@njit
def demo_rhs(t, y, args, dy):
    """Four test systems in one kernel (one compilation): args = (p, Q), p[0] the system,
    p[1] the parameter mu."""
    p, Q = args
    kind = int(p[0])
    mu = p[1]
    if kind == NF:  # x' = (mu + a r^2 + b r^4) x - w y, y' = (mu + a r^2 + b r^4) y + w x
        a, b, w = p[2], p[3], p[4]
        r2 = y[0] * y[0] + y[1] * y[1]
        g = mu + a * r2 + b * r2 * r2
        dy[0] = g * y[0] - w * y[1]
        dy[1] = g * y[1] + w * y[0]
    elif kind == PLANAR:  # u = Q^T y: (x, y) planar polynomial, z' = -z + c xy, y' = Q u'
        w = p[2]
        x = Q[0, 0] * y[0] + Q[1, 0] * y[1] + Q[2, 0] * y[2]
        yy = Q[0, 1] * y[0] + Q[1, 1] * y[1] + Q[2, 1] * y[2]
        z = Q[0, 2] * y[0] + Q[1, 2] * y[1] + Q[2, 2] * y[2]
        f = p[3] * x * x + p[4] * x * yy + p[5] * yy * yy + p[6] * x**3 + p[7] * x * yy * yy
        g = p[8] * x * x + p[9] * x * yy + p[10] * yy * yy + p[11] * x * x * yy + p[12] * yy**3
        v0 = mu * x - w * yy + f + p[14] * x * z
        v1 = w * x + mu * yy + g
        v2 = -z + p[13] * x * yy
        for i in range(3):
            dy[i] = Q[i, 0] * v0 + Q[i, 1] * v1 + Q[i, 2] * v2
    elif kind == PD:  # unit cycle at rate w; w = (u, v) turns half a revolution per period
        w = 1.0 + p[2] * mu
        x, yy, u, v = y[0], y[1], y[2], y[3]
        r2 = x * x + yy * yy
        r = np.sqrt(r2)
        c, s = x / r, yy / r
        dy[0] = x * (1.0 - r2) - w * yy
        dy[1] = yy * (1.0 - r2) + w * x
        sig, dlt = 0.5 * (mu - 1.0), 0.5 * (mu + 1.0)
        q2 = u * u + v * v
        dy[2] = sig * u + dlt * (c * u + s * v) - 0.5 * w * v - q2 * u
        dy[3] = sig * v + dlt * (s * u - c * v) + 0.5 * w * u - q2 * v
    else:  # x' = mu - x^2, y' = -y
        dy[0] = mu - y[0] * y[0]
        dy[1] = -y[1]
    return True


def demo(kind, extra=(), n=2, Q=None) -> orbits.System:
    Q = np.eye(3) if Q is None else Q
    return orbits.System(demo_rhs, lambda U: (np.array([kind, U, *extra], float), Q), n)


def match(a, b) -> float:
    """Largest |a_i - b_pi(i)| over the best one-to-one matching of two multiplier sets."""
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, c = linear_sum_assignment(d)
    return float(d[r, c].max())


# --- the pipe ------------------------------------------------------------------------------

PAPER = (Pipe(), Field(), Pattern(), Numerics())  # N = 4, uniform, P = 0


@pytest.fixture(scope="module")
def pipe():
    return orbits.pipe_system(*PAPER)


@pytest.fixture(scope="module")
def brute_force_12():
    res = steady.simulate(*PAPER, U=12.0)
    assert res.status == "periodic"
    return res


@pytest.fixture(scope="module")
def orbit_12(pipe, brute_force_12):
    res = brute_force_12
    return orbits.shoot(pipe, res.state, res.period, 12.0)


def test_kernel_jacobian_at_rest_is_the_linear_companion_matrix(pipe):
    """The central-difference Jacobian of the nonlinear kernel at theta = 0 (the one the
    variational equations apply) against the companion matrix of the linear Galerkin
    matrices (Eq. 24): 1e-8 relative."""
    comp = _Companion(pipe.model.linear, 0.0)
    for U in (0.0, 6.2, 12.0):
        J = pipe.jacobian(np.zeros(pipe.n), U)
        A = comp(U)[0]
        assert np.max(np.abs(J - A)) <= 1e-8 * np.max(np.abs(A))


def test_monodromy_multipliers_match_a_finite_difference_monodromy(pipe, orbit_12):
    """Multipliers of the shooting monodromy (variational equations) against those of a
    monodromy matrix from central differences of whole orbits (y0 perturbed column by
    column by 1e-5 in the natural units of p and p', rtol 1e-13): 1e-6 asked, ~2e-9
    found; the trivial multiplier within 1e-8 of 1 at the defaults."""
    o = orbit_12
    tight = orbits.OrbitOptions(rtol=1e-13, atol=1e-15)
    n = pipe.n
    M = np.empty((n, n))
    for j in range(n):
        h = 1e-5 / pipe.weights[j]
        e = np.zeros(n)
        e[j] = h
        plus = pipe.flow(o.y0 + e, [0.0, o.period], o.U, tight)[1]
        minus = pipe.flow(o.y0 - e, [0.0, o.period], o.U, tight)[1]
        M[:, j] = (plus - minus) / (2 * h)
    assert match(o.multipliers, np.linalg.eigvals(M)) < 1e-7
    assert np.max(np.abs(o.monodromy - M)) < 1e-7 * np.max(np.abs(M))
    assert o.trivial_error < 1e-8
    assert o.stable and np.max(np.abs(o.floquet.nontrivial)) < 1.0
    assert o.residual < 1e-9


def test_implicit_variational_equations_match_the_explicit_ones(pipe, orbit_12):
    """Radau IIA with the derivative of its own steps (stiff spaces) against DOP853 on the
    variational system, two method families: the state, Phi and psi = dy/dU after one
    period of the paper's cycle at U = 12, relative to their sizes."""
    o = orbit_12
    y_e, Phi_e, psi_e = pipe.variational(o.y0, o.period, o.U, orbits.OrbitOptions())
    stiff = orbits.pipe_system(*PAPER[:3], Numerics(integrator="radau"))
    assert stiff.implicit and not pipe.implicit
    y_i, Phi_i, psi_i = stiff.variational(o.y0, o.period, o.U, orbits.OrbitOptions())
    assert np.max(np.abs(y_i - y_e)) < 1e-8 * np.max(np.abs(y_e))
    assert np.max(np.abs(Phi_i - Phi_e)) < 1e-7 * np.max(np.abs(Phi_e))
    assert np.max(np.abs(psi_i - psi_e)) < 1e-7 * np.max(np.abs(psi_e))


def test_the_structured_step_derivative_is_the_full_one():
    """The implicit monodromy of a second-order system y = [p, v] eliminates the stage
    derivatives of p (orbit_kernels._structured_step_derivative, a 3 half system); with the
    structure undeclared (half = 0) the same steps are differentiated on the full 3n system
    of the stage equations. The two are one derivative: they agree to round-off, relative
    to their sizes, for Phi and for psi = dy/dU, on a stiff Legendre cycle."""
    num = Numerics(modes=10, basis="legendre")
    system = orbits.pipe_system(Pipe(), Field(P=40.0), Pattern(), num)
    assert system.implicit
    res = steady.simulate(Pipe(), Field(P=40.0), Pattern(), num, U=14.0)
    opts = orbits.OrbitOptions(rtol=1e-8, atol=1e-8)
    y_s, Phi_s, psi_s = system.variational(res.state, res.period, 14.0, opts)
    system.half = 0
    y_f, Phi_f, psi_f = system.variational(res.state, res.period, 14.0, opts)
    assert np.array_equal(y_s, y_f)  # the same steps: the flow does not see the elimination
    assert np.max(np.abs(Phi_s - Phi_f)) < 1e-11 * np.max(np.abs(Phi_f))
    assert np.max(np.abs(psi_s - psi_f)) < 1e-11 * np.max(np.abs(psi_f))
    assert np.max(np.abs(Phi_f)) > 1.0  # a non-trivial monodromy, not one near the identity


@pytest.mark.slow
def test_a_stiff_legendre_orbit_is_shot_on_the_implicit_path():
    """Legendre N = 8 at P = 40, U = 14 (stiff: DOP853's step is bound by the outlier
    eigenvalues): the orbit agrees with simulate's settled cycle, its trivial multiplier
    is 1 and its multipliers match a finite-difference monodromy of the implicit flow."""
    num = Numerics(modes=8, basis="legendre")
    system = orbits.pipe_system(Pipe(), Field(P=40.0), Pattern(), num)
    assert system.implicit
    res = steady.simulate(Pipe(), Field(P=40.0), Pattern(), num, U=14.0)
    opts = orbits.OrbitOptions(rtol=1e-9, atol=1e-9)
    o = orbits.shoot(system, res.state, res.period, 14.0, options=opts)
    assert abs(o.period / res.period - 1.0) < 1e-5
    assert steady.figure_change(steady.SteadyState("periodic", U=14.0, **o.figures), res) < 1e-5
    assert o.trivial_error < 1e-6
    tight = orbits.OrbitOptions(rtol=1e-11, atol=1e-11)
    n = system.n
    M = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1e-5 / system.weights[j]
        plus = system.flow(o.y0 + e, [0.0, o.period], o.U, tight)[1]
        minus = system.flow(o.y0 - e, [0.0, o.period], o.U, tight)[1]
        M[:, j] = (plus - minus) / (2 * e[j])
    assert match(o.multipliers, np.linalg.eigvals(M)) < 1e-5
    assert o.stable == (res.status == "periodic")


def test_orbit_agrees_with_the_brute_force_steady_state(orbit_12, brute_force_12):
    """The paper's pipe at U = 12: the shot orbit and hmspipe.simulate's settled cycle, its
    period and every figure (relative to its size, as steady.figure_change measures it)."""
    o, res = orbit_12, brute_force_12
    assert abs(o.period - res.period) <= 1e-5 * res.period
    mine = steady.SteadyState("periodic", U=12.0, **o.figures)
    assert steady.figure_change(mine, res) < 1e-5
    assert abs(o.figures["theta_tip_max_deg"] - res.theta_tip_max_deg) < 1e-5 * 90.0


def test_brute_force_cycles_lie_on_the_continued_stable_branch(pipe):
    """The paper's pipe continued from its Hopf point over U 6 to 13, read at U values that
    are not continuation points (Branches.cycles_at shoots there), against simulate's
    settled cycles: stable, tip-rotation maximum and period to 1e-5 (issue 12's Fig. 6 check,
    scripts/fig6_brute_vs_branches.py, on a subset); below the Hopf point no cycle."""
    br = orbits.continue_branch(*PAPER, (6.0, 13.0))
    for U in (7.3, 12.45):
        res = steady.simulate(*PAPER, U=U)
        assert res.status == "periodic"
        found = br.cycles_at(pipe, U)
        assert found
        _, _, o = min(found, key=lambda f: abs(f[2].period - res.period))
        assert o.stable
        assert abs(o.figures["theta_tip_max_deg"] / res.theta_tip_max_deg - 1.0) < 1e-5
        assert abs(o.period / res.period - 1.0) < 1e-5
    assert br.cycles_at(pipe, 6.1) == []


def test_hopf_point_is_the_linear_ucr_and_the_branch_starts_there(pipe):
    """The Hopf point on the nonlinear kernel is stability.py's U_cr (1e-7) with its
    frequency; the pipe's Hopf bifurcation is supercritical (l1 < 0, reliable to its second
    step size); the amplitude^2 of shot cycles just above onset extrapolates to zero at U_cr
    (1e-7); and a continued branch starts with the Hopf point."""
    lin = LinearStability(*PAPER).critical_flow_velocity(xtol=1e-12)
    h = orbits.hopf(pipe)
    assert abs(h.U - lin.U_cr) < 1e-7
    assert abs(h.frequency - lin.frequency) < 1e-5 * lin.frequency
    assert h.criticality == orbits.SUPERCRITICAL and h.l1 < 0
    assert h.l1_error < 1e-6 * abs(h.l1)
    dU = np.array([1e-3, 2e-3, 3e-3])
    amp2 = []
    for U in h.U + dU:
        y0, T, _ = h.guess(U)
        o = orbits.shoot(pipe, y0, T, U, figures=False)
        assert o.stable and o.trivial_error < 1e-8
        amp2.append(float(pipe.section @ o.y0) ** 2)
    roots = np.roots(np.polyfit(dU, amp2, 2))
    onset = h.U + roots[np.argmin(np.abs(roots))].real
    assert abs(onset - lin.U_cr) < 1e-7
    opts = orbits.ContinuationOptions(ds_max=0.2, detect=False)
    br = orbits.continuation(pipe, (6.0, 6.4), continuation_options=opts)
    cyc = br.branch_points(1)
    assert cyc[0]["kind"] == "hopf" and abs(cyc[0]["U"] - lin.U_cr) < 1e-7
    assert cyc[0]["theta_tip_max_deg"] == 0.0
    assert all(p["stable"] for p in cyc[1:])
    amp = [p["theta_tip_max_deg"] for p in cyc]
    assert np.all(np.diff(amp) > 0) and cyc[-1]["U"] == pytest.approx(6.4, abs=1e-12)
    eq = br.branch_points(0)
    assert eq[0]["U"] == 6.0 and eq[0]["stable"] and eq[-1]["U"] == pytest.approx(h.U)


# --- generic systems -----------------------------------------------------------------------


def test_first_lyapunov_coefficient_of_known_systems():
    """l1 of the normal form x' = (mu + a r^2) x - w y (l1 = 2 a / w in Kuznetsov's
    normalization), and of a planar polynomial system with quadratic and cubic terms, a
    stable third direction coupled quadratically both ways and an orthogonal change of
    coordinates: l1 = 2 a_GH / w, with a_GH from Guckenheimer and Holmes (3.4.11) plus the
    centre-manifold term."""
    for a, w in ((-1.0, 2.0), (1.0, 1.0), (-0.3, 5.0)):
        h = orbits.hopf(demo(NF, (a, 0.0, w)), 0.1)
        assert abs(h.U) < 1e-10 and h.frequency == pytest.approx(w, rel=1e-12)
        assert h.l1 == pytest.approx(2 * a / w, rel=1e-9)
        assert h.criticality == (orbits.SUBCRITICAL if a > 0 else orbits.SUPERCRITICAL)
    w = 1.3
    p = np.array([0.7, -0.4, 0.9, -0.5, 0.3, 0.6, 0.8, -0.2, 0.4, -0.9, 0.5, -0.7])
    Q = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    h = orbits.hopf(demo(PLANAR, (w, *p), n=3, Q=Q), 0.05)
    fxx, fxy, fyy, fxxx, fxyy = 2 * p[0], p[1], 2 * p[2], 6 * p[3], 2 * p[4]
    gxx, gxy, gyy, gxxy, gyyy = 2 * p[5], p[6], 2 * p[7], 2 * p[8], 6 * p[9]
    a = (fxxx + fxyy + gxxy + gyyy) / 16 + (
        fxy * (fxx + fyy) - gxy * (gxx + gyy) - fxx * gxx + fyy * gyy
    ) / (16 * w)
    beta = p[10] / (1 + 4 * w * w)  # z = beta (xy - w x^2 + w y^2) on the centre manifold
    a -= p[11] * beta * w / 4  # the cubic terms p14 x z contributes there
    assert abs(h.U) < 1e-10
    assert h.l1 == pytest.approx(2 * a / w, rel=1e-8)


def test_fold_of_cycles_of_the_subcritical_normal_form():
    """r' = mu r + r^3 - r^5: a subcritical Hopf point at mu = 0 and a fold of cycles at
    mu = -1/4 (r^2 = 1/2), where the cycle turns from unstable to stable; period 2 pi / w
    throughout, the stable cycles at r^2 = (1 + sqrt(1 + 4 mu)) / 2."""
    w = 1.5
    br = orbits.continuation(demo(NF, (1.0, -1.0, w)), (-0.5, 0.5))
    assert br.hopf["criticality"] == orbits.SUBCRITICAL and abs(br.hopf["U"]) < 1e-10
    folds = [b for b in br.bifurcations if b["kind"] == orbits.FOLD]
    assert len(folds) == 1 and len(br.bifurcations) == 2  # the Hopf point and the fold
    assert folds[0]["U"] == pytest.approx(-0.25, abs=1e-7)
    assert abs(folds[0]["critical"] - 1.0) < 1e-3
    cyc = [p for p in br.points if p["kind"] == "cycle"]
    for p in cyc:
        assert p["period"] == pytest.approx(2 * math.pi / w, rel=1e-9)
    after = cyc[[p["label"] for p in cyc].index("fold") + 1 :]
    before = cyc[: [p["label"] for p in cyc].index("fold")]
    assert all(not p["stable"] for p in before) and all(p["stable"] for p in after)
    for p in after:
        r2 = (1 + math.sqrt(1 + 4 * p["U"])) / 2
        assert p["amplitude"] == pytest.approx(math.sqrt(r2), rel=1e-7)
    assert cyc[-1]["U"] == pytest.approx(0.5, abs=1e-12)


def test_period_doubling_is_located_and_the_doubled_branch_followed():
    """Transverse multiplier -exp(mu T): period doubling at mu = 0; the doubled cycle has
    |w|^2 = mu and period 4 pi / (1 + mu / 4), and is stable where the primary one is not."""
    k = 0.25
    system = demo(PD, (k,), n=4)
    mu0 = -0.3
    o = orbits.shoot(system, [1.0, 0.0, 0.01, 0.0], 2 * math.pi / (1 + k * mu0), mu0)
    T = 2 * math.pi / (1 + k * mu0)
    exact = [1.0, -math.exp(mu0 * T), -math.exp(-T), math.exp(-2 * T)]
    assert match(o.multipliers, exact) < 1e-8 and o.trivial_error < 1e-8
    br = orbits.continuation(system, (mu0, 0.3), start=o)
    pds = [b for b in br.bifurcations if b["kind"] == orbits.PERIOD_DOUBLING]
    assert len(pds) == 1 and abs(pds[0]["U"]) < 1e-7
    assert abs(pds[0]["critical"] + 1.0) < 1e-6
    doubled = br.branch_points(1)
    assert br.branches[1]["period_multiple"] == 2 and len(doubled) >= 3
    for p in doubled:
        assert p["period"] == pytest.approx(4 * math.pi / (1 + k * p["U"]), rel=1e-9)
        assert p["y0"][2] ** 2 + p["y0"][3] ** 2 == pytest.approx(p["U"], rel=1e-7)
        assert p["stable"]
    primary = br.branch_points(0)
    assert all(p["stable"] == (p["U"] < 0) for p in primary if abs(p["U"]) > 1e-6)


def test_multiple_shooting_of_a_strongly_unstable_cycle():
    """At mu = 3 the cycle's largest multiplier is -exp(3 T) ~ -5e4: the automatic choice
    takes more than one segment, and the multipliers are the closed-form ones; a branch
    continued from mu = 0.5 (one segment) re-segments on its way to mu = 3."""
    k, mu = 0.25, 3.0
    system = demo(PD, (k,), n=4)

    def exact(mu):
        T = 2 * math.pi / (1 + k * mu)
        return T, np.array([-math.exp(mu * T), 1.0, -math.exp(-T), math.exp(-2 * T)])

    T, mus = exact(mu)
    o = orbits.shoot(system, [1.0, 0.0, 0.0, 0.0], T * 1.01, mu)
    assert o.segments.shape[0] >= 2 and o.period == pytest.approx(T, rel=1e-10)
    d = np.abs(o.multipliers[:, None] - mus[None, :])
    assert np.all(d.min(axis=1) <= 1e-7 * np.maximum(np.abs(mus), 1.0)[d.argmin(axis=1)])
    assert not o.stable and o.trivial_error < 1e-8
    start = orbits.shoot(system, [1.0, 0.0, 0.0, 0.0], exact(0.5)[0], 0.5)
    opts = orbits.ContinuationOptions(switch_period_doubling=False)
    br = orbits.continuation(system, (0.5, mu), start=start, continuation_options=opts)
    assert br.points[0]["segments"] == 1 and br.points[-1]["segments"] >= 2
    assert br.points[-1]["U"] == pytest.approx(mu, abs=1e-12) and not br.bifurcations
    for p in br.points:
        lead = exact(p["U"])[1][0]
        assert p["multipliers"][0] == pytest.approx(lead, rel=1e-8)
        assert p["trivial_error"] < 1e-8


def test_equilibria_fold_and_hopf_detection():
    """x' = mu - x^2 from (mu, x) = (1, 1): the fold at mu = 0 is located, the branch turns
    back on x < 0 (unstable); the normal form's equilibrium branch has its Hopf point at 0,
    and the cycles that start there have r^2 = mu."""
    br = orbits.continuation(demo(FOLD_EQ), (1.0, -1.0), y_eq=[1.0, 0.0], kind="equilibrium")
    folds = [b for b in br.bifurcations if b["kind"] == orbits.FOLD]
    assert len(folds) == 1 and abs(folds[0]["U"]) < 1e-9
    for p in br.points:
        assert abs(p["y0"][0] ** 2 - p["U"]) < 1e-9
        assert p["stable"] == (p["y0"][0] > 1e-9) or abs(p["y0"][0]) < 1e-6
    br = orbits.continuation(demo(NF, (-1.0, 0.0, 1.0)), (-0.5, 0.5))
    assert br.hopf["criticality"] == orbits.SUPERCRITICAL and abs(br.hopf["U"]) < 1e-10
    assert [b["kind"] for b in br.bifurcations] == [orbits.HOPF]
    cyc = [p for p in br.points if p["kind"] == "cycle"]
    assert cyc[-1]["U"] == pytest.approx(0.5, abs=1e-12)
    for p in cyc:
        assert p["amplitude"] ** 2 == pytest.approx(p["U"], rel=1e-7) and p["stable"]


def test_deflected_equilibria_of_an_inclined_field_match_steady():
    """The pipe in a field inclined by 30 deg: the continued deflected equilibria against
    hmspipe.steady's root finder at every point; the branch loses stability at a Hopf point
    whose eigenvalues cross at that U."""
    field = Field(P=20.0, angle=math.radians(30.0))
    br = orbits.continue_branch(Pipe(), field, Pattern(), Numerics(), (0.0, 10.0),
                                kind="equilibrium")  # fmt: skip
    system = orbits.pipe_system(Pipe(), field, Pattern(), Numerics())
    n = system.model.modes
    for p in br.points:
        args = system.model.rhs_args(p["U"])
        p_eq = steady._equilibrium(system.model, args, p["y0"][:n] * 0.9)
        assert np.max(np.abs(p_eq - p["y0"][:n])) < 1e-9
        assert np.max(np.abs(p["y0"][n:])) == 0.0
    hopfs = [b for b in br.bifurcations if b["kind"] == orbits.HOPF]
    assert len(hopfs) == 1
    lam = orbits.equilibrium(system, hopfs[0]["U"], hopfs[0]["y0"]).eigenvalues
    assert abs(lam[0].real) < 1e-6 * abs(lam[0])


def test_fig6_uniform_p40_branch_has_a_torus_bifurcation():
    """The paper's pipe (N = 4, uniform, P = 40) from U = 6 to 16: the hanging state up to
    U_cr, a stable cycle branch off the supercritical Hopf point, and a Neimark-Sacker
    (torus) bifurcation where a complex pair of multipliers leaves the unit circle; below
    it the continued cycle agrees with the brute-force steady state."""
    field = Field(P=40.0)
    br = orbits.continue_branch(Pipe(), field, Pattern(), Numerics(), (6.0, 16.0))
    lin = LinearStability(Pipe(), field, Pattern(), Numerics()).critical_flow_velocity()
    assert abs(br.hopf["U"] - lin.U_cr) < 1e-7
    kinds = [(b["kind"], b["U"]) for b in br.bifurcations]
    tori = [U for k, U in kinds if k == orbits.TORUS]
    assert len(tori) == 1 and 14.0 < tori[0] < 15.5
    cyc = br.branch_points(1)
    assert all(p["stable"] for p in cyc if p["U"] < tori[0] - 1e-6 and p["kind"] == "cycle")
    assert not any(p["stable"] for p in cyc if p["U"] > tori[0] + 1e-6)
    U = 13.0
    near = min(cyc, key=lambda p: abs(p["U"] - U))
    system = orbits.pipe_system(Pipe(), field, Pattern(), Numerics())
    o = orbits.shoot(system, near["y0"], near["period"], U)
    res = steady.simulate(Pipe(), field, Pattern(), Numerics(), U=U)
    mine = steady.SteadyState("periodic", U=U, **o.figures)
    assert res.status == "periodic" and steady.figure_change(mine, res) < 1e-5


def test_newtons_corrector_locates_the_torus_of_the_explicit_path(monkeypatch):
    """On the implicit path the continuation corrects with Newton (a monodromy costs a few
    flows there: System.cheap_variational), on the explicit path with Broyden. Two
    integrators and two correctors, one branch: the paper's pipe at P = 40 continued over
    U 14.5 to 15.2 on Radau IIA (Numerics(integrator="radau")) has its torus where DOP853's
    run has it, to twice the locator's tolerance locate_tol (1 + U), each run located to
    it."""
    from hmspipe.orbits import continuer

    used = {"newton": 0}
    newton_iteration = continuer.newton_iteration

    def counted(ext, first=None):
        used["newton"] += 1
        return newton_iteration(ext, first)

    monkeypatch.setattr(continuer, "newton_iteration", counted)
    field = Field(P=40.0)
    rng = (14.5, 15.2)
    explicit = orbits.continue_branch(Pipe(), field, Pattern(), Numerics(), rng)
    assert used["newton"] == 0
    implicit = orbits.continue_branch(Pipe(), field, Pattern(), Numerics(integrator="radau"), rng)
    cycles = [p for p in implicit.points if p["period"] is not None]
    assert len(cycles) > 3 and used["newton"] >= len(cycles)
    tori = [[b["U"] for b in br.bifurcations if b["kind"] == orbits.TORUS]
            for br in (explicit, implicit)]  # fmt: skip
    assert len(tori[0]) == 1 and len(tori[1]) == 1
    tol = orbits.ContinuationOptions().locate_tol * (1.0 + tori[0][0])
    assert abs(tori[1][0] - tori[0][0]) < 2.0 * tol


def test_newtons_corrector_converges_from_starts_off_the_cycle():
    """Newton's corrector (the implicit path) from four starts 3 % off the cycle in the
    weighted norm of the arclength (random directions, the period 3 % off), steps damped
    where a full one does not reduce the residual: each converges to the cycle that DOP853
    and Broyden shoot on the explicit path, its period to 1e-8 (the implicit flow's rtol,
    the larger of the two integrators' errors), with the residual its acceptance needs."""
    field = Field(P=40.0)
    implicit = orbits.pipe_system(Pipe(), field, Pattern(), Numerics(integrator="radau"),
                                  linear=False)  # fmt: skip
    explicit = orbits.pipe_system(Pipe(), field, Pattern(), Numerics(), linear=False)
    assert implicit.cheap_variational and not explicit.cheap_variational
    res = steady.simulate(Pipe(), field, Pattern(), Numerics(), U=14.0)
    ref = orbits.shoot(explicit, res.state, res.period, 14.0)
    w = implicit.weights
    tol = orbits.default_options(implicit).tol
    for seed in range(4):
        kick = np.random.default_rng(seed).standard_normal(ref.y0.size)
        start = ref.y0 + 3e-2 * (kick / w) * np.max(np.abs(w * ref.y0)) / np.max(np.abs(kick))
        o = orbits.shoot(implicit, start, ref.period * 1.03, 14.0, to_maximum=False)
        assert o.iterations >= 3  # linearizations: it had to correct
        assert abs(o.period - ref.period) < 1e-8 * ref.period
        assert o.residual <= 1e3 * tol
