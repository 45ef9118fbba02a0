"""The frame of every figure: a constrained-layout Figure made without pyplot (no global
backend state: a FigureCanvasAgg is attached), its panels and its legend."""

from __future__ import annotations

import math

from .style import DOUBLE, SINGLE


def _grid(n: int) -> tuple[int, int]:
    return {1: (1, 1), 2: (1, 2), 3: (1, 3), 4: (2, 2), 5: (2, 3), 6: (2, 3)}.get(
        n, (math.ceil(n / 4), 4)
    )


def new_frame(
    n: int,
    row_height: float = 2.0,
    legend_rows: int = 0,
    width: float | None = None,
    tags: bool = True,
    width_ratios=None,
):
    """A constrained-layout Figure with n panels (extra grid cells removed), Agg canvas;
    width_ratios: of the grid's columns (equal when None)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    nrows, ncols = _grid(n)
    width = width or (SINGLE if ncols == 1 else DOUBLE)
    height = nrows * row_height + 0.18 * legend_rows
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    kw = {} if width_ratios is None else {"width_ratios": width_ratios}
    axes = list(fig.subplots(nrows, ncols, squeeze=False, **kw).ravel())
    for ax in axes[n:]:
        ax.remove()
    axes = axes[:n]
    if n > 1 and tags:
        for i, ax in enumerate(axes):
            ax.set_title(f"({chr(ord('a') + i)})", loc="left")
    return fig, axes


def add_legend(fig, handles: list, ncols: int | None = None) -> None:
    if not handles:
        return
    ncols = ncols or min(len(handles), 4)
    fig.legend(handles=handles, loc="outside upper center", ncols=ncols)


def legend_row_count(n: int, ncols: int = 4) -> int:
    return math.ceil(n / ncols) if n else 0


def proxy(label: str, **kw):
    from matplotlib.lines import Line2D

    return Line2D([], [], label=label, **kw)
