"""The stability boundaries of a boundaries store (hmspipe boundary -o) in the (q, U) plane:
each flutter curve solid where the onset is soft (l1 < 0) and dashed where it is hard
(l1 > 0), each divergence curve in its own colour, the parts of a curve that do not bound
the stable hanging state (other eigenvalues unstable there) thin, and the special points
marked, one marker per kind, named in the legend; under them, where the store has its grid,
the regions shaded: stable (white), flutter, divergence. A curve of folds of cycles is drawn
dash-dotted with the band of hard flutter between it and its Hopf curve hatched, and the
band's width U_H - U_fold in a second panel."""

from __future__ import annotations

import json
import math

import numpy as np

from .frame import add_legend, legend_row_count, new_frame, proxy
from .style import LABELS, MARK_GREY

FLUTTER_COLOUR, DIVERGENCE_COLOUR, CYCLE_FOLD_COLOUR = "#2166ac", "#b2182b", "#762a83"
REGION_COLOURS = ("#ffffff", "#d1e5f0", "#fddbc7")  # stable, flutter, divergence (light)
SPECIAL_MARKS = {
    "fold_q": ("fold of the boundary in q", "s"),
    "hopf_hopf": ("Hopf-Hopf", "D"),
    "zero_hopf": ("zero-Hopf", "P"),
    "generalized_hopf": ("generalized Hopf (soft | hard)", "*"),
    "bogdanov_takens": ("Bogdanov-Takens", "X"),
}


def curve_slices(ds):
    """(slice of `point`, kind) of each curve of a boundaries store (its ragged layout)."""
    sizes = np.asarray(ds["curve_size"].values, dtype=int)
    kinds = np.asarray(ds["curve_kind"].values).astype(str)
    ends = np.cumsum(sizes)
    return [(slice(int(e - n), int(e)), k) for n, e, k in zip(sizes, ends, kinds, strict=True)]


def has_boundaries(ds) -> bool:
    return ds.attrs.get("hmspipe_kind") == "boundaries" and "curve_size" in ds


def boundaries(ds):
    from ..boundary import CYCLE_FOLD_CURVE

    q = ds.attrs.get("boundary_q", "q")
    U = np.asarray(ds["U"].values, dtype=float)
    special = np.asarray(ds["special_kind"].values).astype(str)
    folds = bool(np.any(np.asarray(ds["curve_kind"].values).astype(str) == CYCLE_FOLD_CURVE))
    ncols = 3 if folds else 2
    fig, axes = new_frame(2 if folds else 1, row_height=3.2, legend_rows=legend_row_count(
        4 + len(set(special)) + 3 * folds, ncols))  # fmt: skip
    ax = axes[0]
    handles = _shade(ax, ds) if "region" in ds else []
    handles += draw_curves(ax, ds)
    q_range = json.loads(ds.attrs.get("inputs", "{}")).get("q_range")
    if q_range:
        ax.set_xlim(*q_range)
    ax.set_xlabel(LABELS.get(q, q))
    ax.set_ylabel(LABELS["U"])
    lo = [v for v in (np.nanmin(U) if U.size else math.nan,) if math.isfinite(v)]
    if "region" in ds:
        ax.set_ylim(float(ds["region_U"].min()), float(ds["region_U"].max()))
    elif lo:
        ax.set_ylim(bottom=max(0.0, lo[0] - 0.5))
    if folds:
        _band_width(axes[1], ds)
        if q_range:
            axes[1].set_xlim(*q_range)
    add_legend(fig, handles, ncols=ncols)
    return fig


def _band_width(ax, ds) -> None:
    """The width U_H - U_fold of each band of hard flutter against q (the Hopf curve's U
    interpolated at the folds' q), with the folds' change at N + 2 as error bars; 0 at the
    generalized Hopf point."""
    from ..boundary import BAUTIN, CYCLE_FOLD_CURVE, HOPF_CURVE

    q = ds.attrs.get("boundary_q", "q")
    Q = np.asarray(ds[q].values, dtype=float)
    U = np.asarray(ds["U"].values, dtype=float)
    err = np.asarray(ds["U_error"].values, dtype=float)
    for sl, kind in curve_slices(ds):
        if kind != CYCLE_FOLD_CURVE:
            continue
        hq, hU = _hard_hopf_of(ds, Q[sl][-1], HOPF_CURVE, BAUTIN)
        if hq.size < 2:
            continue
        x, width = Q[sl], np.interp(Q[sl], hq, hU) - U[sl]
        e = np.where(np.isfinite(err[sl]), err[sl], np.nan)
        ax.errorbar(x, width, yerr=e, color=CYCLE_FOLD_COLOUR, marker="o", ms=3, lw=1.0,
                    capsize=2, gid="band_width")  # fmt: skip
    ax.axhline(0.0, color=MARK_GREY, lw=0.6)
    ax.set_xlabel(LABELS.get(q, q))
    ax.set_ylabel(r"$U_H - U_\mathrm{fold}$ (hard flutter band)")


def draw_curves(ax, ds, colour=None, overlay: bool = False) -> list:
    """The curves and special points of a boundaries store on ax (module); overlay: all in
    one colour, thinner, over another figure (one legend entry for the curves). Returns the
    legend handles."""
    from ..boundary import CYCLE_FOLD_CURVE, HOPF_CURVE

    q = ds.attrs.get("boundary_q", "q")
    Q = np.asarray(ds[q].values, dtype=float)
    U = np.asarray(ds["U"].values, dtype=float)
    l1 = np.asarray(ds["l1"].values, dtype=float)
    bounding = np.asarray(ds["unstable_others"].values, dtype=float) == 0
    special = np.asarray(ds["special_kind"].values).astype(str)
    handles, seen = [], set()
    for sl, kind in curve_slices(ds):
        if kind == CYCLE_FOLD_CURVE:
            handles += _cycle_folds(ax, ds, sl, colour, overlay, seen)
            continue
        c = colour or (FLUTTER_COLOUR if kind == HOPF_CURVE else DIVERGENCE_COLOUR)
        x, y, hard, bound = Q[sl], U[sl], l1[sl] > 0, bounding[sl]
        for i0, i1, ls, lw in _runs(kind == HOPF_CURVE, hard, bound):
            ax.plot(x[i0 : i1 + 1], y[i0 : i1 + 1], color=c, ls=ls,
                    lw=min(lw, 1.0) if overlay else lw, zorder=3,
                    gid=f"{'overlay' if overlay else 'curve'}:{kind}")  # fmt: skip
        if overlay:
            continue
        key = (kind, bool(np.any(hard)))
        if kind not in seen:
            seen.add(kind)
            name = "flutter (Hopf)" if kind == HOPF_CURVE else "divergence (fold)"
            handles.append(proxy(name + (", soft onset" if kind == HOPF_CURVE else ""),
                                 color=c, lw=1.6))  # fmt: skip
        if kind == HOPF_CURVE and key[1] and "hard" not in seen:
            seen.add("hard")
            handles.append(proxy("flutter, hard onset (l1 > 0)", color=c, ls="--", lw=1.6))
    if overlay:
        handles.append(proxy("continued boundary, every crossing",
                             color=colour or "k", lw=1.0))  # fmt: skip
    elif np.any(~bounding):
        handles.append(proxy("not bounding the stable state", color=MARK_GREY, lw=0.6))
    sq = np.asarray(ds["special_q"].values, dtype=float)
    su = np.asarray(ds["special_U"].values, dtype=float)
    lost = (np.asarray(ds["special_U_error"].values, dtype=float) == math.inf
            if "special_U_error" in ds else np.zeros(special.size, dtype=bool))  # fmt: skip
    for kind in dict.fromkeys(special):
        label, marker = SPECIAL_MARKS.get(kind, (kind, "o"))
        pick = (special == kind) & ~lost
        mfc = "white" if kind == "fold_q" else "k"
        if np.any(pick):
            ax.plot(sq[pick], su[pick], ls="none", marker=marker, color="k", ms=5, zorder=4,
                    mfc=mfc, gid=f"special:{kind}")  # fmt: skip
            handles.append(proxy(label, ls="none", marker=marker, color="k", ms=5, mfc=mfc))
    if np.any(lost):  # drawn apart and named: a truncation artefact, or not converged
        for kind in dict.fromkeys(special[lost]):
            marker = SPECIAL_MARKS.get(kind, (kind, "o"))[1]
            pick = (special == kind) & lost
            ax.plot(sq[pick], su[pick], ls="none", marker=marker, color=MARK_GREY, ms=5,
                    mfc="none", zorder=4, gid=f"special_not_found_at_N+2:{kind}")  # fmt: skip
        handles.append(proxy("special point not found at N + 2 (not converged)", ls="none",
                             marker="o", color=MARK_GREY, ms=5, mfc="none"))  # fmt: skip
    return handles


def _cycle_folds(ax, ds, sl: slice, colour, overlay: bool, seen: set) -> list:
    """A curve of folds of cycles (dash-dotted) and the band of hard flutter between it and
    the Hopf curve it ends on (hatched: the stable hanging state and a stable cycle
    coexist); its points not found at N + 2 open circles. Returns the legend handles."""
    from matplotlib.patches import Patch

    from ..boundary import BAUTIN, HOPF_CURVE

    q = ds.attrs.get("boundary_q", "q")
    Q = np.asarray(ds[q].values, dtype=float)
    U = np.asarray(ds["U"].values, dtype=float)
    c = colour or CYCLE_FOLD_COLOUR
    x, y = Q[sl], U[sl]
    ax.plot(x, y, color=c, ls="-.", lw=1.0 if overlay else 1.4, zorder=3,
            gid=f"{'overlay' if overlay else 'curve'}:cycle_fold")  # fmt: skip
    if overlay:
        return []
    out = []
    lost = np.asarray(ds["U_error"].values, dtype=float)[sl] == math.inf
    if np.any(lost):
        ax.plot(x[lost], y[lost], ls="none", marker="o", mfc="white", color=c, ms=3.5, zorder=4,
                gid="cycle_fold:not_found_at_N+2")  # fmt: skip
        out.append(proxy("fold not found at N + 2", ls="none", marker="o",
                         mfc="white", color=c, ms=3.5))  # fmt: skip
    hopf_q, hopf_U = _hard_hopf_of(ds, x[-1], HOPF_CURVE, BAUTIN)
    if hopf_q.size >= 2:
        order = np.argsort(x)
        top = np.interp(x[order], hopf_q, hopf_U)
        ax.fill_between(x[order], y[order], top, facecolor="none", edgecolor=c, hatch="////",
                        lw=0.0, zorder=2, gid="band:hard_flutter")  # fmt: skip
        if "band" not in seen:
            seen.add("band")
            out.append(Patch(facecolor="none", edgecolor=c, hatch="////", lw=0.0,
                             label="hard flutter (bistable) band"))  # fmt: skip
    if "cycle_fold" not in seen:
        seen.add("cycle_fold")
        out.insert(0, proxy("fold of cycles", color=c, ls="-.", lw=1.4))
    return out


def _hard_hopf_of(ds, q_gh: float, hopf_kind: str, bautin: str) -> tuple:
    """The points (q sorted) of the Hopf curve through the generalized Hopf point at q_gh
    where its onset is hard (l1 > 0), the point itself included; empty where none."""
    q = ds.attrs.get("boundary_q", "q")
    Q = np.asarray(ds[q].values, dtype=float)
    U = np.asarray(ds["U"].values, dtype=float)
    l1 = np.asarray(ds["l1"].values, dtype=float)
    labels = np.asarray(ds["label"].values).astype(str)
    for sl, kind in curve_slices(ds):
        gh = (labels[sl] == bautin) & np.isclose(Q[sl], q_gh, rtol=1e-12, atol=0.0)
        if kind != hopf_kind or not np.any(gh):
            continue
        pick = (l1[sl] > 0) | gh
        order = np.argsort(Q[sl][pick])
        return Q[sl][pick][order], U[sl][pick][order]
    return np.empty(0), np.empty(0)


def _shade(ax, ds) -> list:
    """The regions of the store's grid (stable, flutter, divergence of the hanging state)
    shaded under the curves; their legend patches."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    code = np.asarray(ds["region"].values, dtype=float)
    mesh = ax.pcolormesh(np.asarray(ds["region_q"].values, float),
                         np.asarray(ds["region_U"].values, float), code.T,
                         cmap=ListedColormap(REGION_COLOURS),
                         norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3), shading="nearest",
                         zorder=0, rasterized=True)  # fmt: skip
    mesh.set_gid("regions")
    names = ("stable", "flutter (linear)", "divergence (linear)")
    return [Patch(facecolor=REGION_COLOURS[k], edgecolor=MARK_GREY, lw=0.4,
                  label=f"{names[k]} region") for k in (1, 2) if np.any(code == k)]  # fmt: skip


def _runs(flutter: bool, hard, bound):
    """(first, last, linestyle, width) of each stretch of a curve drawn alike: dashed where
    the onset is hard (a Hopf curve with l1 > 0), thin where the curve does not bound the
    stable state; consecutive stretches share their end point."""
    n = len(hard)
    style = [("--" if flutter and hard[i] and hard[i + 1] else "-",
              1.6 if bound[i] and bound[i + 1] else 0.6) for i in range(n - 1)]  # fmt: skip
    out, i0 = [], 0
    for i in range(1, n):
        if i == n - 1 or style[i] != style[i0]:
            out.append((i0, i, *style[i0]))
            i0 = i
    return out
