"""Design of the magnetization (hmspipe.design, issue 22): the exact gradient of U_cr against
central differences of a U_cr refined far below their step, the family against closed forms,
and the optimum against feasible points it must beat (uniform, 1 - s^n inside the family)
and against every feasible perturbation of it."""

import json

import numpy as np
import pytest
from scipy.optimize import brentq

from hmspipe import Field, Numerics, Pattern, Pipe
from hmspipe.cli import main
from hmspipe.design import Bernstein, evaluate, optimize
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
    g = evaluate(Pipe(), field, NUM, fam, c).gradient
    h = 1e-4
    for k in range(fam.size):
        e = np.zeros(fam.size)
        e[k] = h
        fd = (_ucr(c + e, fam, field) - _ucr(c - e, fam, field)) / (2.0 * h)
        assert abs(g[k] - fd) <= 1e-6 * max(abs(fd), 1e-2 * np.max(np.abs(g))), (k, g[k], fd)


@pytest.mark.slow
def test_the_optimum_beats_every_feasible_point_it_must_and_is_stationary():
    """P = 40, 8 coefficients: the optimum's U_cr is not below uniform's nor 1 - s^6's (both
    in the family), its projected gradient vanishes, and no feasible step from it along a
    random direction raises U_cr beyond second order."""
    fam = Bernstein(7)
    field = Field(P=40.0)
    d = optimize(Pipe(), field, NUM, coefficients=8, starts=2)
    best = d.best
    u6 = LinearStability(Pipe(), field, Pattern(6.0), NUM).critical_flow_velocity().U_cr
    assert best.U_cr >= max(d.uniform, u6) - 1e-9
    assert d.certificate < 1e-5
    rng = np.random.default_rng(0)
    for _ in range(4):
        step = rng.normal(size=fam.size)
        step[best.c <= 1e-7] = np.abs(step[best.c <= 1e-7])
        step[best.c >= 1 - 1e-7] = -np.abs(step[best.c >= 1 - 1e-7])
        step *= 1e-3 / np.linalg.norm(step)
        moved = evaluate(Pipe(), field, NUM, fam, np.clip(best.c + step, 0.0, 1.0)).U_cr
        assert moved <= best.U_cr + 1e-5


def test_the_design_command(capsys):
    assert main(["design", "--P", "0", "--coefficients", "4", "--starts", "1", "--modes", "8",
                 "--basis", "legendre", "--json"]) == 0  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert doc["U_cr"] >= doc["uniform_U_cr"] - 1e-9 and len(doc["coefficients"]) == 4
    assert all(0.0 <= c <= 1.0 for c in doc["coefficients"])
    assert main(["design", "--coefficients", "1"]) == 2
    assert "--coefficients" in capsys.readouterr().err
