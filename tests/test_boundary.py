"""Boundaries of the hanging state by continuation (hmspipe.boundary, issue 21 item 1), each
checked against something the continuation does not use: the grid search's U_cr, the
independent w-form collocation's crossings, the eigenvalues themselves at the special
points, and the sign of l1 on either side of a generalized Hopf point."""

import json
import math

import numpy as np
import pytest
from test_crossings import wform_crossings

from hmspipe.boundary import (
    BAUTIN,
    BOGDANOV_TAKENS,
    FOLD_CURVE,
    FOLD_IN_Q,
    HOPF_CURVE,
    HOPF_HOPF,
    ZERO_HOPF,
    Pencil,
    boundaries,
)
from hmspipe.cli import main
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability

LEGENDRE = Numerics(modes=12, basis="legendre")


def test_a_single_valued_hopf_curve_is_the_grid_u_cr():
    """The flutter boundary of the uniform pipe over P in [0, 60] at N = 8: its points at
    P = 0, 20, 60 against the grid search's U_cr (refined to 1e-9) at those P, to 1e-8."""
    num = Numerics(modes=8, basis="legendre")
    b = boundaries(Pipe(), Field(), Pattern(), num, "P", (0.0, 60.0), q_at=(20.0,),
                   lyapunov=False)  # fmt: skip
    (curve,) = b.curves
    assert curve.kind == HOPF_CURVE
    for P in (0.0, 20.0, 60.0):
        (hit,) = curve.at_q(P)
        grid = LinearStability(Pipe(), Field(P=P), Pattern(), num).critical_flow_velocity()
        assert abs(hit.U - grid.U_cr) < 1e-8
        assert hit.omega == pytest.approx(grid.frequency, rel=1e-7)
        assert hit.direction == "loss" and hit.unstable == 0


def test_the_s_curve_of_the_classical_pipe_against_the_wform():
    """gamma = alpha = 0 over beta: the Hopf curve folds twice in beta, so at beta = 0.295 it
    crosses three times (loss, regain, loss) where the w-form finds them, to 1e-6; between
    the folds' beta values the grid finds three crossings, beyond them one."""
    pipe = Pipe(beta=0.2, gamma=0.0, alpha=0.0)
    b = boundaries(pipe, Field(), Pattern(), LEGENDRE, "beta", (0.1, 0.5), q_at=(0.295,),
                   lyapunov=False)  # fmt: skip
    (curve,) = b.curves
    hits = sorted(curve.at_q(0.295), key=lambda p: p.U)
    ref = wform_crossings(0.295, 0.0, 0.0, 0.0, U_max=10.0)
    assert [p.direction for p in hits] == [d for _, d, _ in ref] == ["loss", "regain", "loss"]
    for p, (u, _, f) in zip(hits, ref, strict=True):
        assert abs(p.U - u) < 1e-6 and p.omega == pytest.approx(f, rel=1e-5)
    folds = sorted(sp["q"] for sp in curve.special if sp["kind"] == FOLD_IN_Q)
    assert len(folds) == 2
    for beta, count in ((0.5 * sum(folds), 3), (folds[1] + 2e-3, 1), (folds[0] - 2e-3, 1)):
        grid = LinearStability(Pipe(beta=beta, gamma=0.0, alpha=0.0), Field(), Pattern(),
                               LEGENDRE).critical_flow_velocity(U_max=10.0)  # fmt: skip
        assert len(grid.crossings) == count, beta


def test_the_s_curve_of_a_magnetized_pipe_against_the_wform():
    """Uniform magnetization in an antiparallel field (P = -2, gamma = alpha = 0) keeps the S:
    two folds in beta, and midway between them three crossings (loss, regain, loss) where
    the w-form finds them, to 1e-6."""
    pipe, field = Pipe(beta=0.3, gamma=0.0, alpha=0.0), Field(P=-2.0)
    b = boundaries(pipe, field, Pattern(), LEGENDRE, "beta", (0.1, 0.5), U_range=(0.0, 12.0),
                   lyapunov=False)  # fmt: skip
    (curve,) = b.curves
    folds = sorted(sp["q"] for sp in curve.special if sp["kind"] == FOLD_IN_Q)
    assert len(folds) == 2
    mid = round(0.5 * sum(folds), 4)
    b = boundaries(pipe, field, Pattern(), LEGENDRE, "beta", (0.1, 0.5), U_range=(0.0, 12.0),
                   q_at=(mid,), lyapunov=False)  # fmt: skip
    hits = sorted(b.curves[0].at_q(mid), key=lambda p: p.U)
    ref = wform_crossings(mid, 0.0, 0.0, -2.0, U_max=10.0)
    assert [p.direction for p in hits] == [d for _, d, _ in ref] == ["loss", "regain", "loss"]
    for p, (u, _, f) in zip(hits, ref, strict=True):
        assert abs(p.U - u) < 1e-6 and p.omega == pytest.approx(f, rel=1e-5)


def test_a_hopf_curve_ends_on_the_fold_curve_at_a_bogdanov_takens_point():
    """lam = s (no magnet at the clamp) over P: the flutter curve's frequency falls to 0 where
    it meets the divergence curve. Both curves give the same Bogdanov-Takens point (the
    Hopf curve's end refined from omega -> 0, the fold curve's from its second real
    eigenvalue through 0) to 1e-8, and there the pencil has a double zero: two eigenvalues
    within 1e-4 of 0 (a Jordan block splits by about sqrt(round-off)), the next far off."""
    num = Numerics(modes=8, basis="legendre")
    pattern = Pattern(lam="s")
    b = boundaries(Pipe(), Field(), pattern, num, "P", (40.0, 120.0), U_range=(0.0, 30.0),
                   lyapunov=False)  # fmt: skip
    bt = {c.kind: [sp for sp in c.special if sp["kind"] == BOGDANOV_TAKENS] for c in b.curves}
    ((h,), (f,)) = bt[HOPF_CURVE], bt[FOLD_CURVE]
    assert abs(h["U"] - f["U"]) < 1e-8 and abs(h["q"] - f["q"]) < 1e-8 * f["q"]
    ev = Pencil(Pipe(), Field(), pattern, num, "P").eigenvalues(f["U"], f["q"])
    near = np.sort(np.abs(ev))
    assert near[1] < 1e-4 < 1.0 < near[2]
    assert not any(sp["kind"] == FOLD_IN_Q for sp in b.curves[0].special if
                   abs(sp["q"] - f["q"]) < 1e-6)  # fmt: skip


def test_two_flutter_curves_cross_at_a_hopf_hopf_point_with_both_pairs_critical():
    """gamma = 30, alpha = 0, P = 30, lam = s over beta: two flutter curves cross near
    beta = 0.93; each locates the Hopf-Hopf point (the same one, to 1e-9), and there two
    distinct pairs are on the imaginary axis, both growth rates within 1e-8."""
    pipe, field, pattern = Pipe(gamma=30.0, alpha=0.0), Field(P=30.0), Pattern(lam="s")
    num = Numerics(modes=8, basis="legendre")
    b = boundaries(pipe, field, pattern, num, "beta", (0.85, 0.95), U_range=(15.0, 30.0),
                   lyapunov=False)  # fmt: skip
    hh = [sp for c in b.curves for sp in c.special if sp["kind"] == HOPF_HOPF]
    assert len(hh) == 2 and {round(sp["omega"]) for sp in hh} == {100, 138}
    assert abs(hh[0]["U"] - hh[1]["U"]) < 1e-9 and abs(hh[0]["q"] - hh[1]["q"]) < 1e-9
    ev = Pencil(pipe, field, pattern, num, "beta").eigenvalues(hh[0]["U"], hh[0]["q"])
    upper = ev[ev.imag > 0]
    (a, b2) = upper[np.argsort(np.abs(upper.real))[:2]]
    assert max(abs(a.real), abs(b2.real)) < 1e-8 and abs(a.imag - b2.imag) > 10.0


def test_a_narrow_range_across_the_s_is_one_curve_that_never_jumps_to_its_other_side():
    """beta in [0.25, 0.33] at N = 10: near the folds the S's two sides lie close, and a
    step once converged onto the far side (the curve jumped from U 7.34 to 8.25, missing the
    S, and a second curve traced it again). One curve, each step within the predictor's
    reach (ds_max with the corrector's allowance), and at beta = 0.295 the three crossings
    the grid search finds (loss, regain, loss), to 1e-7."""
    from hmspipe.boundary.curves import CurveOptions, scales

    pipe = Pipe(gamma=0.0, alpha=0.0)
    num = Numerics(modes=10, basis="legendre")
    b = boundaries(pipe, Field(), Pattern(), num, "beta", (0.25, 0.33),
                   q_at=(0.25, 0.29, 0.295, 0.3, 0.33), lyapunov=False)  # fmt: skip
    (curve,) = b.curves
    opts = CurveOptions()
    z = [np.array([p.U, p.q, p.omega]) for p in curve.points if not p.label]
    reach = opts.ds_max * (1.0 + opts.max_correction)
    for a, c in zip(z[:-1], z[1:], strict=True):
        assert np.linalg.norm((c - a) / scales(a, (0.25, 0.33))) <= 1.05 * reach
    hits = sorted(curve.at_q(0.295), key=lambda p: p.U)
    grid = LinearStability(Pipe(beta=0.295, gamma=0.0, alpha=0.0), Field(), Pattern(),
                           num).critical_flow_velocity(U_max=15.0).crossings  # fmt: skip
    assert [p.direction for p in hits] == [c.direction for c in grid] == ["loss", "regain",
                                                                           "loss"]  # fmt: skip
    for p, c in zip(hits, grid, strict=True):
        assert abs(p.U - c.U) < 1e-7


def test_divergence_and_flutter_curves_meet_at_a_zero_hopf_point():
    """The antiparallel field (P < 0): the divergence curve (the flow restabilizes the buckled
    pipe) and the flutter curve meet where the pencil has 0 and a pair +-i omega at once;
    at P = -8 the crossings are those of the w-form."""
    b = boundaries(Pipe(), Field(), Pattern(), LEGENDRE, "P", (-20.0, 0.0), q_at=(-8.0,),
                   lyapunov=False)  # fmt: skip
    kinds = sorted(c.kind for c in b.curves)
    assert kinds == [FOLD_CURVE, HOPF_CURVE]
    ref = wform_crossings(0.142, 18.9, 0.0018, -8.0, U_max=10.0)
    found = b.crossings_at(-8.0)
    assert [k for _, k, _ in found] == [FOLD_CURVE, HOPF_CURVE]
    assert [abs(u - r[0]) < 1e-6 for (u, _, _), r in zip(found, ref[1:], strict=True)] == [
        True, True]  # fmt: skip
    zh = [sp for c in b.curves for sp in c.special if sp["kind"] == ZERO_HOPF]
    assert len(zh) == 2 and abs(zh[0]["U"] - zh[1]["U"]) < 1e-7
    U, P, om = zh[0]["U"], zh[0]["q"], max(sp["omega"] for sp in zh)
    ev = LinearStability(Pipe(), Field(P=P), Pattern(), LEGENDRE).eigenvalues(U)[0]
    assert np.min(np.abs(ev)) < 1e-6 and np.min(np.abs(ev - 1j * om)) < 1e-6 * om


@pytest.mark.slow
def test_the_onset_turns_hard_at_a_generalized_hopf_point_between_p40_and_p80():
    """l1 < 0 at P = 40 (the supercritical onset of the continuation) and > 0 at P = 80 (the
    subcritical one of configs/hysteresis.yaml): the Hopf curve has one generalized Hopf point
    between, with l1 = 0 there to 1e-6 of its size on the curve and opposite signs on
    either side."""
    num = Numerics(modes=8, basis="legendre")
    b = boundaries(Pipe(), Field(), Pattern(), num, "P", (30.0, 90.0), q_at=(40.0, 80.0))
    (curve,) = b.curves
    (gh,) = [sp for sp in curve.special if sp["kind"] == BAUTIN]
    assert 40.0 < gh["q"] < 80.0
    scale = max(abs(p.l1) for p in curve.points)
    assert abs(gh["l1"]) < 1e-6 * scale
    (a,) = curve.at_q(40.0)
    (c,) = curve.at_q(80.0)
    assert a.l1 < 0.0 < c.l1
    k = next(i for i, p in enumerate(curve.points) if p.label == BAUTIN)
    assert curve.points[k - 1].l1 * curve.points[k + 1].l1 < 0.0


def test_the_boundary_command(capsys):
    assert main(["boundary", "--q", "P", "--range", "0:40", "--at", "20", "--modes", "6",
                 "--basis", "legendre", "--no-lyapunov", "--json"]) == 0  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    (curve,) = doc["curves"]
    (hit,) = [p for p in curve["points"] if p["label"] == "crossing" and p["q"] == 20.0]
    assert hit["direction"] == "loss" and math.isfinite(hit["U_error"])
    # the text's header names the pipe without the scene's value of q, which the curve varies
    assert main(["boundary", "--q", "P", "--range", "0:40", "--modes", "6", "--basis",
                 "legendre", "--no-lyapunov"]) == 0  # fmt: skip
    head = capsys.readouterr().out.splitlines()[0]
    assert "beta 0.142" in head and " P " not in head
    for bad, flag in ((["--range", "5"], "--range"), (["--range", "4:1"], "--range"),
                      (["--range", "0:1", "--at", "x"], "--at")):  # fmt: skip
        assert main(["boundary", "--q", "P", *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and flag in err


def test_a_boundaries_store_is_ragged_curves_that_plot_and_read(tmp_path, capsys):
    """-o writes the curves as CF contiguous ragged arrays (curve_size sums to the points),
    hmspipe info verifies it, and the boundary figure draws every curve, soft and hard
    stretches apart, with the special points named in the legend; by default the folds of
    cycles from the generalized Hopf point are a curve of their own (dash-dotted), each fold
    with its change at N + 2, which is small (converged at P = 80)."""
    from hmspipe import plot
    from hmspipe.store import open_store

    store = tmp_path / "b.h5"
    assert main(["boundary", "--q", "P", "--range", "30:90", "--at", "40,80", "--modes", "8",
                 "--basis", "legendre", "-o", str(store)]) == 0  # fmt: skip
    capsys.readouterr()
    ds = open_store(store, kind="boundaries")
    assert int(ds.curve_size.sum()) == ds.sizes["point"]
    assert ds.curve_size.attrs["sample_dimension"] == "point"
    assert list(ds.special_kind.values) == ["generalized_hopf"]
    l1 = ds.l1.values
    assert np.nanmin(l1) < 0.0 < np.nanmax(l1)
    assert main(["info", str(store)]) == 0
    fig = plot.figure(ds, "boundary")
    styles = {ln.get_linestyle() for ax in fig.axes for ln in ax.lines
              if (ln.get_gid() or "").startswith("curve:")}  # fmt: skip
    assert styles == {"-", "--", "-."}
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any("generalized Hopf" in t for t in texts) and any("hard" in t for t in texts)
    assert list(ds.curve_kind.values) == ["flutter", "cycle_fold"]
    folds = ds.point_curve.values == 1
    at80 = folds & (ds.label.values == "crossing")
    assert np.all(ds.U_error.values[at80] < 1e-3) and np.isfinite(ds.special_l2.values[0])


def test_a_scene_with_method_boundary_writes_the_curves_and_resumes_finished(tmp_path, capsys):
    """`method: boundary` in a scene: its U axis the range of U, its one other axis q (here
    beta, over the S of the classical pipe) the range of q and where every crossing is
    listed; the store holds the resolved scene, its crossings at q's values are the grid
    search's (to 1e-7), --resume of the finished store computes nothing; a second q axis is
    one line naming `sweep`, exit 2."""
    from hmspipe.store import open_store

    scene = tmp_path / "b.yaml"
    scene.write_text("method: boundary\npipe: {gamma: 0, alpha: 0}\n"
                     "numerics: {modes: 8, basis: legendre}\n"
                     "sweep:\n  U: 0:12:2\n  beta: [0.27, 0.295, 0.32]\n")  # fmt: skip
    store = tmp_path / "b.h5"
    assert main(["sweep", str(scene), "-o", str(store)]) == 0
    out = capsys.readouterr().out
    assert "boundary curves" in out and "cases" not in out  # curves are not called cases
    ds = open_store(store, kind="boundaries")
    assert json.loads(ds.attrs["config"])["method"] == "boundary"
    num = Numerics(modes=8, basis="legendre")
    for beta in (0.27, 0.295, 0.32):
        mine = sorted(
            float(u)
            for u, q, lab in zip(ds.U.values, ds.beta.values, ds.label.values, strict=True)
            if lab == "crossing" and q == beta
        )
        grid = LinearStability(Pipe(beta=beta, gamma=0.0, alpha=0.0), Field(), Pattern(),
                               num).critical_flow_velocity(U_max=12.0).crossings  # fmt: skip
        assert len(mine) == len(grid) and np.allclose(mine, [c.U for c in grid], atol=1e-7)
    # the shading's grid agrees with the curves: at a q of one crossing, stable below it and
    # flutter above (both sides beyond a grid step)
    from hmspipe import plot
    from hmspipe.boundary import FLUTTERING, STABLE

    i = int(np.argmin(np.abs(ds.region_q.values - 0.27)))
    q = float(ds.region_q.values[i])
    (u_c,) = [c.U for c in LinearStability(Pipe(beta=q, gamma=0.0, alpha=0.0), Field(),
                                           Pattern(), num).critical_flow_velocity(
                                               U_max=12.0).crossings]  # fmt: skip
    rU, code = ds.region_U.values, ds.region.values[i]
    step = rU[1] - rU[0]
    assert np.all(code[rU < u_c - step] == STABLE) and np.all(code[rU > u_c + step] == FLUTTERING)
    fig = plot.figure(ds, "boundary")
    assert any(m.get_gid() == "regions" for ax in fig.axes for m in ax.collections)
    assert main(["sweep", str(scene), "-o", str(store), "--resume"]) == 0
    assert "0 computed" in capsys.readouterr().out
    scene.write_text(scene.read_text() + "  P: [0, 40]\n")
    assert main(["sweep", str(scene), "-o", str(tmp_path / "c.h5")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweep" in err and "Traceback" not in err


def test_boundaries_drawn_over_the_grid_map_of_their_pipe_only(tmp_path, capsys):
    """Figs. 4 and 5 as curves over the grid maps: a boundaries store over beta drawn over
    the stability map of the same pipe (--overlay), its curves over the map's line; over a
    map of another pipe (gamma 18.9 against 0) or another axis, one line naming it, exit 2."""
    from hmspipe import plot
    from hmspipe.store import open_store

    common = ["--gamma", "0", "--alpha", "0", "--modes", "8", "--basis", "legendre"]
    grid, curves = tmp_path / "map.h5", tmp_path / "b.h5"
    assert main(["stability", "--beta", "0.25:0.33:9", *common, "-o", str(grid)]) == 0
    assert main(["boundary", "--q", "beta", "--range", "0.25:0.33", *common, "--no-lyapunov",
                 "-o", str(curves)]) == 0  # fmt: skip
    fig = plot.figure(open_store(grid), "stability_map", overlay=open_store(curves))
    assert any((ln.get_gid() or "").startswith("overlay:") for ax in fig.axes for ln in ax.lines)
    png = tmp_path / "ov.png"
    assert main(["plot", str(grid), "--overlay", str(curves), "-o", str(png)]) == 0
    assert png.stat().st_size > 0
    capsys.readouterr()
    other = tmp_path / "other.h5"
    assert main(["stability", "--beta", "0.25:0.33:5", "--modes", "8", "--basis", "legendre",
                 "-o", str(other)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["plot", str(other), "--overlay", str(curves), "-o", str(png)]) == 2
    err = capsys.readouterr().err
    assert "gamma" in err and err.count("\n") == 1
    over_p = tmp_path / "p.h5"
    assert main(["boundary", "--q", "P", "--range", "0:10", *common, "--no-lyapunov", "-o",
                 str(over_p)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["plot", str(grid), "--overlay", str(over_p), "-o", str(png)]) == 2
    assert "over P" in capsys.readouterr().err


@pytest.mark.parametrize("case", ["generalized_hopf", "fold_q", "bogdanov_takens"])
def test_a_special_point_s_change_at_n_plus_2_is_its_true_error(case):
    """converged_boundaries locates every special point again at N + 2; its changes of U and
    q are its error, checked against the true error (a much finer N, found by a run that
    does not use them): within 0.9 to 1.5 of it where N converges the point spectrally."""
    from hmspipe.boundary import converged_boundaries

    pipe, field, pattern, q, rng, kw, n = {
        "generalized_hopf": (Pipe(), Field(), Pattern(), "P", (30.0, 90.0), {}, 6),
        "fold_q": (Pipe(gamma=0.0, alpha=0.0), Field(), Pattern(), "beta", (0.2, 0.4),
                   {"lyapunov": False}, 8),
        "bogdanov_takens": (Pipe(), Field(), Pattern(lam="s"), "P", (40.0, 120.0),
                            {"lyapunov": False}, 8),
    }[case]  # fmt: skip

    def specials(b):
        return sorted((sp for c in b.curves for sp in c.special if sp["kind"] == case),
                      key=lambda sp: sp["U"])  # fmt: skip

    coarse = specials(
        converged_boundaries(
            pipe, field, pattern, Numerics(modes=n, basis="legendre"), q, rng, **kw
        )
    )
    truth = specials(boundaries(pipe, field, pattern, Numerics(modes=n + 8, basis="legendre"),
                                q, rng, **kw))  # fmt: skip
    assert coarse and len(coarse) == len(truth)
    for sp, ref in zip(coarse, truth, strict=True):
        for key in ("U", "q"):
            true_error = abs(sp[key] - ref[key])
            assert 0.9 * true_error <= sp[f"{key}_error"] <= 1.5 * true_error, (key, sp, ref)


def test_a_special_point_the_finer_discretization_does_not_have_says_so(tmp_path, capsys):
    """gamma = 30, alpha = 0, P = 30, lam = s: at N = 8 two flutter curves of high modes cross
    near beta = 0.93 (U about 22.7), and from N = 10 on no flutter curve is in U 15 to 30 at
    all (the grid search finds nothing there): the Hopf-Hopf point is a truncation artefact,
    and the text, the store and the figure say so."""
    from hmspipe import plot
    from hmspipe.store import open_store

    field, pattern = Field(P=30.0), Pattern(lam="s")
    for beta in (0.9, 0.93):
        ls = LinearStability(Pipe(beta=beta, gamma=30.0, alpha=0.0), field, pattern,
                             Numerics(modes=10, basis="legendre"))  # fmt: skip
        assert all(not (15.0 <= c.U <= 30.0) for c in ls.critical_flow_velocity().crossings)
    store = tmp_path / "hh.h5"
    args = ["boundary", "--q", "beta", "--range", "0.85:0.95", "--gamma", "30", "--alpha", "0",
            "--P", "30", "--pattern", "s", "--modes", "8", "--basis", "legendre",
            "--no-lyapunov"]  # fmt: skip
    assert main(args) == 0
    out = capsys.readouterr().out
    hh = [ln for ln in out.splitlines() if "hopf_hopf" in ln]
    assert len(hh) == 2 and all("not found at N + 2: not converged" in ln for ln in hh)
    assert main(args + ["--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    hh = [sp for c in doc["curves"] for sp in c["special"] if sp["kind"] == "hopf_hopf"]
    assert len(hh) == 2 and not any(sp["found_at_finer_N"] for sp in hh)
    assert main(args + ["-o", str(store)]) == 0
    capsys.readouterr()
    ds = open_store(store, kind="boundaries")
    hh = ds.special_kind.values == "hopf_hopf"
    assert np.all(np.isinf(ds.special_U_error.values[hh]))
    fig = plot.figure(ds, "boundary")
    gids = {ln.get_gid() for ax in fig.axes for ln in ax.lines}
    assert "special_not_found_at_N+2:hopf_hopf" in gids and "special:hopf_hopf" not in gids
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any("not found at N + 2" in t for t in texts)
