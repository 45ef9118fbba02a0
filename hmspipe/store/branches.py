"""The `branches` store: what a continuation in U found (hmspipe.orbits.Branches).

Dimensions: `point` (the points of every branch, in order along each, branch after branch),
`multiplier` (the Floquet multipliers of a cycle, or the eigenvalues of an equilibrium, by
modulus), `bifurcation` (the located bifurcations), and, for a scene continued line by line
(`method: continuation`), the scene's axes other than U in front of `point` and
`bifurcation` (shorter lines padded with NaN / ""). The Hopf point is a set of variables
over those axes (`hopf_U`, `hopf_frequency`, `hopf_criticality`, `hopf_l1`).
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from .. import schema
from ..orbits.kinds import KINDS
from .files import labelled

POINT_FIGURES = ("period",) + tuple(o.name for o in schema.steady_scalars() if o.figure
                                     and o.name != "period")  # fmt: skip

ATTRS = {
    "branch": ("1", "index of the branch a point lies on"),
    "branch_kind": ("", "cycle or equilibrium"),
    "U_point": ("1", "dimensionless flow velocity U of the point"),
    "stable": ("1", "1 if every non-trivial multiplier (eigenvalue) is inside (left of) 1 (0)"),
    "multiplier_real": ("1", "Floquet multipliers (cycles) or eigenvalues (equilibria), real"),
    "multiplier_imag": ("1", "Floquet multipliers (cycles) or eigenvalues (equilibria), imag"),
    "trivial_error": ("1", "distance of the trivial Floquet multiplier from 1 (accuracy)"),
    "bifurcation_kind": ("", ", ".join(k.name for k in KINDS[:-1]) + f" or {KINDS[-1].name}"),
    "bifurcation_U": ("1", "U of a located bifurcation"),
    "bifurcation_branch": ("1", "branch a bifurcation lies on"),
    "bifurcation_U_error": (
        "1",
        "truncation estimate of bifurcation_U (from the runs at finer "
        "or coarser N; inf: not in every run)",
    ),
    "bifurcation_status": ("", "located, or vanishing (the finer runs do not have it)"),
    "bifurcation_modes": ("1", "Galerkin modes N of the run the bifurcation was located in"),
    "truncation_error": ("1", "truncation estimate of a cycle's figures (relative)"),
    "hopf_U_error": ("1", "truncation estimate of hopf_U"),
    "hopf_U": ("1", "U of the Hopf point (the onset of flutter)"),
    "hopf_frequency": ("1", "frequency Im(Omega) at the Hopf point"),
    "hopf_criticality": ("", "supercritical or subcritical onset"),
    "hopf_l1": ("1", "first Lyapunov coefficient at the Hopf point"),
}


def _spectrum(p: dict) -> list:
    """A point's Floquet multipliers (a cycle) or eigenvalues (an equilibrium)."""
    for key in ("multipliers", "eigenvalues"):
        v = p.get(key)
        if v is not None and np.size(v):
            return list(np.ravel(v))
    return []


def _point_table(br, n_mult: int) -> dict:
    pts = br.points
    out = {k: np.full(len(pts), np.nan) for k in ("U_point", "branch", "stable", "trivial_error",
                                                  "truncation_error")}  # fmt: skip
    out.update({k: np.full(len(pts), np.nan) for k in POINT_FIGURES})
    out["branch_kind"] = np.array([str(p.get("kind", "")) for p in pts], dtype=object)
    mult = np.full((len(pts), n_mult), np.nan + 0j)
    for i, p in enumerate(pts):
        out["U_point"][i] = p["U"]
        out["branch"][i] = p.get("branch", 0)
        out["stable"][i] = float(bool(p.get("stable")))
        out["trivial_error"][i] = p.get("trivial_error", np.nan) or np.nan
        out["truncation_error"][i] = p.get("truncation_error", np.nan)
        for k in POINT_FIGURES:
            v = p.get(k)
            out[k][i] = np.nan if v is None else float(v)
        m = np.atleast_1d(np.asarray(_spectrum(p), dtype=complex))[:n_mult]
        mult[i, : m.size] = m
    out["multiplier_real"], out["multiplier_imag"] = mult.real, mult.imag
    return out


def every_bifurcation(br) -> list:
    """The reported run's bifurcations, then those of a target's coarser runs that vanish
    at its N (orbits.truncation)."""
    modes = getattr(br, "modes", None)
    mine = [b | {"modes": b.get("modes", modes)} for b in br.bifurcations]
    return mine + list((getattr(br, "truncation", None) or {}).get("vanished", []))


def _bif_table(br) -> dict:
    b = every_bifurcation(br)
    return {
        "bifurcation_kind": np.array([str(x["kind"]) for x in b], dtype=object),
        "bifurcation_U": np.array([float(x["U"]) for x in b]),
        "bifurcation_branch": np.array([float(x.get("branch", np.nan)) for x in b]),
        "bifurcation_U_error": np.array([float(x.get("U_error", np.nan)) for x in b]),
        "bifurcation_status": np.array([str(x.get("status", "")) for x in b], dtype=object),
        "bifurcation_modes": np.array([float(x.get("modes") or np.nan) for x in b]),
    }


def _hopf(br) -> dict:
    h = br.hopf or {}
    return {
        "hopf_U": float(h.get("U", np.nan)),
        "hopf_frequency": float(h.get("frequency", np.nan)),
        "hopf_criticality": str(h.get("criticality", "")),
        "hopf_l1": float(h.get("l1", np.nan)),
        "hopf_U_error": float(h.get("U_error", np.nan)),
    }


def branches_dataset(lines: dict, axes: dict, inputs: dict, n_mult: int) -> xr.Dataset:
    """A Dataset of continued branches: `lines` maps an index tuple over `axes` (name ->
    values; empty for one pipe) to its orbits.Branches."""
    names = list(axes)
    shape = tuple(len(axes[k]) for k in names)
    spectra = [len(_spectrum(p)) for b in lines.values() for p in b.points]
    n_mult = max(spectra) if spectra else n_mult  # a target's N is known once it has run
    n_pt = max([len(b.points) for b in lines.values()] + [1])
    n_bif = max([len(every_bifurcation(b)) for b in lines.values()] + [1])
    data: dict = {}

    def put(name, idx, values, extent, kind):
        arr = data.get(name)
        if arr is None:
            fill = "" if kind == "s" else np.nan
            full = shape + extent
            arr = data[name] = np.full(full, fill, dtype=object if kind == "s" else float)
        values = np.asarray(values, dtype=object if kind == "s" else float)
        arr[idx + tuple(slice(0, n) for n in values.shape)] = values

    for idx, br in lines.items():
        pt = _point_table(br, n_mult)
        for k, v in pt.items():
            put(k, idx, v, (n_pt, n_mult) if v.ndim == 2 else (n_pt,), "s" if v.dtype == object
                else "f")  # fmt: skip
        for k, v in _bif_table(br).items():
            put(k, idx, v, (n_bif,), "s" if v.dtype == object else "f")
        for k, v in _hopf(br).items():
            put(k, idx, v, (), "s" if isinstance(v, str) else "f")
    vars_ = {}
    for k, arr in data.items():
        extra = ("point", "multiplier") if arr.ndim == len(shape) + 2 else (
            ("bifurcation",) if k.startswith("bifurcation") else ("point",)
            if arr.ndim == len(shape) + 1 else ())  # fmt: skip
        values = arr.astype(str) if arr.dtype == object else arr
        vars_[k] = (names + list(extra), values)
    coords = {k: np.asarray(v, dtype=float) for k, v in axes.items()}
    coords |= {"point": np.arange(n_pt), "multiplier": np.arange(n_mult),
               "bifurcation": np.arange(n_bif)}  # fmt: skip
    ds = xr.Dataset(vars_, coords=coords)
    for k, (units, long_name) in ATTRS.items():
        if k in ds:
            ds[k].attrs.update(units=units, long_name=long_name)
    ds = labelled(ds, kind="branches", inputs=inputs)
    ds.attrs["wall_s"] = json.dumps({str(i): b.wall_s for i, b in lines.items()})
    return ds


def branches_json(br) -> dict:
    """One continuation as the JSON `hmspipe continue --json` prints."""

    def num(v):
        return None if v is None or (isinstance(v, float) and not np.isfinite(v)) else float(v)

    h = br.hopf
    tr = getattr(br, "truncation", None)
    return {
        "hopf": None
        if h is None
        else {
            "U": num(h.get("U")),
            "frequency": num(h.get("frequency")),
            "criticality": h.get("criticality"),
            "U_error": num(h.get("U_error")),
        },  # fmt: skip
        "modes": getattr(br, "modes", None),
        "basis": getattr(br, "basis", None),
        "truncation": None
        if tr is None
        else {
            "modes": tr["modes"],
            "estimate": num(tr["estimate"]),
            "target": tr["target"],
            "met": tr["met"],
        },  # fmt: skip
        "bifurcations": [
            {
                "kind": b["kind"],
                "U": num(b["U"]),
                "U_error": num(b.get("U_error")),
                "status": b.get("status"),
                "modes": b.get("modes"),
                "instead": b.get("instead"),
            }
            for b in every_bifurcation(br)
        ],  # fmt: skip
        "points": [
            {
                "U": num(p["U"]),
                "period": num(p.get("period")),
                "theta_tip_max_deg": num(p.get("theta_tip_max_deg")),
                "sigma_max": num(p.get("sigma_max")),
                "truncation_error": num(p.get("truncation_error")),
                "stable": bool(p.get("stable")),
                "multipliers": [[float(np.real(m)), float(np.imag(m))] for m in _spectrum(p)],
                "branch": int(p.get("branch", 0)),
            }
            for p in br.points
        ],  # fmt: skip
    }
