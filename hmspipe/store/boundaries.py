"""The `boundaries` store: the curves of hmspipe.boundary (Boundaries) as contiguous ragged
arrays (CF conventions, Sec. 9.3.3): every curve's points one after the other along
`point`, `curve_size` (attribute sample_dimension = point) the count of each curve's points,
and per point its curve index; the special points along `special`. Readable by xarray as
is."""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

from .files import labelled

POINT = ("U", "frequency", "l1", "unstable_others", "U_error", "growth_slope", "amplitude")
ATTRS = {
    "U": ("1", "dimensionless flow velocity U of the boundary point"),
    "frequency": (
        "1",
        "frequency omega of the critical pair (0 on a divergence curve; on a "
        "curve of folds of cycles 2 pi / the cycle's period)",
    ),
    "l1": ("1", "first Lyapunov coefficient (Hopf curves: < 0 soft, > 0 hard onset)"),
    "unstable_others": (
        "1",
        "eigenvalues with Re > 0 besides the critical ones (0: the curve "
        "bounds the stable hanging state)",
    ),
    "U_error": (
        "1",
        "change of U at N + 2 (the crossings; every fold of cycles; inf: not found at N + 2)",
    ),
    "amplitude": ("degree", "tip rotation maximum of the cycle at a fold of cycles"),
    "growth_slope": ("1", "dRe(Omega)/dU of the critical eigenvalue (> 0: a loss along U)"),
    "label": (
        "",
        "crossing (at a q asked for), fold_q, hopf_hopf, zero_hopf, "
        "generalized_hopf, or '' for a plain point",
    ),
    "point_curve": ("1", "index of the curve a point lies on"),
    "curve_kind": (
        "",
        "flutter (a Hopf curve), divergence (a fold curve) or cycle_fold (the "
        "folds of cycles from a generalized Hopf point: the edge of hard flutter)",
    ),
    "curve_size": ("1", "points of each curve"),
    "curve_stop": ("", "why the curve ends on either side"),
    "special_kind": ("", "fold_q, hopf_hopf, zero_hopf, generalized_hopf, bogdanov_takens"),
    "special_U": ("1", "U of a special point"),
    "special_frequency": ("1", "frequency at a special point"),
    "special_l1": ("1", "first Lyapunov coefficient at a special point"),
    "special_l2": (
        "1",
        "second Lyapunov coefficient at a generalized Hopf point (from its "
        "curve of folds of cycles)",
    ),
    "special_l2_error": ("1", "error bound of special_l2"),
    "special_U_error": (
        "1",
        "truncation error of special_U: its change at N + 2 (inf: not found there, "
        "nan: not computed)",
    ),
    "special_q_error": ("1", "truncation error of special_q: its change at N + 2"),
    "special_curve": ("1", "the curve a special point lies on"),
}


def boundaries_dataset(b) -> xr.Dataset:
    """A Dataset of one boundary.Boundaries; q's values are the variable named after q (`P`,
    `beta`, ...) and `special_q`."""
    pts = [(k, p) for k, c in enumerate(b.curves) for p in c.points]
    sp = [(k, s) for k, c in enumerate(b.curves) for s in c.special]
    data = {name: ("point", np.array([float(getattr(p, _FIELD.get(name, name)))
                                      for _, p in pts])) for name in POINT}  # fmt: skip
    data[b.q] = ("point", np.array([p.q for _, p in pts], dtype=float))
    data["label"] = ("point", np.array([p.label for _, p in pts], dtype=str))
    data["point_curve"] = ("point", np.array([k for k, _ in pts], dtype=float))
    data["curve_kind"] = ("curve", np.array([c.kind for c in b.curves], dtype=str))
    data["curve_size"] = ("curve", np.array([len(c.points) for c in b.curves], dtype=float))
    data["curve_stop"] = ("curve", np.array([c.stop for c in b.curves], dtype=str))
    data["special_kind"] = ("special", np.array([s["kind"] for _, s in sp], dtype=str))
    for key in ("U", "q", "omega", "l1", "l2", "l2_error", "U_error", "q_error"):
        name = {"omega": "special_frequency"}.get(key, f"special_{key}")
        data[name] = ("special", np.array([float(s.get(key, math.nan)) for _, s in sp],
                                          dtype=float))  # fmt: skip
    data["special_curve"] = ("special", np.array([k for k, _ in sp], dtype=float))
    coords = {}
    if b.regions is not None:
        from ..boundary import DIVERGING, FLUTTERING, STABLE

        rq, rU, code = b.regions
        coords = {"region_q": ("region_q", np.asarray(rq, float)),
                  "region_U": ("region_U", np.asarray(rU, float))}  # fmt: skip
        data["region"] = (("region_q", "region_U"), np.asarray(code, dtype=np.int8), {
            "long_name": "linear stability of the hanging state on a grid (for shading)",
            "flag_values": np.array([STABLE, FLUTTERING, DIVERGING], dtype=np.int8),
            "flag_meanings": "stable flutter divergence"})  # fmt: skip
    ds = xr.Dataset(data, coords=coords)
    if coords:
        ds["region_q"].attrs.update(long_name=f"{b.q} of the region grid")
        ds["region_U"].attrs.update(units="1", long_name="U of the region grid")
    for k, (units, long_name) in ATTRS.items():
        if k in ds:
            ds[k].attrs.update(units=units, long_name=long_name)
    ds["curve_size"].attrs["sample_dimension"] = "point"
    ds[b.q].attrs.update(long_name=f"{b.q} of the boundary point")
    ds["special_q"].attrs.update(long_name=f"{b.q} of a special point")
    ds = labelled(ds, kind="boundaries", inputs=b.inputs | {"q": b.q, "q_range": list(
        b.q_range), "U_range": list(b.U_range), "seeds": list(b.seeds)})  # fmt: skip
    ds.attrs["boundary_q"] = b.q
    ds.attrs["wall_s"] = json.dumps(b.wall_s if math.isfinite(b.wall_s) else None)
    return ds


_FIELD = {"frequency": "omega", "unstable_others": "unstable"}


def boundaries_json(b) -> dict:
    """One boundary.Boundaries as the JSON `hmspipe boundary --json` prints."""

    def point(p):
        return {"U": p.U, "q": p.q, "frequency": p.omega, "l1": p.l1, "label": p.label,
                "unstable_others": p.unstable, "U_error": p.U_error, "amplitude": p.amplitude,
                "direction": (p.direction or None) if p.label else None}  # fmt: skip

    return {
        "q": b.q, "q_range": list(b.q_range), "U_range": list(b.U_range), "seeds": b.seeds,
        "inputs": b.inputs, "wall_s": b.wall_s,
        "curves": [{"kind": c.kind, "stop": c.stop, "special": c.special,
                    "points": [point(p) for p in c.points]} for c in b.curves],
    }  # fmt: skip
