"""DOP853 against closed-form solutions and known constants, not against snapshots of itself:
convergence order 8 (fixed steps) and tolerance proportionality, the 7th-order dense output,
the van der Pol limit cycle located by run_sections, and Hairer's stiffness test."""

import numpy as np
import pytest
from numba import njit

from hmspipe.integrate import base, dop853, dopri5, sections

# van der Pol, mu = 1: period and amplitude of the limit cycle (e.g. scipy's DOP853 at
# rtol 1e-13 gives 6.663286859323136 and 2.008619860874837)
VDP_PERIOD = 6.66328685932313
VDP_AMPLITUDE = 2.00861986087484


@njit
def oscillator(t, y, args, dy):
    dy[0] = y[1]
    dy[1] = -y[0]
    return True


@njit
def riccati(t, y, args, dy):
    """y' = -2 t y^2, y(0) = 1: y = 1 / (1 + t^2) (nonlinear and non-autonomous)."""
    dy[0] = -2.0 * t * y[0] * y[0]
    return True


@njit
def van_der_pol(t, y, args, dy):
    dy[0] = y[1]
    dy[1] = args[0] * (1.0 - y[0] * y[0]) * y[1] - y[0]
    return True


@njit
def relaxation(t, y, args, dy):
    """y' = -lambda (y - cos t): stiff for lambda = 1e4."""
    dy[0] = -args[0] * (y[0] - np.cos(t))
    return True


@njit
def solve853(f, args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl):
    return dop853.solve(
        f, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl
    )


@njit
def solve5(f, args, t0, y0, t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl):
    return dopri5.solve(
        f, args, t0, y0.copy(), t_eval, rtol, atol, h_max, max_steps, Y, stats, ws, rc, ctrl
    )


@njit
def sections853(
    f, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
    decay_amp, still_tol, y_sec, out, coef,
):  # fmt: skip
    return dop853.run_sections(
        f, args, y, ws, rc, ctrl, rs, c, ev, t_max, rtol, atol, h_max, chunk, tol, min_cycles,
        decay_amp, still_tol, y_sec, out, coef, np.zeros(1), np.zeros((0, 1, 1)), np.zeros((0, 2)),
    )  # fmt: skip


@njit
def fixed_steps(f, args, y, h, nsteps, thetas, Yd, ws, rc, ctrl):
    """nsteps steps of size h from t = 0 (tolerances so loose that every step is accepted as
    tried), dense output at t_k + theta h into Yd[k]; returns the number of bad steps."""
    f(0.0, y, args, ws[dop853.K1])
    t = 0.0
    bad = 0
    for k in range(nsteps):
        st, hu, _ = dop853.step(f, args, t, y, h, h, 0.0, 1e6, 1e6, ws, rc, ctrl)
        if st != base.OK or hu != h or not dop853.prepare_dense(f, args, t, h, y, ws, rc, ctrl):
            bad += 1
        for j in range(thetas.size):
            dop853.dense(rc, thetas[j], Yd[k, j])
        t += h
    return bad


def run(module, solver, f, args, y0, t_eval, rtol, atol, h_max=np.inf):
    ws, rc, ctrl = module.workspace(y0.size)
    Y = np.zeros((t_eval.size, y0.size))
    stats = np.zeros(5)
    status = solver(f, args, 0.0, y0, t_eval, rtol, atol, h_max, 10**6, Y, stats, ws, rc, ctrl)
    return status, Y, stats


def oscillator_exact(t):
    t = np.asarray(t)
    return np.stack([np.cos(t), -np.sin(t)], axis=-1)


def sections_vdp(mu, y0, chunk, rtol=1e-10):
    """run_sections on van der Pol with e = y0, called until it stops."""
    ws, rc, ctrl = dop853.workspace(2)
    rs = dop853.driver_state()
    ev = np.zeros((64, 3))
    y = np.array(y0, dtype=float)
    y_sec, out, coef = np.zeros(2), np.zeros(5), np.zeros(dop853.COEF_SIZE)
    status = sections.RUNNING
    calls = 0
    while status == sections.RUNNING and calls < 10**4:
        status = sections853(
            van_der_pol, np.array([mu]), y, ws, rc, ctrl, rs, np.array([1.0, 0.0]), ev, 300.0,
            rtol, rtol * 1e-2, np.inf, chunk, 1e-8, 6, 1e-4, 1e-10, y_sec, out, coef,
        )  # fmt: skip
        calls += 1
    return status, ev[: int(rs[dop853.R_NEV])], y_sec, out, rs, ctrl, calls


def test_api_mirrors_dopri5():
    for name in ("S_FACOLD", "S_REJECTED", "S_NEVAL", "S_NREJ", "S_IASTI", "S_NONSTI", "S_STIFF"):
        assert getattr(dop853, name) == getattr(dopri5, name)
    for name in ("R_T", "R_H", "R_NEV", "R_RUNMIN", "R_DE0", "R_STEPS", "R_STARTED"):
        assert getattr(dop853, name) == getattr(dopri5, name)
    ws, rc, ctrl = dop853.workspace(3)
    assert ws.shape == (dop853.WS_ROWS, 3) and rc.shape == (dop853.RC_ROWS, 3)
    assert ctrl.shape == (dop853.CTRL_SIZE,) and ctrl[dop853.S_FACOLD] == 1e-4
    assert dop853.driver_state().shape == dopri5.driver_state().shape


def test_order_eight_with_fixed_steps():
    """Halving h divides the error at the end and of the dense output by about 2^8."""
    thetas = np.array([0.13, 0.37, 0.5, 0.71, 0.94])
    end, inside = [], []
    for h in (0.5, 0.25, 0.125):
        nsteps = int(round(3.0 / h))
        ws, rc, ctrl = dop853.workspace(1)
        y = np.array([1.0])
        Yd = np.zeros((nsteps, thetas.size, 1))
        assert fixed_steps(riccati, np.zeros(1), y, h, nsteps, thetas, Yd, ws, rc, ctrl) == 0
        t = (np.arange(nsteps)[:, None] + thetas[None, :]) * h
        end.append(abs(y[0] - 1.0 / (1.0 + 9.0)))
        inside.append(np.max(np.abs(Yd[:, :, 0] - 1.0 / (1.0 + t**2))))
    order_end = np.log2(np.array(end[:-1]) / end[1:])
    order_inside = np.log2(np.array(inside[:-1]) / inside[1:])
    assert np.all(order_end > 7.3), order_end
    assert np.all(order_inside > 7.0), order_inside
    assert end[-1] < 1e-11 and inside[-1] < 1e-10


def test_dense_functional_matches_dense_output():
    """On the step [2.1, 2.8] of the oscillator: functional_value is c . dense(theta), its
    slope is h c . f at both ends, and locate_extremum finds the minimum of cos t - sin t at
    t = 3 pi / 4."""
    ws, rc, ctrl = dop853.workspace(2)
    y = np.array([1.0, 0.0])
    h, t_old = 0.7, 2.1
    Yd = np.zeros((4, 1, 2))
    assert fixed_steps(oscillator, np.zeros(1), y, h, 4, np.array([0.5]), Yd, ws, rc, ctrl) == 0
    c = np.array([1.0, 1.0])
    coef = np.zeros(dop853.COEF_SIZE)
    dop853.dense_functional(rc, c, coef)
    out = np.zeros(2)
    for theta in (0.0, 0.2, 0.55, 1.0):
        dop853.dense(rc, theta, out)
        v, _ = dop853.functional_value(coef, theta)
        assert v == pytest.approx(c @ out, abs=1e-14)
        assert out == pytest.approx(oscillator_exact(t_old + h * theta), abs=1e-7)
    assert dop853.functional_value(coef, 0.0)[1] == pytest.approx(h * c @ ws[dop853.K1OLD])
    assert dop853.functional_value(coef, 1.0)[1] == pytest.approx(h * c @ ws[dop853.K1])
    d = 1e-6
    slope = dop853.functional_value(coef, 0.4 + d)[0] - dop853.functional_value(coef, 0.4 - d)[0]
    assert dop853.functional_value(coef, 0.4)[1] == pytest.approx(slope / (2 * d), rel=1e-6)
    th, v = dop853.locate_extremum(coef, 0.0, 1.0)
    assert abs(dop853.functional_value(coef, th)[1]) < 1e-12
    assert t_old + th * h == pytest.approx(0.75 * np.pi, abs=2e-6)  # h = 0.7, loose tolerances
    assert v == pytest.approx(-np.sqrt(2.0), abs=1e-7)


@pytest.mark.slow
def test_tolerance_proportionality_and_cost():
    """Global error follows rtol (about 10^3 per 10^3 of rtol), is below 1e-9 at rtol 1e-10,
    and DOP853 needs fewer evaluations than DOPRI5 at rtol 1e-8."""
    y0 = np.array([1.0, 0.0])
    t_eval = np.array([0.0, 20.0])
    exact = oscillator_exact(20.0)
    errors = []
    for rtol in (1e-4, 1e-7, 1e-10):
        status, Y, stats = run(
            dop853, solve853, oscillator, np.zeros(1), y0, t_eval, rtol, 1e-2 * rtol
        )
        assert status == base.OK and stats[4] == 20.0
        errors.append(np.max(np.abs(Y[-1] - exact)))
    assert errors[0] / errors[1] > 100.0 and errors[1] / errors[2] > 100.0, errors
    assert errors[-1] < 1e-9
    _, _, s853 = run(dop853, solve853, oscillator, np.zeros(1), y0, t_eval, 1e-8, 1e-10)
    _, _, s5 = run(dopri5, solve5, oscillator, np.zeros(1), y0, t_eval, 1e-8, 1e-10)
    assert s853[2] < 0.5 * s5[2], (s853[2], s5[2])


def test_dense_output_is_lazy_and_accurate():
    """Many t_eval inside every step: the closed form to about the tolerance, and 3 more
    evaluations per step than without (no dense output when only the end is asked for)."""
    y0 = np.array([1.0, 0.0])
    t_eval = np.linspace(0.0, 20.0, 2001)
    status, Y, stats = run(dop853, solve853, oscillator, np.zeros(1), y0, t_eval, 1e-10, 1e-12)
    assert status == base.OK
    assert np.max(np.abs(Y - oscillator_exact(t_eval))) < 1e-9
    _, Y1, plain = run(dop853, solve853, oscillator, np.zeros(1), y0, t_eval[[0, -1]], 1e-10, 1e-12)
    assert plain[0] == stats[0] and np.array_equal(Y1[-1], Y[-1])
    assert plain[2] == 1 + 12 * plain[0] + 11 * plain[1]
    # every step but possibly the last (the end point needs no dense output) had t_eval inside
    dense_steps = (stats[2] - plain[2]) / 3
    assert dense_steps in (stats[0] - 1, stats[0]), (dense_steps, stats[0])


@pytest.mark.slow
def test_van_der_pol_limit_cycle():
    """run_sections settles on the mu = 1 cycle: period and extrema of y0 on the dense output,
    y_sec at the maximum (y0' = y1 = 0 there); resuming in small chunks changes nothing."""
    status, ev, y_sec, out, rs, ctrl, _ = sections_vdp(1.0, [0.5, 0.0], 10**6)
    assert status == sections.PERIODIC
    assert out[0] == 1
    assert out[1] == pytest.approx(VDP_PERIOD, abs=1e-6)
    assert ev[-1, sections.EV_T] - ev[-2, sections.EV_T] == pytest.approx(VDP_PERIOD, abs=1e-6)
    assert ev[-1, sections.EV_MAX] == pytest.approx(VDP_AMPLITUDE, abs=1e-6)
    assert ev[-1, sections.EV_MIN] == pytest.approx(-VDP_AMPLITUDE, abs=1e-6)
    assert y_sec == pytest.approx([VDP_AMPLITUDE, 0.0], abs=1e-6)
    assert out[4] == ev[-1, sections.EV_T]
    # dense output (3 evaluations) only on the steps where y1 = y0' changes sign: about
    # one maximum and one minimum per event
    steps, rejected = rs[dop853.R_STEPS], ctrl[dop853.S_NREJ]
    extra = ctrl[dop853.S_NEVAL] - 12 * steps - 11 * rejected
    assert extra % 3 == 0 and abs(extra / 3 - 2 * len(ev)) <= 1, (extra, len(ev))
    chunked = sections_vdp(1.0, [0.5, 0.0], 37)
    # a call takes at most 37 accepted steps: the run was resumed that many times at least
    assert chunked[0] == status and chunked[6] >= max(2, chunked[4][dop853.R_STEPS] / 37)
    assert np.array_equal(chunked[1], ev) and np.array_equal(chunked[2], y_sec)


def test_stiffness_is_detected():
    """Hairer's test: van der Pol at mu = 1000 stops run_sections with STIFF, and the stiff
    relaxation y' = -1e4 (y - cos t) raises the flag in solve (the step is stability bound)."""
    status, *_, ctrl, _ = sections_vdp(1000.0, [2.0, 0.0], 10**6, rtol=1e-6)
    assert status == base.STIFF and ctrl[dop853.S_STIFF] == 1.0
    args = np.array([1e4])
    status, Y, stats = run(
        dop853, solve853, relaxation, args, np.array([1.0]), np.array([0.0, 1.0]), 1e-6, 1e-8
    )
    assert status == base.OK and stats[3] == 1.0
    # the stable steps of an explicit method: h |lambda| at DOP853's stability limit on the
    # negative real axis, |R(-z)| = 1 at z = 6.39
    assert 1e4 / stats[0] == pytest.approx(6.39, rel=0.1)
    lam = args[0]
    exact = (lam**2 * np.cos(1.0) + lam * np.sin(1.0) + np.exp(-lam)) / (lam**2 + 1.0)
    assert Y[-1, 0] == pytest.approx(exact, rel=1e-6)
    # not flagged on the non-stiff oscillator
    *_, stats = run(
        dop853,
        solve853,
        oscillator,
        np.zeros(1),
        np.array([1.0, 0.0]),
        np.array([0.0, 50.0]),
        1e-6,
        1e-8,
    )
    assert stats[3] == 0.0


@njit
def decay_defined_for_positive_y(t, y, args, dy):
    """y' = -50 y, a kernel that cannot be evaluated at y < 0 (as the pipe's fails where its
    mass matrix is not positive definite): only a too-long trial step gets there."""
    if y[0] < 0.0:
        return False
    dy[0] = -50.0 * y[0]
    return True


@njit
def one_step853(f, args, y, h, ws, rc, ctrl):
    f(0.0, y, args, ws[dop853.K1])
    return dop853.step(f, args, 0.0, y, h, 10.0, 1e-12, 1e-8, 1e-10, ws, rc, ctrl)


@njit
def one_step5(f, args, y, h, ws, rc, ctrl):
    f(0.0, y, args, ws[dopri5.K1])
    return dopri5.step(f, args, 0.0, y, h, 10.0, 1e-12, 1e-8, 1e-10, ws, rc, ctrl)


@pytest.mark.parametrize(("method", "one_step"), [(dop853, one_step853), (dopri5, one_step5)])
def test_a_stage_the_kernel_cannot_evaluate_rejects_the_step(method, one_step):
    """A trial step of 1.0 sends the stages to y < 0: the step is rejected and shortened, not
    failed, and the step taken is accurate (closed form exp(-50 h))."""
    y = np.array([1.0])
    ws, rc, ctrl = method.workspace(1)
    status, h_used, _ = one_step(decay_defined_for_positive_y, np.zeros(1), y, 1.0, ws, rc, ctrl)
    assert status == base.OK
    assert 0.0 < h_used < 0.1 and ctrl[method.S_NREJ] >= 1
    assert y[0] == pytest.approx(np.exp(-50.0 * h_used), rel=1e-7)
