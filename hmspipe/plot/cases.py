"""The cases of a store: --select specifications, the cases of a one-period figure, and
the legend labels that name them."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass

import numpy as np

from ..errors import StoreError
from .errors import SelectError

# order of parameters in a legend label, and how each is named
PARAM_ORDER = (
    "n",
    "pattern",
    "P",
    "U",
    "beta",
    "gamma",
    "alpha",
    "phi0",
    "density_ratio",
    "modes",
    "mode",
    "direction",
)
PARAM_NAMES = {
    "P": "P",
    "U": "U",
    "beta": r"$\beta$",
    "gamma": r"$\gamma$",
    "alpha": r"$\alpha$",
    "phi0": r"$\varphi_0$",
    "density_ratio": r"$\rho_m/\rho_e$",
    "modes": "N",
}
KEY_ALIASES = {"N": "modes"}  # --select keys that stand for others
CASE_DIMS_EXCLUDED = ("phase", "s", "section")  # dims within a case, never case parameters
MAX_CASES = 8  # series of one-period figures per figure


def inputs_of(ds) -> dict:
    try:
        out = json.loads(ds.attrs.get("inputs", "{}") or "{}")
    except (TypeError, ValueError):
        return {}
    return out if isinstance(out, dict) else {}


def as_number(v) -> float:
    """A store or input value as float (n 'uniform' is inf); NaN for anything else."""
    if isinstance(v, str):
        if v.strip().lower() in ("uniform", "inf"):
            return math.inf
        try:
            return float(v)
        except ValueError:
            return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def fmt_value(key: str, v) -> str:
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, str | np.str_):
        return str(v)
    x = as_number(v)
    if key == "n" and math.isinf(x):
        return "uniform"
    if key in ("modes", "mode") and math.isfinite(x) and x.is_integer():
        return str(int(x))
    return f"{x:.4g}"


def _holds(key: str, values) -> str:
    vals = [fmt_value(key, v) for v in values]
    if len(vals) > 8:
        return f"{key} = {vals[0]} .. {vals[-1]} ({len(vals)} values)"
    return f"{key} = {', '.join(vals)}"


def _parse_spec(spec: str) -> dict[str, list[str]]:
    want: dict[str, list[str]] = {}
    for tok in str(spec).split(","):
        tok = tok.strip()
        if not tok:
            continue
        key, eq, val = tok.partition("=")
        key, val = key.strip(), val.strip()
        if not eq or not key or not val:
            raise SelectError(f"{tok!r}: expected key=value, e.g. U=14,P=40,n=5")
        key = KEY_ALIASES.get(key, key)
        want.setdefault(key, [])
        if val not in want[key]:
            want[key].append(val)
    return want


def _match(coord: np.ndarray, key: str, tok: str) -> int:
    """Index of the coordinate value tok names: exact for text, nearest within a tolerance
    (1e-3 relative, 1e-9 absolute) for numbers."""
    if coord.dtype.kind in "USO":
        names = [str(c) for c in coord]
        low = [c.lower() for c in names]
        if tok.lower() in low:
            return low.index(tok.lower())
        raise SelectError(f"{key} = {tok} is not in the store (it holds {_holds(key, names)})")
    v = as_number(tok)
    if math.isnan(v):
        raise SelectError(f"{key} = {tok!r} is not a number")
    c = coord.astype(float)
    if math.isinf(v):
        hits = np.flatnonzero(c == v)
        if hits.size:
            return int(hits[0])
    else:
        d = np.where(np.isfinite(c), np.abs(c - v), np.inf)
        j = int(np.argmin(d)) if d.size else -1
        if j >= 0 and d[j] <= 1e-9 + 1e-3 * abs(v):
            return j
    raise SelectError(f"{key} = {tok} is not in the store (it holds {_holds(key, c)})")


def select(ds, spec: str | None):
    """The cases of ds that spec names, e.g. "U=14,P=40,n=5" ('n=uniform' for n = inf; a key
    given twice keeps both values, "U=11,U=14"; 'N' stands for modes).

    A key that is a dimension of the store keeps the matching coordinate values (nearest
    within a tolerance; the dimension stays, with those values); a key that is a fixed input
    of the store (its `inputs` attribute) must match it. An unknown key or a value the store
    does not hold raises SelectError naming the key.
    """
    if spec is None or not str(spec).strip():
        return ds
    want = _parse_spec(spec)
    if not want:
        return ds
    inputs = inputs_of(ds)
    for key, toks in want.items():
        if key in ds.dims and key in ds.coords:
            coord = np.asarray(ds[key].values)
            idx = []
            for tok in toks:
                j = _match(coord, key, tok)
                if j not in idx:
                    idx.append(j)
            ds = ds.isel({key: idx})
        elif key in inputs or (key in ds.variables and ds[key].ndim == 0):
            held = inputs[key] if key in inputs else ds[key].values.item()
            number = as_number(held)
            coord = np.asarray([str(held)] if math.isnan(number) else [number])
            for tok in toks:
                _match(coord, key, tok)
        else:
            keys = [k for k in ds.dims if k in ds.coords and k not in CASE_DIMS_EXCLUDED]
            keys += [k for k in inputs if k not in keys]
            has = ", ".join(keys) if keys else "no selectable keys"
            raise SelectError(f"unknown key {key!r} (this store has {has})")
    return ds


def label_of(params: dict, keys) -> str:
    ordered = [k for k in PARAM_ORDER if k in keys] + sorted(
        k for k in keys if k not in PARAM_ORDER
    )
    parts = []
    for k in ordered:
        v = params[k]
        text = fmt_value(k, v)
        if k == "n":
            parts.append(text if text == "uniform" else f"n = {text}")
        elif k == "pattern":
            from ..params import Pattern

            label = Pattern.parse(text).label if text else text
            parts.append(label if label == "uniform" else f"lam = {label}")
        elif k == "direction":
            parts.append(f"sweep {text}")
        elif k == "mode":
            parts.append(f"mode {text}")
        else:
            parts.append(f"{PARAM_NAMES.get(k, k)} = {text}")
    return ", ".join(parts)


def labels_of(plist: list[dict], fallback: dict | None = None) -> list[str]:
    """Legend labels naming only the parameters that vary among plist; a lone series is
    named by all its parameters (or the store's fixed n and P)."""
    keys = []
    for p in plist:
        keys += [k for k in p if k not in keys]
    vary = [k for k in keys if len({fmt_value(k, p.get(k, "-")) for p in plist}) > 1]
    if vary:
        return [label_of(p, [k for k in vary if k in p]) for p in plist]
    out = []
    for p in plist:
        if p:
            out.append(label_of(p, list(p)))
        elif fallback:
            out.append(label_of(fallback, list(fallback)))
        else:
            out.append("")
    return out


def fixed_params(ds) -> dict:
    """n and P of the store's fixed inputs, for naming a lone series."""
    inputs = inputs_of(ds)
    return {k: inputs[k] for k in ("n", "P") if k in inputs}


def finite_any(da) -> bool:
    try:
        return bool(np.isfinite(np.asarray(da.values, dtype=float)).any())
    except (TypeError, ValueError):
        return False


def combos(ds, dims):
    """{dim: index} for every combination of the dims, in store order."""
    for idx in itertools.product(*(range(ds.sizes[d]) for d in dims)):
        yield dict(zip(dims, idx, strict=True))


def params_of(ds, idx: dict) -> dict:
    out = {}
    for d, i in idx.items():
        if d in ds.coords:
            v = np.asarray(ds[d].values)[i]
            out[d] = v.item() if isinstance(v, np.generic) else v
        else:
            out[d] = i
    return out


def status_of(sub, n: int) -> np.ndarray:
    if "status" not in sub:
        return np.full(n, "periodic", dtype=object)
    return np.asarray(sub["status"].values).astype(str).reshape(-1)


def _scalar(sub, name: str) -> float:
    if name not in sub or sub[name].ndim != 0:
        return math.nan
    return as_number(sub[name].values.item())


@dataclass
class DrawnCase:
    """One case of a one-period figure: its parameters and its slice of the store."""

    params: dict
    data: object  # xarray.Dataset without the case dims
    status: str
    period: float


def select_cases(
    ds, names: tuple[str, ...], need_period: bool = False, keep=None
) -> list[DrawnCase]:
    """Cases with finite data in any of names (all of names must be variables), and for
    which keep(slice) holds when keep is given, thinned to MAX_CASES: with more, only two U
    values are kept, the largest and the one nearest the middle of the U values with data."""
    present = [v for v in names if v in ds]
    if len(present) != len(names):
        return []
    cdims = [d for d in ds[present[0]].dims if d not in CASE_DIMS_EXCLUDED]
    out = []
    fixed = _steady_params(ds) if not cdims else None
    base = ds[present + [v for v in ("period", "status") if v in ds and v not in present]]
    for idx in combos(ds, cdims):
        sub = base.isel(idx) if idx else base
        if not any(finite_any(sub[v]) for v in present):
            continue
        period = _scalar(sub, "period")
        if need_period and not (math.isfinite(period) and period > 0):
            continue
        if keep is not None and not keep(sub):
            continue
        st = status_of(sub, 1)[0] if "status" in sub and sub["status"].ndim == 0 else "periodic"
        out.append(DrawnCase(fixed if fixed is not None else params_of(ds, idx), sub, st, period))
    if len(out) > MAX_CASES and "U" in cdims:
        Us = sorted({as_number(c.params["U"]) for c in out})
        mid = min(Us, key=lambda u: abs(u - 0.5 * (Us[0] + Us[-1])))
        keep = {Us[-1], mid}
        out = [c for c in out if as_number(c.params["U"]) in keep]
    if len(out) > MAX_CASES:
        raise StoreError(
            f"{len(out)} cases hold {', '.join(names)}; one figure draws at most {MAX_CASES}: "
            f"choose some with --select (e.g. U=14,P=40)"
        )
    return out


def _steady_params(ds) -> dict:
    """U, P and n of a single-case store, from its inputs (or its U variable)."""
    inputs = inputs_of(ds)
    out = {}
    if "U" in ds and ds["U"].ndim == 0:
        out["U"] = as_number(ds["U"].values.item())
    elif "U" in inputs:
        out["U"] = inputs["U"]
    for k in ("P", "n"):
        if k in inputs:
            out[k] = as_number(inputs[k])
    return out


def case_labels(cases: list[DrawnCase], ds) -> list[str]:
    labels = labels_of([c.params for c in cases], fixed_params(ds))
    return [
        lab + (" (not settled)" if c.status == "not_settled" else "")
        for lab, c in zip(labels, cases, strict=True)
    ]


def same_value(a, b, rel: float = 1e-6) -> bool:
    """Two values of a parameter alike: numbers within 1e-9 + rel |b|, infinities equal,
    labels ('uniform') equal whatever their case."""
    x, y = as_number(a), as_number(b)
    if math.isnan(x) or math.isnan(y):
        return str(a).strip().lower() == str(b).strip().lower()
    if math.isinf(x) or math.isinf(y):
        return x == y
    return abs(x - y) <= 1e-9 + rel * abs(y)
