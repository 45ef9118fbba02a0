"""The figures of linear stability:

- ``stability_map``: U_cr over (beta, P) as filled contours, or as lines over one axis, and
  its increase over P = 0 (Fig. 4 a, b).
- ``ucr_beta``: U_cr against beta for several patterns n, one panel per P (Fig. 5).
- ``argand``: eigenvalue loci Omega(U) in the complex plane, and Re, Im against U.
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
    inputs_of,
    labels_of,
    params_of,
    same_value,
)
from .frame import add_legend, legend_row_count, new_frame, proxy
from .style import LABELS, MARK_GREY, UCR_DASH, style_of

# Argand branches drawn when a store holds more than twice as many (not schema.MAX_MODES,
# the Galerkin limit)
ARGAND_BRANCHES = 4
# x-axes of a stability map, in preference order
MAP_X_ORDER = ("beta", "P", "gamma", "alpha", "phi0", "density_ratio", "modes", "n")


def _ucr_source(ds):
    """U_cr over map axes (not over U), or None."""
    if "U_cr" not in ds or "U" in ds["U_cr"].dims or not finite_any(ds["U_cr"]):
        return None
    return ds["U_cr"]


def _numeric_axis(ds, d) -> bool:
    if d not in ds.coords:
        return False
    c = np.asarray(ds[d].values)
    return c.dtype.kind in "fiu" and bool(np.isfinite(c.astype(float)).all())


def _map_axes(ds, da) -> tuple[list[str], list[str]]:
    """(varying dims of da, those that can be an x-axis, in preference order)."""
    varying = [d for d in da.dims if ds.sizes[d] > 1]
    xs = [d for d in MAP_X_ORDER if d in varying and _numeric_axis(ds, d)]
    xs += [d for d in varying if d not in xs and _numeric_axis(ds, d)]
    return varying, xs


def has_stability_map(ds) -> bool:
    """Whether ds holds U_cr over an axis that can be drawn (not U)."""
    da = _ucr_source(ds)
    return da is not None and bool(_map_axes(ds, da)[1])


def has_ucr_beta(ds) -> bool:
    """Whether ds holds U_cr over several beta and several patterns n."""
    da = _ucr_source(ds)
    return (
        da is not None
        and "beta" in da.dims
        and "n" in da.dims
        and ds.sizes["beta"] > 1
        and ds.sizes["n"] > 1
        and _numeric_axis(ds, "beta")
    )


def has_argand(ds) -> bool:
    """Whether ds holds eigenvalue loci over U."""
    return all(v in ds and "U" in ds[v].dims for v in ("Omega_real", "Omega_imag")) and (
        finite_any(ds["Omega_real"])
    )


def _lines_over(ds, da, x: str, kinds=None):
    """(params, x values, U_cr, divergence mask) for every line of da over x."""
    others = [d for d in da.dims if d != x]
    xv = np.asarray(ds[x].values, dtype=float)
    out = []
    for idx in combos(ds, others):
        line = da.isel(idx).transpose(x)
        y = np.asarray(line.values, dtype=float)
        if not np.isfinite(y).any():
            continue
        div = np.zeros(y.size, bool)
        if kinds is not None:
            div = np.asarray(kinds.isel(idx).transpose(x).values).astype(str) == "divergence"
        out.append((params_of(ds, idx), xv, y, div))
    return out


def _draw_lines(ax, lines, labels, colours=None) -> list:
    handles = []
    for i, ((_, xv, y, div), lab) in enumerate(zip(lines, labels, strict=True)):
        colour, ls = colours[i] if colours else style_of(i)
        ax.plot(xv, y, color=colour, ls=ls, marker="o", gid="series")
        if div.any():
            ax.plot(
                xv[div],
                y[div],
                color=colour,
                ls="none",
                marker="s",
                mfc="none",
                ms=5,
                gid="status:divergence",
            )
        handles.append(proxy(lab, color=colour, ls=ls, marker="o"))
    return handles


PHYSICAL = ("beta", "gamma", "alpha", "phi0", "density_ratio", "P", "n")  # a case's pipe


def _same(a, b) -> bool:
    return same_value(a, b, rel=1e-9)


def _boundary_overlay(ds, overlay, x: str, panels) -> list:
    """Where a boundaries store's curves go on a figure of U_cr over x: panels is a list of
    (axes, fixed params of the panel, [(line params, colour)]); the curves are drawn in the
    panel (and the colour of the line) whose pipe is the overlay's, the map's own inputs
    agreeing with it too; OverlayError naming the parameter otherwise. Returns the legend
    handles."""
    from .boundaries import draw_curves
    from .errors import OverlayError

    q = overlay.attrs.get("boundary_q")
    if q != x:
        raise OverlayError(f"the boundaries are over {q}; this figure's axis is {x}")
    theirs = inputs_of(overlay)
    mine = inputs_of(ds)
    for k in PHYSICAL:
        if k != x and k in mine and k in theirs and k not in ds.dims and \
                not _same(mine[k], theirs[k]):  # fmt: skip
            raise OverlayError(f"the boundaries are at {k} = {theirs[k]}, the map at {mine[k]}")
    for ax, fixed, lines in panels:
        if any(k in theirs and not _same(v, theirs[k]) for k, v in fixed.items()):
            continue
        for params, colour in lines:
            if all(k not in theirs or _same(v, theirs[k]) for k, v in params.items()
                   if k in PHYSICAL and k != x):  # fmt: skip
                return draw_curves(ax, overlay, colour=colour, overlay=True)
    where = ", ".join(f"{k} = {theirs[k]}" for k in PHYSICAL if k != x and k in theirs
                      and k in ds.dims)  # fmt: skip
    raise OverlayError(f"no line of this figure has the boundaries' {where or 'pipe'}")


def _p_zero(ds, da) -> int | None:
    if "P" not in da.dims or ds.sizes["P"] < 2:
        return None
    P = np.asarray(ds["P"].values, dtype=float)
    hits = np.flatnonzero(np.abs(P) <= 1e-12)
    return int(hits[0]) if hits.size else None


def stability_map(ds, overlay=None):
    """U_cr as filled contours over two axes (P up), or as lines over one axis; beside it
    the increase over P = 0 when P is an axis that holds 0. overlay: a boundaries store
    over the lines' axis, its curves (every crossing) over the line of its pipe."""
    from matplotlib.ticker import MaxNLocator

    da = _ucr_source(ds)
    varying, xs = _map_axes(ds, da)
    kinds = ds["kind"] if "kind" in ds and ds["kind"].dims == da.dims else None
    i0 = _p_zero(ds, da)
    contour = len(varying) == 2 and len(xs) == 2
    if contour:
        x, y = xs if "P" not in xs else (next(d for d in xs if d != "P"), "P")
        Z = np.asarray(da.transpose(..., y, x).values, dtype=float).reshape(
            ds.sizes[y], ds.sizes[x]
        )
        ok = np.isfinite(Z)
        contour = ok.sum() >= 4 and np.nanmax(Z) > np.nanmin(Z)
    if contour and overlay is not None:
        from .errors import OverlayError

        raise OverlayError("boundary curves are drawn over a map along one axis: --select "
                           "the other (P=40, say)")  # fmt: skip
    if contour:
        X, Y = np.asarray(ds[x].values, float), np.asarray(ds[y].values, float)
        fields = [("U_cr", Z)]
        if i0 is not None and y == "P":
            fields.append(("dU_cr", Z - Z[i0][None, :]))
        fig, axes = new_frame(len(fields), row_height=2.4)
        for ax, (name, F) in zip(axes, fields, strict=True):
            M = np.ma.masked_invalid(F)
            if not (np.nanmax(F) > np.nanmin(F)):
                levels = 3
            else:
                levels = MaxNLocator(nbins=10, steps=[1, 2, 2.5, 5, 10]).tick_values(
                    np.nanmin(F), np.nanmax(F)
                )
            cs = ax.contourf(X, Y, M, levels=levels, cmap="viridis")
            cs.set_gid(name)
            lines = ax.contour(X, Y, M, levels=cs.levels, colors="k", linewidths=0.4)
            ax.clabel(lines, lines.levels[::2], fontsize=6, fmt="%g")
            if kinds is not None:
                K = np.asarray(kinds.transpose(..., y, x).values).astype(str)
                K = K.reshape(Z.shape)
                jj, ii = np.nonzero(K == "divergence")
                if jj.size:
                    ax.plot(X[ii], Y[jj], ls="none", marker="x", color="w", gid="status:divergence")
            cb = fig.colorbar(cs, ax=ax)
            cb.set_label(LABELS[name])
            ax.set_xlabel(LABELS.get(x, x))
            ax.set_ylabel(LABELS.get(y, y))
        return fig

    x = xs[0]
    lines = _lines_over(ds, da, x, kinds)
    labels = labels_of([p for p, *_ in lines], fixed_params(ds))
    panels = [("U_cr", lines, labels)]
    if i0 is not None:
        if x == "P":
            dlines = [(p, xv, y - y[i0], np.zeros_like(d)) for p, xv, y, d in lines]
            panels.append(("dU_cr", dlines, labels))
        else:
            base = {
                tuple((k, fmt_value(k, v)) for k, v in p.items() if k != "P"): y
                for p, _, y, _ in lines
                if abs(as_number(p.get("P"))) <= 1e-12
            }
            dl, dlab = [], []
            for (p, xv, y, _), lab in zip(lines, labels, strict=True):
                key = tuple((k, fmt_value(k, v)) for k, v in p.items() if k != "P")
                if abs(as_number(p.get("P"))) > 1e-12 and key in base:
                    dl.append((p, xv, y - base[key], np.zeros(y.size, bool)))
                    dlab.append(lab)
            if dl:
                panels.append(("dU_cr", dl, dlab))
    colours = {lab: style_of(i) for i, lab in enumerate(labels)}
    extra = any(d.any() for *_, d in lines)
    fig, axes = new_frame(len(panels), legend_rows=legend_row_count(len(labels) + extra))
    handles = []
    for ax, (name, ls_, labs) in zip(axes, panels, strict=True):
        h = _draw_lines(ax, ls_, labs, [colours[lab] for lab in labs])
        if name == "U_cr":
            handles = h
        ax.set_xlabel(LABELS.get(x, x))
        ax.set_ylabel(LABELS[name])
    if extra:
        handles.append(proxy("divergence", color=MARK_GREY, ls="none", marker="s", mfc="none"))
    if overlay is not None:
        drawn = [(p, colours[lab][0]) for (p, *_), lab in zip(lines, labels, strict=True)]
        handles += _boundary_overlay(ds, overlay, x, [(axes[0], {}, drawn)])
    add_legend(fig, handles if len(lines) > 1 or extra or overlay is not None else [])
    if len(lines) == 1 and not extra and labels[0]:
        axes[0].set_title(labels[0])
    return fig


def ucr_beta(ds, overlay=None):
    """U_cr against beta, a line per pattern n, a panel per P (the least and the largest P
    when there are more than four). overlay: a boundaries store over beta, its curves
    (every crossing) in the panel of its P over the line of its n."""
    da = _ucr_source(ds)
    kinds = ds["kind"] if "kind" in ds and ds["kind"].dims == da.dims else None
    if "P" in da.dims:
        P = np.asarray(ds["P"].values, dtype=float)
        picks = list(range(P.size)) if P.size <= 4 else [int(np.argmin(P)), int(np.argmax(P))]
        views = [
            (
                f"P = {fmt_value('P', P[i])}",
                da.isel(P=i),
                None if kinds is None else kinds.isel(P=i),
                {"P": float(P[i])},
            )
            for i in picks
        ]
    else:
        p = inputs_of(ds).get("P")
        views = [(f"P = {fmt_value('P', p)}" if p is not None else "", da, kinds, {})]
    panels = []
    for title, v, k, fixed in views:
        lines = _lines_over(ds, v, "beta", k)
        if lines:
            panels.append((title, lines, fixed))
    if not panels:
        raise StoreError("no ucr_beta plot: no U_cr has been computed")
    allp = []
    for _, lines, _ in panels:
        for p, *_ in lines:
            if p not in allp:
                allp.append(p)
    labels = labels_of(allp, fixed_params(ds))
    colours = [style_of(i) for i in range(len(allp))]
    fig, axes = new_frame(len(panels), legend_rows=legend_row_count(len(allp)))
    extra = False
    for ax, (title, lines, _) in zip(axes, panels, strict=True):
        idx = [allp.index(p) for p, *_ in lines]
        _draw_lines(ax, lines, [labels[i] for i in idx], [colours[i] for i in idx])
        extra |= any(d.any() for *_, d in lines)
        if title:
            ax.set_title(title)
        ax.set_xlabel(LABELS["beta"])
        ax.set_ylabel(LABELS["U_cr"])
    handles = [
        proxy(lab, color=c, ls=ls, marker="o") for lab, (c, ls) in zip(labels, colours, strict=True)
    ]
    if extra:
        handles.append(proxy("divergence", color=MARK_GREY, ls="none", marker="s", mfc="none"))
    if overlay is not None:
        handles += _boundary_overlay(ds, overlay, "beta", [
            (ax, fixed, [(p, colours[allp.index(p)][0]) for p, *_ in lines])
            for ax, (_, lines, fixed) in zip(axes, panels, strict=True)])  # fmt: skip
    add_legend(fig, handles)
    return fig


def argand(ds):
    """The loci Omega(U) of the branches (the first ARGAND_BRANCHES of more than twice as
    many), Re and Im against U, and the linear U_cr where the largest growth rate crosses zero."""
    re = ds["Omega_real"].transpose("U", ...)
    im = ds["Omega_imag"].transpose("U", ...)
    U = np.asarray(ds["U"].values, dtype=float)
    R = np.asarray(re.values, dtype=float).reshape(U.size, -1)
    I_ = np.asarray(im.values, dtype=float).reshape(U.size, -1)
    if "mode" in ds.coords and "mode" in re.dims:
        modes = list(np.asarray(ds["mode"].values))
    else:
        modes = list(range(1, R.shape[1] + 1))
    keep = [j for j in range(R.shape[1]) if np.isfinite(R[:, j]).any()]
    if len(keep) > 2 * ARGAND_BRANCHES:
        keep = keep[:ARGAND_BRANCHES]
    labels = labels_of([{"mode": modes[j]} for j in keep])
    if len(keep) == 1:
        labels = [f"mode {fmt_value('mode', modes[keep[0]])}"]
    # linear U_cr: the first crossing of the largest growth rate through zero
    g = np.nanmax(np.where(np.isfinite(R[:, keep]), R[:, keep], -np.inf), axis=1)
    ucr, jcr = math.nan, None
    for i in range(1, U.size):
        if g[i - 1] <= 0 < g[i] and np.isfinite(g[i - 1]):
            ucr = U[i - 1] + (U[i] - U[i - 1]) * (-g[i - 1]) / (g[i] - g[i - 1])
            jcr = int(np.nanargmax(R[i, keep]))
            break
    fig, axes = new_frame(3, legend_rows=legend_row_count(len(keep) + 1))
    handles = []
    for k, (j, lab) in enumerate(zip(keep, labels, strict=True)):
        colour, ls = style_of(k)
        axes[0].plot(
            R[:, j], I_[:, j], color=colour, ls=ls, marker="o", markevery=[0], gid="series"
        )
        axes[1].plot(U, R[:, j], color=colour, ls=ls, gid="series")
        axes[2].plot(U, I_[:, j], color=colour, ls=ls, gid="series")
        handles.append(proxy(lab, color=colour, ls=ls))
    axes[0].axvline(0.0, color=MARK_GREY, lw=0.5, zorder=0)
    axes[1].axhline(0.0, color=MARK_GREY, lw=0.5, zorder=0)
    axes[0].set_xlabel(LABELS["re"])
    axes[0].set_ylabel(LABELS["im"])
    for ax, name in ((axes[1], "re"), (axes[2], "im")):
        ax.set_xlabel(LABELS["U"])
        ax.set_ylabel(LABELS[name])
    if math.isfinite(ucr):
        colour = style_of(jcr)[0]
        for ax in axes[1:]:
            ax.axvline(ucr, color=colour, ls=UCR_DASH, lw=0.8, gid="U_cr")
        handles.append(proxy(r"$U_{cr}$", color=MARK_GREY, ls=UCR_DASH, lw=0.8))
    handles.append(proxy(r"$U = 0$", color=MARK_GREY, ls="none", marker="o"))
    add_legend(fig, handles, ncols=min(len(handles), 6))
    return fig
