"""Radau IIA (radau5) against closed-form solutions and independent references, not against
snapshots of itself: order 5 with fixed steps, the dense output between steps, L-stability
on a linear system with an eigenvalue -1e6, van der Pol at mu = 1000 and Robertson's
reaction (scipy at tight tolerances), a kernel that cannot be evaluated, and on the pipe the
stiff case against the explicit path and scipy's Radau, with the hand-over of 'auto'.

All the small problems go through one kernel (selected by args[0]), so that the integrator,
inlined into each wrapper below, is compiled once per wrapper and not once per problem."""

import numpy as np
import pytest
from numba import njit

from hmspipe.integrate import base, dopri5, radau5, sections

RICCATI, OSCILLATOR, VDP, ROBERTSON, LINEAR, POSITIVE = 0, 1, 2, 3, 4, 5

# van der Pol, mu = 1000, from (2, 0): period and amplitude of the limit cycle (scipy's Radau
# at rtol 1e-12, atol 1e-14, with the analytic Jacobian and events at y1 = 0; LSODA agrees
# to 1e-10)
VDP_PERIOD = 1614.4011258082
VDP_AMPLITUDE = 2.0000729660026
# Robertson at t = 40 and 4e5 (scipy's Radau at rtol 1e-13, atol 1e-24; LSODA agrees to 1e-11)
ROBERTSON_40 = (0.7158270687194, 9.185534764558e-06, 0.2841637457458)
ROBERTSON_4E5 = (0.004938274520980, 1.984994087954e-08, 0.9950617056291)


@njit
def problems(t, y, args, dy):
    k = int(args[0])
    if k == RICCATI:  # y' = -2 t y^2, y(0) = 1: y = 1 / (1 + t^2)
        dy[0] = -2.0 * t * y[0] * y[0]
    elif k == OSCILLATOR:
        dy[0] = y[1]
        dy[1] = -y[0]
    elif k == VDP:
        dy[0] = y[1]
        dy[1] = args[1] * (1.0 - y[0] * y[0]) * y[1] - y[0]
    elif k == ROBERTSON:
        dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2]
        dy[2] = 3e7 * y[1] * y[1]
        dy[1] = -dy[0] - dy[2]
    elif k == LINEAR:  # y' = A y, A row-major in args[1:]
        n = y.size
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += args[1 + i * n + j] * y[j]
            dy[i] = acc
    else:  # POSITIVE: y' = -50 y, not defined at y < 0 (as the pipe's where M(p) is not SPD)
        if y[0] < 0.0:
            return False
        dy[0] = -50.0 * y[0]
    return True


@njit
def solve_w(f, args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl):
    return radau5.solve(
        f, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl
    )


@njit
def sections_w(
    f, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
    decay_amp, still_tol, y_sec, out, coef,
):  # fmt: skip
    return radau5.run_sections(
        f, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out, coef, np.zeros(1), np.zeros((0, 1, 1)), np.zeros((0, 2)),
    )  # fmt: skip


@njit
def steps_w(f, args, y, h, nsteps, rtol, thetas, Yd, ws, rc, ctrl, hs):
    """nsteps calls of step from t = 0 with trial size h; h_used into hs, the dense output at
    t_k + theta h_used into Yd[k]; returns the number of calls that did not return OK."""
    f(0.0, y, args, ws[radau5.K1])
    t = 0.0
    bad = 0
    for k in range(nsteps):
        st, hu, _ = radau5.step(f, args, t, y, h, 10.0, 1e-12, rtol, 1e-2 * rtol, ws, rc, ctrl)
        hs[k] = hu
        if st != base.OK:
            bad += 1
        for j in range(thetas.size):
            radau5.dense(rc, thetas[j], Yd[k, j])
        t += hu
    return bad


def run(args, y0, t_eval, rtol, atol, h_max=np.inf):
    ws, rc, ctrl = radau5.workspace(y0.size)
    Y = np.zeros((t_eval.size, y0.size))
    stats = np.zeros(5)
    status = solve_w(problems, args, t_eval[0], y0, t_eval, rtol, atol, h_max, 10**6, Y, stats,
                     ws, rc, ctrl)  # fmt: skip
    return status, Y, stats, ctrl


def fixed(args, y0, h, nsteps, thetas, rtol=1e-10):
    """nsteps steps of exactly h (S_FIXED: every step whose Newton iteration converges is
    accepted; rtol sets the Newton tolerance only)."""
    y = np.array(y0, dtype=float)
    ws, rc, ctrl = radau5.workspace(y.size)
    ctrl[radau5.S_FIXED] = 1.0
    Yd = np.zeros((nsteps, thetas.size, y.size))
    hs = np.zeros(nsteps)
    bad = steps_w(problems, args, y, h, nsteps, rtol, thetas, Yd, ws, rc, ctrl, hs)
    return bad, y, Yd, hs, ws, rc, ctrl


def test_api_mirrors_the_explicit_methods():
    for name in ("R_T", "R_H", "R_NEV", "R_RUNMIN", "R_DE0", "R_STEPS", "R_STARTED"):
        assert getattr(radau5, name) == getattr(dopri5, name)
    ws, rc, ctrl = radau5.workspace(3, 1)
    assert ws.shape == (radau5.ws_rows(3), 3) and rc.shape == (radau5.RC_ROWS, 3)
    assert ctrl.shape == (radau5.CTRL_SIZE,) and ctrl[radau5.S_M1] == 1.0
    assert ctrl[radau5.S_STIFF] == 0.0 and ctrl[radau5.S_FIRST] == 1.0
    assert radau5.driver_state().shape == dopri5.driver_state().shape
    # the transformation of A^-1: real eigenvalue gamma, complex pair alpha +- i beta
    assert radau5.GAMMA == pytest.approx(3.637834252744496)
    assert radau5.ALPHA == pytest.approx(2.6810828736277523)
    assert radau5.BETA == pytest.approx(3.0504301992474105)


def test_order_five_with_fixed_steps():
    """Halving h divides the error at the step ends by about 2^5 (superconvergence of the
    collocation method), and inside the steps (the collocation polynomial, stage order 3) by
    about 2^4."""
    thetas = np.array([0.13, 0.37, 0.5, 0.71, 0.94])
    args = np.array([float(RICCATI)])
    end, inside = [], []
    for h in (0.125, 0.0625, 0.03125):
        nsteps = int(round(3.0 / h))
        bad, y, Yd, hs, *_ = fixed(args, [1.0], h, nsteps, thetas)
        assert bad == 0 and np.all(hs == h)
        t = (np.arange(nsteps)[:, None] + thetas[None, :]) * h
        end.append(abs(y[0] - 1.0 / (1.0 + 9.0)))
        inside.append(np.max(np.abs(Yd[:, :, 0] - 1.0 / (1.0 + t**2))))
    order_end = np.log2(np.array(end[:-1]) / end[1:])
    order_inside = np.log2(np.array(inside[:-1]) / inside[1:])
    assert np.all(order_end > 4.6), order_end
    assert np.all(order_inside > 3.7), order_inside
    assert end[-1] < 1e-11


def test_tolerance_proportionality():
    """The global error follows rtol (RADAU5's transformed tolerance: about a factor 10^3 for
    10^3 in rtol) and the cost grows slowly: the error estimate is O(h^4) against the
    transformed tolerance 0.1 rtol^(2/3), so the steps grow as rtol^(-1/6), a factor 10 for
    10^6 in rtol (bounded here by 2.5 and 20, the theory's factor with a margin of two either
    way for the Newton iterations per step, which fall as the steps shrink)."""
    args = np.array([float(OSCILLATOR)])
    exact = np.array([np.cos(20.0), -np.sin(20.0)])
    errors, nfev = [], []
    for rtol in (1e-4, 1e-7, 1e-10):
        status, Y, stats, _ = run(args, np.array([1.0, 0.0]), np.array([0.0, 20.0]), rtol,
                                  1e-2 * rtol)  # fmt: skip
        assert status == base.OK and stats[4] == 20.0
        errors.append(np.max(np.abs(Y[-1] - exact)))
        nfev.append(stats[2])
    assert 30.0 < errors[0] / errors[1] < 3e4 and 30.0 < errors[1] / errors[2] < 3e4, errors
    assert errors[-1] < 1e-8
    assert 2.5 * nfev[0] < nfev[2] < 20 * nfev[0], nfev


def test_dense_output_between_steps():
    """Many output times inside every step: the closed form to about the tolerance; the
    functional used for the section events agrees with c . dense at the step ends, has the
    slope h c . f there, and its extremum is located to the method's accuracy."""
    args = np.array([float(OSCILLATOR)])
    t_eval = np.linspace(0.0, 20.0, 2001)
    status, Y, stats, _ = run(args, np.array([1.0, 0.0]), t_eval, 1e-9, 1e-11)
    # steps are not cut at the 2001 output times: about 400 (rtol^(-1/6) from the 59 of
    # rtol 1e-4), bounded at twice that
    assert status == base.OK and stats[0] < 800
    exact = np.stack([np.cos(t_eval), -np.sin(t_eval)], axis=-1)
    assert np.max(np.abs(Y - exact)) < 2e-8
    # fixed steps of 0.35: the 7th, over [2.1, 2.45], holds the minimum of cos t - sin t
    h, t_old = 0.35, 2.1
    bad, y, Yd, hs, ws, rc, ctrl = fixed(args, [1.0, 0.0], h, 7, np.array([0.0]), rtol=1e-10)
    assert bad == 0
    y_old = Yd[6, 0]  # the collocation polynomial at theta = 0 is the old state
    assert y_old == pytest.approx([np.cos(t_old), -np.sin(t_old)], abs=5e-6)
    c = np.array([1.0, 1.0])
    coef = np.zeros(radau5.COEF_SIZE)
    radau5.dense_functional(rc, c, coef)
    out = np.zeros(2)
    for theta in (0.0, 1.0):
        radau5.dense(rc, theta, out)
        assert radau5.functional_value(coef, theta)[0] == pytest.approx(c @ out, abs=1e-13)
    f_old = np.array([y_old[1], -y_old[0]])
    assert radau5.functional_value(coef, 0.0)[1] == pytest.approx(h * c @ f_old, abs=1e-14)
    assert radau5.functional_value(coef, 1.0)[1] == pytest.approx(h * c @ ws[radau5.K1],
                                                                  abs=1e-10)  # fmt: skip
    d = 1e-6
    slope = radau5.functional_value(coef, 0.4 + d)[0] - radau5.functional_value(coef, 0.4 - d)[0]
    assert radau5.functional_value(coef, 0.4)[1] == pytest.approx(slope / (2 * d), rel=1e-6)
    th, v = radau5.locate_extremum(coef, 0.0, 1.0)
    assert abs(radau5.functional_value(coef, th)[1]) < 1e-12
    assert t_old + th * h == pytest.approx(0.75 * np.pi, abs=5e-6)
    assert v == pytest.approx(-np.sqrt(2.0), abs=5e-6)
    # the slope of the collocation cubic alone (quadratic through the stage slopes) would
    # place the extremum ~100 times further off
    coef[4] = 0.0
    th3, _ = radau5.locate_extremum(coef, 0.0, 1.0)
    assert abs(t_old + th3 * h - 0.75 * np.pi) > 20 * abs(t_old + th * h - 0.75 * np.pi)


def _linear_system():
    """A = S B S^-1 with a fast real mode (-1e6) and a slow damped oscillation (-0.5 +- 2i)."""
    S = np.array([[1.0, 0.3, -0.2], [0.5, 1.0, 0.4], [-0.3, 0.2, 1.0]])
    B = np.array([[-1e6, 0.0, 0.0], [0.0, -0.5, 2.0], [0.0, -2.0, -0.5]])
    Si = np.linalg.inv(S)
    A = S @ B @ Si

    def exact(t, y0):
        x0 = Si @ y0
        e = np.exp(-0.5 * t)
        x = np.array([0.0 if 1e6 * t > 700 else x0[0] * np.exp(-1e6 * t),
                      e * (np.cos(2 * t) * x0[1] + np.sin(2 * t) * x0[2]),
                      e * (-np.sin(2 * t) * x0[1] + np.cos(2 * t) * x0[2])])  # fmt: skip
        return S @ x

    return A, Si, exact


def test_stiff_linear_system_is_damped_in_large_steps():
    """L-stability: the mode at -1e6 is gone after the first steps and never comes back as an
    oscillation (its coordinate stays at round-off at every output time), while the steps
    grow to h |lambda| ~ 1e5 and the slow mode follows the closed form and scipy's Radau."""
    from scipy.integrate import solve_ivp

    A, Si, exact = _linear_system()
    args = np.concatenate([[float(LINEAR)], A.ravel()])
    y0 = np.array([1.0, 0.0, 1.0])
    t_eval = np.concatenate([[0.0], np.logspace(-5, 1, 61)])
    status, Y, stats, ctrl = run(args, y0, t_eval, 1e-7, 1e-9)
    assert status == base.OK
    ref = np.array([exact(t, y0) for t in t_eval])
    assert np.max(np.abs(Y - ref)) < 1e-6
    fast = (Y @ Si.T)[:, 0]
    assert np.max(np.abs(fast[t_eval >= 1e-4])) < 1e-9
    # the steps follow the slow mode: 10 time units in a few hundred steps, h |lambda| ~ 4e4
    assert stats[0] < 400, stats
    assert 10.0 / stats[0] * 1e6 > 2e4
    sp = solve_ivp(lambda t, y: A @ y, (0.0, 10.0), y0, method="Radau", rtol=1e-7, atol=1e-9,
                   jac=lambda t, y: A, t_eval=t_eval)  # fmt: skip
    assert np.max(np.abs(Y - sp.y.T)) < 2e-6


def _vdp_sections(mu, rtol, chunk=10**6):
    ws, rc, ctrl = radau5.workspace(2, 1)  # y0' = y1 exactly: the top row of J is [0, 1]
    rs = radau5.driver_state()
    ev = np.zeros((64, 3))
    y = np.array([2.0, 0.0])
    y_sec, out, coef = np.zeros(2), np.zeros(5), np.zeros(radau5.COEF_SIZE)
    args = np.array([float(VDP), mu])
    status = sections.RUNNING
    while status == sections.RUNNING:
        status = sections_w(
            problems, args, y, ws, rc, ctrl, rs, np.array([1.0, 0.0]), ev, 3e4, rtol,
            rtol * 1e-2, np.inf, chunk, 1e-7, 6, 1e-4, 1e-10, y_sec, out, coef,
        )  # fmt: skip
    return status, ev[: int(rs[radau5.R_NEV])], y_sec, out, rs, ctrl


def test_van_der_pol_mu_1000_limit_cycle():
    """run_sections settles on the relaxation cycle of mu = 1000: period and amplitude against
    scipy's Radau at rtol 1e-12, in a few thousand steps (an explicit method would need
    ~1e7: its stable step is ~1/mu^... at the slow branches, where |lambda| ~ 2 mu)."""
    status, ev, y_sec, out, rs, ctrl = _vdp_sections(1000.0, 1e-9)
    assert status == sections.PERIODIC and out[0] == 1
    assert out[1] == pytest.approx(VDP_PERIOD, rel=1e-7)
    assert ev[-1, sections.EV_MAX] == pytest.approx(VDP_AMPLITUDE, rel=1e-8)
    assert ev[-1, sections.EV_MIN] == pytest.approx(-VDP_AMPLITUDE, rel=1e-8)
    assert y_sec == pytest.approx([VDP_AMPLITUDE, 0.0], abs=1e-6)
    assert rs[radau5.R_STEPS] < 2e4
    # Jacobians are reused: far fewer than steps, and no more factorizations than steps
    # plus rejections
    assert ctrl[radau5.S_NJAC] < 0.7 * rs[radau5.R_STEPS]
    assert ctrl[radau5.S_NDEC] <= rs[radau5.R_STEPS] + ctrl[radau5.S_NREJ] + 1


def test_robertson():
    """Robertson's reaction over 4e5 time units (eigenvalues down to -1e4 and a component of
    size 1e-8): against scipy's Radau at rtol 1e-13, with the mass conserved."""
    args = np.array([float(ROBERTSON)])
    t_eval = np.array([0.0, 0.4, 4.0, 40.0, 400.0, 4e3, 4e4, 4e5])
    status, Y, stats, _ = run(args, np.array([1.0, 0.0, 0.0]), t_eval, 1e-8, 1e-14)
    assert status == base.OK
    assert Y[3] == pytest.approx(ROBERTSON_40, rel=1e-6)
    assert Y[-1] == pytest.approx(ROBERTSON_4E5, rel=1e-6)
    assert np.max(np.abs(Y.sum(axis=1) - 1.0)) < 1e-12
    assert stats[0] < 1000


def test_a_stage_the_kernel_cannot_evaluate_rejects_the_step():
    """A trial step of 1.0 sends the stages to y < 0 (the Newton iterate overshoots): the
    step is rejected and shortened, not failed, and the step taken is accurate."""
    ws, rc, ctrl = radau5.workspace(1)
    y = np.array([1.0])
    hs = np.zeros(1)
    args = np.array([float(POSITIVE)])
    bad = steps_w(problems, args, y, 1.0, 1, 1e-8, np.zeros(0), np.zeros((1, 0, 1)), ws, rc,
                  ctrl, hs)  # fmt: skip
    assert bad == 0
    assert 0.0 < hs[0] < 0.5 and ctrl[radau5.S_NREJ] >= 1
    assert y[0] == pytest.approx(np.exp(-50.0 * hs[0]), rel=1e-6)


# ----------------------------------------------------------------------------------------
# the pipe: the stiff case (alpha = 0.1, N = 10, U = 12, uniform, P = 0, cantilever basis)

FIGURES = ("theta_tip_max_deg", "period", "sigma_max", "eta_tip_max", "zeta_tip_min")


def _stiff_case(integrator, rtol=1e-8):
    from hmspipe import simulate
    from hmspipe.params import Field, Numerics, Pattern, Pipe

    return simulate(Pipe(alpha=0.1), Field(), Pattern(),
                    Numerics(modes=10, integrator=integrator, rtol=rtol), U=12.0)  # fmt: skip


def test_pipe_stiff_case_radau5_and_the_auto_hand_over():
    """'radau' runs radau5 from the start, 'auto' hands over to it from DOP853 when stiffness
    is detected (continuing the explicit driver's state); both agree to ~1e-6, and radau5 is
    fast (a few thousand steps to the settled cycle)."""
    from hmspipe import kernels, steady
    from hmspipe.galerkin import PipeModel
    from hmspipe.params import Field, Numerics, Pattern, Pipe, SettleOptions

    a = _stiff_case("radau")
    b = _stiff_case("auto")
    assert a.status == b.status == "periodic"
    assert (a.integrator, b.integrator) == ("radau", "dop853+radau")
    assert b.stiff_switch and not a.stiff_switch
    assert a.steps < 5000 and a.evaluations < 60000
    for k in FIGURES:
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-6), k
    # the run lands on radau5 (numba), not on scipy's Radau
    model = PipeModel(Pipe(alpha=0.1), Field(), Pattern(), Numerics(modes=10))
    n = model.modes
    c = np.concatenate([model.tip.phi[:, 0], np.zeros(n)])
    opts = SettleOptions()
    y0 = steady._first_mode_start(model, opts.perturbation_deg)
    run = kernels.settle(model.rhs_args(12.0), y0, c, "auto", 1e-8, 1e-10, 2000.0, opts)
    assert run.stiff_switch and run.method == "radau5" and run.problem is None
    assert run.status == sections.PERIODIC


@pytest.mark.slow
def test_pipe_stiff_case_agrees_with_dop853_and_scipy_radau():
    """At rtol 1e-8 the figures of radau5 agree with the explicit DOP853 path (stability-bound
    steps, far more accurate than asked) and scipy's Radau to ~1e-6."""
    a = _stiff_case("radau")
    ref = _stiff_case("dop853")
    sp = _stiff_case("scipy_radau")
    assert a.status == ref.status == sp.status == "periodic"
    assert sp.integrator == "scipy_radau" and not ref.stiff_switch
    for k in FIGURES:
        assert getattr(a, k) == pytest.approx(getattr(ref, k), rel=1e-6), k
        assert getattr(a, k) == pytest.approx(getattr(sp, k), rel=1e-6), k
    assert a.evaluations < 0.5 * sp.evaluations


def test_the_settled_cycle_from_the_run_s_own_record_is_the_one_a_second_integration_gives():
    """radau5 keeps the dense output of the steps since the last section, so the settled
    period is sampled without integrating it again (kernels.last_cycle): its states at 64
    phases against a separate integration of the next period from the section state
    (kernels.sample, a fresh step sequence) agree to the settling tolerance, both ends are
    the section state, and an explicit run (no record) falls back to None."""
    from hmspipe import kernels, steady
    from hmspipe.galerkin import PipeModel
    from hmspipe.params import Field, Numerics, Pattern, Pipe, SettleOptions

    model = PipeModel(Pipe(), Field(P=40.0), Pattern(), Numerics(modes=8, basis="legendre"))
    n, args = model.modes, model.rhs_args(14.0)
    c = np.concatenate([model.tip.phi[:, 0], np.zeros(n)])
    opts = SettleOptions(tol=1e-7)
    y0 = steady._first_mode_start(model, opts.perturbation_deg)
    run = kernels.settle(args, y0, c, "radau", 1e-9, 1e-9, 2000.0, opts)
    assert run.status == sections.PERIODIC and int(run.out[0]) == 1
    T, t_sec = float(run.out[1]), float(run.out[4])
    phase = np.linspace(0.0, 1.0, 65)
    mine = kernels.last_cycle(run, t_sec - T + T * phase)
    other = kernels.sample(run, args, run.y_sec, t_sec + T * phase, "radau", 1e-9, 1e-9)
    scale = np.max(np.abs(other), axis=0)
    assert np.max(np.abs(mine - other) / scale) < 1e-6
    assert np.max(np.abs(mine[-1] - run.y_sec) / scale) < 1e-12
    assert 0.0 < np.max(np.abs(mine[0] - mine[-1]) / scale) < 1e-5  # the cycle closes
    explicit = kernels.settle(args, y0, c, "dopri5", 1e-9, 1e-9, 2000.0, opts)
    assert kernels.last_cycle(explicit, t_sec - T + T * phase) is None
