"""The `design` store: one or more designs of hmspipe.design (a study over the number of
coefficients is several), along `design`: the coefficients (padded along `coefficient`),
lam(s) of each optimum beside uniform and the best 1 - s^n, the objective and the constraints
at every evaluation (padded along `evaluation`), the eigenvalue loci of each optimum and of
the baselines over U (`U` by `mode`), and each design's JSON report (`design_json`)."""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .files import labelled

ATTRS = {
    "coefficients": ("1", "Bernstein coefficients c_k of lam(s) (NaN past a design's count)"),
    "lam": ("1", "polarity pattern lam(s) of the optimum"),
    "lam_best_power": ("1", "lam(s) = 1 - s^n of the best n scanned"),
    "objective": ("1", "the objective at the optimum (U_cr, or the cycle figure at U)"),
    "U_cr": ("1", "critical flow velocity of the optimum"),
    "U_cr_error": ("1", "truncation estimate of U_cr (N + 2, N + 4 and the tail)"),
    "certificate": ("1", "KKT residual at the optimum, relative to its largest term"),
    "phi0": ("1", "particle volume fraction at the clamp of the optimum (--phi0-range)"),
    "P": ("1", "magnetic parameter P of the optimum (a design variable with --P-range)"),
    "modes": ("1", "Galerkin modes N of the design"),
    "history_objective": ("1", "objective at each evaluation of the optimizer"),
    "loci_real": ("1", "Re Omega of the lowest eigenvalues over U (growth rate)"),
    "loci_imag": ("1", "Im Omega of the lowest eigenvalues over U (frequency)"),
    "post_theta_tip_max_deg": ("degree", "largest tip rotation of the steady state at U_post"),
    "post_sigma_max": ("1", "stress maximum of the steady state at U_post"),
    "post_period": ("1", "period of the steady state at U_post (NaN: not periodic)"),
    "post_status": ("", "status of the steady state at U_post (hmspipe.steady)"),
    "post_error_estimate": ("1", "truncation estimate of the steady state's figures"),
    "U_post": ("1", "flow velocity U of the post-flutter steady states"),
}


def design_dataset(docs: list, lams: np.ndarray, loci: dict, s: np.ndarray,
                   best_power: np.ndarray, inputs: dict, post=None) -> xr.Dataset:  # fmt: skip
    """A Dataset of checked() designs with their lam(s) (design, s); loci: pattern name ->
    (U, Omega (U, mode)); post: (U values, pattern name -> {figure: values}) of the
    post-flutter steady states, stored as post_<figure> (pattern, U_post)."""
    from ..design.report import public

    width = max(len(d["coefficients"]) for d in docs)
    runs = max(len(d.get("history", [])) for d in docs)
    coef = np.full((len(docs), width), np.nan)
    hist = np.full((len(docs), max(runs, 1)), np.nan)
    for i, d in enumerate(docs):
        coef[i, : len(d["coefficients"])] = d["coefficients"]
        h = [e[0] for e in d.get("history", [])]
        hist[i, : len(h)] = h
    data = {
        "coefficients": (("design", "coefficient"), coef),
        "lam": (("design", "s"), np.asarray(lams, dtype=float)),
        "lam_best_power": ("s", best_power),
        "objective": ("design", np.array([d["value"] for d in docs], dtype=float)),
        "U_cr": ("design", np.array([d["U_cr"] for d in docs], dtype=float)),
        "U_cr_error": ("design", np.array([d["U_cr_error"] for d in docs], dtype=float)),
        "certificate": ("design", np.array([d["certificate"] for d in docs], dtype=float)),
        "modes": ("design", np.array([d["modes"] for d in docs], dtype=float)),
        "phi0": ("design", np.array([d["phi0"] for d in docs], dtype=float)),
        "P": ("design", np.array([d["P"] for d in docs], dtype=float)),
        "history_objective": (("design", "evaluation"), hist),
        "design_json": ("design", np.array([json.dumps(public(d)) for d in docs], dtype=str)),
    }
    names = list(loci)
    if names:
        U = loci[names[0]][0]
        data["loci_real"] = (("pattern", "U", "mode"), np.array([loci[k][1].real for k in names]))
        data["loci_imag"] = (("pattern", "U", "mode"), np.array([loci[k][1].imag for k in names]))
    coords = {"s": ("s", s), "design": np.arange(len(docs))}
    if names:
        coords |= {"pattern": ("pattern", np.array(names, dtype=str)), "U": ("U", U)}
    if post is not None:
        U_post, lines = post
        names = names or list(lines)
        coords |= {"pattern": ("pattern", np.array(names, dtype=str)), "U_post": ("U_post", U_post)}
        for key in next(iter(lines.values())):
            data[f"post_{key}"] = (("pattern", "U_post"), np.array([lines[k][key] for k in names]))
    ds = xr.Dataset(data, coords=coords)
    for k, (units, long_name) in ATTRS.items():
        if k in ds:
            ds[k].attrs.update(units=units, long_name=long_name)
    ds["s"].attrs.update(units="1", long_name="arclength s / L")
    ds = labelled(ds, kind="design", inputs=inputs)
    ds.attrs["design_objective"] = docs[0]["objective"]
    return ds


def design_docs(ds: xr.Dataset) -> list:
    """The JSON reports of a design store's designs."""
    return [json.loads(str(v)) for v in ds["design_json"].values]
