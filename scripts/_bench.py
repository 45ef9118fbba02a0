"""What every benchmark prints beside its figures: the machine's CPU model and a baseline
measured in the same run (one steady state of the paper's case, U = 12, N = 4), so that a
figure is read as a ratio, not as seconds that hold on one machine only."""

from __future__ import annotations

import platform
import statistics
import time
from pathlib import Path


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def baseline(repeat: int = 5) -> float:
    """Median wall time of one steady state of the paper's case (uniform, P = 0, U = 12,
    N = 4, the figures' truncation estimate off), warm."""
    from hmspipe import Field, Numerics, Pattern, Pipe, simulate

    simulate(Pipe(), Field(), Pattern(), Numerics(), U=12.0)  # compile or load the cache
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        simulate(Pipe(), Field(), Pattern(), Numerics(), U=12.0)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def header() -> tuple[str, float]:
    """The line to print first, and the baseline in seconds."""
    b = baseline()
    return f"CPU: {cpu_model()}; baseline (one paper case, U = 12, N = 4): {b * 1e3:.1f} ms", b
