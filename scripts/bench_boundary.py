"""A converged flutter boundary by continuation against the grid search (issue 21's speed
check), measured side by side in one process:

    .venv/bin/python scripts/bench_boundary.py [--repeat 3]

- grid: hmspipe's U_cr search (stability.LinearStability, refined to 1e-9) at 35 values of
  beta from 0.01 to 0.9 (P = 0, the paper's pipe otherwise), at the N the boundary chose;
- boundary: boundary.converged_boundaries over beta in [0.01, 0.9] at the default target
  1e-3 (its N chosen by the U_cr ladder at three seeds, each crossing re-solved at N + 2),
  with every crossing at the same 35 beta values (Newton's tolerance 1e-11 on the
  extended system: at least the grid's accuracy at equal N).

Prints the CPU model, both times (minimum of --repeat), the ratio (target: at most 1/5), and
the largest difference between the grid's U_cr and the curve's first crossing at each beta.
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
    ap.add_argument("--repeat", type=int, default=3)
    opts = ap.parse_args()
    print(f"CPU: {cpu_model()}")

    def curve():
        return converged_boundaries(Pipe(), Field(), Pattern(), Numerics(), "beta",
                                    (0.01, 0.9), target=1e-3, q_at=tuple(BETAS),
                                    lyapunov=False)  # fmt: skip

    b = curve()
    num = replace(Numerics(), modes=b.inputs["modes"], basis=b.inputs["basis"])

    def grid():
        return [LinearStability(Pipe(beta=float(x)), Field(), Pattern(), num)
                .critical_flow_velocity() for x in BETAS]  # fmt: skip

    g = grid()
    tb, tg = [], []
    for _ in range(opts.repeat):
        t = time.perf_counter()
        b = curve()
        tb.append(time.perf_counter() - t)
        t = time.perf_counter()
        g = grid()
        tg.append(time.perf_counter() - t)
    worst = 0.0
    for x, r in zip(BETAS, g, strict=True):
        first = min((u for u, kind, _ in b.crossings_at(float(x)) if kind == HOPF_CURVE),
                    default=np.nan)  # fmt: skip
        worst = max(worst, abs(first - r.U_cr))
    ratio = min(tb) / min(tg)
    n_cross = sum(len(b.crossings_at(float(x))) for x in BETAS)
    print(f"boundary (N = {num.modes}, {num.basis}): {min(tb):.3f} s, {len(b.curves)} curves, "
          f"{n_cross} crossings at the 35 beta values")  # fmt: skip
    print(f"grid U_cr at 35 beta values, same N: {min(tg):.3f} s")
    print(
        f"boundary / grid: {ratio:.3f} (target at most 0.2: {'met' if ratio <= 0.2 else 'NOT met'})"
    )
    print(f"largest |first crossing - grid U_cr|: {worst:.1e}")


if __name__ == "__main__":
    main()
