"""hmspipe plot: every kind of figure drawn headless (Agg) from small stores made here, and
checked through matplotlib's objects (labels, series, marks, no empty panel, absent cases)."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass, field

import h5py
import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner
from matplotlib.colors import to_rgba

from hmspipe import cli, plot, schema
from hmspipe.errors import StoreError
from hmspipe.plot.style import MARK_GREY
from hmspipe.store import labelled, write_dataset

U = np.arange(8.0, 15.0)  # 8 .. 14
P = np.array([0.0, 40.0])
N = np.array([np.inf, 5.0])
UCR = {(0.0, np.inf): 9.3, (40.0, np.inf): 10.4, (0.0, 5.0): 9.1, (40.0, 5.0): 10.6}
NOT_SETTLED = {"U": 12.0, "P": 40.0, "n": 5.0}
FAILED = {"U": 13.0, "P": 0.0, "n": np.inf}
N_PHASE, N_S = 32, 11
# the (P, n) lines in store order (P outer)
SERIES_NAMES = ("uniform, P = 0", "n = 5, P = 0", "uniform, P = 40", "n = 5, P = 40")
# the figures of a steady state the synthetic sweep holds (all declared figure=True in the
# schema, which may declare more): the period and the paper's max/min pairs
SWEEP_FIGURES = (
    "period",
    "theta_tip_max_deg",
    "theta_tip_min_deg",
    "eta_tip_max",
    "eta_tip_min",
    "zeta_tip_max",
    "zeta_tip_min",
    "sigma_max",
    "sigma_min",
)


def sweep_dataset(partial: bool = False) -> xr.Dataset:
    """A sweep over U x P x n with every output: stable below U_cr, periodic above, one
    not_settled and one failed case; partial: a killed sweep, the n = 5 cases from U = 12 on
    never computed (status "", NaN) and the line (P = 40, n = 5) not started at all."""
    phase = np.arange(N_PHASE) / N_PHASE
    s = np.linspace(0.0, 1.0, N_S)
    shp = (U.size, P.size, N.size)
    status = np.full(shp, "", dtype=object)
    scal = {k: np.full(shp, np.nan) for k in SWEEP_FIGURES}
    ser = {k: np.full((*shp, N_PHASE), np.nan) for k in ("theta_tip_deg", "eta_tip", "zeta_tip")}
    fld = {k: np.full((*shp, N_PHASE, N_S), np.nan) for k in ("shape_x", "shape_y", "sigma")}
    w = 2 * np.pi * phase
    for i, u in enumerate(U):
        for j, p in enumerate(P):
            for k, n in enumerate(N):
                if partial and n == 5.0 and (u >= 12.0 or p == 40.0):
                    continue
                case = {"U": u, "P": p, "n": n}
                if case == FAILED:
                    status[i, j, k] = "failed"
                    continue
                a = math.sqrt(max(u - UCR[(p, n)], 0.0))
                if a == 0.0:
                    status[i, j, k] = "stable"
                    for key in scal:
                        scal[key][i, j, k] = 0.0 if key != "period" else np.nan
                    continue
                status[i, j, k] = "not_settled" if case == NOT_SETTLED else "periodic"
                amp = 40.0 * a
                th = amp * np.sin(w)
                eta, zeta = 0.01 * th, -1e-4 * th**2 - 1e-3 * a
                scal["theta_tip_max_deg"][i, j, k], scal["theta_tip_min_deg"][i, j, k] = amp, -amp
                scal["eta_tip_max"][i, j, k], scal["eta_tip_min"][i, j, k] = eta.max(), eta.min()
                scal["zeta_tip_max"][i, j, k], scal["zeta_tip_min"][i, j, k] = (
                    zeta.max(),
                    zeta.min(),
                )
                scal["sigma_max"][i, j, k], scal["sigma_min"][i, j, k] = 2 * a, -2 * a
                scal["period"][i, j, k] = 0.2 + 0.002 * p
                ser["theta_tip_deg"][i, j, k] = th
                ser["eta_tip"][i, j, k] = eta
                ser["zeta_tip"][i, j, k] = zeta
                ang = np.deg2rad(th)[:, None] * s[None, :]
                fld["shape_x"][i, j, k] = np.cumsum(np.cos(ang), axis=1) / N_S
                fld["shape_y"][i, j, k] = np.cumsum(np.sin(ang), axis=1) / N_S
                fld["sigma"][i, j, k] = 2 * a * np.sin(w[:, None] + 3 * s[None, :]) * (1 - s)
    dims = ("U", "P", "n")
    data = {"status": (dims, status.astype(str))}
    data |= {k: (dims, v) for k, v in scal.items()}
    data |= {k: (dims + ("phase",), v) for k, v in ser.items()}
    data |= {k: (dims + ("phase", "s"), v) for k, v in fld.items()}
    ucr = np.array([[UCR[(p, n)] for n in N] for p in P])
    if partial:
        ucr[1, 1] = np.nan
    data["U_cr"] = (("P", "n"), ucr)
    ds = xr.Dataset(data, coords={"U": U, "P": P, "n": N, "phase": phase, "s": s})
    return labelled(ds, kind="sweep", inputs={"beta": 0.142, "gamma": 18.9, "modes": 4})


def map_dataset(n_values=None) -> xr.Dataset:
    """A stability map over beta x P (x n): U_cr grows with beta and P."""
    beta = np.linspace(0.05, 0.35, 7)
    Pm = np.linspace(0.0, 40.0, 5)
    coords = {"beta": beta, "P": Pm}
    B, PP = np.meshgrid(beta, Pm, indexing="ij")
    ucr = 8.0 + 10.0 * B + 0.03 * PP
    dims = ["beta", "P"]
    if n_values is not None:
        coords["n"] = np.asarray(n_values, dtype=float)
        ucr = ucr[..., None] + np.where(np.isinf(coords["n"]), 0.0, 0.05 * coords["n"])
        dims.append("n")
    kind = np.full(ucr.shape, "flutter", dtype=object)
    kind[0, 0] = "divergence"
    data = {"U_cr": (dims, ucr), "frequency": (dims, 20 + ucr), "kind": (dims, kind.astype(str))}
    ds = xr.Dataset(data, coords=coords)
    return labelled(ds, kind="stability_map", inputs={"gamma": 18.9, "n": "uniform"})


def loci_dataset() -> xr.Dataset:
    Ul = np.linspace(0.0, 15.0, 31)
    modes = np.arange(1, 5)
    re = -0.1 * modes[None, :] + 0.0 * Ul[:, None]
    re[:, 1] = -0.5 + 0.05 * Ul  # the second branch crosses at U = 10
    im = 3.0 * modes[None, :] ** 2 + 0.1 * Ul[:, None]
    ds = xr.Dataset(
        {"Omega_real": (("U", "mode"), re), "Omega_imag": (("U", "mode"), im)},
        coords={"U": Ul, "mode": modes},
    )
    return labelled(ds, kind="eigenvalue_loci", inputs={"P": 40.0, "n": 5.0})


def steady_dataset() -> xr.Dataset:
    """One case as hmspipe simulate -o writes it (store.case_dataset)."""
    from hmspipe.steady import SteadyState
    from hmspipe.store import case_dataset

    phase = np.arange(N_PHASE) / N_PHASE
    s = np.linspace(0.0, 1.0, N_S)
    th = 30 * np.sin(2 * np.pi * phase)
    ang = np.deg2rad(th)[:, None] * s[None, :]
    res = SteadyState(
        status="periodic", U=14.0, period=0.25, theta_tip_max_deg=30.0, theta_tip_min_deg=-30.0
    )
    res.phase, res.s = phase, s
    res.series = {
        "theta_tip_deg": th,
        "eta_tip": 0.01 * th,
        "zeta_tip": -1e-4 * th**2,
        "shape_x": np.cumsum(np.cos(ang), axis=1) / N_S,
        "shape_y": np.cumsum(np.sin(ang), axis=1) / N_S,
        "sigma": np.sin(2 * np.pi * phase)[:, None] * (1 - s)[None, :],
    }
    return case_dataset(res, {"P": 40.0, "n": "uniform", "U": 14.0, "modes": 4})


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    d = tmp_path_factory.mktemp("stores")
    out = {
        "sweep": sweep_dataset(),
        "partial": sweep_dataset(partial=True),
        "map": map_dataset(),
        "map_n": map_dataset([np.inf, 5.0, 10.0]),
        "loci": loci_dataset(),
        "steady": steady_dataset(),
    }
    return {k: write_dataset(ds, d / f"{k}.h5") for k, ds in out.items()}


@pytest.fixture(scope="module")
def sweep(stores):
    from hmspipe.store import open_store

    return open_store(stores["sweep"])


@pytest.fixture(scope="module")
def partial(stores):
    from hmspipe.store import open_store

    return open_store(stores["partial"])


def lines(ax, gid):
    return [ln for ln in ax.get_lines() if ln.get_gid() == gid]


def legend_texts(fig):
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def assert_no_empty_panel(fig):
    for ax in fig.axes:
        assert ax.get_lines() or ax.collections or ax.images, f"empty panel {ax.get_title()}"


def panel_name(ax) -> str:
    """A per-case panel's title without its tag, unwrapped."""
    title = ax.get_title(loc="left").replace("\n", " ")
    return title.split(") ", 1)[1] if title.startswith("(") else title


def finite_points(line):
    x, y = (np.asarray(v, dtype=float) for v in line.get_data())
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


# ----------------------------------------------------------------------------- kinds


def test_registry():
    """One registry entry per kind, and the CLI offers exactly these kinds."""
    assert plot.KINDS == tuple(plot.REGISTRY)
    for kind in plot.KINDS:
        entry = plot.REGISTRY[kind]
        assert entry.name == kind
        assert callable(entry.draw) and callable(entry.available)
        assert isinstance(entry.needs, str) and entry.needs.strip()
    (option,) = [p for p in cli.plot.params if p.name == "kind"]
    assert tuple(option.type.choices) == plot.KINDS


def test_import_is_light():
    """The CLI imports hmspipe.plot at start-up: no matplotlib, xarray or PIL there."""
    heavy = ("matplotlib", "xarray", "PIL")
    code = f"import sys, hmspipe.plot; print([m for m in {heavy!r} if m in sys.modules])"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]"


def test_available_kinds(stores):
    from hmspipe.store import open_store

    got = {k: plot.available_kinds(open_store(p)) for k, p in stores.items()}
    per_case = ["traces", "phase_planes", "trajectory", "shapes", "stress_field"]
    assert got["sweep"] == ["bifurcation", "figures", "stability_map"] + per_case
    assert got["partial"] == got["sweep"]
    assert got["map"] == ["stability_map"]
    assert got["map_n"] == ["stability_map", "ucr_beta"]
    assert got["loci"] == ["argand"]
    assert got["steady"] == per_case


def test_bifurcation(sweep):
    fig = plot.figure(sweep, "bifurcation")
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == [
        r"$\theta_\mathrm{tip}$ (deg)",
        r"$\eta$",
        r"$\zeta$",
        r"$\sigma$",
    ]
    assert all(ax.get_xlabel() == "$U$" for ax in axes)
    assert_no_empty_panel(fig)
    texts = legend_texts(fig)
    assert texts[:4] == list(SERIES_NAMES)
    assert {"not settled", "failed", "stable (hanging state)", r"linear $U_{cr}$"} <= set(texts)
    ns_colour = to_rgba(plot.OKABE_ITO[3])  # the 4th line: n = 5, P = 40
    for ax in axes:
        assert len(lines(ax, "series")) == 4  # one per (P, n) line
        assert len(lines(ax, "series_min")) == 4
        ns = lines(ax, "status:not_settled")
        assert len(ns) == 1 and ns[0].get_markerfacecolor() == "none"
        assert set(ns[0].get_xdata()) == {NOT_SETTLED["U"]}
        assert to_rgba(ns[0].get_color()) == ns_colour
        failed = lines(ax, "status:failed")
        assert [set(ln.get_xdata()) for ln in failed] == [{FAILED["U"]}]
        assert failed[0].get_marker() == "x"
        ucr = sorted(ln.get_xdata()[0] for ln in lines(ax, "U_cr"))
        assert ucr == sorted(UCR.values())
        for ln in lines(ax, "series"):
            x, _ = finite_points(ln)
            assert FAILED["U"] not in x or ln.get_color() != plot.OKABE_ITO[0]
    # the failed case is absent from its line (uniform, P = 0), not drawn as a zero
    x, y = finite_points(lines(axes[0], "series")[0])
    assert FAILED["U"] not in x and np.all(y > 0)


def test_bifurcation_both_directions(sweep):
    """A sweep continued up and down in U: a line per (P, n, direction), one U_cr per (P, n)."""
    both = xr.Dataset(
        {
            k: v.expand_dims(direction=["up", "down"]).copy() if "U" in v.dims else v
            for k, v in sweep.data_vars.items()
        },
        attrs=sweep.attrs,
    )
    hyst = {"direction": "down", "U": 9.0, "P": 0.0, "n": np.inf}  # below U_cr on the way down
    both["status"].loc[hyst] = "periodic"
    both["theta_tip_max_deg"].loc[hyst] = 20.0
    fig = plot.figure(both, "bifurcation")
    texts = legend_texts(fig)
    assert texts[:2] == ["uniform, P = 0, sweep up", "n = 5, P = 0, sweep up"]
    assert "uniform, P = 0, sweep down" in texts
    ax = fig.axes[0]
    series = lines(ax, "series")
    assert len(series) == 8 and len(lines(ax, "U_cr")) == 4
    down = [ln for ln in series if ln.get_linestyle() == "--"]
    assert len(down) == 4
    x, y = finite_points(down[0])
    assert 9.0 in x and y[list(x).index(9.0)] == 20.0
    x, _ = finite_points(series[0])
    assert 9.0 not in x  # on the way up the case at U = 9 is stable, off the branch


def test_partial_store_plots_without_missing_cases(partial):
    fig = plot.figure(partial, "bifurcation")
    assert_no_empty_panel(fig)
    assert legend_texts(fig)[:3] == list(SERIES_NAMES[:3])  # (P = 40, n = 5) never started
    for ax in fig.axes:
        series = lines(ax, "series")
        assert len(series) == 3
        x, y = finite_points(series[1])  # n = 5, P = 0: computed up to U = 11 only
        assert x.size and x.max() <= 11.0 and np.all(y != 0)
        for ln in ax.get_lines():  # nothing at all is drawn for the n = 5 cases not computed
            if to_rgba(ln.get_color()) == to_rgba(plot.OKABE_ITO[1]) and ln.get_gid() != "U_cr":
                assert finite_points(ln)[0].max() <= 11.0
        assert len(lines(ax, "U_cr")) == 3
    for kind in ("traces", "phase_planes", "trajectory", "shapes", "stress_field"):
        f = plot.figure(partial, kind, select="U=13,U=14")
        assert_no_empty_panel(f)
        labels = legend_texts(f) or [panel_name(ax) for ax in f.axes]
        assert not any("n = 5" in lab for lab in labels), (kind, labels)


def figure_label(o) -> str:
    """The y label of a figure's panel: its long name and units (none when dimensionless)."""
    return o.long_name + ("" if o.units in ("", "1") else f" ({o.units})")


def test_figures(sweep):
    """A panel per figure of the schema (figure=True) the store holds over U, its y label
    from the variable's long_name and units, a line per (P, n) marked as in bifurcation."""
    figures = [o for o in schema.steady_scalars() if o.figure]
    assert set(SWEEP_FIGURES) <= {o.name for o in figures}
    declared = [o for o in figures if o.name in sweep]  # schema order
    assert sorted(o.name for o in declared) == sorted(SWEEP_FIGURES)
    fig = plot.figure(sweep, "figures")
    axes = fig.axes
    assert len(axes) == len(declared)
    assert [ax.get_ylabel().replace("\n", " ") for ax in axes] == [
        figure_label(o) for o in declared
    ]
    assert all(ax.get_xlabel() == "$U$" for ax in axes)
    assert_no_empty_panel(fig)
    texts = legend_texts(fig)
    assert texts[:4] == list(SERIES_NAMES)
    assert {"not settled", "failed", "stable (hanging state)", r"linear $U_{cr}$"} <= set(texts)
    for ax, o in zip(axes, declared, strict=True):
        series = lines(ax, "series")
        assert len(series) == 4 and not lines(ax, "series_min")  # one variable per panel
        ns = lines(ax, "status:not_settled")
        assert len(ns) == 1 and set(ns[0].get_xdata()) == {NOT_SETTLED["U"]}
        assert [set(ln.get_xdata()) for ln in lines(ax, "status:failed")] == [{FAILED["U"]}]
        assert len(lines(ax, "U_cr")) == 4
        x, y = finite_points(series[2])  # uniform, P = 40: the store's values where periodic
        want = sweep[o.name].sel(P=40.0, n=np.inf)
        periodic = sweep["status"].sel(P=40.0, n=np.inf).values == "periodic"
        assert list(x) == list(U[periodic]) and list(y) == list(want.values[periodic])

    # an output the store lacks, or holds only as NaN, has no panel; the labels do not
    # need the store's attributes (the schema's are the fallback)
    fewer = sweep.drop_vars(["sigma_max", "sigma_min"]).assign(period=sweep["period"] * np.nan)
    for v in fewer.variables:
        fewer[v].attrs = {}
    fig = plot.figure(fewer, "figures")
    held = [o for o in declared if o.name not in ("sigma_max", "sigma_min", "period")]
    assert [ax.get_ylabel().replace("\n", " ") for ax in fig.axes] == [
        figure_label(o) for o in held
    ]


def test_figures_of_a_new_output(monkeypatch, tmp_path):
    """A figure declared in the schema only (figure=True) is drawn by the figures kind with
    no change to the plot code; an output that is not a figure is not."""
    from hmspipe.store import open_store

    new = schema.Output("x_test", "1", "a test figure", figure=True)
    other = schema.Output("y_test", "s", "not a figure")
    monkeypatch.setattr(schema, "OUTPUTS", schema.OUTPUTS + (new, other))
    monkeypatch.setattr(schema, "OUTPUT", schema.OUTPUT | {"x_test": new, "y_test": other})
    assert new in schema.steady_scalars() and other in schema.steady_scalars()

    ds = sweep_dataset()
    periodic = ds["status"].values == "periodic"
    grid = U[:, None, None] + P[None, :, None] / 10 + np.zeros((1, 1, N.size))
    ds["x_test"] = (("U", "P", "n"), np.where(periodic, grid, np.nan))
    ds["y_test"] = (("U", "P", "n"), grid)
    ds = open_store(write_dataset(labelled(ds, kind="sweep"), tmp_path / "new.h5"))
    assert ds["x_test"].attrs["long_name"] == "a test figure"  # the store labels it

    fig = plot.figure(ds, "figures")
    assert len(fig.axes) == len(SWEEP_FIGURES) + 1
    ax = fig.axes[-1]
    assert ax.get_ylabel() == "a test figure"
    assert "not a figure" not in [a.get_ylabel() for a in fig.axes]
    series = lines(ax, "series")
    assert len(series) == 4
    x, y = finite_points(series[3])  # n = 5, P = 40: periodic from U = 11, not settled at 12
    assert list(x) == [11.0, 13.0, 14.0] and list(y) == [15.0, 17.0, 18.0]
    assert len(lines(ax, "status:not_settled")) == 1

    # held alone, it is still a figure of the store, and the only one
    only = ds[["status", "x_test", "y_test"]]
    assert plot.available_kinds(only) == ["figures"]
    (ax,) = plot.figure(only, "figures").axes
    assert ax.get_ylabel() == "a test figure" and len(lines(ax, "series")) == 4


def test_one_period_kinds(sweep):
    sel = "U=14"  # four cases: (P, n) lines
    fig = plot.figure(sweep, "traces", select=sel)
    assert [ax.get_ylabel() for ax in fig.axes] == [
        plot.LABELS[k] for k in ("theta", "eta", "zeta")
    ]
    assert all(ax.get_xlabel() == r"$\tau$" for ax in fig.axes)
    assert legend_texts(fig) == list(SERIES_NAMES)
    for ax in fig.axes:
        cases = lines(ax, "case")
        assert len(cases) == 4
        x = cases[2].get_xdata()  # uniform, P = 40: period 0.28, closed at phase 1
        assert x[0] == 0.0 and x[-1] == pytest.approx(0.28)

    fig = plot.figure(sweep, "phase_planes", select=sel)
    assert [ax.get_xlabel() for ax in fig.axes] == [
        plot.LABELS[k] for k in ("theta", "eta", "zeta")
    ]
    assert fig.axes[0].get_ylabel() == plot.LABELS["dtheta"]
    th, dth = lines(fig.axes[0], "case")[0].get_data()
    amp = 40 * math.sqrt(14 - 9.3)
    assert np.max(th) == pytest.approx(amp)
    assert np.max(dth) == pytest.approx(2 * np.pi * amp / 0.2, rel=1e-6)  # spectral d/dtau

    fig = plot.figure(sweep, "trajectory", select=sel)
    (ax,) = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == (r"$\eta$", r"$\zeta$")
    assert len(lines(ax, "case")) == 4

    for kind, gid in (("shapes", "shape"), ("stress_field", None)):
        fig = plot.figure(sweep, kind, select=sel)
        assert_no_empty_panel(fig)
        panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
        assert len(panels) == 4
        assert [panel_name(ax) for ax in panels] == list(SERIES_NAMES)
        cbar = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
        assert len(cbar) == 1
        for ax in panels:
            if gid:
                assert len(lines(ax, gid)) == plot.SNAPSHOTS
                assert (ax.get_xlabel(), ax.get_ylabel()) == ("$Y$", "$X$")
                assert ax.yaxis_inverted()
            else:
                assert [c.get_gid() for c in ax.collections] == ["sigma"]
                assert (ax.get_xlabel(), ax.get_ylabel()) == ("$s$", r"$\tau/T$")


def test_select_one_case_and_not_settled_label(sweep):
    fig = plot.figure(sweep, "traces", select="U=12,P=40,n=5")
    assert legend_texts(fig) == ["n = 5, P = 40, U = 12 (not settled)"]
    fig = plot.figure(sweep, "traces", select="U=14, P=40, n=uniform")
    assert legend_texts(fig) == ["uniform, P = 40, U = 14"]
    # without a selection: more than MAX_CASES cases, two U values are kept
    fig = plot.figure(sweep, "traces")
    texts = legend_texts(fig)
    # U with data: 10 .. 14; kept: 14 and the one nearest the middle, 12
    assert len(texts) == 8 and {t.split("U = ")[1][:2] for t in texts} == {"12", "14"}


def test_steady_state_store(stores):
    from hmspipe.store import open_store

    ds = open_store(stores["steady"])
    for kind in ("traces", "phase_planes", "trajectory", "shapes", "stress_field"):
        fig = plot.figure(ds, kind, select="U=14,n=uniform")
        assert_no_empty_panel(fig)
        names = legend_texts(fig) or [panel_name(ax) for ax in fig.axes if panel_name(ax)]
        assert names == ["uniform, P = 40, U = 14"]
    with pytest.raises(plot.SelectError, match="P = 0 is not in the store"):
        plot.figure(ds, "traces", select="P=0")


def test_stability_map_contours(stores):
    from hmspipe.store import open_store

    fig = plot.figure(open_store(stores["map"]), "stability_map")
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2
    for ax, name in zip(panels, ("U_cr", "dU_cr"), strict=True):
        assert (ax.get_xlabel(), ax.get_ylabel()) == (r"$\beta$", "$P$")
        assert name in [c.get_gid() for c in ax.collections]
    bars = [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bars == [r"$U_{cr}$", r"$\delta U_{cr}$"]
    div = lines(panels[0], "status:divergence")
    assert len(div) == 1 and tuple(div[0].get_xydata()[0]) == (0.05, 0.0)
    assert_no_empty_panel(fig)


def test_stability_map_lines_and_ucr_beta(stores, sweep):
    from hmspipe.store import open_store

    # a sweep's linear U_cr over (P, n): lines over P, one per pattern, and the increase
    fig = plot.figure(sweep, "stability_map")
    assert [ax.get_ylabel() for ax in fig.axes] == [r"$U_{cr}$", r"$\delta U_{cr}$"]
    assert all(ax.get_xlabel() == "$P$" for ax in fig.axes)
    assert legend_texts(fig) == ["uniform", "n = 5"]
    inc = lines(fig.axes[1], "series")
    assert [tuple(ln.get_ydata()) for ln in inc] == [
        pytest.approx((0.0, 1.1)),
        pytest.approx((0.0, 1.5)),
    ]

    ds = open_store(stores["map_n"])
    fig = plot.figure(ds, "ucr_beta", select="P=0,P=40")
    assert [ax.get_title() for ax in fig.axes] == ["P = 0", "P = 40"]
    for ax in fig.axes:
        assert (ax.get_xlabel(), ax.get_ylabel()) == (r"$\beta$", "$U_{cr}$")
        assert len(lines(ax, "series")) == 3  # n = uniform, 5, 10
    assert legend_texts(fig)[:3] == ["uniform", "n = 5", "n = 10"]
    assert "divergence" in legend_texts(fig)
    # five P values: the absence and the strongest field
    fig = plot.figure(ds, "ucr_beta")
    assert [ax.get_title() for ax in fig.axes] == ["P = 0", "P = 40"]


def test_argand(stores):
    from hmspipe.store import open_store

    fig = plot.figure(open_store(stores["loci"]), "argand")
    a, b, c = fig.axes
    assert (a.get_xlabel(), a.get_ylabel()) == (r"Re($\Omega$)", r"Im($\Omega$)")
    assert (b.get_xlabel(), b.get_ylabel()) == ("$U$", r"Re($\Omega$)")
    assert (c.get_xlabel(), c.get_ylabel()) == ("$U$", r"Im($\Omega$)")
    for ax in fig.axes:
        assert len(lines(ax, "series")) == 4
    assert legend_texts(fig)[:4] == [f"mode {m}" for m in range(1, 5)]
    (ucr,) = lines(b, "U_cr")
    assert ucr.get_xdata()[0] == pytest.approx(10.0)
    assert to_rgba(ucr.get_color()) == to_rgba(plot.OKABE_ITO[1])  # the second branch
    fig = plot.figure(open_store(stores["loci"]), "argand", select="mode=1,mode=2")
    assert len(lines(fig.axes[0], "series")) == 2


# ----------------------------------------------------------------------------- selection


def test_select(sweep):
    assert plot.select(sweep, None) is sweep
    one = plot.select(sweep, "U=14.0000001,P=40,n=uniform")
    assert dict(one.sizes) | {} == {"U": 1, "P": 1, "n": 1, "phase": N_PHASE, "s": N_S}
    assert np.isinf(one.n.values[0])
    two = plot.select(sweep, "U=11,U=14")
    assert list(two.U.values) == [11.0, 14.0]
    assert plot.select(sweep, "beta=0.142").sizes == sweep.sizes  # a fixed input that matches
    for spec, msg in (
        ("U=14.5", r"U = 14\.5 is not in the store \(it holds U = 8, 9"),
        ("n=7", "n = 7 is not in the store"),
        ("beta=0.2", r"beta = 0\.2 is not in the store \(it holds beta = 0\.142\)"),
        ("Q=1", r"unknown key 'Q' \(this store has U, P, n"),
        ("U14", "expected key=value"),
        ("P=x", "P = 'x' is not a number"),
    ):
        with pytest.raises(plot.SelectError, match=msg):
            plot.select(sweep, spec)


# ----------------------------------------------------------------------------- errors


def test_errors(tmp_path, stores, sweep):
    text = tmp_path / "notes.h5"
    text.write_text("not a store\n")
    bare = tmp_path / "bare.h5"
    with h5py.File(bare, "w") as f:
        f["x"] = np.arange(3.0)
    out = tmp_path / "fig.png"
    with pytest.raises(StoreError, match="not a readable HDF5/netCDF file"):
        plot.plot_store(text, out)
    with pytest.raises(StoreError, match="not an hmspipe store"):
        plot.plot_store(bare, out)
    with pytest.raises(StoreError, match="no such file"):
        plot.plot_store(tmp_path / "missing.h5", out)
    with pytest.raises(StoreError, match="no argand plot: this 'sweep' store lacks eigenvalue"):
        plot.figure(sweep, "argand")
    with pytest.raises(StoreError) as err:
        plot.plot_store(stores["loci"], out, kind="shapes")
    assert "\n" not in str(err.value) and "lacks centreline shapes" in str(err.value)
    with pytest.raises(StoreError, match="for the selected cases"):
        plot.figure(sweep, "traces", select="U=8")  # stable everywhere: no series
    with pytest.raises(plot.PlotError, match=r"must end in \.png, \.pdf or \.svg"):
        plot.plot_store(stores["sweep"], tmp_path / "fig.jpg")
    with pytest.raises(plot.PlotError, match="unknown kind"):
        plot.figure(sweep, "histogram")
    empty = sweep_dataset()
    empty["status"][:] = ""
    for v in empty.data_vars:
        if empty[v].dtype.kind == "f":
            empty[v][:] = np.nan
    write_dataset(empty, tmp_path / "empty.h5")
    with pytest.raises(StoreError, match="nothing to plot"):
        plot.plot_store(tmp_path / "empty.h5", out)


# ----------------------------------------------------------------------------- files


def test_plot_store_files(tmp_path, stores):
    written = plot.plot_store(stores["sweep"], tmp_path / "fig.png", select="U=14")
    names = sorted(p.name for p in written)
    kinds = plot.available_kinds(plot.select(xr.open_dataset(stores["sweep"]), "U=14"))
    assert names == sorted(f"fig_{k}.png" for k in kinds)
    assert {"fig_bifurcation.png", "fig_figures.png"} <= set(names)
    for p in written:
        head = p.read_bytes()[:8]
        assert head == b"\x89PNG\r\n\x1a\n" and p.stat().st_size < 400_000
    one = plot.plot_store(stores["sweep"], tmp_path / "b.pdf", kind="bifurcation")
    assert one == [tmp_path / "b.pdf"] and one[0].read_bytes()[:5] == b"%PDF-"
    svg = plot.plot_store(stores["map"], tmp_path / "m.svg")
    assert svg == [tmp_path / "m.svg"] and b"<svg" in svg[0].read_bytes()[:400]
    assert not list(tmp_path.glob(".*.tmp"))
    from PIL import Image

    with Image.open(written[0]) as im:
        dpi = im.info.get("dpi", (0, 0))[0]
        assert round(dpi) == plot.DPI
        assert im.size[0] == round(plot.DOUBLE * plot.DPI)


# ----------------------------------------------------------------------------- CLI


def test_plot_command(tmp_path, stores):
    runner = CliRunner()
    res = runner.invoke(cli.cli, ["plot", str(stores["loci"]), "-o", str(tmp_path / "l.svg")])
    assert res.exit_code == 0, res.output
    assert res.output == f"wrote {tmp_path / 'l.svg'}\n"
    res = runner.invoke(cli.cli, ["plot", str(stores["loci"]), "--select", "U=1,Q=2"])
    assert res.exit_code == 2 and "Invalid value for '--select': unknown key 'Q'" in res.output
    res = runner.invoke(cli.cli, ["plot", str(stores["loci"]), "-o", "x.gif"])
    assert res.exit_code == 2 and "must end in .png" in res.output
    res = runner.invoke(cli.cli, ["plot", str(stores["loci"]), "--kind", "nope"])
    assert res.exit_code == 2
    res = runner.invoke(cli.cli, ["plot", str(stores["loci"]), "--kind", "shapes"])
    assert isinstance(res.exception, StoreError)


def test_cli_main(tmp_path, stores, capsys):
    steady = tmp_path / "case.h5"
    steady.write_bytes(stores["steady"].read_bytes())
    assert cli.main(["plot", str(steady), "--kind", "traces"]) == 0
    assert capsys.readouterr().out == f"wrote {tmp_path / 'case.png'}\n"
    assert (tmp_path / "case.png").is_file()
    assert cli.main(["plot", str(stores["sweep"]), "--kind", "argand"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Error: ") and err.count("\n") == 1 and "lacks eigenvalue" in err
    bad = tmp_path / "bad.h5"
    bad.write_text("text")
    assert cli.main(["plot", str(bad)]) == 2
    assert "not a readable HDF5/netCDF file" in capsys.readouterr().err


# ----------------------------------------------------------------------------- motions

# the cases of the line (P = 40, uniform) that do not settle but are recognised: no period,
# extrema the envelope over the time observed, and their Poincare section
MOTIONS = {12.0: "quasi_periodic", 13.0: "chaotic", 14.0: "transient"}
MOTION_LINE = {"P": 40.0, "n": np.inf}
MOTION_TEXTS = {
    "quasi_periodic": ("quasi-periodic (envelope)", "^", "none"),
    "chaotic": ("chaotic (envelope)", "*", "filled"),
    "transient": ("transient (envelope)", "d", "none"),
}
DOUBLED = {"U": 11.0, **MOTION_LINE}  # a periodic case with two maxima per period
SECTION_FINITE = {"periodic": 24, "quasi_periodic": 256, "chaotic": 200, "transient": 40}


def section_maxima(status: str, amp: float, size: int = schema.SECTION_POINTS) -> np.ndarray:
    """The last maxima of the tip rotation (deg), NaN-padded at the start: a cycle (constant,
    or alternating for DOUBLED), a torus (an irrational rotation: a closed curve), chaos (the
    Henon map: a scattered set), a transient (an alternation decaying to a fixed point)."""
    m = SECTION_FINITE[status]
    k = np.arange(m)
    if status == "periodic":
        v = np.full(m, amp)
    elif status == "quasi_periodic":
        v = amp + 0.2 * amp * np.cos(2 * np.pi * 0.5 * (math.sqrt(5.0) - 1.0) * k)
    elif status == "chaotic":
        x, y, v = 0.1, 0.0, np.empty(m)
        for j in range(m + 100):
            x, y = 1.0 - 1.4 * x * x + y, 0.3 * x
            if j >= 100:
                v[j - 100] = amp + 0.15 * amp * x
    else:
        v = amp + 0.3 * amp * np.exp(-0.08 * k) * (-1.0) ** k
    out = np.full(size, np.nan)
    out[size - m :] = v
    return out


def motion_dataset() -> xr.Dataset:
    """The sweep with the cases MOTIONS of the line MOTION_LINE recognised as such (status,
    envelope, no period, no series over one period) and a Poincare section for every
    oscillating case (outputs: poincare)."""
    ds = sweep_dataset().copy(deep=True)
    ds["status"] = ds["status"].astype("<U16")  # room for the longer statuses
    sec = np.full((U.size, P.size, N.size, schema.SECTION_POINTS), np.nan)
    for i, u in enumerate(U):
        for j, p in enumerate(P):
            for k, n in enumerate(N):
                case = {"U": u, "P": p, "n": n}
                st = str(ds["status"].values[i, j, k])
                amp = float(ds["theta_tip_max_deg"].values[i, j, k])
                if case["P"] == MOTION_LINE["P"] and n == MOTION_LINE["n"] and u in MOTIONS:
                    st = MOTIONS[u]
                    v = section_maxima(st, amp)
                    env = float(np.nanmax(v))
                    ds["status"][i, j, k] = st
                    ds["period"][i, j, k] = np.nan
                    for name in SWEEP_FIGURES[1:]:
                        ds[name][i, j, k] = ds[name].values[i, j, k] * env / amp
                    ds["theta_tip_min_deg"][i, j, k] = -1.1 * env
                    for name in ("theta_tip_deg", "eta_tip", "zeta_tip"):
                        ds[name][i, j, k] = np.nan
                    for name in ("shape_x", "shape_y", "sigma"):
                        ds[name][i, j, k] = np.nan
                    sec[i, j, k] = v
                elif st in ("periodic", "not_settled"):
                    v = section_maxima("periodic", amp)
                    if case == DOUBLED:
                        v[v.size - SECTION_FINITE["periodic"] + 1 :: 2] = 0.8 * amp
                    sec[i, j, k] = v
    ds["section_theta_deg"] = (("U", "P", "n", "section"), sec)
    ds = ds.assign_coords(section=np.arange(schema.SECTION_POINTS))
    return labelled(ds, kind="sweep", inputs={"beta": 0.142, "gamma": 18.9, "modes": 4})


def steady_motion_dataset(status: str = "chaotic", points: int | None = None) -> xr.Dataset:
    """One case as hmspipe simulate -o writes it with outputs: poincare, a motion that does
    not settle: no period, its envelope, its section (points: how many maxima it holds)."""
    from hmspipe.steady import SteadyState
    from hmspipe.store import case_dataset

    res = SteadyState(
        status=status, U=13.0, theta_tip_max_deg=36.0, theta_tip_min_deg=-40.0, motion=status
    )
    v = section_maxima(status, 30.0)
    if points is not None:
        v[: v.size - points] = np.nan
    res.series = {"section_theta_deg": v}
    return case_dataset(res, {"P": 40.0, "n": "uniform", "U": 13.0, "modes": 4})


@pytest.fixture(scope="module")
def motion_stores(tmp_path_factory):
    d = tmp_path_factory.mktemp("motions")
    out = {
        "sweep": motion_dataset(),
        "steady": steady_motion_dataset(),
        "steady_few": steady_motion_dataset(points=7),
    }
    return {k: write_dataset(ds, d / f"{k}.h5") for k, ds in out.items()}


@pytest.fixture(scope="module")
def motions(motion_stores):
    from hmspipe.store import open_store

    return open_store(motion_stores["sweep"])


def test_bifurcation_of_motions(motions):
    """A torus, chaos and a slow transient are marked by their envelope (max and min), a
    marker and a legend entry each, never on the periodic line; a torus and chaos also as
    the cloud of their section maxima in the tip-rotation panel."""
    fig = plot.figure(motions, "bifurcation")
    assert_no_empty_panel(fig)
    texts = legend_texts(fig)
    assert texts[:4] == list(SERIES_NAMES)
    assert {t for t, *_ in MOTION_TEXTS.values()} | {"section maxima"} <= set(texts)
    colour = to_rgba(plot.OKABE_ITO[2])  # the 3rd line: uniform, P = 40
    line = motions.sel(MOTION_LINE)
    from hmspipe.plot.bifurcation import BIFURCATION_PANELS

    held = [(vmax, vmin) for _, vmax, vmin in BIFURCATION_PANELS if vmax in motions]
    assert len(held) == len(fig.axes) == 4
    for ax, (vmax, vmin) in zip(fig.axes, held, strict=True):
        for u, st in MOTIONS.items():
            text, marker, fill = MOTION_TEXTS[st]
            (mk,) = lines(ax, f"status:{st}")
            assert set(mk.get_xdata()) == {u} and mk.get_marker() == marker
            assert (mk.get_markerfacecolor() == "none") == (fill == "none")
            assert mk.get_linestyle() == "None" and to_rgba(mk.get_color()) == colour
            want = [line[vmax].sel(U=u).item(), line[vmin].sel(U=u).item()]
            assert sorted(mk.get_ydata()) == sorted(want)  # the envelope
        for ln in lines(ax, "series") + lines(ax, "series_min"):  # the periodic line
            x, _ = finite_points(ln)
            if to_rgba(ln.get_color()) == colour:
                assert list(x) == [11.0]  # periodic there only
        cloud = lines(ax, "section")
        if vmax != "theta_tip_max_deg":
            assert not cloud
            continue
        (cloud,) = cloud
        x, y = finite_points(cloud)
        assert to_rgba(cloud.get_color()) == colour and cloud.get_linestyle() == "None"
        counts = {u: int((x == u).sum()) for u in set(x)}
        assert counts == {12.0: SECTION_FINITE["quasi_periodic"], 13.0: SECTION_FINITE["chaotic"]}
        want = line["section_theta_deg"].sel(U=13.0).values
        assert sorted(y[x == 13.0]) == sorted(want[np.isfinite(want)])

    # the figures kind: the same marks, and no period for these cases (a mark at the foot
    # of the period panel, in axes coordinates, as for the other cases without one)
    stale = motions.copy(deep=True)
    stale["period"].loc[{"U": 13.0, **MOTION_LINE}] = 0.3  # never drawn, even when held
    fig = plot.figure(stale, "figures")
    assert {t for t, *_ in MOTION_TEXTS.values()} <= set(legend_texts(fig))
    assert "section maxima" not in legend_texts(fig)
    (period_ax,) = [ax for ax in fig.axes if ax.get_ylabel().startswith("period")]
    for st in MOTIONS.values():
        for ln in lines(period_ax, f"status:{st}"):
            assert ln.get_transform() is period_ax.get_xaxis_transform()
            assert list(ln.get_ydata()) == [0.03]
    for ln in lines(period_ax, "series"):
        x, y = finite_points(ln)
        assert not set(x) & set(MOTIONS) or to_rgba(ln.get_color()) != colour
        assert 0.3 not in y
    theta_ax = fig.axes[1]
    (mk,) = lines(theta_ax, "status:chaotic")
    assert list(mk.get_xdata()) == [13.0]


def test_poincare(motions, motion_stores):
    """A panel per chosen case: its return map (the pairs of consecutive finite maxima),
    titled by the case and its status, and its maxima against k below."""
    from hmspipe.store import open_store

    assert "poincare" in plot.KINDS
    assert "poincare" in plot.available_kinds(motions)
    assert plot.available_kinds(open_store(motion_stores["steady"])) == ["poincare"]
    assert plot.available_kinds(open_store(motion_stores["steady_few"])) == []

    fig = plot.figure(motions, "poincare", select="U=11,U=12,U=13,U=14,P=40,n=uniform")
    maps = [ax for ax in fig.axes if ax.get_label() == "return_map"]
    strips = [ax for ax in fig.axes if ax.get_label() == "section_series"]
    assert len(maps) == len(strips) == 4
    status = {11.0: "periodic", 12.0: "quasi-periodic", 13.0: "chaotic", 14.0: "transient"}
    names = [panel_name(ax) for ax in maps]
    assert names == [f"U = {u:g}, {st}" for u, st in status.items()]
    for ax, strip, u in zip(maps, strips, status, strict=True):
        st = str(motions["status"].sel(U=u, **MOTION_LINE).item())
        want = motions["section_theta_deg"].sel(U=u, **MOTION_LINE).values
        finite = want[np.isfinite(want)]
        (pts,) = lines(ax, "return_map")
        x, y = pts.get_data()
        assert len(x) == SECTION_FINITE[st] - 1  # NaNs dropped: consecutive pairs
        assert list(x) == list(finite[:-1]) and list(y) == list(finite[1:])
        assert pts.get_linestyle() == "None"
        assert (ax.get_xlabel(), ax.get_ylabel()) == (
            r"$\theta_k$ (deg)",
            r"$\theta_{k+1}$ (deg)",
        )
        (ser,) = lines(strip, "section")
        assert len(ser.get_xdata()) == SECTION_FINITE[st]
        assert ser.get_xdata()[-1] == schema.SECTION_POINTS - 1  # the newest last
    # the cycle with two maxima per period: two dots
    (pts,) = lines(maps[0], "return_map")
    assert len(set(map(tuple, pts.get_xydata()))) == 2

    # a one-case store as hmspipe simulate -o writes it
    fig = plot.figure(open_store(motion_stores["steady"]), "poincare")
    (ax,) = [a for a in fig.axes if a.get_label() == "return_map"]
    assert panel_name(ax) == "uniform, P = 40, U = 13, chaotic"
    assert len(lines(ax, "return_map")[0].get_xdata()) == SECTION_FINITE["chaotic"] - 1
    with pytest.raises(StoreError, match="no poincare plot: this 'steady_state' store lacks"):
        plot.figure(open_store(motion_stores["steady_few"]), "poincare")
    with pytest.raises(StoreError, match="no poincare plot for the selected cases"):
        plot.figure(motions, "poincare", select="U=8")  # stable: no section


def test_motion_files(tmp_path, motion_stores):
    written = plot.plot_store(motion_stores["sweep"], tmp_path / "m.png", kind="poincare",
                              select="U=12,U=13,U=14,P=40,n=uniform")  # fmt: skip
    assert written == [tmp_path / "m.png"] and written[0].read_bytes()[:4] == b"\x89PNG"
    res = CliRunner().invoke(
        cli.cli,
        ["plot", str(motion_stores["steady"]), "--kind", "poincare", "-o", str(tmp_path / "s.svg")],
    )
    assert res.exit_code == 0, res.output


# ----------------------------------------------------------------------------- branches


@dataclass
class FakeBranches:
    """What hmspipe.store.branches_dataset reads of an orbits.Branches."""

    hopf: dict | None
    bifurcations: list
    points: list
    branches: list = field(default_factory=list)
    wall_s: float = 0.0


N_MULT = 4  # 2N, N = 2: a cycle has 3 non-trivial multipliers
HOPF_SUPER, TORUS = 10.0, 13.0  # the line P = 0: supercritical, a torus bifurcation
HOPF_SUB, FOLD = 11.0, 10.0  # the line P = 40: subcritical, the fold of its cycles


def branch_point(U, kind, branch, stable, amp, multipliers=None, eigenvalues=None) -> dict:
    """A point of a continued branch, its figures from the amplitude amp (deg)."""
    figs = {"theta_tip_max_deg": amp, "theta_tip_min_deg": -amp, "eta_tip_max": 0.005 * amp,
            "eta_tip_min": -0.005 * amp, "zeta_tip_max": -1e-4 * amp, "zeta_tip_min": -1e-3 * amp,
            "sigma_max": 0.05 * amp, "sigma_min": -0.05 * amp}  # fmt: skip
    return {"U": U, "kind": kind, "branch": branch, "stable": stable, "trivial_error": 1e-10,
            "period": None if kind == "equilibrium" else 0.3, "multipliers": multipliers,
            "eigenvalues": eigenvalues, **figs}  # fmt: skip


def equilibria(Us, U_hopf) -> list[dict]:
    """The hanging state (branch 0, theta 0) up to the Hopf point, its eigenvalues."""
    return [branch_point(u, "equilibrium", 0, True, 0.0,
                         eigenvalues=[complex(0.1 * (u - U_hopf), 17.0),
                                      complex(0.1 * (u - U_hopf), -17.0), -1.0, -2.0])
            for u in Us]  # fmt: skip


def torus_line() -> FakeBranches:
    """A supercritical Hopf point at 10, its cycles stable up to a torus bifurcation at 13
    (a complex pair of multipliers leaves the unit circle), unstable on to 16."""
    pts = equilibria([6.0, 8.0, HOPF_SUPER], HOPF_SUPER)
    for u in (10.0, 10.5, 11.5, 12.5, 13.0, 14.0, 15.0, 16.0):
        r = 1.0 + 0.1 * (u - TORUS)
        mult = [r * np.exp(1j), r * np.exp(-1j), 0.9 if u == 10.0 else 0.2]
        if u == 10.0:
            mult = [1.0, 0.3 * np.exp(1j), 0.3 * np.exp(-1j)]
        kind = "hopf" if u == HOPF_SUPER else "cycle"
        pts.append(branch_point(u, kind, 1, u <= TORUS, 40 * math.sqrt(u - HOPF_SUPER), mult))
    return FakeBranches(
        hopf={"U": HOPF_SUPER, "frequency": 17.0, "criticality": "supercritical", "l1": -0.01},
        bifurcations=[{"kind": "torus", "U": TORUS, "branch": 1}],
        points=pts,
    )


def fold_line() -> FakeBranches:
    """A subcritical Hopf point at 11, its cycles unstable back to a fold at 10 (a real
    multiplier through 1), stable from there on to 16."""
    pts = equilibria([6.0, 8.0, HOPF_SUB], HOPF_SUB)
    down = [(11.0, 0.0), (10.6, 10.0), (10.2, 20.0), (FOLD, 30.0)]
    up = [(10.5, 45.0), (12.0, 60.0), (14.0, 75.0), (16.0, 85.0)]
    for j, (u, amp) in enumerate(down + up):
        lead = 1.0 + 0.02 * (u - FOLD) if j < len(down) else 1.0 - 0.01 * amp
        kind = "hopf" if j == 0 else "cycle"
        pts.append(branch_point(u, kind, 1, j >= len(down) - 1, amp, [lead, 0.1, -0.05]))
    return FakeBranches(
        hopf={"U": HOPF_SUB, "frequency": 18.0, "criticality": "subcritical", "l1": 0.01},
        bifurcations=[
            {"kind": "fold", "U": FOLD, "branch": 1},
            {"kind": "hopf", "U": HOPF_SUB, "branch": 0},
        ],  # listed again  # fmt: skip
        points=pts,
    )


def branches_store(lines: dict, axes: dict, inputs: dict) -> xr.Dataset:
    from hmspipe.store import branches_dataset

    return branches_dataset(lines, axes, inputs, N_MULT)


@pytest.fixture(scope="module")
def branch_stores(tmp_path_factory):
    """one: the torus line alone (P = 40, uniform, from its inputs); two: the torus line
    (P = 0) and the fold line (P = 40), uniform; other: the fold line alone at P = 20."""
    d = tmp_path_factory.mktemp("branches")
    base = {"modes": 2, "beta": 0.142, "gamma": 18.9, "U_range": [6.0, 16.0]}
    out = {
        "one": branches_store({(): torus_line()}, {}, base | {"P": 40.0, "n": "uniform"}),
        "two": branches_store(
            {(0,): torus_line(), (1,): fold_line()}, {"P": [0.0, 40.0]}, base | {"n": "uniform"}
        ),  # fmt: skip
        "other": branches_store({(): fold_line()}, {}, base | {"P": 20.0, "n": "uniform"}),
    }
    return {k: write_dataset(ds, d / f"{k}.h5") for k, ds in out.items()}


@pytest.fixture(scope="module")
def two_lines(branch_stores):
    from hmspipe.store import open_store

    return open_store(branch_stores["two"])


def xy(line):
    """The finite vertices of a line, as (x, y) pairs."""
    x, y = finite_points(line)
    return list(zip(x.round(9), y.round(9), strict=True))


def test_every_store_layout_is_drawn():
    from hmspipe.store import KINDS

    assert set(plot.STORE_KINDS) == set(KINDS)


def test_branch_kinds_available(branch_stores, stores):
    from hmspipe.store import open_store

    assert "branches" in plot.STORE_KINDS
    assert {"branches", "multipliers"} <= set(plot.KINDS)
    for k in ("one", "two", "other"):
        assert plot.available_kinds(open_store(branch_stores[k])) == ["branches", "multipliers"]
    for p in stores.values():  # nothing of a branches figure in the other stores
        got = plot.available_kinds(open_store(p))
        assert "branches" not in got and "multipliers" not in got
    with pytest.raises(StoreError, match="no bifurcation plot: this 'branches' store lacks"):
        plot.figure(open_store(branch_stores["one"]), "bifurcation")


def test_branches(two_lines):
    """The branches against U: the panels of the bifurcation kind, a colour per cycle
    branch, the hanging state grey, solid where stable and dashed where not, the change at
    the bifurcation, the bifurcations marked on their branch with a legend entry each."""
    from hmspipe.plot.bifurcation import BIFURCATION_PANELS

    fig = plot.figure(two_lines, "branches")
    ref = plot.figure(sweep_dataset(), "bifurcation")
    assert [ax.get_ylabel() for ax in fig.axes] == [ax.get_ylabel() for ax in ref.axes]
    assert len(fig.axes) == len(BIFURCATION_PANELS)
    assert all(ax.get_xlabel() == "$U$" for ax in fig.axes)
    assert_no_empty_panel(fig)
    texts = legend_texts(fig)
    assert texts[:2] == ["P = 0", "P = 40"]
    assert {"hanging state", "stable", "unstable", "Hopf (supercritical)",
            "Hopf (subcritical)", "torus", "fold"} <= set(texts)  # fmt: skip
    ax = fig.axes[0]  # the tip rotation
    c0, c1 = to_rgba(plot.OKABE_ITO[0]), to_rgba(plot.OKABE_ITO[1])
    stable, unstable = lines(ax, "branch:stable"), lines(ax, "branch:unstable")
    assert all(ln.get_linestyle() == "-" for ln in stable)
    assert unstable and all(ln.get_linestyle() == "--" for ln in unstable)
    by = {(to_rgba(ln.get_color()), ln.get_linestyle()): ln for ln in stable + unstable}
    # P = 0: stable from the Hopf point up to the torus at 13, unstable beyond
    x, y = finite_points(by[(c0, "-")])
    assert x.min() == HOPF_SUPER and x.max() == TORUS
    assert y.max() == pytest.approx(40 * math.sqrt(TORUS - HOPF_SUPER))
    x, _ = finite_points(by[(c0, "--")])
    assert x.min() == TORUS and x.max() == 16.0
    # P = 40: unstable from the subcritical Hopf point back to the fold, stable from it on
    x, _ = finite_points(by[(c1, "--")])
    assert x.min() == FOLD and x.max() == HOPF_SUB
    x, _ = finite_points(by[(c1, "-")])
    assert x.min() == FOLD and x.max() == 16.0
    # the hanging state: grey, theta 0, solid
    grey = [ln for ln in stable if to_rgba(ln.get_color()) == to_rgba(MARK_GREY)]
    assert len(grey) == 2 and all(set(finite_points(ln)[1]) == {0.0} for ln in grey)
    assert lines(ax, "branch_min:unstable")  # the minimum drawn alike
    # the bifurcations: on their branch, max and min, a marker per kind
    (torus,) = lines(ax, "bifurcation:torus")
    amp = 40 * math.sqrt(TORUS - HOPF_SUPER)
    assert xy(torus) == [(TORUS, round(amp, 9)), (TORUS, round(-amp, 9))]
    assert torus.get_marker() == "X" and to_rgba(torus.get_color()) == c0
    (fold,) = lines(ax, "bifurcation:fold")
    assert xy(fold) == [(FOLD, 30.0), (FOLD, -30.0)] and fold.get_marker() == "v"
    hopf = lines(ax, "bifurcation:hopf")  # once per line (listed twice on P = 40)
    assert sorted(set(finite_points(ln)[0][0] for ln in hopf)) == [HOPF_SUPER, HOPF_SUB]
    assert len(hopf) == 2 and all(set(finite_points(ln)[1]) == {0.0} for ln in hopf)
    faces = {finite_points(ln)[0][0]: ln.get_markerfacecolor() for ln in hopf}
    assert faces[HOPF_SUB] == "none" and faces[HOPF_SUPER] != "none"  # subcritical: open
    # a line picked by --select: the one line, named by its P
    one = plot.figure(two_lines, "branches", select="P=40")
    assert legend_texts(one)[0] == "P = 40"
    assert {"Hopf (subcritical)", "fold"} <= set(legend_texts(one))
    assert "torus" not in legend_texts(one)


def test_branches_all_stable_has_no_stability_entries(tmp_path):
    from hmspipe.store import open_store

    br = torus_line()
    br.points = [p for p in br.points if p["U"] <= TORUS]
    br.bifurcations = []
    ds = open_store(write_dataset(branches_store({(): br}, {}, {"P": 0.0, "n": "uniform"}),
                                  tmp_path / "s.h5"))  # fmt: skip
    fig = plot.figure(ds, "branches")
    texts = legend_texts(fig)
    assert texts == ["uniform, P = 0", "hanging state", "Hopf (supercritical)"]
    assert not any(lines(ax, "branch:unstable") for ax in fig.axes)


def test_a_vanishing_bifurcation_is_drawn_open_and_named_in_the_legend(tmp_path):
    """A bifurcation the finer runs lack (orbits.truncation: vanishing) is stored with its
    status, drawn with an open marker and named as such in the legend."""
    from hmspipe.store import open_store

    br = torus_line()
    br.bifurcations = [b | {"status": "vanishing", "U_error": math.inf} for b in br.bifurcations]
    ds = open_store(write_dataset(branches_store({(): br}, {}, {"P": 0.0, "n": "uniform"}),
                                  tmp_path / "v.h5"))  # fmt: skip
    assert list(ds.bifurcation_status.values) == ["vanishing"]
    fig = plot.figure(ds, "branches")
    assert any("vanishing at finer N" in t for t in legend_texts(fig))
    marks = [ln for ax in fig.axes for ln in ax.lines if ln.get_gid() == "bifurcation:torus"]
    assert marks and all(ln.get_markerfacecolor() == "none" for ln in marks)
    plain = open_store(write_dataset(branches_store({(): torus_line()}, {}, {"P": 0.0}),
                                     tmp_path / "p.h5"))  # fmt: skip
    assert not any("vanishing" in t for t in legend_texts(plot.figure(plain, "branches")))


def test_multipliers(two_lines):
    """(a) the moduli against U with the unit line, the largest solid or dashed as the
    point is stable, the bifurcations at modulus 1; (b) the complex plane, the unit
    circle, the multipliers coloured by U, the critical ones marked."""
    fig = plot.figure(two_lines, "multipliers")
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2
    ax, cx = panels
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$U$", r"$|\mu|$")
    assert ax.get_yscale() == "log"
    (unit,) = lines(ax, "unit")
    assert set(unit.get_ydata()) == {1.0}
    c0 = to_rgba(plot.OKABE_ITO[0])
    (st,) = [ln for ln in lines(ax, "modulus:stable") if to_rgba(ln.get_color()) == c0]
    (un,) = [ln for ln in lines(ax, "modulus:unstable") if to_rgba(ln.get_color()) == c0]
    assert st.get_linestyle() == "-" and un.get_linestyle() == "--"
    x, y = finite_points(st)
    assert x.max() == TORUS and np.all(y <= 1.0 + 1e-12)
    x, y = finite_points(un)
    assert x.min() == TORUS and y.max() == pytest.approx(1.3)
    assert lines(ax, "moduli")  # the others, thin
    marks = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid().startswith("bif")}
    assert {"bifurcation:torus", "bifurcation:fold", "bifurcation:hopf"} == set(marks)
    assert all(set(ln.get_ydata()) == {1.0} for ln in marks.values())
    # the complex plane: no eigenvalue of an equilibrium, the unit circle, colour by U
    (circle,) = lines(cx, "unit_circle")
    r = np.hypot(*circle.get_data())
    assert np.allclose(r, 1.0)
    assert (cx.get_xlabel(), cx.get_ylabel()) == (r"Re($\mu$)", r"Im($\mu$)")
    dots = cx.collections
    assert {c.get_gid() for c in dots} == {"multipliers", "multipliers_unstable"}
    U_dots = np.concatenate([np.asarray(c.get_array()) for c in dots])
    assert U_dots.min() == HOPF_SUPER and U_dots.max() == 16.0  # the cycles only
    n_cycle = 8 * 3 + 8 * 3  # points x non-trivial multipliers, both lines
    assert U_dots.size == n_cycle
    (torus,) = lines(cx, "bifurcation:torus")
    z = torus.get_xdata() + 1j * torus.get_ydata()
    assert np.allclose(np.abs(z), 1.0) and sorted(np.angle(z)) == pytest.approx([-1.0, 1.0])
    (fold,) = lines(cx, "bifurcation:fold")
    assert list(fold.get_xdata()) == [1.0] and list(fold.get_ydata()) == [0.0]
    bars = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    assert len(bars) == 1 and bars[0].get_ylabel() == "$U$"
    assert {"Hopf (supercritical)", "torus", "fold", "stable", "unstable"} <= set(legend_texts(fig))


def test_multipliers_need_a_cycle(tmp_path):
    from hmspipe.store import open_store

    br = torus_line()
    br.points = [p for p in br.points if p["kind"] == "equilibrium"]
    br.bifurcations = []
    ds = open_store(write_dataset(branches_store({(): br}, {}, {"P": 0.0}), tmp_path / "e.h5"))
    assert plot.available_kinds(ds) == ["branches"]
    with pytest.raises(StoreError, match="no multipliers plot"):
        plot.figure(ds, "multipliers")


def overlay_lines(fig):
    return {gid: [ln for ax in fig.axes for ln in lines(ax, gid)]
            for gid in ("overlay:stable", "overlay:unstable")}  # fmt: skip


def test_overlay(sweep, branch_stores, two_lines):
    """The branches drawn over the sweep's bifurcation diagram, each line over the sweep's
    line of the same P and n, in its colour; the sweep's own lines as without."""
    from hmspipe.store import open_store

    plain = plot.figure(sweep, "bifurcation")
    fig = plot.figure(sweep, "bifurcation", overlay=two_lines)
    assert len(fig.axes) == len(plain.axes)
    for a, b in zip(plain.axes, fig.axes, strict=True):
        for gid in ("series", "series_min", "U_cr", "status:failed"):
            assert [xy(ln) for ln in lines(a, gid)] == [xy(ln) for ln in lines(b, gid)]
        assert not [ln for ln in a.get_lines() if "overlay" in str(ln.get_gid())]
    drawn = overlay_lines(fig)
    assert drawn["overlay:stable"] and drawn["overlay:unstable"]
    assert all(ln.get_linestyle() == "--" for ln in drawn["overlay:unstable"])
    colours = {to_rgba(ln.get_color()) for v in drawn.values() for ln in v}
    # matched: (P = 0, uniform) and (P = 40, uniform), the 1st and 3rd lines of the sweep
    assert colours == {to_rgba(plot.OKABE_ITO[0]), to_rgba(plot.OKABE_ITO[2]),
                       to_rgba(MARK_GREY)}  # fmt: skip
    ax = fig.axes[0]
    assert lines(ax, "overlay_min:stable")
    assert [xy(ln)[0][0] for ln in lines(ax, "bifurcation:torus")] == [TORUS]
    texts = legend_texts(fig)
    assert texts[:4] == list(SERIES_NAMES)  # the sweep's legend first, as it was
    assert {"continuation, stable", "continuation, unstable", "torus", "fold",
            "Hopf (supercritical)", "Hopf (subcritical)"} <= set(texts)  # fmt: skip

    # one line (P = 40 and uniform from its inputs) over the sweep's 3rd line only; a path
    fig = plot.figure(sweep, "bifurcation", overlay=branch_stores["one"])
    drawn = overlay_lines(fig)
    cycle = {to_rgba(ln.get_color()) for v in drawn.values() for ln in v} - {to_rgba(MARK_GREY)}
    assert cycle == {to_rgba(plot.OKABE_ITO[2])}

    # unmatched: not drawn, unless there is one line of each (its legend says what differs)
    other = open_store(branch_stores["other"])
    with pytest.raises(plot.OverlayError, match="no line of the overlay .*P = 20.* matches"):
        plot.figure(sweep, "bifurcation", overlay=other)
    fig = plot.figure(sweep, "bifurcation", select="P=0,n=uniform", overlay=other)
    assert overlay_lines(fig)["overlay:stable"]
    assert "continuation (P = 20), stable" in legend_texts(fig)
    # an overlay only over the kinds that draw one, and only of a store they draw
    with pytest.raises(plot.OverlayError, match="ucr_beta kinds, not figures"):
        plot.figure(sweep, "figures", overlay=two_lines)
    with pytest.raises(plot.OverlayError, match="holds no continued branches"):
        plot.figure(sweep, "bifurcation", overlay=sweep)


def test_no_overlay_is_unchanged(sweep, tmp_path):
    """Without an overlay the bifurcation figure is the same file as before."""
    a = plot.save(plot.figure(sweep, "bifurcation"), tmp_path / "a.svg").read_bytes()
    b = plot.save(plot.figure(sweep, "bifurcation", overlay=None), tmp_path / "b.svg")
    assert a == b.read_bytes()


def test_overlay_files_and_cli(tmp_path, stores, branch_stores):
    out = plot.plot_store(stores["sweep"], tmp_path / "o.png", overlay=branch_stores["two"])
    assert out == [tmp_path / "o.png"] and out[0].read_bytes()[:4] == b"\x89PNG"
    written = plot.plot_store(branch_stores["two"], tmp_path / "b.svg")
    assert [p.name for p in written] == ["b_branches.svg", "b_multipliers.svg"]
    with pytest.raises(plot.OverlayError, match="holds a .sweep., not branches or boundaries"):
        plot.plot_store(stores["sweep"], tmp_path / "x.png", overlay=stores["sweep"])
    with pytest.raises(plot.OverlayError, match="not traces"):
        plot.plot_store(stores["sweep"], tmp_path / "x.png", kind="traces",
                        overlay=branch_stores["two"])  # fmt: skip

    runner = CliRunner()
    target = tmp_path / "cli.svg"
    args = ["plot", str(stores["sweep"]), "--overlay", str(branch_stores["two"]), "-o", str(target)]
    res = runner.invoke(cli.cli, args)
    assert res.exit_code == 0, res.output
    assert res.output == f"wrote {target}\n" and b"<svg" in target.read_bytes()[:400]
    res = runner.invoke(cli.cli, ["plot", str(stores["sweep"]), "--overlay",
                                  str(branch_stores["other"]), "-o", str(target)])  # fmt: skip
    assert res.exit_code == 2 and "Invalid value for '--overlay'" in res.output
    res = runner.invoke(cli.cli, ["plot", str(branch_stores["one"]), "--kind", "multipliers",
                                  "-o", str(tmp_path / "m.png")])  # fmt: skip
    assert res.exit_code == 0 and (tmp_path / "m.png").is_file()
    (option,) = [p for p in cli.plot.params if p.name == "overlay"]
    assert "branches store" in option.help


def test_real_branches(tmp_path):
    """A small continuation (N = 2, U 5 to 8) as hmspipe continue -o writes it: both kinds
    drawn, the Hopf point marked at theta 0, and over a sweep as its overlay."""
    from hmspipe.orbits import continue_branch
    from hmspipe.params import Field, Numerics, Pattern, Pipe
    from hmspipe.store import open_store

    br = continue_branch(Pipe(), Field(), Pattern(), Numerics(modes=2), U_range=(5.0, 8.0))
    ds = branches_store({(): br}, {}, {"P": 0.0, "n": "uniform", "modes": 2})
    ds = open_store(write_dataset(ds, tmp_path / "br.h5"))
    assert plot.available_kinds(ds) == ["branches", "multipliers"]
    fig = plot.figure(ds, "branches")
    assert_no_empty_panel(fig)
    (hopf,) = lines(fig.axes[0], "bifurcation:hopf")
    assert finite_points(hopf)[0][0] == pytest.approx(br.hopf["U"])
    assert set(finite_points(hopf)[1]) == {0.0}
    assert f"Hopf ({br.hopf['criticality']})" in legend_texts(fig)
    assert lines(fig.axes[0], "branch:stable")
    fig = plot.figure(ds, "multipliers")
    assert_no_empty_panel(fig)
    fig = plot.figure(sweep_dataset(), "bifurcation", select="P=0,n=uniform", overlay=ds)
    assert overlay_lines(fig)["overlay:stable"]
    written = plot.plot_store(tmp_path / "br.h5", tmp_path / "real.png")
    assert [p.name for p in written] == ["real_branches.png", "real_multipliers.png"]
