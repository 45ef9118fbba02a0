"""The figures of the steady state against U (kind ``figures``): a small panel per scalar
output the schema marks figure=True (period and the extrema today, and any declared later)
that the store holds over a U axis, a line per combination of the other sweep axes, drawn
and marked as in the bifurcation diagram (module bifurcation), each y-axis labelled with the
variable's long_name and units.

Nothing here names an output: a figure declared in hmspipe.schema is drawn as it is.
"""

from __future__ import annotations

from .bifurcation import has_u_axis, over_u
from .quantities import axis_label, figure_outputs

ROW_HEIGHT = 1.8  # inches per row of panels
LABEL_WIDTH = 28  # characters per line of a y label


def _held(ds) -> list[str]:
    """The figures of the schema that ds holds over a U axis with a finite value."""
    return [o.name for o in figure_outputs() if has_u_axis(ds, o.name)]


def has_figures(ds) -> bool:
    """Whether ds holds a figure of the steady state over a U axis (a sweep)."""
    return "U" in ds.dims and bool(_held(ds))


def figures(ds):
    """A panel per figure the store holds over U, a line per combination of the other
    sweep axes that has a computed case."""
    return over_u(
        ds,
        [(axis_label(ds, v, LABEL_WIDTH), (v,)) for v in _held(ds)],
        "figures",
        row_height=ROW_HEIGHT,
    )
