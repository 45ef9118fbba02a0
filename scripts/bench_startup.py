"""Whole-process start-up of the two everyday commands (issue: <= 0.4 s and <= 0.6 s).

    python scripts/bench_startup.py [--repeat 5]

Each command runs once to warm numba's cache and the file system, then `--repeat` times; the
median wall time of the whole process is printed with the minimum and maximum, and the
commands' output is checked to be the same in every run.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "hmspipe stability --beta 0.142": (["stability", "--beta", "0.142"], 0.4),
    "hmspipe simulate --U 12": (["simulate", "--U", "12"], 0.6),
}


def timed(args: list[str]) -> tuple[float, str]:
    exe = shutil.which("hmspipe")
    cmd = [exe, *args] if exe else [sys.executable, "-m", "hmspipe.cli", *args]
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return time.perf_counter() - t, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    n = ap.parse_args().repeat
    worst = 0
    for label, (args, target) in COMMANDS.items():
        _, ref = timed(args)
        times = []
        for _ in range(n):
            dt, out = timed(args)
            times.append(dt)
            # the wall time of the case is printed by simulate: compare the figures only
            if [ln for ln in out.splitlines() if " s" not in ln[-8:]] != [
                ln for ln in ref.splitlines() if " s" not in ln[-8:]
            ]:
                print(f"{label}: output changed between runs")
                worst = 1
        med = statistics.median(times)
        ok = "ok" if med <= target else "OVER"
        print(f"{label:34s} median {med:.3f} s  (min {min(times):.3f}, max {max(times):.3f};"
              f" target {target} s: {ok})")  # fmt: skip
    return worst


if __name__ == "__main__":
    sys.exit(main())
