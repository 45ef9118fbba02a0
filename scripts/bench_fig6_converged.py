"""configs/fig6.yaml converged against the same scene at the paper preset (issue 20, the
sweep target: at most 5x), as whole `hmspipe sweep` processes side by side in one run:

    .venv/bin/python scripts/bench_fig6_converged.py [--workers 2] [--out DIR]

- paper: `hmspipe sweep configs/fig6.yaml` (numerics: paper: N = 4 on Eq. 19, each case
  with its truncation estimate from N = 6 and 8);
- converged: `hmspipe sweep configs/fig6_converged.yaml` (the default target 1e-3, lines
  along U swept upward, every case's ladder started from its neighbour's N and cycle).

Prints the CPU model, both wall times and their ratio, and what each found (the converged
sweep's largest estimate, the paper's).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import cpu_model  # noqa: E402

TOP = Path(__file__).resolve().parents[1]


def sweep(scene: str, out: Path, workers: int) -> tuple[float, str]:
    exe = Path(sys.executable).with_name("hmspipe")
    t = time.perf_counter()
    proc = subprocess.run([str(exe), "sweep", str(TOP / "configs" / scene), "-o", str(out),
                           "--workers", str(workers), "--quiet", "--force"],
                          capture_output=True, text=True, check=False)  # fmt: skip
    if proc.returncode not in (0, 3):
        raise SystemExit(f"{scene}: exit {proc.returncode}: {proc.stderr.strip()}")
    return time.perf_counter() - t, proc.stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="keep the stores in this folder")
    opts = ap.parse_args()
    out = Path(opts.out or tempfile.mkdtemp(prefix="hmspipe-fig6-"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"CPU: {cpu_model()}; {opts.workers} workers")
    sweep("demo.yaml", out / "warm.h5", opts.workers)  # the numba cache, loaded once
    tp, sp = sweep("fig6.yaml", out / "fig6.h5", opts.workers)
    tc, sc = sweep("fig6_converged.yaml", out / "fig6_converged.h5", opts.workers)
    print(f"paper preset  {tp:7.1f} s\n  {sp}".replace("\n", "\n  "))
    print(f"converged     {tc:7.1f} s\n  {sc}".replace("\n", "\n  "))
    ratio = tc / tp
    print(f"converged / paper preset: {ratio:.2f}x (target at most 5x: "
          f"{'met' if ratio <= 5.0 else 'NOT met'})")  # fmt: skip


if __name__ == "__main__":
    main()
