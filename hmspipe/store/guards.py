"""Checks made before anything is computed: is the output writable, may it be replaced, does
the scene fit in memory and on the disk. Each failure is one StoreError line naming the file.

The rule for outputs (every command's `-o`): a new file is written; an existing hmspipe
store is replaced only with `--force` (a sweep also takes `--resume`), never while another
process writes it, and never when an unfinished sweep's journal lies beside it; a file that is
not an hmspipe store (a scene, a figure, anything else) is never replaced.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

from .. import schema
from ..errors import StoreError
from .hdf import size_text, temporary_prefix
from .journal import StoreLock, journal_path

MAX_MEMORY = 2 << 30  # bytes the parent may plan to hold
JOURNAL_BYTES = 2048  # a journal frame's JSON of one case's scalars, about
SIDECAR = len(".journal")  # the longest name a store's companions add to its own


def shown(path) -> str:
    """A path as an error line shows it: whole unless it is very long."""
    text = str(path)
    return text if len(text) <= 120 else f"{text[:40]}...{text[-60:]}"


def store_kind(path: Path) -> str | None:
    """The kind of an hmspipe store at path, or None if the file is not one (not HDF5, or no
    hmspipe_kind attribute); a damaged store whose attributes still read is one."""
    from .hdf import open_read

    try:
        with open_read(path) as f:
            kind = f.attrs.get("hmspipe_kind")
    except Exception:  # noqa: BLE001  (h5py raises many types for a file that is not HDF5)
        return None
    if isinstance(kind, bytes):
        kind = kind.decode(errors="replace")
    return str(kind) if kind is not None else None


def check_writable(path) -> None:
    """Refuse an output that cannot be written, before anything is computed: a name too
    long for the file system (with the journal's suffix), a folder, a file where a folder
    should be; the folder is made if missing and a temporary file is created in it (the only
    test that holds for read-only file systems and for root alike)."""
    target = Path(path)
    try:
        folder = target.parent if str(target.parent) else Path(".")
        name_max = _pathconf(folder, "PC_NAME_MAX", 255)
        path_max = _pathconf(folder, "PC_PATH_MAX", 4096)
        if len(target.name.encode()) + SIDECAR > name_max:
            raise StoreError(f"{shown(path)}: the file name is too long ({len(target.name)} "
                             f"characters; at most {name_max - SIDECAR}, as its journal adds "
                             f"'.journal')")  # fmt: skip
        if len(os.fsencode(os.path.abspath(target))) + SIDECAR >= path_max:
            raise StoreError(f"{shown(path)}: the path is too long (at most {path_max - SIDECAR} "
                             "bytes)")  # fmt: skip
        if target.is_dir():
            raise StoreError(f"{shown(path)}: is a folder")
        if folder.exists() and not folder.is_dir():
            raise StoreError(f"{shown(path)}: cannot write there ({shown(folder)} is a file, "
                             "not a folder)")  # fmt: skip
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=temporary_prefix(target), suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
        if target.exists() and not os.access(target, os.W_OK):
            raise StoreError(f"{shown(path)}: the file is not writable")
    except OSError as exc:
        raise StoreError(f"{shown(path)}: cannot write there ({exc.strerror or exc})") from None


def _pathconf(folder: Path, name: str, fallback: int) -> int:
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        return int(os.pathconf(probe if str(probe) else ".", name))
    except (OSError, ValueError):
        return fallback


def check_output(path, force: bool = False) -> None:
    """The rule for a command's output file (see the module): StoreError unless path may be
    written."""
    check_writable(path)
    target = Path(path)
    holder = StoreLock.holder(target)
    if holder:
        raise StoreError(f"{shown(path)}: is being written by {holder}; wait for it or stop it")
    if journal_path(target).exists() and not force:
        raise StoreError(f"{shown(path)}: an unfinished sweep's journal lies beside it; "
                         "'hmspipe sweep --resume' finishes it, --force discards it")  # fmt: skip
    if not target.exists():
        return
    kind = store_kind(target)
    if kind is None:
        raise StoreError(f"{shown(path)}: exists and is not an hmspipe store; hmspipe never "
                         "replaces it (choose another name)")  # fmt: skip
    if not force:
        raise StoreError(f"{shown(path)}: exists (a {kind} store); --force replaces it")


def estimate(layout) -> dict:
    """Cases, parent memory, file and journal size a scene's layout needs, from its shape."""
    cases = math.prod(layout.shape) if layout.shape else 1
    per_case = layout.bytes_per_case()
    series = sum(8 * math.prod(layout.series_shape(k)) for k in layout.series)
    return {"cases": cases, "memory": cases * 200, "file": cases * per_case,
            "journal": cases * (JOURNAL_BYTES + series)}  # fmt: skip


def check_size(layout, name: str, max_cases: int | None = None, where: Path | None = None,
               done: int = 0) -> dict:  # fmt: skip
    """Refuse a scene too large to run before anything starts (one line naming the scene):
    more cases than the limit, more memory than the parent may hold, or, given the folder
    of its store, more disk than is free there for the store and its journal (less what
    `done` cases already hold)."""
    est = estimate(layout)
    limit = max_cases or schema.MAX_CASES
    if est["cases"] > limit:
        raise StoreError(f"{name}: {est['cases']:,} cases are more than the limit of "
                         f"{limit:,} (--max-cases raises it)")  # fmt: skip
    if est["memory"] > MAX_MEMORY * max(1, limit // schema.MAX_CASES):
        raise StoreError(f"{name}: {est['cases']:,} cases need about "
                         f"{size_text(est['memory'])} of memory to run")  # fmt: skip
    if where is not None:
        free = shutil.disk_usage(where).free
        left = 1.0 - done / max(est["cases"], 1)
        need = est["file"] * (0.0 if done else 1.0) + est["journal"] * left
        if need > free:
            raise StoreError(f"{name}: the store and its journal need about {size_text(need)}; "
                             f"{size_text(free)} are free in {shown(where)}")  # fmt: skip
    return est
