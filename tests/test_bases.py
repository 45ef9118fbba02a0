"""The Legendre basis and truncation estimates (issue 7), against the independent w-form
discretization and against the paper's basis where both converge."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from hmspipe.basis import LegendreBasis, QuadratureGrid
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability
from hmspipe.steady import simulate

_spec = importlib.util.spec_from_file_location(
    "wform_reference", Path(__file__).with_name("wform_reference.py")
)
wform = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(wform)


def ucr(basis, modes, P=40.0, n=None):
    num = Numerics(modes=modes, basis=basis)
    return LinearStability(Pipe(), Field(P=P), Pattern(n), num).critical_flow_velocity().U_cr


def test_legendre_functions_vanish_at_the_clamp_only():
    b = LegendreBasis(8)
    v = b(np.array([0.0, 1.0]))
    assert np.max(np.abs(v.phi[:, 0])) == 0.0
    assert np.min(np.abs(v.phi[:, 1])) > 1.0  # nothing imposed at the tip
    g = QuadratureGrid.make(48, 16)
    vals = b(g.s)
    # Phi = int_0^s phi in closed form, against the spectral cumulative integral
    np.testing.assert_allclose(vals.Phi, g.cumulative_integral(vals.phi), atol=1e-13)
    # phi' against differentiating the interpolant
    h = 1e-6
    d = (b(g.s + h).phi - b(g.s - h).phi) / (2 * h)
    np.testing.assert_allclose(vals.dphi, d, rtol=1e-6, atol=1e-6)


def test_legendre_reaches_the_wform_ucr_to_1e6_where_the_paper_basis_is_slow():
    """Uniform P = 40 (the field acts at the tip, where every cantilever function has
    phi'' = 0): the Legendre basis meets the w-form value to 1e-6; the cantilever basis
    needs N = 8 for 1e-3 and is still 1e-4 off at N = 12."""
    ref, _ = wform.critical_flow_velocity(0.142, P=40.0)
    leg = ucr("legendre", 10)
    assert abs(leg - ref) / ref < 1e-6
    assert abs(ucr("legendre", 9) - ref) / ref < 1e-6
    assert abs(ucr("cantilever", 7) - ref) / ref > 1e-3
    assert abs(ucr("cantilever", 12) - ref) / ref > 1e-4


@pytest.mark.parametrize(("P", "n"), [(0.0, None), (40.0, 5.0), (0.0, 5.0)])
def test_legendre_matches_the_wform_in_every_case(P, n):
    ref, _ = wform.critical_flow_velocity(0.142, P=P, n=n)
    assert ucr("legendre", 12, P=P, n=n) == pytest.approx(ref, rel=1e-6)


def test_both_bases_give_the_same_converged_steady_state():
    """Graded n = 5, P = 40, U = 14, where both series converge: amplitude and period of the
    cantilever basis at N = 10 and the Legendre basis at N = 12 agree to 0.1 %."""
    common = dict(pipe=Pipe(), field=Field(P=40.0), pattern=Pattern(5.0), U=14.0)
    a = simulate(numerics=Numerics(modes=10), **common)
    b = simulate(numerics=Numerics(modes=12, basis="legendre"), **common)
    assert a.status == b.status == "periodic"
    for k in ("period", "theta_tip_max_deg", "eta_tip_max", "zeta_tip_min"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-3), k


@pytest.mark.slow
def test_truncation_estimate_and_target():
    """The estimate comes from N, N + 2 and N + 4; asking for a target raises N until the
    estimate meets it, and the result then agrees with a much finer run to about the target."""
    common = dict(pipe=Pipe(), field=Field(P=40.0), pattern=Pattern(5.0), U=14.0)
    coarse = simulate(numerics=Numerics(modes=4, basis="legendre"), truncation=True, **common)
    assert coarse.truncation_error is not None and coarse.truncation_error > 1e-2
    aimed = simulate(numerics=Numerics(modes=6, basis="legendre"), target=1e-3, **common)
    assert aimed.truncation_error <= 1e-3 and aimed.modes > 6
    fine = simulate(numerics=Numerics(modes=14, basis="legendre"), **common)
    err = abs(aimed.theta_tip_max_deg - fine.theta_tip_max_deg) / fine.theta_tip_max_deg
    assert err < 3e-3
