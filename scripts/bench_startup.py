"""Whole-process time of the everyday commands against numba's own start-up floor, measured
side by side in one run (issue 20: `hmspipe simulate --U 14 --P 40`, converged by default,
in at most 2x the floor):

    python scripts/bench_startup.py [--repeat 5]

The floor is a process that imports numpy and numba and calls one trivial function compiled
with cache=True (loaded from numba's cache after the first run): what any numba program pays
before it computes anything. Each command runs once to warm numba's cache and the file
system, then --repeat times, alternating with the floor; the medians and their ratio to the
floor's median are printed with the CPU model, and each command's figures are checked to be
the same in every run.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import cpu_model  # noqa: E402

COMMANDS = {
    "hmspipe stability --beta 0.142": (["stability", "--beta", "0.142"], None),
    "hmspipe simulate --U 12 --paper": (["simulate", "--U", "12", "--paper"], None),
    "hmspipe simulate --U 14 --P 40": (["simulate", "--U", "14", "--P", "40", "--quiet"], 2.0),
}
FLOOR = """
import numpy, numba
@numba.njit(cache=True)
def one(x):
    return x + 1.0
one(1.0)
"""


def timed(cmd: list[str]) -> tuple[float, str]:
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return time.perf_counter() - t, out


def figures(text: str) -> list[str]:
    """The output without the lines that carry a wall time."""
    return [ln for ln in text.splitlines() if " s" not in ln[-8:]]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    n = ap.parse_args().repeat
    exe = shutil.which("hmspipe") or str(Path(sys.executable).with_name("hmspipe"))
    floor_file = Path(tempfile.mkdtemp(prefix="hmspipe-floor-")) / "floor.py"
    floor_file.write_text(FLOOR)
    floor = [sys.executable, str(floor_file)]
    timed(floor)
    print(f"CPU: {cpu_model()}")
    worst = 0
    base = []
    for label, (args, target) in COMMANDS.items():
        _, ref = timed([exe, *args])
        times = []
        for _ in range(n):
            base.append(timed(floor)[0])
            dt, out = timed([exe, *args])
            times.append(dt)
            if figures(out) != figures(ref):
                print(f"{label}: output changed between runs")
                worst = 1
        ratio = statistics.median(times) / statistics.median(base)
        verdict = ""
        if target is not None:
            verdict = f"; target at most {target:g}x: {'met' if ratio <= target else 'NOT met'}"
        print(f"{label:34s} {ratio:5.2f}x the numba floor (median of {n}){verdict}")
    print(f"the floor: median {statistics.median(base):.3f} s on this machine")
    return worst


if __name__ == "__main__":
    sys.exit(main())
