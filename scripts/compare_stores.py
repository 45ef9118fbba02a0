"""Compare two folders of hmspipe results, variable by variable (numeric ones bit for bit).

    python scripts/compare_stores.py BEFORE AFTER

For each store (*.h5) in BEFORE, the store of the same name in AFTER must hold every
numeric variable of BEFORE with identical values (NaN equal to NaN; `wall_s` skipped: it is a
time), and the same text variables. For each *.json file, the numbers of BEFORE's keys must
be equal in AFTER. Used to show that a refactoring changed no result.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import xarray as xr

SKIP = {"wall_s"}


def compare_store(a: Path, b: Path) -> list[str]:
    da = xr.open_dataset(a, engine="h5netcdf").load()
    db = xr.open_dataset(b, engine="h5netcdf").load()
    bad = []
    for k in list(da.data_vars) + list(da.coords):
        if k in SKIP:
            continue
        if k not in db:
            bad.append(f"{k}: missing")
            continue
        x, y = da[k].values, db[k].values
        if x.shape != y.shape:
            bad.append(f"{k}: shape {x.shape} -> {y.shape}")
        elif x.dtype.kind in "fciub" and y.dtype.kind in "fciub":
            if not np.array_equal(x.astype(float), y.astype(float), equal_nan=True):
                diff = np.nanmax(np.abs(x.astype(float) - y.astype(float)))
                bad.append(f"{k}: values differ (max {diff:.3g})")
        elif not np.array_equal(x.astype(str), y.astype(str)):
            bad.append(f"{k}: text differs")
    return bad


def compare_json(a: Path, b: Path) -> list[str]:
    """Every value of BEFORE, at any depth, equal in AFTER (keys AFTER adds are allowed)."""
    out: list[str] = []

    def walk(x, y, where):
        if isinstance(x, dict):
            if not isinstance(y, dict):
                out.append(f"{where}: {type(x).__name__} -> {type(y).__name__}")
                return
            for k, v in x.items():
                if k not in SKIP:
                    walk(v, y.get(k, "<missing>"), f"{where}.{k}" if where else k)
        elif isinstance(x, list):
            if not isinstance(y, list) or len(x) != len(y):
                out.append(
                    f"{where}: a list of {len(x)} -> {y if not isinstance(y, list) else len(y)}"
                )
                return
            for i, (u, v) in enumerate(zip(x, y, strict=True)):
                walk(u, v, f"{where}[{i}]")
        elif x != y:
            out.append(f"{where}: {x!r} -> {y!r}")

    walk(json.loads(a.read_text()), json.loads(b.read_text()), "")
    return out[:10] + ([f"... {len(out) - 10} more"] if len(out) > 10 else [])


def main(before: str, after: str) -> int:
    worst = 0
    for a in sorted(Path(before).iterdir()):
        b = Path(after) / a.name
        if a.suffix not in (".h5", ".json"):
            continue
        if not b.exists():
            print(f"{a.name}: missing in {after}")
            worst = 1
            continue
        bad = compare_store(a, b) if a.suffix == ".h5" else compare_json(a, b)
        print(f"{a.name}: {'identical' if not bad else '; '.join(bad)}")
        worst |= bool(bad)
    return worst


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
