"""The sweep runner: per-case overhead, parallel efficiency, memory of a large scene.

    python scripts/bench_sweep.py [--cases 10000]

(a) per-case overhead of the runner (scheduling, transfer, writing parts and the store):
    a scene of cases that stop at once (t_max tiny), total wall time less the cases' own;
(b) parallel efficiency on 2 cores, T(1 worker) / (2 T(2 workers)), on configs/demo.yaml and
    on a scene of 520 cases of about 25 ms each (N = 5, rtol 1e-10);
(c) the pool's fixed costs: a one-case scene on 2 workers, its wall time less the case's;
(d) peak memory of the parent on a scene of --cases cases without traces.
Targets: (a) < 50 ms, (b) >= 90 % for the 520-case scene, (d) < 1 GiB.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hmspipe.config import load_scene, parse_scene
from hmspipe.runner import run_sweep
from hmspipe.store import open_store

ROOT = Path(__file__).resolve().parents[1]


def quick_scene(n_cases: int, outputs: str = "[]"):
    side = int(np.ceil(np.sqrt(n_cases)))
    return parse_scene(
        f"numerics: {{modes: 2, t_max: 1.0e-3}}\n"
        f"sweep: {{U: '1:10:{side}', beta: '0.05:0.3:{side}'}}\noutputs: {outputs}\n",
        "quick.yaml",
    )


def overhead(tmp: Path, workers: int, n: int = 400) -> float:
    scene = quick_scene(n)
    t = time.perf_counter()
    s = run_sweep(scene, tmp / f"quick{workers}.h5", workers=workers, force=True, quiet=True)
    total = time.perf_counter() - t
    ds = open_store(tmp / f"quick{workers}.h5")
    own = float(np.nansum(ds.wall_s.values))
    return (total * workers - own) / s["cases"] if workers > 1 else (total - own) / s["cases"]


EFFICIENCY = """\
name: efficiency
numerics: {modes: 5, rtol: 1.0e-10, truncation: false}
sweep: {U: 6:14:130, P: [0, 40], n: [uniform, 5]}
"""


def timed(scene, out, workers):
    t = time.perf_counter()
    run_sweep(scene, out, workers=workers, force=True, quiet=True)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="hmspipe-bench-"))
    demo = load_scene(ROOT / "configs" / "demo.yaml")
    run_sweep(demo, tmp / "warm.h5", workers=1, force=True, quiet=True)  # load caches
    o1, o2 = overhead(tmp, 1), overhead(tmp, 2)
    t1 = t2 = np.inf
    for _ in range(args.repeat):
        t = time.perf_counter()
        run_sweep(demo, tmp / "d1.h5", workers=1, force=True, quiet=True)
        t1 = min(t1, time.perf_counter() - t)
        t = time.perf_counter()
        run_sweep(demo, tmp / "d2.h5", workers=2, force=True, quiet=True)
        t2 = min(t2, time.perf_counter() - t)
    eff = parse_scene(EFFICIENCY, "efficiency.yaml")
    e1 = min(timed(eff, tmp / "e1.h5", 1) for _ in range(args.repeat))
    e2 = min(timed(eff, tmp / "e2.h5", 2) for _ in range(args.repeat))
    per_case = float(np.nanmedian(open_store(tmp / "e1.h5").wall_s.values))
    one = parse_scene("numerics: {modes: 4, truncation: false}\nsweep: {U: [12]}\n", "one.yaml")
    fixed = min(timed(one, tmp / "one.h5", 2) for _ in range(3))
    fixed -= float(open_store(tmp / "one.h5").wall_s.values.item())
    big = quick_scene(args.cases)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t = time.perf_counter()
    s = run_sweep(big, tmp / "big.h5", workers=2, force=True, quiet=True)
    big_wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("| measurement | value | target |")
    print("|---|---:|---:|")
    print(f"| per-case overhead, 1 worker (in process) | {o1 * 1e3:.1f} ms | < 50 ms |")
    print(f"| per-case overhead, 2 workers (process pool) | {o2 * 1e3:.1f} ms | < 50 ms |")
    print(f"| demo scene ({demo.n_cases} cases), 1 worker | {t1:.2f} s | |")
    print(f"| demo scene, 2 workers | {t2:.2f} s | |")
    print(f"| parallel efficiency on 2 cores, demo | {100 * t1 / (2 * t2):.0f} % | |")
    print(f"| {eff.n_cases}-case scene (median case {per_case * 1e3:.0f} ms): 1 / 2 workers | "
          f"{e1:.2f} s / {e2:.2f} s | |")  # fmt: skip
    print(f"| parallel efficiency on 2 cores, {eff.n_cases} cases | {100 * e1 / (2 * e2):.0f} % "
          "| >= 90 % |")  # fmt: skip
    print(f"| pool fixed costs (start, warm-up, final write; one case on 2 workers) | "
          f"{fixed:.2f} s | |")  # fmt: skip
    print(f"| {s['cases']}-case scene, parent peak RSS | {peak:.0f} MiB "
          f"(before {before:.0f} MiB; {big_wall:.0f} s) | < 1024 MiB |")  # fmt: skip
    sys.stdout.flush()


if __name__ == "__main__":
    main()
