"""A converged flutter boundary by continuation against the grid search (issue 21's speed
check), measured side by side in one process, in interleaved repeats:

    .venv/bin/python scripts/bench_boundary.py [--repeat 5]

- boundary: boundary.converged_boundaries over beta in [0.01, 0.9] at the default target
  1e-3 (its N chosen by the U_cr ladder at the five seeds, each crossing re-solved at
  N + 2), with every crossing at 35 values of beta from 0.01 to 0.9 (P = 0, the paper's
  pipe otherwise; Newton's tolerance 1e-11 on the extended system);
- grid, the baseline the target names: U_cr alone at the same 35 beta values to the same
  accuracy, each by hmspipe's converged U_cr search (stability.LinearStability.converged
  with its ladder N = 4, 6, ... until the target 1e-3 is met, crossings=False);
- for reference: the same with every crossing at each beta (what `hmspipe stability
  --beta 0.01:0.9:35` computes), and U_cr with every crossing at the boundary's own N
  given for free (no ladder).

Prints the CPU model, the times (minimum over --repeat), the ratios (target: boundary at
most 1/5 of the grid), and the largest difference between the grid's U_cr and the curve's
first crossing at each beta.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import cpu_model  # noqa: E402

from hmspipe import Field, Numerics, Pattern, Pipe  # noqa: E402
from hmspipe.boundary import HOPF_CURVE, converged_boundaries  # noqa: E402
from hmspipe.stability import LinearStability  # noqa: E402

BETAS = np.linspace(0.01, 0.9, 35)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    opts = ap.parse_args()
    print(f"CPU: {cpu_model()}")

    def curve():
        return converged_boundaries(Pipe(), Field(), Pattern(), Numerics(), "beta",
                                    (0.01, 0.9), target=1e-3, q_at=tuple(BETAS),
                                    lyapunov=False)  # fmt: skip

    b = curve()
    num = replace(Numerics(), modes=b.inputs["modes"], basis=b.inputs["basis"])

    def grid(crossings=False):
        return [LinearStability(Pipe(beta=float(x)), Field(), Pattern(), Numerics())
                .converged(1e-3, crossings=crossings) for x in BETAS]  # fmt: skip

    def grid_every():
        return grid(crossings=True)

    def grid_at_n():
        return [LinearStability(Pipe(beta=float(x)), Field(), Pattern(), num)
                .critical_flow_velocity() for x in BETAS]  # fmt: skip

    runs = {"boundary": curve, "grid": grid, "grid_every": grid_every, "grid_at_n": grid_at_n}
    times: dict = {k: [] for k in runs}
    out: dict = {}
    for _ in range(opts.repeat):
        for name, fn in runs.items():
            t = time.perf_counter()
            out[name] = fn()
            times[name].append(time.perf_counter() - t)
    best = {k: min(v) for k, v in times.items()}
    b, g = out["boundary"], out["grid"]
    worst = 0.0
    for x, r in zip(BETAS, g, strict=True):
        first = min((u for u, kind, _ in b.crossings_at(float(x)) if kind == HOPF_CURVE),
                    default=np.nan)  # fmt: skip
        worst = max(worst, abs(first - r.U_cr))
    n_cross = sum(len(b.crossings_at(float(x))) for x in BETAS)
    modes = sorted({r.truncation_modes for r in g})
    print(f"boundary (N = {num.modes}, {num.basis}): {best['boundary']:.3f} s, {len(b.curves)} "
          f"curves, {n_cross} crossings at the 35 beta values")  # fmt: skip
    print(f"grid, U_cr alone to the target (its N {modes}): {best['grid']:.3f} s")
    ratio = best["boundary"] / best["grid"]
    print(
        f"boundary / grid: {ratio:.3f} (target at most 0.2: {'met' if ratio <= 0.2 else 'NOT met'})"
    )
    print(
        f"  for reference: / grid with every crossing {best['boundary'] / best['grid_every']:.3f}"
        f", / grid at the boundary's N given {best['boundary'] / best['grid_at_n']:.3f}"
    )
    print(
        f"largest |first crossing - grid U_cr|: {worst:.1e} (the grid's estimate: "
        f"{max(r.truncation for r in g):.1e})"
    )


if __name__ == "__main__":
    main()
