"""The one file format of every store: netCDF4-flavoured HDF5 (h5netcdf), checksummed whole.

Every store kind is written by `write_dataset` (a Dataset written whole, to a temporary name
and then moved into place) or created by `create` and then written in place (a sweep).
Both take the same care, so that no byte of a store can change without being noticed:

- the file is in HDF5's newest format (`libver="latest"`): every superblock, object header
  and chunk index carries HDF5's own checksum;
- every array of one or more dimensions (coordinates, texts and the map arrays included) is
  chunked with a Fletcher-32 checksum per chunk, which HDF5 verifies on reading;
- text is stored as fixed-width UTF-8 bytes (variable-length strings live in HDF5's global
  heap, which has no checksum);
- what no chunk checksum covers, the attributes of the file and of every variable and the
  values of 0-d variables, is digested (SHA-256) into the attribute `hmspipe_digest`, itself
  inside a checksummed object header, and `verify` recomputes it.

`verify` reads every chunk and the digest and reports what it checked; `open_store` does the
same on the way in.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import StoreError

ENGINE = "h5netcdf"
LIBVER = "latest"
DIGEST = "hmspipe_digest"
# attributes that HDF5's dimension scales and h5netcdf keep for themselves (object
# references and bookkeeping, rewritten as the file is built); not part of the digest
INTERNAL_ATTRS = frozenset(
    {
        "DIMENSION_LIST",
        "REFERENCE_LIST",
        "CLASS",
        "NAME",
        "_Netcdf4Dimid",
        "_Netcdf4Coordinates",
        "_nc3_strict",
        DIGEST,
    }
)


class DiskFull(StoreError):
    """A write failed for want of space: the run stops, what is journaled is kept."""

    exit_code = 3  # the run is incomplete (not bad input): --resume finishes it


def is_disk_full(exc: BaseException) -> bool:
    """ENOSPC or EDQUOT, as Python reports it or as HDF5 writes it into its message."""
    if getattr(exc, "errno", None) in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(exc)
    return "errno = 28" in text or "No space left" in text or "errno = 122" in text


# --------------------------------------------------------------------- values and variables


def text_width(values) -> int:
    """Bytes of the longest UTF-8 text among values (at least 1)."""
    flat = np.asarray(values, dtype=object).ravel()
    return max([1] + [len(str(v).encode()) for v in flat])


def encode_text(values, width: int) -> np.ndarray:
    """Texts as fixed-width UTF-8 bytes (cut to width)."""
    arr = np.asarray(values, dtype=object)
    out = np.array([str(v).encode()[:width] for v in arr.ravel()], dtype=f"S{width}")
    return out.reshape(arr.shape)


def add_variable(
    f,
    name: str,
    dims: tuple,
    values=None,
    dtype=None,
    chunks=None,
    attrs: dict | None = None,
    width: int | None = None,
    early: bool = False,
):
    """One variable of an h5netcdf file: text as fixed-width UTF-8, floats filled with NaN
    where not written, integers with 0; a Fletcher-32 checksum on every chunk of an array of
    one or more dimensions (a 0-d variable cannot be chunked: the digest covers it). early:
    every chunk is allocated now, so that writing into it later needs no more disk (a file
    written in place cannot run out of space under a running sweep: only its journal can,
    and a torn journal frame is cut off cleanly)."""
    attrs = dict(attrs or {})
    kind = np.dtype(dtype).kind if dtype is not None else np.asarray(values).dtype.kind
    if values is not None and kind == "b":
        values, kind, attrs["dtype"] = np.asarray(values, dtype="i1"), "i", "bool"
    filters = {"fletcher32": True} if dims else {}
    if early and dims:
        import h5py

        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
        filters["dcpl"] = dcpl
    if kind in "USO":
        width = width or text_width(values if values is not None else [""])
        data = None if values is None else encode_text(values, width)
        v = f.create_variable(name, dims, f"S{width}", data=data, chunks=chunks, **filters)
        attrs["_Encoding"] = "utf-8"
    elif kind == "f":
        data = None if values is None else np.asarray(values, dtype="f8")
        v = f.create_variable(name, dims, "f8", data=data, chunks=chunks, fillvalue=np.nan,
                              **filters)  # fmt: skip
    else:
        dt = np.dtype(dtype) if dtype is not None else np.asarray(values).dtype
        v = f.create_variable(name, dims, dt, data=values, chunks=chunks, **filters)
    v.attrs.update(attrs)
    return v


# --------------------------------------------------------------------------- the digest


def _plain(value):
    """An attribute or 0-d value as JSON-able data, the same whichever way it was read."""
    if isinstance(value, bytes | np.bytes_):
        return value.decode(errors="replace")
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.ravel().tolist()] + [list(value.shape)]
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float) and value != value:
        return "NaN"
    return value


def digest_of(f) -> str:
    """SHA-256 of what chunk checksums do not cover: every attribute (of the file and of each
    variable) and the value of every 0-d variable, in name order. f: an open h5py.File."""
    import h5py

    h = hashlib.sha256()

    def take(path, attrs):
        for key in sorted(attrs):
            if key not in INTERNAL_ATTRS:
                h.update(json.dumps([path, key, _plain(attrs[key])], default=str).encode())

    take("/", f.attrs)
    for name in sorted(f):
        obj = f[name]
        take(name, obj.attrs)
        if isinstance(obj, h5py.Dataset) and obj.shape == ():
            h.update(name.encode() + b"\0" + np.asarray(obj[()]).tobytes())  # bits, NaN too
    return h.hexdigest()[:32]


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def heap_damage(path) -> str | None:
    """Why the global heap of an HDF5 file cannot be read safely, or None.

    The global heap (where the object references of the dimension scales live) is the one
    piece of metadata without a checksum, and HDF5 2.0 reads a collection by walking its
    objects until the end: an object with index 0 and size 0 (zeroed bytes) does not
    advance the walk, and the read never returns. This walks every collection the way HDF5
    does (format spec III.E: "GCOL", version 1, three reserved bytes, the collection size,
    then objects of index, reference count, reserved, size and data padded to 8 bytes;
    index 0 is the free space, its size counting its header) and names the first that would
    not end. Files that are not HDF5 pass: h5py refuses them with its own error."""
    import mmap

    try:
        with open(path, "rb") as fh:
            block = fh.read(16)
            if block[:8] != HDF5_SIGNATURE or len(block) < 16:
                return None
            lengths = block[10] if block[8] >= 2 else block[14]  # superblock: size of lengths
            if lengths not in (2, 4, 8):
                return None
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                end_of_file, pos = len(mm), 0
                while (at := mm.find(b"GCOL", pos)) >= 0:
                    pos = at + 4
                    head = mm[at + 4 : at + 8 + lengths]
                    if len(head) < 4 + lengths or head[0] != 1 or head[1:4] != bytes(3):
                        continue  # four such bytes in the raw data, not a collection
                    size = int.from_bytes(head[4:], "little")
                    if not 16 <= size <= end_of_file - at:
                        continue
                    if (why := _collection_damage(mm, at, size, lengths)) is not None:
                        return f"its global heap collection at byte {at} {why}"
    except OSError:
        return None
    return None


def _collection_damage(mm, at: int, size: int, lengths: int) -> str | None:
    header = -(-(8 + lengths) // 8) * 8  # both headers padded to 8 bytes (H5HG_ALIGN)
    p, end = at + header, at + size
    while p < end:
        if p + header > end:  # too little left for an object header: free space
            return None
        index = int.from_bytes(mm[p : p + 2], "little")
        obj = int.from_bytes(mm[p + 8 : p + 8 + lengths], "little")
        need = header + -(-obj // 8) * 8 if index > 0 else obj
        if need == 0:
            return "has an empty free-space object (HDF5 would read it forever)"
        if p + need > end:
            return "has an object that runs past its end"
        p += need
    return None


def check_heaps(path) -> None:
    """StoreError naming the file if its global heap cannot be read safely (heap_damage)."""
    why = heap_damage(path)
    if why is not None:
        raise StoreError(f"{path}: damaged ({why})")


def open_read(path):
    """An h5py.File for reading, with the file-locking setting this process already opened
    it with (xarray's is HDF5's default; HDF5 refuses to open one file twice with two).
    StoreError for a file whose global heap HDF5 would not come back from (heap_damage)."""
    import h5py

    check_heaps(path)
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        if "lock" not in str(exc).lower():
            raise
        return h5py.File(path, "r", locking=False)


def seal(path: Path) -> None:
    """Write the digest of a finished file into it (the file's attributes are then final)."""
    import h5py

    with h5py.File(path, "r+", locking=False) as f:
        f.attrs[DIGEST] = np.bytes_(digest_of(f))


@dataclass
class Verified:
    """What `verify` read: arrays, checksummed chunks and bytes, and whether a digest held."""

    arrays: int = 0
    chunks: int = 0
    bytes: int = 0
    digest: bool = False

    def __str__(self) -> str:
        d = "digest of the attributes and scalars matches" if self.digest else "no digest"
        return (f"{self.arrays} arrays, {self.chunks} checksummed chunks, "
                f"{self.bytes / 2**20:.2f} MiB read; {d}")  # fmt: skip


def check_digest(f, path: Path) -> bool:
    """True if the file carries a digest and it matches; StoreError if it does not match."""
    stored = f.attrs.get(DIGEST)
    if stored is None:
        return False
    stored = stored.decode() if isinstance(stored, bytes | np.bytes_) else str(stored)
    if stored != digest_of(f):
        raise StoreError(f"{path}: damaged (its attributes or scalars do not match the digest "
                         "written with them)")  # fmt: skip
    return True


def verify(path: str | os.PathLike, block_bytes: int = 1 << 24) -> Verified:
    """Read every array of a store in blocks (memory O(block), not O(store)): HDF5 checks each
    chunk's Fletcher-32 sum as it reads; then the digest. StoreError naming the file if any
    check fails."""
    import h5py

    path = Path(path)
    out = Verified()
    try:
        with open_read(path) as f:
            for name in f:
                dset = f[name]
                if not isinstance(dset, h5py.Dataset) or dset.shape == ():
                    continue
                out.arrays += 1
                if dset.chunks is not None and dset.fletcher32:
                    out.chunks += dset.id.get_num_chunks()
                if dset.size == 0:
                    continue
                row = max(1, int(np.prod(dset.shape[1:])) * dset.dtype.itemsize)
                step = max(1, block_bytes // row)
                for i in range(0, dset.shape[0], step):
                    out.bytes += dset[i : i + step].nbytes
            out.digest = check_digest(f, path)
    except StoreError:
        raise
    except Exception as exc:  # noqa: BLE001  (h5py raises OSError, KeyError, ... for damage)
        raise StoreError(f"{path}: damaged (a checksum does not match: {exc})") from None
    return out


# ------------------------------------------------------------------------ writing files


def publish(tmp: str | os.PathLike, path: Path) -> None:
    """Move a finished temporary file into place, with the permissions a plain open() would
    have given it (mkstemp makes files private)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


def temporary_prefix(path: Path) -> str:
    """The prefix of the temporary files of a store: short whatever the store's name (a name
    of 250 characters must leave room for it), and the same for every writer of that store,
    so that the temporaries a killed writer left can be found and removed."""
    tag = hashlib.sha1(path.name.encode()).hexdigest()[:12]
    return f".hms-{tag}."


def temporary_beside(path: Path) -> str:
    """A new temporary file in path's folder (same file system: os.replace is atomic)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(path), suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise StoreError(f"{path}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    return tmp


@contextmanager
def written_whole(path: Path, what: str = ""):
    """A temporary file beside path to write into: published to path when the block ends
    (os.replace: path is written whole or not at all), removed if it fails; an OSError is one
    StoreError line naming path ("cannot write{what}"), a full disk a DiskFull."""
    tmp = temporary_beside(path)
    try:
        with unraisable_as_errors():
            yield tmp
        publish(tmp, path)
    except OSError as exc:
        if is_disk_full(exc):
            raise DiskFull(f"{path}: cannot write{what}: the disk is full "
                           f"({free_text(path.parent)} free)") from None  # fmt: skip
        raise StoreError(f"{path}: cannot write{what} ({exc.strerror or exc})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextmanager
def unraisable_as_errors():
    """Errors that h5py can only report from a destructor (a chunk flushed as the file closes
    onto a full disk: "Exception ignored in ObjectID.__dealloc__") raised here as OSError,
    instead of printed and dropped."""
    caught: list[BaseException] = []
    previous = sys.unraisablehook

    def hook(unraisable):
        if isinstance(unraisable.exc_value, OSError | RuntimeError):
            caught.append(unraisable.exc_value)
        else:
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous
    if caught:
        exc = caught[0]
        raise exc if isinstance(exc, OSError) else OSError(str(exc))


def free_text(folder: Path) -> str:
    try:
        import shutil

        return size_text(shutil.disk_usage(folder if str(folder) else ".").free)
    except OSError:
        return "unknown"


def size_text(n: float) -> str:
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} bytes"


def write_dataset(ds, path: str | os.PathLike) -> Path:
    """Write an xarray Dataset to path whole (a temporary file in the same folder, then
    os.replace), in the format above."""
    import h5netcdf

    path = Path(path)
    beside = [c for c in ds.coords if c not in ds.dims]  # coordinates that are not axes
    with written_whole(path) as tmp:
        with h5netcdf.File(tmp, "w", libver=LIBVER) as f:
            f.dimensions = {str(d): int(n) for d, n in ds.sizes.items()}
            for name in list(ds.coords) + list(ds.data_vars):
                var = ds[name].variable
                attrs = dict(var.attrs)
                if name in ds.data_vars:  # CF: the coordinates that label it
                    mine = [c for c in beside if set(ds[c].dims) <= set(var.dims)]
                    if mine:
                        attrs["coordinates"] = " ".join(str(c) for c in mine)
                add_variable(f, str(name), tuple(str(d) for d in var.dims), var.values,
                             attrs=attrs)  # fmt: skip
            f.attrs.update({k: _attr(v) for k, v in ds.attrs.items()})
        seal(Path(tmp))
    return path


def _attr(v):
    if isinstance(v, bool):
        return int(v)
    return v


BROKEN: dict = {"file": None, "kept": []}  # an in-place write that failed, and its h5py file


class InPlace:
    """An h5py file open for in-place writes, whose datasets are held (`[name]`) until the
    write is done, so that each is flushed, and its failure raised, here, not printed and
    dropped by the dataset's destructor."""

    def __init__(self, f):
        self.file = f
        self.held: list = []

    def __getitem__(self, name: str):
        d = self.file[name]
        self.held.append(d)
        return d

    def finish(self) -> None:
        for d in self.held:
            d.flush()
        self.file.flush()
        self.held.clear()
        self.file.close()


@contextmanager
def open_in_place(path: Path):
    """The file of a store for in-place writes (h5py, r+), whoever reads it: other
    processes' HDF5 locks are ignored (locking=False), and a Dataset this process still has
    open is closed first (HDF5 does not open one file twice in one process with different
    modes). Every dataset written is flushed and the file closed at the end; any error of
    theirs is raised (OSError), and after one the file's objects are never touched again."""
    import h5py

    with unraisable_as_errors():
        try:
            f = h5py.File(path, "r+", locking=False)
        except OSError as exc:
            if "already open" not in str(exc):
                raise
            from xarray.backends.file_manager import FILE_CACHE

            FILE_CACHE.clear()
            f = h5py.File(path, "r+", locking=False)
        place = InPlace(f)
        try:
            yield place
            place.finish()
        except BaseException as exc:
            if not isinstance(exc, OSError | RuntimeError | KeyError | ValueError):
                try:  # interrupted (a signal), not failed: close as usual
                    place.held.clear()
                    place.file.close()
                    raise
                except (OSError, RuntimeError):
                    pass
            # a failed write: not closed, and never collected, since closing (or a
            # destructor) makes HDF5 write its metadata again onto the disk that just
            # failed, and can crash the process
            BROKEN["file"] = str(path)
            BROKEN["kept"].append(place)
            if isinstance(exc, RuntimeError | KeyError | ValueError):  # h5py's, for I/O
                raise OSError(str(exc)) from None
            raise
