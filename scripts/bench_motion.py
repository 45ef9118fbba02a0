"""The sweep past the paper where motion stops settling (issue: every case periodic, static
or classified; <= 40 s on 2 cores; periodic figures unchanged by the classification).

    python scripts/bench_motion.py [--workers 2] [--compare]

Runs configs/motion.yaml (uniform, P = 40, N = 4, U = 12 to 16 in 33 steps, up and down with
warm starts) and prints the wall time, as a multiple of the baseline case measured in the
same run (scripts/_bench.py, with the CPU model), and the statuses. With --compare it runs the scene
without warm starts (each case from the same start) with and without the classification
(settle.classify_after beyond t_max) and checks that every case periodic in both has the
same figures to the last digit. (With warm starts a case after one that was stopped early
starts from another state, so its cycle may be resolved from another section point.)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("period", "theta_tip_max_deg", "theta_tip_min_deg", "eta_tip_max", "eta_tip_min",
           "zeta_tip_max", "zeta_tip_min", "sigma_max", "sigma_min")  # fmt: skip


def run(overrides, workers, out):
    from hmspipe.config import load_scene
    from hmspipe.runner import run_sweep
    from hmspipe.store import open_store

    scene = load_scene(ROOT / "configs" / "motion.yaml", overrides)
    t = time.perf_counter()
    summary = run_sweep(scene, out, workers=workers, quiet=True, force=True)
    return time.perf_counter() - t, summary, open_store(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compare", action="store_true")
    a = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _bench import header

    line, base = header()
    print(line)
    with tempfile.TemporaryDirectory() as d:
        wall, summary, ds = run([], a.workers, Path(d) / "motion.h5")
        print(f"classified: {wall:.1f} s on {a.workers} workers = {wall / base:.0f} baseline "
              f"cases; {summary['counts']}")  # fmt: skip
        for i, U in enumerate(ds.U.values):
            for j, direction in enumerate(ds.direction.values):
                st = str(ds.status.values[i, j])
                if st != "periodic":
                    print(f"  U {U:6.3f} {direction:4s} {st:15s} tau {ds.t_end.values[i, j]:7.1f}"
                          f"  {str(ds.reason.values[i, j])[:90]}")  # fmt: skip
        bare = int((ds.status.values == "not_settled").sum())
        print(f"bare not_settled: {bare}")
        if not a.compare:
            return 0
        cold = ["continuation.direction=none"]
        _, summary1, ds = run(cold, a.workers, Path(d) / "cold.h5")
        wall2, summary2, ref = run([*cold, "settle.classify_after=1.0e+9"], a.workers,
                                   Path(d) / "plain.h5")  # fmt: skip
        print(
            f"without warm starts: classified {summary1['counts']}; unclassified "
            f"{summary2['counts']} ({wall2:.1f} s)"
        )
        both = (ds.status.values == "periodic") & (ref.status.values == "periodic")
        diff = [k for k in FIGURES if not np.array_equal(ds[k].values[both], ref[k].values[both])]
        print(f"{int(both.sum())} cases periodic in both; figures that differ: {diff or 'none'}")
        return 1 if diff or bare else 0


if __name__ == "__main__":
    sys.exit(main())
