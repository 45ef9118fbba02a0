"""Progress of a run on stderr: a bar with rate and ETA on a terminal, plain lines otherwise."""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """A bar with rate and ETA on a terminal, plain lines otherwise; a line per failure."""

    def __init__(self, total: int, done: int, stream=None, quiet: bool = False):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.printed = -1  # the count of the last line printed (off a terminal)

    def case(self, label: str, summary: dict) -> None:
        self.done += 1
        if summary.get("status") == "failed" and not self.quiet:
            self._clear()
            print(f"failed: {label}: {summary.get('reason', '')}", file=self.stream)
        self.show()

    def _clear(self):
        if self.tty:
            print("\r\033[K", end="", file=self.stream)

    def show(self, final: bool = False) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        el = now - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 else 0.0
        left = self.total - self.done
        eta = left / rate if rate > 0 else math.inf
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        if self.tty:
            width = 30
            fill = int(width * self.done / max(self.total, 1))
            bar = "#" * fill + "." * (width - fill)
            print(f"\r[{bar}] {self.done}/{self.total}  {rate:.2f} cases/s  ETA {eta_s}",
                  end="\n" if final else "", file=self.stream, flush=True)  # fmt: skip
        elif (final or now - self.last > 10.0 or self.done == self.total) \
                and self.printed != self.done:  # fmt: skip
            print(f"{self.done}/{self.total} cases, {rate:.2f} cases/s, ETA {eta_s}",
                  file=self.stream, flush=True)  # fmt: skip
            self.last, self.printed = now, self.done
