"""Faults for the tests and the kill matrix: a disk that fills up, a Dask scheduler that dies.

The disk is real where the machine allows it: a small tmpfs mounted as root. Elsewhere the
fault is injected: a small LD_PRELOAD library (built here with the C compiler) makes every
write(2) of a process under the folder fail with ENOSPC while a flag file exists there.
`HMSPIPE_TEST_DISK=injected` forces the second way (to test it where the first works)."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHIM = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include <unistd.h>
#include <sys/types.h>
#include <sys/uio.h>

static int full_for(int fd) {
    const char *dir = getenv("HMSPIPE_FULL_DIR");
    char flag[4096], link[64], path[4096];
    if (!dir) return 0;
    snprintf(flag, sizeof flag, "%s/.full", dir);
    if (access(flag, F_OK) != 0) return 0;
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    ssize_t n = readlink(link, path, sizeof path - 1);
    if (n <= 0) return 0;
    path[n] = 0;
    return strncmp(path, dir, strlen(dir)) == 0 && strcmp(path, flag) != 0;
}

#define WRAP(name, ret, args, call) \
    ret name args { \
        static ret (*real) args; \
        if (!real) real = dlsym(RTLD_NEXT, #name); \
        if (full_for(fd)) { errno = ENOSPC; return -1; } \
        return real call; \
    }

WRAP(write, ssize_t, (int fd, const void *b, size_t c), (fd, b, c))
WRAP(pwrite, ssize_t, (int fd, const void *b, size_t c, off_t o), (fd, b, c, o))
WRAP(pwrite64, ssize_t, (int fd, const void *b, size_t c, off_t o), (fd, b, c, o))
WRAP(writev, ssize_t, (int fd, const struct iovec *v, int n), (fd, v, n))
WRAP(pwritev, ssize_t, (int fd, const struct iovec *v, int n, off_t o), (fd, v, n, o))
"""


class Disk:
    """A folder whose disk can be filled and freed again."""

    def __init__(self, folder: Path, mode: str, env: dict):
        self.folder, self.mode, self.env = folder, mode, env
        self._filler = folder / "filler"

    def fill(self) -> None:
        if self.mode == "injected":
            (self.folder / ".full").write_bytes(b"")
            return
        block = b"\0" * (1 << 16)
        with open(self._filler, "ab") as fh:
            try:
                while True:
                    fh.write(block)
                    fh.flush()
            except OSError as exc:
                if exc.errno != errno.ENOSPC:
                    raise
        with contextlib.suppress(OSError), open(self._filler, "ab") as fh:  # the last bytes
            for _ in range(1 << 12):
                fh.write(b"\0" * 256)
                fh.flush()

    def free(self) -> None:
        (self.folder / ".full").unlink(missing_ok=True)
        self._filler.unlink(missing_ok=True)


def _tmpfs(folder: Path, size: str) -> bool:
    if os.geteuid() != 0 or os.environ.get("HMSPIPE_TEST_DISK") == "injected":
        return False
    run = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                         capture_output=True)  # fmt: skip
    return run.returncode == 0


def _shim(work: Path) -> Path | None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    src, lib = work / "enospc.c", work / "libenospc.so"
    src.write_text(SHIM)
    run = subprocess.run([cc, "-shared", "-fPIC", "-O1", "-o", str(lib), str(src), "-ldl"],
                         capture_output=True)  # fmt: skip
    return lib if run.returncode == 0 else None


@contextlib.contextmanager
def small_disk(base: Path, size: str = "2m"):
    """A Disk in a new folder under base, or None where neither way is available."""
    folder = Path(tempfile.mkdtemp(prefix="disk-", dir=base)).resolve()
    mounted = _tmpfs(folder, size)
    try:
        if mounted:
            yield Disk(folder, "tmpfs", dict(os.environ))
            return
        lib = _shim(Path(tempfile.mkdtemp(prefix="shim-", dir=base)))
        if lib is None:
            yield None
            return
        env = dict(os.environ) | {"LD_PRELOAD": str(lib), "HMSPIPE_FULL_DIR": str(folder)}
        yield Disk(folder, "injected", env)
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)


class Scheduler:
    """A Dask scheduler and one worker as processes of their own on the loopback address,
    so that the scheduler can be killed under a running sweep."""

    def __init__(self, work: Path, workers: int = 1):
        self.file = Path(tempfile.mkdtemp(prefix="scheduler-", dir=work)) / "scheduler.json"
        py = [sys.executable, "-m"]
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.scheduler = subprocess.Popen(
            py + ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                  "--no-dashboard", "--scheduler-file", str(self.file)], **quiet)  # fmt: skip
        deadline = time.time() + 60
        while not self.file.exists() and time.time() < deadline:
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [
            subprocess.Popen(
                py
                + [
                    "distributed.cli.dask_worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--nworkers",
                    "1",
                ],
                **quiet,
            )
            for _ in range(workers)
        ]
        from distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)

    def kill_scheduler(self) -> None:
        self.scheduler.kill()
        self.scheduler.wait()

    def close(self) -> None:
        for p in [self.scheduler, *self.workers]:
            if p.poll() is None:
                p.kill()
            p.wait()
