"""The journal of a running sweep, the lock on its store, and the clean-up of torn files.

The journal `<store>.journal` is one append-only file: a header line naming the scene, then
one frame per finished case, `[length, crc32, payload]`, the payload a JSON line (flat index,
scalars, names and shapes of the series) followed by the series as raw float64. A case is
written whole by one `write` and flushed before the store file hears of it, so a sweep killed
at any moment (SIGKILL included) keeps every case the journal holds; a frame torn by the kill
fails its length or checksum and is cut off when the journal is opened again. Appending costs
O(one case), whatever the size of the sweep.

The lock `.<store>.lock` is an exclusive `flock` held while a sweep writes the store (the
kernel drops it when the process dies, however it dies); the file says who holds it.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import struct
import zlib
from pathlib import Path

import numpy as np

from ..errors import StoreError

MAGIC = b"HMSPIPE-JOURNAL-1 "
_FRAME = struct.Struct("<II")  # payload length, crc32 of the payload


def journal_path(store: Path) -> Path:
    return store.with_name(store.name + ".journal")


def _encode(rec: dict) -> bytes:
    series = [(k, list(np.shape(v))) for k, v in rec["series"].items()]
    head = json.dumps({"flat": rec["flat"], "summary": rec["summary"], "series": series},
                      default=float).encode()  # fmt: skip
    blobs = [np.ascontiguousarray(v, dtype="<f8").tobytes() for v in rec["series"].values()]
    return head + b"\n" + b"".join(blobs)


def _decode(payload: bytes) -> dict:
    head, _, rest = payload.partition(b"\n")
    meta = json.loads(head)
    series, at = {}, 0
    for name, shape in meta["series"]:
        size = int(np.prod(shape)) * 8
        series[name] = np.frombuffer(rest[at : at + size], dtype="<f8").reshape(shape).copy()
        at += size
    return {"flat": int(meta["flat"]), "summary": meta["summary"], "series": series}


class Journal:
    """Append-only records of one scene (identified by its hash)."""

    def __init__(self, path: Path, scene_hash: str):
        self.path, self.scene_hash = Path(path), scene_hash
        self._fh = None

    @staticmethod
    def header_of(path: Path) -> dict | None:
        """The header of a journal file, or None if it is not one."""
        try:
            with open(path, "rb") as fh:
                line = fh.readline(4096)
        except OSError:
            return None
        if not line.startswith(MAGIC):
            return None
        try:
            return json.loads(line[len(MAGIC) :])
        except ValueError:
            return None

    def scan(self):
        """(record, byte offset where it ends) for every whole record, in order; a torn or
        damaged frame ends the scan."""
        with open(self.path, "rb") as fh:
            fh.readline(4096)
            while True:
                frame = fh.read(_FRAME.size)
                if len(frame) < _FRAME.size:
                    return
                length, crc = _FRAME.unpack(frame)
                payload = fh.read(length)
                if len(payload) < length or zlib.crc32(payload) != crc:
                    return
                try:
                    rec = _decode(payload)
                except (ValueError, KeyError):
                    return
                yield rec, fh.tell()

    def read(self) -> tuple[list[dict], int]:
        """Every whole record, and the byte offset where the whole ones end."""
        records, end = [], None
        for rec, at in self.scan():
            records.append(rec)
            end = at
        if end is None:
            with open(self.path, "rb") as fh:
                end = len(fh.readline(4096))
        return records, end

    def create(self) -> None:
        head = json.dumps({"scene_hash": self.scene_hash}).encode()
        with open(self.path, "wb") as fh:
            fh.write(MAGIC + head + b"\n")

    def open_for_append(self, end: int | None = None) -> None:
        """Append from `end` (cutting off a torn tail), or from the end of the file."""
        self._fh = open(self.path, "r+b")  # noqa: SIM115  (held open while the sweep runs)
        if end is not None:
            self._fh.truncate(end)
        self._fh.seek(0, os.SEEK_END)

    def append(self, rec: dict) -> None:
        payload = _encode(rec)
        self._fh.write(_FRAME.pack(len(payload), zlib.crc32(payload)) + payload)
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def remove(self) -> None:
        self.close()
        self.path.unlink(missing_ok=True)


def read_journal(store: Path, scene_hash: str | None) -> list[dict]:
    """The records of a store's journal for that scene (none if absent or another scene)."""
    path = journal_path(store)
    head = Journal.header_of(path)
    if head is None or (scene_hash is not None and head.get("scene_hash") != scene_hash):
        return []
    return Journal(path, head.get("scene_hash", "")).read()[0]


HELD: set[int] = set()  # lock descriptors of this process (a forked worker closes its copies)


def drop_inherited_locks() -> None:
    """In a forked child: close the copies of the parent's lock descriptors, so that the lock
    is the parent's alone and dies with it (flock belongs to the open file, which a fork
    shares: a worker outliving a killed parent would hold the store locked)."""
    for fd in list(HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    HELD.clear()


os.register_at_fork(after_in_child=drop_inherited_locks)


class StoreLock:
    """An exclusive lock on a store for the life of one writer."""

    def __init__(self, store: Path):
        self.store = store
        self.path = store.with_name(f".{store.name}.lock")  # hidden: it stays, empty
        self._fd: int | None = None

    def acquire(self) -> None:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise StoreError(f"{self.path}: cannot create the lock ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            msg = f"{self.store}: is being written by {holder}; wait for it or stop it"
            raise StoreError(msg) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"process {os.getpid()} on {socket.gethostname()}".encode(), 0)
        self._fd = fd
        HELD.add(fd)

    def release(self) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            HELD.discard(self._fd)
            self._fd = None  # the file stays: unlinking it would race with a new writer

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()


def clean_temporaries(store: Path) -> int:
    """Remove what a killed writer of this store left half-written (temporary files of
    write_dataset and of the store's creation); returns how many. Call with the lock held."""
    n = 0
    for f in store.parent.glob(f".{store.name}.*.tmp"):
        try:
            f.unlink()
            n += 1
        except OSError:
            pass
    return n
