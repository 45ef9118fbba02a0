"""A design store (hmspipe design -o): the optimal patterns lam(s) beside uniform and the best
1 - s^n, the eigenvalue loci of the optimum and of the baselines (growth rate Re Omega against
U, each pattern's U_cr where its curve crosses zero), their post-flutter tip rotation over U
where stored (the paper's Fig. 6 line), and the objective at every evaluation of the
optimizer."""

from __future__ import annotations

import json

import numpy as np

from .frame import add_legend, legend_row_count, new_frame, proxy
from .style import LABELS, style_of

BASELINE = "#777777"


def has_design(ds) -> bool:
    return ds.attrs.get("hmspipe_kind") == "design" and "lam" in ds


def design(ds):
    loci = "loci_real" in ds
    post = "post_theta_tip_max_deg" in ds
    entries = ds.sizes["design"] + 2 + ds.sizes.get("pattern", 0)
    fig, axes = new_frame(2 + loci + post, row_height=2.6,
                          legend_rows=legend_row_count(entries, 3))  # fmt: skip
    s = ds["s"].values
    ax = axes[0]
    handles = []
    for i in range(ds.sizes["design"]):
        colour, _ = style_of(i)
        k = int(np.sum(np.isfinite(ds["coefficients"].values[i])))
        label = f"optimum, {k} coefficients, N = {int(ds['modes'].values[i])}"
        free = json.loads(str(ds["design_json"].values[i])).get("free") or {}
        label += "".join(f", {name} = {v:.4g}" for name, v in free.items())
        ax.plot(s, ds["lam"].values[i], color=colour, lw=1.6, gid=f"lam:{i}")
        handles.append(proxy(label, color=colour, lw=1.6))
    ax.plot(s, np.ones_like(s), color=BASELINE, ls=":", lw=1.2)
    ax.plot(s, ds["lam_best_power"].values, color=BASELINE, ls="--", lw=1.2)
    ax.plot(s, 1.0 - s**5, color=BASELINE, ls="-.", lw=1.0, gid="lam:1 - s^5")
    handles += [proxy("uniform", color=BASELINE, ls=":", lw=1.2),
                proxy("best 1 - s^n", color=BASELINE, ls="--", lw=1.2),
                proxy("1 - s^5 (the paper's)", color=BASELINE, ls="-.", lw=1.0)]  # fmt: skip
    ax.set_xlabel(LABELS.get("s", "s"))
    ax.set_ylabel("lam(s)")
    ax.set_ylim(-0.05, 1.05)
    if loci:
        ax = axes[1]
        U = ds["U"].values
        for j, name in enumerate(ds["pattern"].values.astype(str)):
            colour = style_of(0)[0] if name == "optimum" else BASELINE
            re = ds["loci_real"].values[j]
            marker = "o" if name == "optimum" else ("." if name == "uniform" else "x")
            ax.plot(np.repeat(U, re.shape[1]), re.ravel(), ls="none", marker=marker, ms=2.5,
                    color=colour, mfc="none", gid=f"locus:{name}")  # fmt: skip
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel(LABELS["U"])
        ax.set_ylabel("Re Omega")
    if post:
        ax = axes[1 + loci]
        U = ds["U_post"].values
        for j, name in enumerate(ds["pattern"].values.astype(str)):
            colour, marker = _pattern_style(name)
            ax.plot(U, ds["post_theta_tip_max_deg"].values[j], color=colour, marker=marker,
                    ms=3, lw=1.0, ls="-" if name == "optimum" else "--",
                    gid=f"post:{name}")  # fmt: skip
        ax.set_xlabel(LABELS["U"])
        ax.set_ylabel(LABELS.get("theta_tip_max_deg", "theta_tip_max_deg"))
    if loci or post:
        for name in ds["pattern"].values.astype(str):
            colour, marker = _pattern_style(name)
            handles.append(proxy(name, color=colour, marker=marker, ls="none", ms=4))
    ax = axes[-1]
    for i in range(ds.sizes["design"]):
        h = ds["history_objective"].values[i]
        h = h[np.isfinite(h)]
        ax.plot(np.arange(1, h.size + 1), h, color=style_of(i)[0], marker=".", ms=3, lw=0.8)
    ax.set_xlabel("evaluation")
    ax.set_ylabel(ds.attrs.get("design_objective", "objective"))
    add_legend(fig, handles, ncols=3)
    return fig


def _pattern_style(name: str) -> tuple[str, str]:
    """(colour, marker) of a pattern of the loci and the post-flutter lines."""
    if name == "optimum":
        return style_of(0)[0], "o"
    return {"uniform": (BASELINE, "."), "1 - s^5": ("#b2182b", "x")}.get(name, ("#4d9221", "+"))
