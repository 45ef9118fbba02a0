"""The analytic Jacobian of the Galerkin right-hand side (rhs.pipe_jacobian) against central
differences of the kernel itself, on states that exercise every term: large rotations, fast
motion (the theta_t^2 and Coriolis terms), inclined and antiparallel fields, graded and
uniform magnetization, both bases, one-panel and panel-by-panel grids, N up to 24."""

import numpy as np
import pytest

from hmspipe.galerkin import PipeModel
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.rhs import pipe_jacobian, pipe_rhs

CASES = [
    # (P, angle, n, basis, modes, quadrature, tip rotation in deg, U)
    (0.0, 0.0, None, "cantilever", 4, None, 30.0, 5.0),
    (40.0, 0.0, None, "cantilever", 4, None, 95.0, 14.0),
    (40.0, 0.0, 5.0, "cantilever", 6, None, 120.0, 12.0),
    (40.0, 0.7, 2.0, "cantilever", 8, None, 80.0, 10.0),
    (-40.0, 0.0, None, "cantilever", 5, None, 150.0, 8.0),
    (10.0, -np.pi / 6, 1.0, "cantilever", 8, 160, 60.0, 11.0),
    (40.0, 0.0, None, "legendre", 12, None, 90.0, 14.0),
    (40.0, 0.3, 5.0, "legendre", 16, None, 170.0, 16.0),
    (80.0, 0.0, 3.0, "legendre", 16, 200, 45.0, 9.0),
    (40.0, np.pi / 2, None, "legendre", 20, None, 110.0, 14.0),
    (0.0, 0.0, None, "legendre", 24, None, 60.0, 7.0),
    (40.0, 0.0, 5.0, "legendre", 24, None, 200.0, 20.0),
]


def state(model, deg, rng):
    """A post-flutter-like shape with the tip at deg, plus noise, and a fast random motion."""
    n = model.modes
    p = (-0.4) ** np.arange(n) / np.arange(1, n + 1)
    p = p * np.deg2rad(deg) / (p @ model.tip.phi[:, 0]) + 0.05 * rng.normal(size=n)
    return np.concatenate([p, 3.0 * rng.normal(size=n)])


def central_differences(args, y):
    n = y.size
    J, fp, fm = np.empty((n, n)), np.empty(n), np.empty(n)
    for j in range(n):
        h = 1e-5 * max(1.0, abs(y[j]))
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        assert pipe_rhs(0.0, yp, args, fp) and pipe_rhs(0.0, ym, args, fm)
        J[:, j] = (fp - fm) / (2.0 * h)
    return J


@pytest.mark.parametrize(("P", "angle", "n", "basis", "modes", "points", "deg", "U"), CASES)
def test_analytic_jacobian_equals_central_differences(P, angle, n, basis, modes, points, deg, U):
    """Central differences at h = 1e-5 are accurate to about h^2 |f'''| ~ 1e-9 of the largest
    entry here; 1e-7 leaves a margin of a hundred for a state where f''' is large."""
    model = PipeModel(
        Pipe(), Field(P=P, angle=angle), Pattern(n),
        Numerics(modes=modes, basis=basis, quadrature=points),
    )  # fmt: skip
    args = model.rhs_args(U)
    y = state(model, deg, np.random.default_rng(modes))
    dy, J = np.empty(y.size), np.empty((y.size, y.size))
    assert pipe_jacobian(0.0, y, args, dy, J)
    f = np.empty(y.size)
    pipe_rhs(0.0, y, args, f)
    np.testing.assert_array_equal(dy, f)
    Jfd = central_differences(args, y)
    assert np.abs(J - Jfd).max() <= 1e-7 * np.abs(Jfd).max()


def test_the_analytic_jacobian_error_against_differences_falls_as_h_squared():
    """The difference between the analytic Jacobian and central differences is the
    differences' own truncation error: it falls a hundredfold when h falls tenfold (until
    round-off), which a wrong term of the Jacobian would not do."""
    model = PipeModel(Pipe(), Field(P=40.0), Pattern(5.0), Numerics(modes=6))
    args = model.rhs_args(12.0)
    y = state(model, 120.0, np.random.default_rng(1))
    dy, J = np.empty(y.size), np.empty((y.size, y.size))
    pipe_jacobian(0.0, y, args, dy, J)
    errors = []
    for h in (1e-2, 1e-3):
        Jfd = np.empty_like(J)
        fp, fm = np.empty(y.size), np.empty(y.size)
        for j in range(y.size):
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            pipe_rhs(0.0, yp, args, fp)
            pipe_rhs(0.0, ym, args, fm)
            Jfd[:, j] = (fp - fm) / (2.0 * h)
        errors.append(np.abs(J - Jfd).max())
    assert 50.0 < errors[0] / errors[1] < 200.0
