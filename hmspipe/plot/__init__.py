"""The paper's figures from an hmspipe store (docs/STORE.md).

Kinds of figure (`KINDS`, one `REGISTRY` entry each), each drawn only from data the store
holds: ``bifurcation`` (Figs. 2 and 6, module bifurcation); ``figures``, every figure of
the steady state that hmspipe.schema declares (figure=True) against U, a panel each (module
scalars); ``stability_map``, ``ucr_beta`` and ``argand`` (Figs. 4 and 5, module linear);
``traces``, ``phase_planes``, ``trajectory``, ``shapes`` and ``stress_field``, one period of
steady oscillation of chosen cases (Figs. 7-11, module period); ``poincare``, the return
map of the Poincare section of chosen cases (module poincare); ``branches`` and
``multipliers``, the continued branches of a branches store (hmspipe continue -o) and their
Floquet multipliers (module branches). The outputs drawn are named as the schema declares
them (module quantities).

`figure(ds, kind, select, overlay)` returns a matplotlib Figure made without pyplot (overlay:
a branches store drawn over the bifurcation diagram), `save(fig, path)` writes PNG, PDF or
SVG, and `plot_store(path, out, kind, select, overlay)` does both for a file. The CLI's
`hmspipe plot` (hmspipe.cli) is a thin layer over `plot_store`.

matplotlib, xarray and PIL are imported only when a figure is made or written, so that
importing this package (the CLI reads `KINDS` at start-up) costs next to nothing.
"""

from .cases import select
from .errors import OverlayError, PlotError, SelectError
from .output import FORMATS, STORE_KINDS, output_format, outputs_for, plot_store, save
from .period import SNAPSHOTS
from .registry import KINDS, REGISTRY, FigureKind, available_kinds, figure
from .style import DOUBLE, DPI, LABELS, OKABE_ITO, SINGLE, style

__all__ = [
    "DOUBLE",
    "DPI",
    "FORMATS",
    "KINDS",
    "LABELS",
    "OKABE_ITO",
    "OverlayError",
    "REGISTRY",
    "SINGLE",
    "SNAPSHOTS",
    "STORE_KINDS",
    "FigureKind",
    "PlotError",
    "SelectError",
    "available_kinds",
    "figure",
    "output_format",
    "outputs_for",
    "plot_store",
    "save",
    "select",
    "style",
]
