"""The folds of cycles from a generalized Hopf point (hmspipe.orbits.cycle_folds, issue 21
item 2): the edge of the band of hard flutter, checked against what the march does not use:
Floquet's double multiplier 1 at a fold, the one-parameter continuation's fold at fixed q,
the normal form's relation for small cycles at the generalized Hopf point itself (l2), and
warm-started integrations up and down in U (hysteresis inside the band, none outside)."""

import math

import numpy as np
import pytest

from hmspipe import orbits
from hmspipe.boundary import BAUTIN, CYCLE_FOLD_CURVE, HOPF_CURVE, boundaries
from hmspipe.orbits import pipe_system
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability
from hmspipe.steady import simulate

NUM = Numerics(modes=4)  # the paper's basis: its generalized Hopf point lies at P = 46.5
AT = (70.0, 90.0)


@pytest.fixture(scope="module")
def band():
    b = boundaries(Pipe(), Field(), Pattern(), NUM, "P", (45.0, 100.0), U_range=(0.0, 20.0),
                   q_at=AT, cycle_folds=True)  # fmt: skip
    (hopf_curve,) = [c for c in b.curves if c.kind == HOPF_CURVE]
    (folds,) = [c for c in b.curves if c.kind == CYCLE_FOLD_CURVE]
    (gh,) = [s for s in hopf_curve.special if s["kind"] == BAUTIN]
    return b, hopf_curve, folds, gh


def _edges(b, q):
    """(U_fold, U_H) at q from the curves' crossings there."""
    cr = b.crossings_at(q)
    (u_fold,) = [u for u, kind, _ in cr if kind == CYCLE_FOLD_CURVE]
    (u_hopf,) = [u for u, kind, _ in cr if kind == HOPF_CURVE]
    return u_fold, u_hopf


def test_every_fold_is_a_double_multiplier_one_below_its_hopf_point_ending_at_the_bautin_point(
    band,
):
    """At a fold of cycles the monodromy has a second multiplier 1 (Floquet; the march
    locates t_U = 0, not the multipliers): within 1e-6 at every fold. Each fold lies below
    the Hopf point at its q (the band has positive width), the width shrinks towards the
    generalized Hopf point, and the curve's last point is that point (amplitude 0)."""
    _, _, curve, gh = band
    assert len(curve.folds) >= 5
    for f in curve.folds:
        assert abs(f.multiplier - 1.0) < 1e-6, (f.q, f.multiplier)
        assert f.U < f.U_hopf and f.l1 > 0.0
    widths = [f.U_hopf - f.U for f in curve.folds]
    assert all(a > b for a, b in zip(widths, widths[1:], strict=False))
    end = curve.points[-1]
    assert end.label == BAUTIN and end.q == gh["q"] and end.U == gh["U"] and end.amplitude == 0
    assert curve.folds[-1].figures["theta_tip_max_deg"] < curve.folds[0].figures[
        "theta_tip_max_deg"]  # fmt: skip


def test_the_fold_at_a_q_asked_for_is_the_one_parameter_continuation_s(band):
    """At P = 90 the fold of the curve against the fold that the continuation in U alone
    (orbits.continue_branch, the Illinois locator on its own branch) finds, to 1e-7."""
    b, _, curve, _ = band
    u_fold, u_hopf = _edges(b, 90.0)
    br = orbits.continue_branch(
        Pipe(), Field(P=90.0), Pattern(), NUM, (u_fold - 0.2, u_hopf + 0.05)
    )
    assert br.hopf["criticality"] == "subcritical"
    (ref,) = [x["U"] for x in br.bifurcations if x["kind"] == "fold"]
    assert abs(u_fold - ref) < 1e-7 * ref
    assert abs(br.hopf["U"] - u_hopf) < 1e-7 * u_hopf


def test_l2_from_the_folds_is_the_small_cycles_at_the_bautin_point(band):
    """At the generalized Hopf point (l1 = 0) the normal form r' = r (mu + omega l2 r^4) gives
    l2 = -mu / (omega r^4) for the small cycles there, r = |<p, y - y_e>| averaged over the
    cycle (Kuznetsov's normalization), mu the equilibrium's growth rate at the cycle's U:
    an estimate that uses no fold. It is extrapolated in r^2 from r = 0.4 and 0.2 and must
    agree with the folds' l2 within its stated error bound (plus 1 %)."""
    _, _, curve, gh = band
    system = pipe_system(Pipe(), Field(P=gh["q"]), Pattern(), NUM, linear=False)
    h = orbits.hopf(system, gh["U"])
    assert abs(h.l1) < 1e-8
    l2_folds = gh["l2"]
    assert l2_folds < 0.0 and math.isfinite(gh["l2_error"])
    est = []
    for r in (0.4, 0.2):
        U = h.U + h.frequency * -l2_folds * r**4 / h.slope  # where the normal form puts r
        o = orbits.shoot(system, h.y + 2.0 * r * h.q.real, 2.0 * math.pi / h.frequency, U)
        assert o.stable  # l2 < 0: the small cycles past the Hopf point attract
        Y = system.samples(o.segments, o.period, U, orbits.default_options(system), 256)
        r_seen = float(np.mean(np.abs((Y - h.y) @ h.p.conj())))
        lam = np.linalg.eigvals(system.jacobian4(h.y, U))
        mu = float(lam[np.argmin(np.abs(lam - 1j * h.frequency))].real)
        est.append((r_seen**2, -mu / (h.frequency * r_seen**4)))
    (xa, ya), (xb, yb) = est
    l2_cycles = yb - xb * (ya - yb) / (xa - xb)
    assert abs(l2_folds - l2_cycles) <= gh["l2_error"] + 0.01 * abs(l2_cycles)


@pytest.mark.slow
def test_hysteresis_inside_the_band_and_none_outside_by_warm_started_integration(band):
    """Integrations (hmspipe.steady, no shooting), warm-started as a sweep up and down in U
    would be. At P = 70 and 90 (inside the map's band): the hanging state at rest stays at
    rest up to the Hopf point and jumps to a large cycle past it; started from that cycle
    the pipe keeps a cycle down to the fold and comes to rest below it (checked at 20 % of
    the band's width either side of each edge). At P = 40 (soft onset, outside the band)
    the cycle from above the Hopf point does not survive below it."""
    b = band[0]
    for q in AT:
        u_fold, u_hopf = _edges(b, q)
        w = u_hopf - u_fold
        assert w > 0.02
        field = Field(P=q)
        big = simulate(Pipe(), field, Pattern(), NUM, U=u_hopf + 0.2 * w)
        fold_amp = next(f for f in band[2].folds if f.q == q).figures["theta_tip_max_deg"]
        assert big.status == "periodic" and big.values["theta_tip_max_deg"] > 0.9 * fold_amp
        rest = simulate(Pipe(), field, Pattern(), NUM, U=u_hopf - 0.2 * w)
        assert rest.status == "stable"
        for U, kept in ((u_fold + 0.2 * w, True), (u_fold - 0.2 * w, False)):
            down = simulate(Pipe(), field, Pattern(), NUM, U=U, initial=big.state)
            assert down.status == ("periodic" if kept else "stable"), (q, U, down.status)
            if kept:
                assert down.values["theta_tip_max_deg"] > 0.9 * fold_amp
    lin = LinearStability(Pipe(), Field(P=40.0), Pattern(), NUM).critical_flow_velocity()
    above = simulate(Pipe(), Field(P=40.0), Pattern(), NUM, U=lin.U_cr + 0.05)
    assert above.status == "periodic"
    below = simulate(Pipe(), Field(P=40.0), Pattern(), NUM, U=lin.U_cr - 0.05,
                     initial=above.state)  # fmt: skip
    assert below.status == "stable"


def test_a_fold_s_error_at_n_plus_2_is_the_change_of_the_continuation_s_fold(band):
    """fold_error re-locates a fold at N + 2 from its padded cycle: the change it reports at
    P = 90 against the fold of the one-parameter continuation at N = 6, to 1e-7."""
    from hmspipe.orbits.cycle_folds import fold_error

    _, _, curve, _ = band
    (f,) = [f for f in curve.folds if f.q == 90.0]
    fine = Numerics(modes=6)
    err = fold_error(f, pipe_system(Pipe(), Field(P=90.0), Pattern(), fine, linear=False), 4, 6)
    br = orbits.continue_branch(Pipe(), Field(P=90.0), Pattern(), fine, (f.U - 0.3, f.U_hopf + 0.2))
    (ref,) = [x["U"] for x in br.bifurcations if x["kind"] == "fold"]
    assert err == pytest.approx(abs(ref - f.U), abs=1e-7)


def test_the_band_in_the_text_the_json_the_store_and_the_figure(band):
    """The curve reaches every output: the crossings at q list the fold with its amplitude,
    the generalized Hopf point carries l2; the store has the curve (kind cycle_fold, the
    amplitude per point, special_l2) as ragged arrays; the figure hatches the band and
    draws its width."""
    from hmspipe import plot
    from hmspipe.store import boundaries_dataset, boundaries_json
    from hmspipe.texts import describe_boundaries

    b, _, curve, gh = band
    text = describe_boundaries(b, list(AT))
    assert text.count("fold of cycles, the edge of hard flutter") == 2
    assert f"l2 = {gh['l2']:.4g}" in text
    doc = boundaries_json(b)
    kinds = [c["kind"] for c in doc["curves"]]
    assert kinds.count(CYCLE_FOLD_CURVE) == 1
    pts = doc["curves"][kinds.index(CYCLE_FOLD_CURVE)]["points"]
    assert all(p["amplitude"] > 0 for p in pts[:-1]) and pts[-1]["amplitude"] == 0.0
    ds = boundaries_dataset(b)
    assert int(ds.curve_size.sum()) == ds.sizes["point"]
    assert list(ds.curve_kind.values).count(CYCLE_FOLD_CURVE) == 1
    assert ds.special_l2.values[0] == gh["l2"] and ds.amplitude.attrs["units"] == "degree"
    fig = plot.figure(ds, "boundary")
    gids = {a.get_gid() for ax in fig.axes for a in ax.get_children()}
    assert "band:hard_flutter" in gids and len(fig.axes) == 2
