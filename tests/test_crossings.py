"""Every loss and regain of stability over the U range (hmspipe.crossings), against the
independent w-form reference (tests/wform_reference.py: a Chebyshev collocation of the
classical transverse equation sharing no code with hmspipe), whose crossings are found here
by a plain scan and bisection of its own growth rate."""

import math

import numpy as np
import pytest
from wform_reference import _Problem

from hmspipe.cli import main
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability


def wform_crossings(beta, gamma, alpha, P, U_max, dU=0.01):
    """[(U, 'loss' or 'regain', |Im Omega| on the unstable side)] of the w-form."""
    problem = _Problem(beta, gamma, alpha, P, None, 0.2, 0.1287, 40)

    def g(u):
        return problem.growth(u)[0]

    grid = np.arange(0.0, U_max + 0.5 * dU, dU)
    values = [g(u) for u in grid]
    out = []
    if values[0] > 0.0:
        out.append((0.0, "loss", abs(problem.growth(0.0)[1].imag)))
    for k in range(1, grid.size):
        if (values[k - 1] > 0.0) == (values[k] > 0.0):
            continue
        lo, hi = grid[k - 1], grid[k]
        rising = values[k] > 0.0
        while hi - lo > 1e-11:
            mid = 0.5 * (lo + hi)
            if (g(mid) > 0.0) == rising:
                hi = mid
            else:
                lo = mid
        unstable = hi if rising else lo
        out.append((0.5 * (lo + hi), "loss" if rising else "regain",
                    abs(problem.growth(unstable)[1].imag)))  # fmt: skip
    return out


def galerkin(beta, gamma, alpha, P, U_max):
    ls = LinearStability(Pipe(beta=beta, gamma=gamma, alpha=alpha), Field(P=P), Pattern(),
                         Numerics(modes=12, basis="legendre"))  # fmt: skip
    return ls.critical_flow_velocity(U_max=U_max)


CASES = [
    # the S-shaped curve of the classical pipe: flutter, restabilization, flutter again
    pytest.param(0.295, 0.0, 0.0, 0.0, ["loss", "regain", "loss"], id="classical-S"),
    # an antiparallel field buckles the hanging pipe (divergence at U = 0); the flow
    # restabilizes it (a regain through Omega = 0) before it flutters
    pytest.param(0.142, 18.9, 0.0018, -8.0, ["loss", "regain", "loss"], id="antiparallel"),
]


@pytest.mark.parametrize(("beta", "gamma", "alpha", "P", "directions"), CASES)
def test_every_crossing_agrees_with_the_wform(beta, gamma, alpha, P, directions):
    """U of every crossing to 1e-6 (Legendre N = 12 and the w-form agree to about 1e-9 on
    U_cr), its direction, and its frequency to 1e-5 (0 for a divergence)."""
    r = galerkin(beta, gamma, alpha, P, U_max=10.0)
    ref = wform_crossings(beta, gamma, alpha, P, U_max=10.0)
    assert [c.direction for c in r.crossings] == [d for _, d, _ in ref] == directions
    for c, (U, _, f) in zip(r.crossings, ref, strict=True):
        assert c.U == pytest.approx(U, abs=1e-6)
        if c.kind == "divergence":
            assert f < 1e-6 and c.frequency == 0.0
        else:
            assert c.frequency == pytest.approx(f, rel=1e-5)
    first = r.crossings[0]
    assert first.U == pytest.approx(r.U_cr, abs=1e-9) and first.kind == r.kind


def test_a_stable_range_has_no_crossing_and_a_single_loss_says_no_other():
    ls = LinearStability(Pipe(), Field(), Pattern(), Numerics())
    assert ls.critical_flow_velocity(U_max=5.0).crossings == []
    r = ls.critical_flow_velocity()
    assert len(r.crossings) == 1 and "no other crossing" in r.summary()


class HandOver:
    """A spectrum with closed-form crossings: a pair A = 0.25 - (U - 5.03)^2 +- 10i, unstable
    on (4.53, 5.53), a pair B = U - 5.55 +- 20i, unstable past 5.55, and a real eigenvalue
    2.5 - U (unstable below 2.5: divergence until it leaves)."""

    def eigenvalues(self, U):
        U = np.atleast_1d(np.asarray(U, dtype=float))
        a = 0.25 - (U - 5.03) ** 2
        b = U - 5.55
        out = np.stack([a - 10j, a + 10j, b - 20j, b + 20j, 2.5 - U + 0j, -1.0 - U + 0j], 1)
        return np.take_along_axis(out, np.argsort(out.imag, axis=-1), axis=-1)


def test_a_mode_handing_over_to_another_within_one_scan_step_is_seen():
    """Between the samples 5.5 and 5.6 the largest growth rate stays positive (A leaves at
    5.53, B enters at 5.55): followed one by one, the eigenvalues give the 0.02 window."""
    from hmspipe.crossings import every_crossing, scan_grid

    U = scan_grid(10.0, 0.1)
    found = every_crossing(HandOver(), U, HandOver().eigenvalues(U), xtol=1e-12)
    expect = [(0.0, "loss", "divergence", 0.0), (2.5, "regain", "divergence", 0.0),
              (4.53, "loss", "flutter", 10.0), (5.53, "regain", "flutter", 10.0),
              (5.55, "loss", "flutter", 20.0)]  # fmt: skip
    assert [(c.direction, c.kind) for c in found] == [(d, k) for _, d, k, _ in expect]
    for c, (U, _, _, f) in zip(found, expect, strict=True):
        # to the round-off allowance of Re(Omega), 1e-10 (1 + |Omega|)
        assert c.U == pytest.approx(U, abs=3e-9) and c.frequency == pytest.approx(f)


def test_the_crossings_reach_text_json_and_the_map_store(tmp_path, capsys):
    import json

    from hmspipe.store import open_store

    args = ["stability", "--beta", "0.295", "--gamma", "0", "--alpha", "0"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "every crossing up to U_max = 30" in out and out.count("regain at U =") == 1
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [c["direction"] for c in doc["crossings"]] == ["loss", "regain", "loss"]
    store = tmp_path / "map.h5"
    assert main(["stability", "--beta", "0.28,0.295", "--gamma", "0", "--alpha", "0", "-o",
                 str(store)]) == 0  # fmt: skip
    ds = open_store(store)
    assert ds.crossings.sel(beta=0.295).item() == 3
    U = ds.crossing_U.sel(beta=0.295).values
    assert np.allclose(U[:3], [c["U"] for c in doc["crossings"]], rtol=0, atol=1e-12)
    assert all(math.isnan(u) for u in U[3:])
    assert list(ds.crossing_sign.sel(beta=0.295).values[:3]) == [1.0, -1.0, 1.0]
    assert ds.crossing_U.attrs["long_name"].startswith("U of each loss or regain")


class Excursions:
    """A spectrum with closed-form crossings that no sample sees: a pair A = 1e-4 - (U -
    5.03)^2 +- 10i, unstable only on (5.02, 5.04), between the samples 5.0 and 5.1."""

    def eigenvalues(self, U):
        U = np.atleast_1d(np.asarray(U, dtype=float))
        a = 1e-4 - (U - 5.03) ** 2
        out = np.stack([a - 10j, a + 10j, -1.0 - U + 0j], 1)
        return np.take_along_axis(out, np.argsort(out.imag, axis=-1), axis=-1)


class Dip(Excursions):
    """A pair B = (U - 7.05)^2 - 1e-4 +- 20i: unstable from U = 0 but on (7.04, 7.06),
    between the samples 7.0 and 7.1."""

    def eigenvalues(self, U):
        U = np.atleast_1d(np.asarray(U, dtype=float))
        b = (U - 7.05) ** 2 - 1e-4
        out = np.stack([b - 20j, b + 20j, -1.0 - U + 0j], 1)
        return np.take_along_axis(out, np.argsort(out.imag, axis=-1), axis=-1)


@pytest.mark.parametrize(("spectrum", "expect"), [
    (Excursions(), [(5.02, "loss"), (5.04, "regain")]),
    (Dip(), [(0.0, "loss"), (7.04, "regain"), (7.06, "loss")]),
], ids=["in-and-out", "out-and-in"])  # fmt: skip
def test_one_eigenvalue_in_and_out_between_two_samples_is_seen(spectrum, expect):
    """One eigenvalue that crosses Re = 0 and back between two samples (the grid step 0.1,
    the window 0.02): its sampled extremum near zero is resolved, both crossings found
    (before, neither was: the largest growth rate keeps its sign at every sample)."""
    from hmspipe.crossings import every_crossing, scan_grid

    U = scan_grid(10.0, 0.1)
    found = every_crossing(spectrum, U, spectrum.eigenvalues(U), xtol=1e-12)
    assert [c.direction for c in found] == [d for _, d in expect]
    for c, (u, _) in zip(found, expect, strict=True):
        # to the round-off allowance of Re(Omega), 1e-10 (1 + |Omega|) <= 2.1e-9, over the
        # slope |dRe/dU| = 0.02 at these crossings: 1.1e-7
        assert c.U == pytest.approx(u, abs=1.2e-7) and c.kind == "flutter"


@pytest.mark.parametrize("beta", [0.29306, 0.29722])
def test_the_narrow_windows_next_to_the_folds_of_the_s_curve_against_the_wform(beta):
    """Next to the folds of the classical S-curve (beta 0.29306 and 0.29722, 1e-6 inside)
    the window between two crossings is 0.015 and 0.011 wide, and no sample of the 0.05 grid
    need fall in it: every crossing is found, each where the independent w-form's growth
    rate changes sign (bisected from +-1e-3 around it) to 5e-6 (there Re(Omega) crosses zero
    with a slope of about 1e-2, so the two discretizations' 1e-8 agreement in Re is 1e-6
    in U), the first one U_cr."""
    r = galerkin(beta, 0.0, 0.0, 0.0, U_max=9.0)
    assert [c.direction for c in r.crossings] == ["loss", "regain", "loss"]
    assert min(b.U - a.U for a, b in zip(r.crossings, r.crossings[1:], strict=False)) < 0.02
    problem = _Problem(beta, 0.0, 0.0, 0.0, None, 0.2, 0.1287, 40)
    for c in r.crossings:
        lo, hi = c.U - 1e-3, c.U + 1e-3
        rising = problem.growth(hi)[0] > 0.0
        assert (problem.growth(lo)[0] > 0.0) != rising
        assert rising == (c.direction == "loss")
        while hi - lo > 1e-11:
            mid = 0.5 * (lo + hi)
            if (problem.growth(mid)[0] > 0.0) == rising:
                hi = mid
            else:
                lo = mid
        assert c.U == pytest.approx(0.5 * (lo + hi), abs=5e-6)
    assert r.crossings[0].U == pytest.approx(r.U_cr, abs=1e-9)
