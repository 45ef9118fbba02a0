"""The Poincare section of chosen cases (kind ``poincare``): the return map of the successive
maxima of the tip rotation, theta_k+1 against theta_k (deg), a panel per case named by its
case and its status, with the maxima against their index k in a strip below it.

A cycle with m maxima per period is m dots, a torus a closed curve, chaos a scattered set,
and a slow transient a trail drifting towards its end. Drawn from the opt-in series
``section_theta_deg`` (outputs: poincare; the last SECTION_POINTS maxima, NaN-padded at the
start): the NaNs are dropped, and only consecutive finite maxima make a point of the map.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import StoreError
from .cases import fixed_params, labels_of, select_cases
from .period import titled
from .style import DOUBLE, LABELS, MARK_GREY, OKABE_ITO, SINGLE

SECTION = "section_theta_deg"
MIN_POINTS = 8  # finite section maxima a case needs to be drawn
COLUMNS = 4  # panels per row
# the colour of a case's points by its status (grey for the others)
STATUS_COLOURS = {
    "periodic": OKABE_ITO[0],
    "quasi_periodic": OKABE_ITO[2],
    "chaotic": OKABE_ITO[1],
    "transient": OKABE_ITO[3],
    "not_settled": OKABE_ITO[4],
}
STATUS_TEXT = {"quasi_periodic": "quasi-periodic", "not_settled": "not settled"}
MAP_HEIGHT, STRIP_HEIGHT = 2.3, 0.85  # inches: a return map, the strip of maxima below it
FEW = 16  # distinct points of a return map (a cycle's m dots) drawn larger, so they show
DOT, BIG_DOT = 2.0, 4.5  # marker sizes of the return map (points)


def _counts(da) -> np.ndarray:
    """The finite section maxima of every case of da (over its dims other than section)."""
    values = np.asarray(da.values, dtype=float)
    return np.isfinite(values).sum(axis=da.get_axis_num("section"))


def has_poincare(ds) -> bool:
    """Whether ds holds the Poincare section with MIN_POINTS finite maxima for some case."""
    if SECTION not in ds or "section" not in ds[SECTION].dims:
        return False
    try:
        return bool(np.max(_counts(ds[SECTION]), initial=0) >= MIN_POINTS)
    except (TypeError, ValueError):
        return False


def _enough(sub) -> bool:
    return bool(_counts(sub[SECTION]) >= MIN_POINTS)


def return_map(values) -> tuple[np.ndarray, np.ndarray]:
    """(theta_k, theta_k+1) of the section maxima: each pair of consecutive finite values."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v[:-1]) & np.isfinite(v[1:])
    return v[:-1][ok], v[1:][ok]


def _distinct(x: np.ndarray, y: np.ndarray, lo: float, hi: float) -> int:
    """The points of a return map that differ by more than 1e-4 of its range."""
    q = np.round((np.column_stack([x, y]) - lo) / max(hi - lo, 1e-300) * 1e4)
    return len(np.unique(q, axis=0)) if q.size else 0


def _limits(v: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.min(v)), float(np.max(v))
    pad = 0.06 * (hi - lo) if hi > lo else max(1.0, 0.05 * abs(hi))
    return lo - pad, hi + pad


def poincare(ds):
    """A panel per case (at most MAX_CASES, see cases.select_cases) with MIN_POINTS or more finite
    section maxima: its return map, and its maxima against k below."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cases = select_cases(ds, (SECTION,), keep=_enough)
    if not cases:
        raise StoreError(
            f"no poincare plot: no case holds {MIN_POINTS} or more section maxima ({SECTION})"
        )
    labels = labels_of([c.params for c in cases], fixed_params(ds))
    n = len(cases)
    ncols = min(n, COLUMNS)
    nrows = math.ceil(n / ncols)
    width = SINGLE if ncols == 1 else DOUBLE
    map_height = min(MAP_HEIGHT, 0.85 * width / ncols + 0.4)
    fig = Figure(figsize=(width, nrows * (map_height + STRIP_HEIGHT)), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2 * nrows, ncols, height_ratios=[map_height, STRIP_HEIGHT] * nrows)
    for i, (c, lab) in enumerate(zip(cases, labels, strict=True)):
        row, col = divmod(i, ncols)
        ax = fig.add_subplot(grid[2 * row, col], label="return_map")
        strip = fig.add_subplot(grid[2 * row + 1, col], label="section_series")
        da = c.data[SECTION].transpose("section")
        v = np.asarray(da.values, dtype=float)
        k = np.asarray(da["section"].values if "section" in da.coords else np.arange(v.size))
        colour = STATUS_COLOURS.get(c.status, MARK_GREY)
        x, y = return_map(v)
        fin = np.isfinite(v)
        lo, hi = _limits(v[fin])
        ax.plot([lo, hi], [lo, hi], color=MARK_GREY, lw=0.5, ls=":", gid="diagonal", zorder=1)
        ms = BIG_DOT if _distinct(x, y, lo, hi) <= FEW else DOT
        ax.plot(x, y, ls="none", marker=".", ms=ms, mew=0.0, color=colour, gid="return_map")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.set_xlabel(LABELS["theta_k"])
        ax.set_ylabel(LABELS["theta_k1"])
        status = STATUS_TEXT.get(c.status, c.status)
        titled(ax, i, f"{lab}, {status}" if lab else status, n > 1)
        ms = 2.5 if fin.sum() <= 4 * FEW else 1.5
        strip.plot(
            k[fin], v[fin], ls="none", marker=".", ms=ms, mew=0.0, color=colour, gid="section"
        )
        strip.set_ylim(lo, hi)
        strip.set_xlabel(LABELS["k"])
        strip.set_ylabel(LABELS["theta_k"])
    return fig
