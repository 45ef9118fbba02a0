"""The journal of a running sweep, the lock on its store, and the clean-up of torn files.

The journal `<store>.journal` is one append-only file: a header line naming the scene and
the store's case dimensions in their order, with its own crc32, then one frame per finished
case, `[mark, length, crc32, payload]`, the payload a JSON line (flat index, scalars, names
and shapes of the series) followed by the series as raw float64. A case is written whole by
one `write` and flushed before the store file hears of it, so a sweep killed at any moment
(SIGKILL included) keeps every case the journal holds; a frame torn by the kill (or by a full
disk) fails its length or checksum and is cut off when the journal is opened again. A frame
damaged in the middle (a flipped byte) is skipped to the next mark whose frame checks, so
one damaged case costs that case and no other, and is reported. Appending costs O(one case),
whatever the size of the sweep.

The lock `.<store>.lock` is an exclusive `flock` held while a sweep writes the store (the
kernel drops it when the process dies, however it dies); the file says who holds it, and is
removed when the writer is done.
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

MAGIC = b"HMSPIPE-JOURNAL-2 "  # a header line: MAGIC, JSON, a space, its crc32 in hex
LEGACY_MAGIC = b"HMSPIPE-JOURNAL-1 "  # no header checksum, no frame marks
SYNC = b"\xa5HMS"  # the mark that starts every frame (to find the next one past damage)
_FRAME = struct.Struct("<II")  # payload length, crc32 of the payload
MAX_FRAME = 1 << 28  # a length above this is damage, not a case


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


def _frame(rec: dict) -> bytes:
    """One case as a frame: the mark, the payload's length and crc32, the payload."""
    payload = _encode(rec)
    return SYNC + _FRAME.pack(len(payload), zlib.crc32(payload)) + payload


def _header_line(scene_hash: str, dims: list | None) -> bytes:
    """The header line of a journal: MAGIC, the JSON naming the scene and its case
    dimensions, a space, the JSON's crc32 in hex."""
    body = json.dumps({"scene_hash": scene_hash, "dims": dims}).encode()
    return MAGIC + body + b" " + f"{zlib.crc32(body):08x}".encode() + b"\n"


def _parse_header(line: bytes) -> dict | None:
    """The header a journal's first line holds (see Journal.header_of)."""
    if line.startswith(LEGACY_MAGIC):
        try:
            return json.loads(line[len(LEGACY_MAGIC) :]) | {"legacy": True}
        except ValueError:
            return {"damaged": True}
    if not line.startswith(MAGIC):
        return {"damaged": True} if line[:8] == MAGIC[:8] else None
    body, _, crc = line[len(MAGIC) :].rstrip(b"\n").rpartition(b" ")
    try:
        if int(crc, 16) != zlib.crc32(body):
            return {"damaged": True}
        return json.loads(body)
    except ValueError:
        return {"damaged": True}


class Scan:
    """What reading a journal found besides its records: where the last whole record ends,
    and the damage seen: stretches skipped in the middle (a flipped byte; the cases they held
    are computed again) and a torn tail (a write cut short by a kill or a full disk: normal,
    cut off when appending)."""

    def __init__(self):
        self.count = 0
        self.end = 0
        self.skipped: list[int] = []  # byte offsets of damaged stretches with whole frames after
        self.torn = False


class Journal:
    """Append-only records of one scene (identified by its hash), with the case dimensions
    of its store in their order."""

    def __init__(self, path: Path, scene_hash: str, dims: list | None = None):
        self.path, self.scene_hash, self.dims = Path(path), scene_hash, dims
        self._fh = None
        self.last_scan = Scan()

    @staticmethod
    def header_of(path: Path) -> dict | None:
        """The header of a journal file: a dict (with "damaged": True if its checksum fails),
        or None if the file is not a journal or does not exist."""
        try:
            with open(path, "rb") as fh:
                line = fh.readline(4096)
        except OSError:
            return None
        return _parse_header(line)

    def scan(self):
        """Every whole record, in order, one at a time (memory O(one case)); a damaged frame
        is skipped to the next mark whose frame checks (its case is lost, no other is);
        damage with no whole frame after it is a torn tail. What was seen is in last_scan."""
        out = self.last_scan = Scan()
        with open(self.path, "rb") as fh:
            head = fh.readline(4096)
            legacy = head.startswith(LEGACY_MAGIC)
            size = os.fstat(fh.fileno()).st_size
            pos = out.end = fh.tell()
            damage_at = None
            while pos < size:
                rec, nxt = _frame_at(fh, pos, legacy)
                if rec is not None:
                    if damage_at is not None:
                        out.skipped.append(damage_at)
                        damage_at = None
                    out.count += 1
                    pos = out.end = nxt
                    yield rec
                    continue
                if damage_at is None:
                    damage_at = pos
                pos = -1 if legacy else _find_sync(fh, pos + 1)
                if pos < 0:
                    break
            out.torn = damage_at is not None

    def read(self) -> list[dict]:
        return list(self.scan())

    def create(self) -> None:
        line = _header_line(self.scene_hash, self.dims)
        with open(self.path, "wb") as fh:
            fh.write(line)

    def rewrite(self) -> None:
        """The journal again without its damage: its whole records copied into a new journal
        (written aside, then moved into place), one at a time."""
        source = Journal(self.path, self.scene_hash, self.dims)
        fresh = Journal(self.path.with_name(self.path.name + ".new"), self.scene_hash,
                        self.dims)  # fmt: skip
        try:
            fresh.create()
            fresh.open_for_append()
            for rec in source.scan():
                fresh.append(rec)
            fresh.close()
            os.replace(fresh.path, self.path)
        finally:
            fresh.close()
            fresh.path.unlink(missing_ok=True)

    def open_for_append(self, end: int | None = None) -> None:
        """Append from `end` (cutting off a torn tail), or from the end of the file."""
        self._fh = open(self.path, "r+b")  # noqa: SIM115  (held open while the sweep runs)
        if end is not None:
            self._fh.truncate(end)
        self._fh.seek(0, os.SEEK_END)

    def append(self, rec: dict) -> None:
        """One frame, written and flushed whole; OSError (a full disk) leaves at most a torn
        frame, which the next scan cuts off."""
        frame = _frame(rec)
        self._fh.write(frame)
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            fh, self._fh = self._fh, None
            try:
                fh.close()
            except OSError:
                pass  # a full disk: the frames flushed before are whole, a torn one is cut

    def remove(self) -> None:
        self.close()
        self.path.unlink(missing_ok=True)


def _frame_at(fh, at: int, legacy: bool):
    """(record, offset after it) for a whole frame starting at `at`, else (None, at)."""
    fh.seek(at)
    if not legacy and fh.read(len(SYNC)) != SYNC:
        return None, at
    frame = fh.read(_FRAME.size)
    if len(frame) < _FRAME.size:
        return None, at
    length, crc = _FRAME.unpack(frame)
    if length > MAX_FRAME:
        return None, at
    payload = fh.read(length)
    if len(payload) < length or zlib.crc32(payload) != crc:
        return None, at
    try:
        return _decode(payload), fh.tell()
    except (ValueError, KeyError, TypeError):
        return None, at


def _find_sync(fh, start: int, block: int = 1 << 20) -> int:
    """Offset of the next frame mark at or after start, or -1."""
    at = start
    while True:
        fh.seek(at)
        chunk = fh.read(block + len(SYNC) - 1)
        if len(chunk) < len(SYNC):
            return -1
        i = chunk.find(SYNC)
        if i >= 0:
            return at + i
        at += block


def read_journal(store: Path, scene_hash: str | None) -> list[dict]:
    """The records of a store's journal for that scene (none if absent or another scene)."""
    path = journal_path(store)
    head = Journal.header_of(path)
    if head is None or head.get("damaged"):
        return []
    if scene_hash is not None and head.get("scene_hash") != scene_hash:
        return []
    return Journal(path, head.get("scene_hash", "")).read()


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
    """An exclusive lock on a store for the life of one writer: `flock` on `.<store>.lock`,
    which the kernel drops when the process dies, however it dies. The file says who holds
    it and is removed on release; a writer that locked a file since removed (it opened the
    name just before the holder removed it) sees that the name no longer leads to its file,
    and tries again."""

    def __init__(self, store: Path):
        self.store = store
        self.path = store.with_name(f".{store.name}.lock")
        self._fd: int | None = None

    def acquire(self) -> None:
        for _ in range(100):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise StoreError(f"{self.path}: cannot create the lock ({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 200, 0).decode(errors="replace").strip()
                os.close(fd)
                msg = f"{self.store}: is being written by {holder or 'another process'}; " \
                      "wait for it or stop it"  # fmt: skip
                raise StoreError(msg) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except OSError:
                same = False
            if not same:  # the holder removed the file between our open and our flock
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"process {os.getpid()} on {socket.gethostname()}".encode(), 0)
            self._fd = fd
            HELD.add(fd)
            return
        raise StoreError(f"{self.path}: the lock keeps changing hands")

    def release(self) -> None:
        if self._fd is not None:
            try:
                self.path.unlink()
            except OSError:
                pass
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            HELD.discard(self._fd)
            self._fd = None

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()

    @staticmethod
    def holder(store: Path) -> str | None:
        """Who writes the store now (None if nobody): a lock held by a live process."""
        path = store.with_name(f".{store.name}.lock")
        try:
            fd = os.open(path, os.O_RDONLY)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
        finally:
            os.close(fd)
        return None


def clean_temporaries(store: Path) -> int:
    """Remove what a killed writer of this store left half-written (temporary files of
    write_dataset and of the store's creation); returns how many. Call with the lock held."""
    from .hdf import temporary_prefix

    n = 0
    names = (f"{temporary_prefix(store)}*.tmp", f".{store.name}.*.tmp")  # (earlier versions)
    for f in (f for pattern in names for f in store.parent.glob(pattern)):
        try:
            f.unlink()
            n += 1
        except OSError:
            pass
    return n
