"""The bifurcation diagram (Figs. 2 and 6): max/min over one period of the tip rotation (deg),
eta, zeta and the stress against U, one series per line of the non-U sweep axes; every
max/min pair of figures the schema declares (quantities.extremum_pairs) has a panel.

The line joins the periodic cases, the others are marked (hollow: not settled, x: failed, at
the foot of the panel when it has no figures; squares/diamonds: equilibria), cases not
computed yet are absent (a gap, never a zero), and the linear U_cr is a dashed vertical line
where stored. A motion that does not settle but is recognised (quasi-periodic, chaotic, a
slow transient) has no period, and its max and min are the envelope over the time observed:
they are marked on their own (open triangles, stars, thin open diamonds), never joined, and
where the store holds its Poincare section (section_theta_deg) a torus or chaos is drawn in
the tip-rotation panel as the cloud of its section maxima at its U, small dots, as in the
classical brute-force diagram. The helpers draw the figures kind (module scalars) the same
way (no cloud there). A branches store given as the overlay has its continued branches drawn
over the lines they match (module branches), nothing else changed.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import StoreError
from .cases import (
    as_number,
    combos,
    finite_any,
    fixed_params,
    fmt_value,
    labels_of,
    params_of,
    status_of,
)
from .frame import add_legend, legend_row_count, new_frame, proxy
from .quantities import BIFURCATION_PANELS, axis_label
from .style import LABELS, MARK_GREY, UCR_DASH, style_of

# marked statuses of a bifurcation diagram: legend text, marker, filled
STATUS_MARKS = {
    "not_settled": ("not settled", "o", False),
    "failed": ("failed", "x", True),
    "stable": ("stable (hanging state)", "s", True),  # drawn grey: the same for every line
    "static": ("static (deflected)", "D", False),
    "quasi_periodic": ("quasi-periodic (envelope)", "^", False),
    "chaotic": ("chaotic (envelope)", "*", True),
    "transient": ("transient (envelope)", "d", False),
}
ON_BRANCH = ("periodic",)  # statuses joined by the line (not settled: marks only)
# motions that do not settle, recognised: their extrema are an envelope, they have no period
ENVELOPE = ("quasi_periodic", "chaotic", "transient")
NOT_OF_ENVELOPE = ("period",)  # figures never drawn for an envelope status
MARK_SIZES = {"chaotic": 4.5, "transient": 4.0}  # markers that read small at the default size
# the Poincare section: its maxima drawn as a cloud at U for these statuses, in the panel of
# the tip rotation's maximum
CLOUD = "section_theta_deg"
CLOUD_STATUSES = ("quasi_periodic", "chaotic")
CLOUD_PANEL = "theta_tip_max_deg"
CLOUD_TEXT = "section maxima"
NARROW_COLUMNS = 2  # legend columns of a one-panel figure with those motions


def has_u_axis(ds, var: str) -> bool:
    return var in ds and "U" in ds[var].dims and finite_any(ds[var])


def has_bifurcation(ds) -> bool:
    """Whether ds holds tip or stress extrema over a U axis."""
    return any(has_u_axis(ds, v) for p in BIFURCATION_PANELS for v in p[1:])


def _series(ds, names: list[str], kind: str, cloud: bool = False):
    """U and the lines of ds over U: (params, status, values by name, linear U_cr) per
    combination of the other axes of the first of names held over U that has a computed
    case (NaN values for a name a line lacks). StoreError naming kind when none has. And,
    per line, its section maxima over (U, section) where cloud is asked for and the line
    has some for a CLOUD_STATUSES case (NaN elsewhere), else None."""
    ref = ds[next(v for v in names if has_u_axis(ds, v))]
    sdims = [d for d in ref.dims if d != "U"]
    ucr = ds["U_cr"] if "U_cr" in ds and "U" not in ds["U_cr"].dims else None
    U_all = np.asarray(ds["U"].values, dtype=float)

    needed = [v for v in names if v in ds] + (["status"] if "status" in ds else [])
    base = ds[needed]
    series, clouds = [], []
    for idx in combos(ds, sdims):
        sub = base.isel(idx) if idx else base
        st = status_of(sub, U_all.size)
        vals = {}
        for v in names:
            if v in sub and sub[v].dims == ("U",):
                vals[v] = np.asarray(sub[v].values, dtype=float)
            else:
                vals[v] = np.full(U_all.size, np.nan)
        finite = np.zeros(U_all.size, bool)
        for y in vals.values():
            finite |= np.isfinite(y)
        if not (finite.any() or (st == "failed").any()):
            continue  # a line with no case computed yet: absent
        u = math.nan
        if ucr is not None and all(d in idx for d in ucr.dims):
            u = as_number(ucr.isel({d: idx[d] for d in ucr.dims}).values.item())
        series.append((params_of(ds, idx), st, vals, u))
        clouds.append(_cloud(ds, idx, st) if cloud else None)
    if not series:
        raise StoreError(f"no {kind} plot: no case of the store has been computed")
    return U_all, series, clouds


def _cloud(ds, idx: dict, st: np.ndarray):
    """The section maxima (U, section) of one line where its status is a CLOUD_STATUSES one
    (NaN elsewhere), or None when the store holds none for such a case."""
    if CLOUD not in ds or "U" not in ds[CLOUD].dims or "section" not in ds[CLOUD].dims:
        return None
    da = ds[CLOUD]
    if any(d not in idx for d in da.dims if d not in ("U", "section")):
        return None
    sub = da.isel({d: i for d, i in idx.items() if d in da.dims})
    arr = np.asarray(sub.transpose("U", "section").values, dtype=float)
    arr = np.where(np.isin(st, CLOUD_STATUSES)[:, None], arr, np.nan)
    return arr if np.isfinite(arr).any() else None


def _styles(series) -> list[tuple]:
    """(colour, line style, colour key) per line: a colour per combination of the axes other
    than the direction, dashed (dotted) on the way down."""
    colour_keys: list[tuple] = []
    styles = []
    for params, *_ in series:
        key = tuple((k, fmt_value(k, v)) for k, v in params.items() if k != "direction")
        if key not in colour_keys:
            colour_keys.append(key)
        colour, ls = style_of(colour_keys.index(key))
        if params.get("direction") == "down":
            ls = "--" if ls == "-" else ":"
        styles.append((colour, ls, key))
    return styles


def _handles(series, labels, styles, clouds=()) -> tuple[list, list[str]]:
    """The legend (a line per series, the marked statuses present, the section maxima when
    drawn, the linear U_cr), and the marked statuses present."""
    present = [s for s in STATUS_MARKS if any((st == s).any() for _, st, _, _ in series)]
    has_ucr = any(math.isfinite(u) for *_, u in series)
    handles = [
        proxy(lab, color=c, ls=ls, marker="o")
        for lab, (c, ls, _) in zip(labels, styles, strict=True)
    ]
    for s in present:
        text, marker, filled = STATUS_MARKS[s]
        size = {"ms": MARK_SIZES[s]} if s in MARK_SIZES else {}
        handles.append(
            proxy(
                text,
                color=MARK_GREY,
                ls="none",
                marker=marker,
                mfc=MARK_GREY if filled else "none",
                **size,
            )
        )
    if any(c is not None for c in clouds):
        handles.append(proxy(CLOUD_TEXT, color=MARK_GREY, ls="none", marker=".", ms=2.0))
    if has_ucr:
        handles.append(proxy(r"linear $U_{cr}$", color=MARK_GREY, ls=UCR_DASH, lw=0.8))
    return handles, present


def _draw(ax, U_all, series, styles, present, names, gids, clouds=None) -> None:
    """One panel: per series a line (gid from gids) per variable of names through its
    periodic cases, the marked statuses of all of names (an envelope status: not its
    period), its section maxima where clouds are given (one per series or None), and its
    linear U_cr."""
    drawn_ucr = set()
    clouds = clouds or [None] * len(series)
    for (_, st, vals, u), (colour, ls, ckey), cloud in zip(series, styles, clouds, strict=True):
        on = np.isin(st, ON_BRANCH)
        for which, v in zip(gids, names, strict=True):
            y = np.where(on, vals[v], np.nan)
            if not np.isfinite(y).any():
                continue
            marks = list(np.flatnonzero((st == "periodic") & np.isfinite(y)))
            ax.plot(U_all, y, color=colour, ls=ls, marker="o", markevery=marks, gid=which)
        for s in present:
            _, marker, filled = STATUS_MARKS[s]
            mask = st == s
            if not mask.any():
                continue
            kept = [v for v in names if not (s in ENVELOPE and v in NOT_OF_ENVELOPE)]
            if kept:
                xs = np.concatenate([U_all[mask] for _ in kept])
                ys = np.concatenate([vals[v][mask] for v in kept])
            else:
                xs = ys = np.empty(0)
            ok = np.isfinite(ys)
            c = MARK_GREY if s == "stable" else colour  # the hanging state, shared
            kw = dict(
                color=c,
                ls="none",
                marker=marker,
                gid=f"status:{s}",
                mfc=c if filled else "none",
                zorder=3,
            )
            if s in MARK_SIZES:
                kw["ms"] = MARK_SIZES[s]
            if ok.any():
                ax.plot(xs[ok], ys[ok], **kw)
            held = np.zeros(U_all.size, bool)
            for v in kept:
                held |= np.isfinite(vals[v])
            lost = mask & ~held
            if lost.any():  # no figures (a failed case): a mark at the foot of the panel
                ax.plot(
                    U_all[lost],
                    np.full(lost.sum(), 0.03),
                    transform=ax.get_xaxis_transform(),
                    **kw,
                )
        if cloud is not None:
            xs = np.broadcast_to(U_all[:, None], cloud.shape)
            ok = np.isfinite(cloud)
            ax.plot(
                xs[ok],
                cloud[ok],
                color=colour,
                ls="none",
                marker=".",
                ms=1.0,
                mew=0.0,
                gid="section",
                zorder=2.5,
            )
        if math.isfinite(u) and ckey not in drawn_ucr:
            drawn_ucr.add(ckey)
            ax.axvline(u, color=colour, ls=UCR_DASH, lw=0.8, gid="U_cr", zorder=1)


def over_u(ds, panels, kind: str, row_height: float = 2.0, ylabel=None, cloud=None,
            overlay=None):  # fmt: skip
    """A figure of panels (label, variables) over U, a line per variable and series; cloud:
    the variable whose panel also draws the section maxima of a torus or chaos (None: no
    panel does); overlay: a branches store drawn over it (module branches)."""
    names = [v for _, vs in panels for v in vs]
    in_panels = cloud is not None and any(cloud in vs for _, vs in panels)
    U_all, series, clouds = _series(ds, names, kind, cloud=in_panels)
    labels = labels_of([p for p, *_ in series], fixed_params(ds))
    styles = _styles(series)
    handles, present = _handles(series, labels, styles, clouds)
    over = None
    if overlay is not None:
        from .branches import overlay_plan

        over = overlay_plan(overlay, ds, series, styles, names)
        handles = handles + over.handles
    # one column of panels: the longer legend of the motions that do not settle in two
    # columns, so that it fits (the others as before)
    narrow = len(panels) == 1 and (
        any(s in ENVELOPE for s in present) or any(c is not None for c in clouds)
    )
    ncols = NARROW_COLUMNS if narrow else None
    rows = legend_row_count(len(handles), ncols) if ncols else legend_row_count(len(handles))
    fig, axes = new_frame(len(panels), row_height=row_height, legend_rows=rows)
    for ax, (label, vs) in zip(axes, panels, strict=True):
        gids = ("series", "series_min")[: len(vs)]
        _draw(ax, U_all, series, styles, present, vs, gids, clouds if cloud in vs else None)
        if over is not None:
            over.draw(ax, vs)
        ax.set_xlabel(LABELS["U"])
        ax.set_ylabel(label)
    add_legend(fig, handles, ncols=ncols)
    return fig


def bifurcation(ds, overlay=None):
    """A panel per quantity the store holds, a line (max and min) per combination of the
    other sweep axes that has a computed case; overlay: a branches store's Dataset whose
    continued branches are drawn over the lines they match (module branches)."""
    panels = [
        (LABELS[name] if name in LABELS else axis_label(ds, vmax, strip="maximum "), (vmax, vmin))
        for name, vmax, vmin in BIFURCATION_PANELS
        if any(has_u_axis(ds, v) for v in (vmax, vmin))
    ]
    return over_u(ds, panels, "bifurcation", cloud=CLOUD_PANEL, overlay=overlay)
