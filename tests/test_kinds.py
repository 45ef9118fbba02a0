"""The table of bifurcation kinds (hmspipe.orbits.kinds): its test functions on points whose
eigenvalues are known by construction, and a kind added by one row (the neutral saddle)
found by a continuation on a system where it lies at a known parameter."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from numba import njit

from hmspipe import orbits
from hmspipe.orbits import kinds
from hmspipe.orbits.base import EQUILIBRIUM


def point(eigenvalues) -> SimpleNamespace:
    """A point of an equilibrium branch whose Jacobian has these eigenvalues (a real block
    form in a random basis), its tangent along U, and its test functions."""
    blocks, lam = [], np.asarray(eigenvalues, complex)
    for z in lam[lam.imag >= 0]:
        blocks.append(np.array([[z.real]]) if z.imag == 0 else
                      np.array([[z.real, z.imag], [-z.imag, z.real]]))  # fmt: skip
    J = np.zeros((lam.size, lam.size))
    i = 0
    for b in blocks:
        J[i : i + len(b), i : i + len(b)] = b
        i += len(b)
    Q = np.linalg.qr(np.random.default_rng(3).normal(size=J.shape))[0]
    J = Q @ J @ Q.T
    pt = SimpleNamespace(data={"eigenvalues": np.linalg.eigvals(J)}, info={"jacobian": J},
                         tangent=np.array([0.0, 0.0, 1.0]))  # fmt: skip
    pt.data["tests"] = kinds.tests(pt, EQUILIBRIUM)
    return pt


def found(a, b) -> list[str]:
    return [k.name for k in kinds.between(EQUILIBRIUM, a, b)]


def test_real_eigenvalues_summing_through_zero_are_a_neutral_saddle_not_a_hopf_point():
    pair = (-0.5 + 3j, -0.5 - 3j)
    a, b = point((0.8, -1.0, *pair)), point((1.2, -1.0, *pair))
    assert found(a, b) == [kinds.NEUTRAL_SADDLE]
    locate = kinds.BY_NAME[kinds.NEUTRAL_SADDLE].equilibrium.locate
    assert locate(a)[0] == pytest.approx(-0.2, abs=1e-12)  # lambda_1 + lambda_2 = a - 1
    assert locate(b)[0] == pytest.approx(0.2, abs=1e-12)


def test_a_complex_pair_through_the_axis_is_a_hopf_point_not_a_neutral_saddle():
    a, b = point((0.3, -1.0, -0.1 + 3j, -0.1 - 3j)), point((0.3, -1.0, 0.1 + 3j, 0.1 - 3j))
    assert found(a, b) == [orbits.HOPF]


def test_a_real_eigenvalue_through_zero_is_a_branch_point_only():
    pair = (-0.5 + 3j, -0.5 - 3j)
    assert found(point((-0.1, -1.0, *pair)), point((0.1, -1.0, *pair))) == [orbits.BRANCH_POINT]


@njit
def saddle_rhs(t, y, args, dy):
    """x' = x, y' = (mu - 1) y: the origin is a saddle whose eigenvalues sum to mu."""
    mu = args[0][0]
    dy[0] = y[0]
    dy[1] = (mu - 1.0) * y[1]
    return True


def test_a_continuation_locates_the_neutral_saddle_where_the_eigenvalues_sum_to_zero():
    system = orbits.System(saddle_rhs, lambda U: (np.array([U], float), np.eye(3)), 2)
    br = orbits.continuation(system, (-0.5, 0.5), y_eq=[0.0, 0.0], kind="equilibrium")
    assert [b["kind"] for b in br.bifurcations] == [kinds.NEUTRAL_SADDLE]
    assert abs(br.bifurcations[0]["U"]) < 1e-9
