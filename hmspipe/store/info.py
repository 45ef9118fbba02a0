"""What a store holds, verified: `hmspipe info STORE`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import StoreError
from .files import case_var, open_store
from .guards import shown, store_kind
from .hdf import size_text, verify
from .journal import Journal, StoreLock, journal_path

PROVENANCE = ("hmspipe_version", "git_commit", "git_dirty", "python_version", "numpy_version",
              "scipy_version", "numba_version", "h5py_version", "xarray_version", "host",
              "kernels_fingerprint")  # fmt: skip


def describe(path) -> dict:
    """Kind, scene, cases done and their statuses, journal, writer, provenance and the
    verification of every checksum (StoreError if the file is missing, foreign or damaged)."""
    path = Path(path)
    if not path.is_file():
        raise StoreError(f"{shown(path)}: no such file")
    if store_kind(path) is None:
        raise StoreError(f"{shown(path)}: not an hmspipe store")
    checked = verify(path)
    ds = open_store(path)
    attrs = ds.attrs
    out: dict = {"store": str(path), "kind": attrs.get("hmspipe_kind"),
                 "size": size_text(path.stat().st_size)}  # fmt: skip
    config = _json(attrs.get("config"))
    if config:
        out["name"] = config.get("name") or ""
    out["dims"] = {str(k): int(v) for k, v in ds.sizes.items()}
    if "status" in ds or "kind" in ds and out["kind"] != "branches":
        var = ds[case_var(ds)]
        texts = np.asarray(var.values).astype(str).ravel()
        out["cases"] = int(texts.size)
        out["done"] = int(np.count_nonzero(texts != ""))
        counts: dict = {}
        for t in texts[texts != ""]:
            counts[t] = counts.get(t, 0) + 1
        out["statuses"] = dict(sorted(counts.items()))
    if out["kind"] == "branches":
        out["points"] = int(ds.sizes.get("point", 0))
        kinds = np.asarray(ds["bifurcation_kind"].values).astype(str).ravel()
        out["bifurcations"] = int(np.count_nonzero(kinds != ""))
    jp = journal_path(path)
    head = Journal.header_of(jp)
    if head is not None:
        journal = Journal(jp, head.get("scene_hash", ""))
        n = sum(1 for _ in journal.scan()) if not head.get("damaged") else 0
        seen = journal.last_scan
        out["journal"] = {
            "file": jp.name,
            "cases": n,
            "damaged_header": bool(head.get("damaged")),
            "skipped_stretches": len(seen.skipped),
            "torn_tail": seen.torn,
        }
    holder = StoreLock.holder(path)
    if holder:
        out["written_by"] = holder
    out["provenance"] = {k: str(attrs[k]) for k in PROVENANCE if k in attrs}
    out["verified"] = {"arrays": checked.arrays, "chunks": checked.chunks,
                       "digest": checked.digest, "text": str(checked)}  # fmt: skip
    return out


def _json(text):
    try:
        return json.loads(text) if text else None
    except ValueError:
        return None


def text(info: dict) -> str:
    """The description as lines a person reads."""
    lines = [f"{info['store']}: {info['kind']} store, {info['size']}"
             + (f", scene {info['name']!r}" if info.get("name") else "")]  # fmt: skip
    dims = ", ".join(f"{k} {v}" for k, v in info["dims"].items())
    lines.append(f"  dimensions   {dims}")
    if "cases" in info:
        st = ", ".join(f"{v} {k}" for k, v in info["statuses"].items()) or "none"
        lines.append(f"  cases        {info['done']:,} of {info['cases']:,} done: {st}")
    if "points" in info:
        lines.append(f"  branches     {info['points']} points, {info['bifurcations']} bifurcations")
    j = info.get("journal")
    if j:
        bad = []
        if j["damaged_header"]:
            bad.append("its header is damaged")
        if j["skipped_stretches"]:
            bad.append(f"{j['skipped_stretches']} damaged stretch(es)")
        if j["torn_tail"]:
            bad.append("a torn last record")
        lines.append(
            f"  journal      {j['file']}: {j['cases']:,} cases"
            + (f" ({'; '.join(bad)})" if bad else "")
            + "; --resume finishes the sweep"
        )
    if info.get("written_by"):
        lines.append(f"  being written by {info['written_by']}")
    prov = info["provenance"]
    if prov:
        made = f"hmspipe {prov.get('hmspipe_version', '?')}"
        if prov.get("git_commit"):
            dirty = ", dirty" if prov.get("git_dirty") == "true" else ""
            made += f" ({prov['git_commit'][:12]}{dirty})"
        made += f" on {prov.get('host', '?')}, numpy {prov.get('numpy_version', '?')}, "
        made += f"numba {prov.get('numba_version', '?')}, h5py {prov.get('h5py_version', '?')}"
        lines.append(f"  made by      {made}")
    lines.append(f"  verified     {info['verified']['text']}")
    return "\n".join(lines)
