"""The store at scale: a 100,000-case scene with `outputs: [envelope]` (issue: parent memory
<= 500 MiB, store writes < 10 % of the wall time, per-case write cost flat).

    python scripts/bench_store.py [--cases 100000] [--workers 2]

The scene is cheap on purpose (below flutter, a start so small that the motion counts as
decayed within a few cycles, N = 2): it measures the sweep machinery, not the physics. The
parent's peak resident memory, the time spent appending to the journal and writing the
store file, and the write cost per case over the run (first and last tenth of the cases,
from the sink's log of writes; the final, partial flush left out) are printed.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100_000)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    from hmspipe import runner
    from hmspipe.config import parse_scene
    from hmspipe.store import Layout, SweepSink, check_size

    nu = 1000
    npv = max(1, math.ceil(a.cases / nu))
    text = f"""\
name: store-bench
numerics: {{modes: 2, truncation: false, t_max: 40.0}}
settle: {{perturbation_deg: 0.001}}
sweep: {{U: 0:4:{nu}, P: 0:20:{npv}}}
outputs: [envelope]
"""
    scene = parse_scene(text, "store-bench.yaml")
    check_size(Layout(scene), "store-bench.yaml")
    with tempfile.TemporaryDirectory() as d:
        store = Path(d) / "bench.h5"
        t0 = time.perf_counter()
        sink = SweepSink(scene, store)
        try:
            summary = runner.run(scene, sink, pool=runner.Pool(a.workers), quiet=True)
        finally:
            sink.close()
        wall = time.perf_counter() - t0
        import h5py

        with h5py.File(store, "r") as f:  # not the whole store into this process's memory
            done = int((f["status"][...] != b"").sum())
        size = store.stat().st_size
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    writes = sum(s for _, s in sink.write_log)
    log = sink.write_log
    cum, first, last = 0, [], []
    total = sum(n for n, _ in log)
    window = max(1000, total // 10)  # the first and the last tenth of the cases
    for n, sec in log[:-1]:  # the final flush holds what is left: a partial batch
        if cum < window:
            first.append((n, sec))
        if cum >= total - window - log[-1][0]:
            last.append((n, sec))
        cum += n

    def per_case(rows):
        n = sum(r[0] for r in rows)
        return sum(r[1] for r in rows) / max(n, 1) * 1e6

    print(f"cases {scene.n_cases}, finished {done}, counts {summary['counts']}")
    print(f"wall {wall:.1f} s on {a.workers} workers; store file {size / 2**20:.1f} MiB")
    print(f"parent peak memory {rss:.0f} MiB (limit 500)")
    print(
        f"journal appends {sink.journal_seconds:.2f} s, store writes {writes:.2f} s in "
        f"{len(log)} flushes: {100 * (writes + sink.journal_seconds) / wall:.2f} % of the wall "
        "time (limit 10 %)"
    )
    print(
        f"write cost per case: first {window} cases {per_case(first):.1f} us, last {window} "
        f"{per_case(last):.1f} us"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
