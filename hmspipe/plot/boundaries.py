"""The stability boundaries of a boundaries store (hmspipe boundary -o) in the (q, U) plane:
each flutter curve solid where the onset is soft (l1 < 0) and dashed where it is hard
(l1 > 0), each divergence curve in its own colour, the parts of a curve that do not bound
the stable hanging state (other eigenvalues unstable there) thin, and the special points
marked, one marker per kind, named in the legend; under them, where the store has its grid,
the regions shaded: stable (white), flutter, divergence."""

from __future__ import annotations

import json
import math

import numpy as np

from .frame import add_legend, legend_row_count, new_frame, proxy
from .style import LABELS, MARK_GREY

FLUTTER_COLOUR, DIVERGENCE_COLOUR = "#2166ac", "#b2182b"
REGION_COLOURS = ("#ffffff", "#d1e5f0", "#fddbc7")  # stable, flutter, divergence (light)
SPECIAL_MARKS = {
    "fold_q": ("fold of the boundary in q", "s"),
    "hopf_hopf": ("Hopf-Hopf", "D"),
    "zero_hopf": ("zero-Hopf", "P"),
    "generalized_hopf": ("generalized Hopf (soft | hard)", "*"),
    "bogdanov_takens": ("Bogdanov-Takens", "X"),
}


def has_boundaries(ds) -> bool:
    return ds.attrs.get("hmspipe_kind") == "boundaries" and "curve_size" in ds


def boundaries(ds):
    q = ds.attrs.get("boundary_q", "q")
    U = np.asarray(ds["U"].values, dtype=float)
    special = np.asarray(ds["special_kind"].values).astype(str)
    fig, axes = new_frame(1, row_height=3.2,
                          legend_rows=legend_row_count(4 + len(set(special)), 2))  # fmt: skip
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
    add_legend(fig, handles, ncols=2)
    return fig


def draw_curves(ax, ds, colour=None, overlay: bool = False) -> list:
    """The curves and special points of a boundaries store on ax (module); overlay: all in
    one colour, thinner, over another figure (one legend entry for the curves). Returns the
    legend handles."""
    from ..boundary import HOPF_CURVE

    q = ds.attrs.get("boundary_q", "q")
    Q = np.asarray(ds[q].values, dtype=float)
    U = np.asarray(ds["U"].values, dtype=float)
    l1 = np.asarray(ds["l1"].values, dtype=float)
    bounding = np.asarray(ds["unstable_others"].values, dtype=float) == 0
    sizes = np.asarray(ds["curve_size"].values, dtype=int)
    kinds = np.asarray(ds["curve_kind"].values).astype(str)
    special = np.asarray(ds["special_kind"].values).astype(str)
    handles, seen = [], set()
    start = 0
    for size, kind in zip(sizes, kinds, strict=True):
        sl = slice(start, start + size)
        start += size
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
    for kind in dict.fromkeys(special):
        label, marker = SPECIAL_MARKS.get(kind, (kind, "o"))
        pick = special == kind
        ax.plot(sq[pick], su[pick], ls="none", marker=marker, color="k", ms=5, zorder=4,
                mfc="white" if kind == "fold_q" else "k", gid=f"special:{kind}")  # fmt: skip
        handles.append(proxy(label, ls="none", marker=marker, color="k", ms=5,
                             mfc="white" if kind == "fold_q" else "k"))  # fmt: skip
    return handles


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
