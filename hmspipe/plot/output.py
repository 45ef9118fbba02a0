"""Figure files: PNG (on a 256-colour palette), PDF or SVG, written whole or not at all, and
the figures of a store file."""

from __future__ import annotations

from pathlib import Path

from ..errors import StoreError
from .cases import select as _select
from .errors import OverlayError, PlotError
from .registry import KINDS, REGISTRY, available_kinds, figure
from .style import DPI, style

FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
# the stores (their hmspipe_kind attribute) that hmspipe plot draws: every one of
# store.files.KINDS (tests/test_plot.py checks it; not imported here, to keep xarray out)
STORE_KINDS = ("sweep", "stability_map", "eigenvalue_loci", "steady_state", "branches",
               "boundaries", "design")  # fmt: skip


def output_format(path) -> str:
    """'png', 'pdf' or 'svg' from the suffix of path; PlotError otherwise."""
    fmt = FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise PlotError(f"{path}: the output must end in .png, .pdf or .svg")
    return fmt


def save(fig, path) -> Path:
    """Write fig to path (format from the suffix; PNG at 300 dpi), whole or not at all."""
    import matplotlib as mpl

    from .. import __version__

    path = Path(path)
    fmt = output_format(path)
    meta = {
        "png": {"Software": f"hmspipe {__version__}"},
        "pdf": {"Creator": f"hmspipe {__version__}", "Producer": None, "CreationDate": None},
        "svg": {"Creator": f"hmspipe {__version__}", "Date": None},
    }[fmt]
    from ..store.hdf import written_whole

    with written_whole(path, " the figure") as tmp, mpl.rc_context(style()):
        if fmt == "png":
            _save_png(fig, tmp, meta)
        else:
            fig.savefig(tmp, format=fmt, dpi=DPI, metadata=meta)
    return path


def _save_png(fig, path, meta: dict) -> None:
    """PNG at DPI, on a 256-colour palette (a third of the size of full colour, no visible
    loss for line art and smooth colour maps)."""
    import io

    from PIL import Image, PngImagePlugin

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})
    buf.seek(0)
    with Image.open(buf) as im:
        pal = im.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT)
    info = PngImagePlugin.PngInfo()
    for k, v in meta.items():
        info.add_text(k, v)
    pal.save(path, format="png", optimize=True, dpi=(DPI, DPI), pnginfo=info)


def outputs_for(out, kinds) -> list[Path]:
    """The files plot_store writes: out itself for one kind, else out stem + '_' + kind."""
    out = Path(out)
    if len(kinds) == 1:
        return [out]
    return [out.with_name(f"{out.stem}_{k}{out.suffix}") for k in kinds]


def plot_store(
    path, out, kind: str | None = None, select: str | None = None, overlay=None
) -> list[Path]:
    """Draw the figures of a store file: the one kind asked for, or every kind it holds
    (one file each, see outputs_for); overlay: a branches store file (hmspipe continue -o)
    drawn over the bifurcation diagram, or a boundaries store (hmspipe boundary -o) over
    the stability map or ucr_beta, the one kind drawn then. Returns the paths
    written; every figure is made before any file is written."""
    from ..store import check_writable, open_store

    path, out = Path(path), Path(out)
    output_format(out)
    check_writable(out)
    if kind is not None and kind not in KINDS:
        raise PlotError(f"unknown kind {kind!r}; kinds are {', '.join(KINDS)}")
    over = None
    if overlay is not None:
        fits = [k for k, e in REGISTRY.items() if e.overlays]
        if kind is not None and kind not in fits:
            raise OverlayError(f"an overlay is drawn over the {', '.join(fits)} kinds, not "
                               f"{kind}")  # fmt: skip
        over = Path(overlay)
    ds = open_store(path)
    held = ds.attrs.get("hmspipe_kind")
    if held not in STORE_KINDS:
        raise StoreError(f"{path}: holds a {held!r}, which hmspipe plot does not draw")
    if over is not None:
        from .registry import as_overlay, overlay_kinds

        try:
            over_ds = as_overlay(over, REGISTRY[kind].overlays if kind else None)
        except StoreError as exc:
            raise OverlayError(str(exc)) from None
        if kind is None:
            under = overlay_kinds(over_ds.attrs.get("hmspipe_kind"))
            drawable = [k for k in under if REGISTRY[k].available(_select(ds, select))]
            kind = (drawable or under)[0]
    ds = _select(ds, select)
    kinds = [kind] if kind else available_kinds(ds)
    if not kinds:
        where = " for the selected cases" if select else ""
        raise StoreError(f"{path}: nothing to plot{where} (no computed case or series)")
    try:
        if over is None:
            figs = [figure(ds, k) for k in kinds]
        else:
            figs = [figure(ds, k, overlay=over_ds) for k in kinds]
    except OverlayError as exc:
        raise OverlayError(f"{over}: {exc}") from None
    except StoreError as exc:
        raise StoreError(f"{path}: {exc}") from None
    targets = outputs_for(out, kinds)
    for store in [path] + ([over] if over is not None else []):
        if any(t.resolve() == store.resolve() for t in targets):
            raise StoreError(f"{store}: the output would overwrite the store")
    return [save(f, t) for f, t in zip(figs, targets, strict=True)]
