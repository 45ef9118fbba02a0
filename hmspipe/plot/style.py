"""The look of every figure: sized for a journal column (3.5 in single, 7.2 in double) at
8 pt, with the Okabe-Ito palette, and the paper's symbols as axis labels."""

from __future__ import annotations

SINGLE, DOUBLE = 3.5, 7.2  # journal column widths, inches
DPI = 300
# Okabe & Ito (2008), colour-blind safe; yellow last (weak on white)
OKABE_ITO = (
    "#0072B2",
    "#D55E00",
    "#009E73",
    "#CC79A7",
    "#E69F00",
    "#56B4E9",
    "#000000",
    "#F0E442",
)
LINESTYLES = ("-", "--", "-.", ":")
UCR_DASH = (0, (4, 2))
MARK_GREY = "0.35"

# axis labels: the paper's symbols
LABELS = {
    "U": r"$U$",
    "P": r"$P$",
    "beta": r"$\beta$",
    "gamma": r"$\gamma$",
    "alpha": r"$\alpha$",
    "phi0": r"$\varphi_0$",
    "density_ratio": r"$\rho_m/\rho_e$",
    "modes": r"$N$",
    "n": r"$n$",
    "theta": r"$\theta_\mathrm{tip}$ (deg)",
    "eta": r"$\eta$",
    "zeta": r"$\zeta$",
    "sigma": r"$\sigma$",
    "U_cr": r"$U_{cr}$",
    "dU_cr": r"$\delta U_{cr}$",
    "re": r"Re($\Omega$)",
    "im": r"Im($\Omega$)",
    "s": r"$s$",
    "phase": r"$\tau/T$",
    "tau": r"$\tau$",
    "dtheta": r"$\mathrm{d}\theta_\mathrm{tip}/\mathrm{d}\tau$ (deg)",
    "deta": r"$\mathrm{d}\eta/\mathrm{d}\tau$",
    "dzeta": r"$\mathrm{d}\zeta/\mathrm{d}\tau$",
    "X": r"$X$",
    "Y": r"$Y$",
    "k": r"$k$",
    "theta_k": r"$\theta_k$ (deg)",
    "theta_k1": r"$\theta_{k+1}$ (deg)",
}


def style() -> dict:
    """rcParams of every figure: journal-column fonts and line widths, Okabe-Ito colours."""
    from cycler import cycler

    return {
        "font.size": 8,
        "axes.labelsize": 8,
        "axes.titlesize": 8,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "legend.fontsize": 7,
        "legend.frameon": False,
        "legend.handlelength": 1.8,
        "lines.linewidth": 1.0,
        "lines.markersize": 3.0,
        "axes.linewidth": 0.6,
        "xtick.major.width": 0.6,
        "ytick.major.width": 0.6,
        "xtick.direction": "in",
        "ytick.direction": "in",
        "axes.prop_cycle": cycler(color=list(OKABE_ITO)),
        "image.cmap": "viridis",
        "figure.dpi": 100,
        "savefig.dpi": DPI,
        "pdf.fonttype": 42,
        "ps.fonttype": 42,
        "svg.fonttype": "none",
        "svg.hashsalt": "hmspipe",
        "path.simplify": True,
    }


def style_of(i: int) -> tuple[str, str]:
    """(colour, line style) of the i-th series: the palette first, then the line styles."""
    return OKABE_ITO[i % len(OKABE_ITO)], LINESTYLES[(i // len(OKABE_ITO)) % len(LINESTYLES)]
