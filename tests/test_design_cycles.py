"""Design of the magnetization (hmspipe.design, issue 22): the designs of a figure of the
limit cycle, the heaviest checks of the design, in a module of their own so that the test
workers share them: the cycle figures' exact gradient against finite differences, and a
stress design against a settled simulation (hmspipe.steady, not shooting)."""

import numpy as np
import pytest
from test_design import _fd4

from hmspipe import Field, Numerics, Pattern, Pipe
from hmspipe.design import Bernstein, Bound, CycleFigure, Space, optimize
from hmspipe.stability import LinearStability


@pytest.mark.slow
def test_the_exact_gradient_of_a_cycle_figure_against_finite_differences():
    """The stress maximum and the tip rotation of the cycle at U = 14, P = 40 (N = 6) as
    functions of (c, phi0, P): the linearized shooting system's gradient (the coefficients'
    and phi0's material derivatives, P's direction through the kernel's arguments) against
    fourth-order differences of the figure (step 2e-3: their truncation ~1e-11, the orbit's
    noise / h ~5e-8; 0.1 in P), to 1e-6 relative; both figures on one cycle (the tip's
    started from the stress's), each kind of variable checked in one of them."""
    space = Space(Bernstein(3), ("phi0", "P"))
    x = np.array([0.95, 0.9, 0.8, 0.6, 0.2, 40.0])
    num = Numerics(modes=6, basis="legendre")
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
    """The least stress of the cycle at U = 14 (P = 40, N = 6, 4 coefficients) at a U_cr of
    at least uniform's: feasible, KKT, below uniform's, and the settled simulation of
    hmspipe.steady (no shooting) finds the same stress maximum to its settling tolerance."""
    from hmspipe.steady import simulate

    num = Numerics(modes=6, basis="legendre")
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
