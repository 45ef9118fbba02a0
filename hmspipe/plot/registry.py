"""The kinds of figure: one table of what each needs, whether a dataset holds it, and how it
is drawn; and `figure`, which draws one kind from a store's Dataset."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .. import schema
from ..errors import StoreError
from . import bifurcation, boundaries, branches, design, linear, period, poincare, scalars
from .cases import select as _select
from .errors import OverlayError, PlotError
from .style import style

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from xarray import Dataset


@dataclass(frozen=True)
class FigureKind:
    """One kind of figure: `needs` names the data it is drawn from (for the error when a store
    lacks it), `available(ds)` says whether ds holds that data, `draw(ds)` makes the Figure
    (under the style's rcParams, see `figure`); `overlays`: the kind of store it draws over
    itself (`draw(ds, overlay=...)`), if any."""

    name: str
    needs: str
    available: Callable[[Dataset], bool]
    draw: Callable[..., Figure]
    overlays: str | None = None


REGISTRY: dict[str, FigureKind] = {
    k.name: k
    for k in (
        FigureKind(
            "bifurcation",
            "tip or stress extrema (theta_tip_max_deg, ...) over a U axis (a sweep)",
            bifurcation.has_bifurcation,
            bifurcation.bifurcation,
            overlays="branches",
        ),
        FigureKind(
            "figures",
            "figures of the steady state (period, theta_tip_max_deg, ...: the schema's "
            "figure=True outputs) over a U axis (a sweep)",
            scalars.has_figures,
            scalars.figures,
        ),
        FigureKind(
            "stability_map",
            "U_cr over a ranged axis such as beta or P (hmspipe stability with ranges, or a "
            "sweep with linear_ucr)",
            linear.has_stability_map,
            linear.stability_map,
            overlays="boundaries",
        ),
        FigureKind(
            "ucr_beta",
            "U_cr over several beta and several patterns n",
            linear.has_ucr_beta,
            linear.ucr_beta,
            overlays="boundaries",
        ),
        FigureKind(
            "argand",
            "eigenvalue loci Omega_real, Omega_imag over U (hmspipe stability --argand)",
            linear.has_argand,
            linear.argand,
        ),
        FigureKind(
            "traces",
            period.NEEDS["traces"],
            period.has_traces,
            period.traces,
        ),
        FigureKind(
            "phase_planes",
            period.NEEDS["phase_planes"],
            period.has_phase_planes,
            period.phase_planes,
        ),
        FigureKind(
            "trajectory",
            "tip series eta_tip and zeta_tip over phase (outputs: trajectory)",
            period.has_trajectory,
            period.trajectory,
        ),
        FigureKind(
            "shapes",
            "centreline shapes shape_x, shape_y over phase and s (outputs: shapes)",
            period.has_shapes,
            period.shapes,
        ),
        FigureKind(
            "stress_field",
            "the stress field sigma over phase and s (outputs: stress_field)",
            period.has_stress_field,
            period.stress_field,
        ),
        FigureKind(
            "poincare",
            f"the Poincare section section_theta_deg with {poincare.MIN_POINTS} or more "
            "maxima for a case (outputs: poincare)",
            poincare.has_poincare,
            poincare.poincare,
        ),
        FigureKind(
            "branches",
            "continued branches: U_point and tip or stress extrema over points (hmspipe "
            "continue -o)",
            branches.has_branches,
            branches.branches,
        ),
        FigureKind(
            "boundary",
            "stability boundaries in (q, U): curves U, q, l1 and special points (hmspipe "
            "boundary -o)",
            boundaries.has_boundaries,
            boundaries.boundaries,
        ),
        FigureKind(
            "design",
            "magnetization designs: the optimal lam(s) against uniform and the best 1 - s^n, "
            "the eigenvalue loci, the optimizer's history (hmspipe design -o)",
            design.has_design,
            design.design,
        ),
        FigureKind(
            "multipliers",
            "Floquet multipliers multiplier_real, multiplier_imag of continued cycles "
            "(hmspipe continue -o)",
            branches.has_multipliers,
            branches.multipliers,
        ),
    )
}
KINDS = tuple(REGISTRY)


def available_kinds(ds) -> list[str]:
    """The kinds of figure the dataset holds the data for, in KINDS order."""
    return [k for k, entry in REGISTRY.items() if entry.available(ds)]


def figure(ds, kind: str, select: str | None = None, overlay=None):
    """The figure of one kind from a store's Dataset (optionally narrowed by a --select
    spec), a matplotlib Figure made without pyplot; overlay: a branches store (its Dataset
    or path) drawn over the bifurcation kind, or a boundaries store over a stability map or
    ucr_beta (its curves in the panel of its P). Raises StoreError, one line,
    when the data lacks what the kind needs, OverlayError when the overlay cannot be
    drawn."""
    import matplotlib as mpl

    if kind not in REGISTRY:
        raise PlotError(f"unknown kind {kind!r}; kinds are {', '.join(KINDS)}")
    entry = REGISTRY[kind]
    if overlay is not None:
        if not entry.overlays:
            over = ", ".join(k for k, e in REGISTRY.items() if e.overlays)
            raise OverlayError(f"an overlay is drawn over the {over} kinds, not {kind}")
        overlay = as_overlay(overlay, entry.overlays)
    picked = _select(ds, select)
    if not entry.available(picked):
        held = ds.attrs.get("hmspipe_kind", "unknown")
        where = " for the selected cases" if select else ""
        raise StoreError(f"no {kind} plot{where}: this {held!r} store lacks {entry.needs}")
    with mpl.rc_context(style()):
        fig = entry.draw(picked) if overlay is None else entry.draw(picked, overlay=overlay)
        words = schema.not_converged(largest_estimate(picked))
        if words is not None:  # a figure of a truncated model says so on its face
            fig.text(0.995, 0.995, words, ha="right", va="top", fontsize=6, color="#b2182b")
        return fig


def as_overlay(overlay, held: str | None = None):
    """The Dataset of an overlay (a Dataset or a store path) of the store kind `held`
    (default: whichever of branches and boundaries it is); OverlayError when it is another
    kind or holds nothing to draw."""
    from . import boundaries as boundary_plot

    if isinstance(overlay, str | bytes) or hasattr(overlay, "__fspath__"):
        from ..store import open_store

        path = overlay
        overlay = open_store(path)
        kind = overlay.attrs.get("hmspipe_kind")
        if kind not in ("branches", "boundaries") or held is not None and kind != held:
            want = held or "branches or boundaries"
            raise OverlayError(f"{path}: holds a {kind!r}, not {want} (hmspipe continue -o, "
                               "hmspipe boundary -o)")  # fmt: skip
    kind = overlay.attrs.get("hmspipe_kind")
    if (held or kind) == "boundaries":
        if not boundary_plot.has_boundaries(overlay):
            raise OverlayError(f"the overlay ({kind!r} store) holds no boundary curves")
        return overlay
    return branches.as_overlay(overlay)


def overlay_kinds(held: str) -> list[str]:
    """The figure kinds drawn under an overlay store of that kind."""
    return [k for k, e in REGISTRY.items() if e.overlays == held]


def largest_estimate(ds) -> float | None:
    """The largest relative error estimate a store's figures carry (the figures' own, else
    their truncation's, and U_cr's relative to U_cr), or None where it holds none."""
    import numpy as np

    found = []
    for name in ("error_estimate", "truncation_error"):
        if name in ds.variables:
            found.append(np.asarray(ds[name].values, dtype=float).ravel())
            break
    if "U_cr_truncation" in ds.variables and "U_cr" in ds.variables:
        u = np.asarray(ds["U_cr"].values, dtype=float)
        du = np.asarray(ds["U_cr_truncation"].values, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            found.append(np.where(np.isinf(du), np.inf, np.where(u > 0, du / u, np.nan)).ravel())
    values = np.concatenate(found) if found else np.array([])
    values = values[~np.isnan(values)]
    return float(values.max()) if values.size else None
