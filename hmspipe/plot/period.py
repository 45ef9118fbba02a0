"""One period of steady oscillation of chosen cases (Figs. 7-11): ``traces``,
``phase_planes``, ``trajectory``, ``shapes`` and ``stress_field``."""

from __future__ import annotations

import math

import numpy as np

from ..errors import StoreError
from .cases import DrawnCase, case_labels, finite_any, fmt_value, select_cases
from .frame import add_legend, legend_row_count, new_frame, proxy
from .quantities import axis_label, symbol, tip_series
from .style import LABELS, LINESTYLES, OKABE_ITO, style_of

# (label key, variable) of the tip series, from the schema: ((theta, theta_tip_deg), ...)
TIP_SERIES = tuple((symbol(v), v) for v in tip_series())
SNAPSHOTS = 12  # deformed shapes per cycle


def _series_ok(ds, var: str, dims: tuple[str, ...]) -> bool:
    return var in ds and all(d in ds[var].dims for d in dims) and finite_any(ds[var])


def has_traces(ds) -> bool:
    """Whether ds holds a tip series over phase."""
    return any(_series_ok(ds, v, ("phase",)) for _, v in TIP_SERIES)


def has_phase_planes(ds) -> bool:
    """Whether ds holds a tip series over phase, and a period."""
    return has_traces(ds) and "period" in ds and finite_any(ds["period"])


def has_trajectory(ds) -> bool:
    """Whether ds holds eta_tip and zeta_tip over phase."""
    return all(_series_ok(ds, v, ("phase",)) for v in ("eta_tip", "zeta_tip"))


def has_shapes(ds) -> bool:
    """Whether ds holds centreline shapes over phase and s."""
    return all(_series_ok(ds, v, ("phase", "s")) for v in ("shape_x", "shape_y"))


def has_stress_field(ds) -> bool:
    """Whether ds holds the stress field over phase and s."""
    return _series_ok(ds, "sigma", ("phase", "s"))


def _closed(phase: np.ndarray, y: np.ndarray):
    """Periodic samples over [0, 1) closed by their first value at phase 1."""
    return np.append(phase, 1.0), np.append(y, y[:1])


def _phase(sub) -> np.ndarray:
    return np.asarray(sub["phase"].values, dtype=float)


def _derivative(phase: np.ndarray, y: np.ndarray, period: float) -> np.ndarray:
    """d/dtau of periodic samples over one period (spectral for equally spaced phases)."""
    n = y.size
    if n >= 4 and np.allclose(np.diff(phase), 1.0 / n, rtol=1e-6, atol=1e-12):
        Y = np.fft.rfft(y)
        k = np.arange(Y.size)
        if n % 2 == 0:
            Y[-1] = 0.0
        return np.fft.irfft(2j * np.pi * k * Y, n=n) / period
    ext = np.concatenate([phase[-1:] - 1.0, phase, phase[:1] + 1.0])
    yy = np.concatenate([y[-1:], y, y[:1]])
    return np.gradient(yy, ext)[1:-1] / period


def _tip_cases(ds, need_period=False):
    """The tip series the store holds, and the cases with data in any of them."""
    names = [v for _, v in TIP_SERIES if _series_ok(ds, v, ("phase",))]
    return names, (select_cases(ds, tuple(names), need_period) if names else [])


# what the two kinds need (the registry's texts)
NEEDS = {
    "traces": "tip series theta_tip_deg, eta_tip or zeta_tip over phase (outputs: traces)",
    "phase_planes": "tip series over phase with a period (outputs: traces)",
}


def traces(ds, phase_plane: bool = False):
    """A panel per tip series, a line per case over one period (over tau when every case has
    a period, else over tau/T); phase_plane: each series against its derivative in tau."""
    names, cases = _tip_cases(ds, need_period=phase_plane)
    kind = "phase_planes" if phase_plane else "traces"
    if not cases:
        raise StoreError(f"no {kind} plot: no case holds {NEEDS[kind].split(' (')[0]}")
    labels = case_labels(cases, ds)
    panels = [(n, v) for n, v in TIP_SERIES if v in names]
    by_tau = all(math.isfinite(c.period) and c.period > 0 for c in cases)
    fig, axes = new_frame(len(panels), legend_rows=legend_row_count(len(cases)))
    handles = []
    for c, lab, (colour, ls) in zip(cases, labels, _case_styles(cases), strict=True):
        for ax, (_, v) in zip(axes, panels, strict=True):
            if v not in c.data:
                continue
            ph = _phase(c.data)
            y = np.asarray(c.data[v].transpose("phase").values, dtype=float)
            if not np.isfinite(y).any():
                continue
            if phase_plane:
                dy = _derivative(ph, y, c.period)
                xs, ys = np.append(y, y[:1]), np.append(dy, dy[:1])
            else:
                xs, ys = _closed(ph, y)
                if by_tau:
                    xs = xs * c.period
            ax.plot(xs, ys, color=colour, ls=ls, gid="case")
        handles.append(proxy(lab, color=colour, ls=ls))
    for ax, (name, v) in zip(axes, panels, strict=True):
        label = LABELS[name] if name in LABELS else axis_label(ds, v)
        if phase_plane:
            ax.set_xlabel(label)
            ax.set_ylabel(LABELS.get("d" + name, r"$\mathrm{d}/\mathrm{d}\tau$ of " + label))
        else:
            ax.set_xlabel(LABELS["tau"] if by_tau else LABELS["phase"])
            ax.set_ylabel(label)
    add_legend(fig, handles)
    return fig


def phase_planes(ds):
    """Each tip series against its derivative in tau, a line per case."""
    return traces(ds, phase_plane=True)


def trajectory(ds):
    """The tip's path (eta, zeta) over one period, a line per case."""
    cases = [
        c
        for c in select_cases(ds, ("eta_tip", "zeta_tip"))
        if finite_any(c.data["eta_tip"]) and finite_any(c.data["zeta_tip"])
    ]
    if not cases:
        raise StoreError("no trajectory plot: no case holds both eta_tip and zeta_tip")
    labels = case_labels(cases, ds)
    fig, (ax,) = new_frame(1, row_height=2.6, legend_rows=legend_row_count(len(cases), 2))
    handles = []
    for c, lab, (colour, ls) in zip(cases, labels, _case_styles(cases), strict=True):
        eta = np.asarray(c.data["eta_tip"].transpose("phase").values, dtype=float)
        zeta = np.asarray(c.data["zeta_tip"].transpose("phase").values, dtype=float)
        ax.plot(np.append(eta, eta[:1]), np.append(zeta, zeta[:1]), color=colour, ls=ls, gid="case")
        handles.append(proxy(lab, color=colour, ls=ls))
    ax.set_xlabel(LABELS["eta"])
    ax.set_ylabel(LABELS["zeta"])
    add_legend(fig, handles, ncols=min(len(handles), 2))
    return fig


def titled(ax, i: int, lab: str, tagged: bool) -> None:
    """A per-case panel's title: its tag and its case, wrapped to fit a narrow panel."""
    text = (f"({chr(ord('a') + i)}) " if tagged else "") + lab
    lines, line = [], ""
    for part in text.split(", "):
        cand = f"{line}, {part}" if line else part
        if line and len(cand) > 24:
            lines.append(line + ",")
            line = part
        else:
            line = cand
    lines.append(line)
    ax.set_title("\n".join(lines), loc="left", fontsize=7)


def _case_styles(cases: list[DrawnCase]) -> list[tuple[str, str]]:
    """(colour, line style) per case: when U varies, colour names the other parameters and
    the line style the U value (solid for the largest); else a colour per case."""
    Us = sorted({fmt_value("U", c.params["U"]) for c in cases if "U" in c.params}, key=float)
    if len(Us) < 2 or len(Us) > len(LINESTYLES):
        return [style_of(i) for i in range(len(cases))]
    keys: list[tuple] = []
    out = []
    for c in cases:
        key = tuple((k, fmt_value(k, v)) for k, v in c.params.items() if k != "U")
        if key not in keys:
            keys.append(key)
        rank = len(Us) - 1 - Us.index(fmt_value("U", c.params.get("U")))
        out.append((OKABE_ITO[keys.index(key) % len(OKABE_ITO)], LINESTYLES[rank]))
    if len(keys) > len(OKABE_ITO):
        return [style_of(i) for i in range(len(cases))]
    return out


def shapes(ds):
    """SNAPSHOTS centreline shapes over one period, coloured by phase, a panel per case."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    cases = select_cases(ds, ("shape_x", "shape_y"))
    if not cases:
        raise StoreError("no shapes plot: no case holds shape_x and shape_y")
    labels = case_labels(cases, ds)
    fig, axes = new_frame(len(cases), row_height=2.1, tags=False)
    norm = Normalize(0.0, 1.0)
    cmap = "viridis"
    from matplotlib import colormaps

    cm = colormaps[cmap]
    for i, (ax, c, lab) in enumerate(zip(axes, cases, labels, strict=True)):
        ph = _phase(c.data)
        X = np.asarray(c.data["shape_x"].transpose("phase", "s").values, dtype=float)
        Y = np.asarray(c.data["shape_y"].transpose("phase", "s").values, dtype=float)
        picks = np.unique(np.linspace(0, ph.size, SNAPSHOTS, endpoint=False).astype(int))
        for j in picks:
            if np.isfinite(X[j]).any():
                ax.plot(Y[j], X[j], color=cm(norm(ph[j])), lw=0.8, gid="shape")
        ax.plot([0.0], [0.0], ls="none", marker="s", color="k", ms=3, gid="clamp")
        ax.set_aspect("equal", adjustable="box")
        ax.invert_yaxis()  # the pipe hangs: X points down
        ax.set_xlabel(LABELS["Y"])
        ax.set_ylabel(LABELS["X"])
        titled(ax, i, lab, len(cases) > 1)
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=axes, shrink=0.8)
    cb.set_label(LABELS["phase"])
    return fig


def stress_field(ds):
    """The stress sigma over (s, phase), a panel per case on one symmetric colour scale."""
    from matplotlib.colors import Normalize

    cases = select_cases(ds, ("sigma",))
    if not cases:
        raise StoreError("no stress_field plot: no case holds sigma")
    labels = case_labels(cases, ds)
    fields = []
    for c in cases:
        ph = _phase(c.data)
        s = np.asarray(c.data["s"].values, dtype=float)
        F = np.asarray(c.data["sigma"].transpose("phase", "s").values, dtype=float)
        fields.append((np.append(ph, 1.0), s, np.vstack([F, F[:1]])))
    vmax = max(float(np.nanmax(np.abs(F))) for *_, F in fields) or 1.0
    norm = Normalize(-vmax, vmax)
    fig, axes = new_frame(len(cases), row_height=2.0, tags=False)
    mesh = None
    for i, (ax, (ph, s, F), lab) in enumerate(zip(axes, fields, labels, strict=True)):
        mesh = ax.pcolormesh(
            s,
            ph,
            np.ma.masked_invalid(F),
            shading="nearest",
            cmap="RdBu_r",
            norm=norm,
            rasterized=True,
        )
        mesh.set_gid("sigma")
        ax.set_xlabel(LABELS["s"])
        ax.set_ylabel(LABELS["phase"])
        titled(ax, i, lab, len(cases) > 1)
    cb = fig.colorbar(mesh, ax=axes, shrink=0.9)
    cb.set_label(LABELS["sigma"])
    return fig
