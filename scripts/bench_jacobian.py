"""The price of the analytic Jacobian (issue 20, item 3): rhs.pipe_jacobian against one
evaluation of the right-hand side it differentiates, and against what a Jacobian by
differences costs (2N evaluations for central, N for forward ones on the second-order
structure), at the paper's N = 4 and on the Legendre basis up to N = 24, in one process.

    .venv/bin/python scripts/bench_jacobian.py [--repeat 7]

Target: the Jacobian at N = 16 in at most 3x the time of one right-hand side. Each time is
the minimum over --repeat blocks of calls (the machine may be shared), warm.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import cpu_model  # noqa: E402

from hmspipe.galerkin import PipeModel  # noqa: E402
from hmspipe.params import Field, Numerics, Pattern, Pipe  # noqa: E402
from hmspipe.rhs import pipe_jacobian, pipe_rhs  # noqa: E402

CASES = [(4, "cantilever"), (8, "legendre"), (12, "legendre"), (16, "legendre"),
         (24, "legendre")]  # fmt: skip


def best_time(fn, args, calls: int, repeat: int) -> float:
    fn(*args)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(calls):
            fn(*args)
        best = min(best, (time.perf_counter() - t) / calls)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    opts = ap.parse_args()
    print(f"CPU: {cpu_model()}")
    print(f"{'N':>3} {'basis':>10} {'Q':>4} {'rhs us':>8} {'jac us':>8} {'jac/rhs':>8} "
          f"{'central/jac':>12}")  # fmt: skip
    for modes, basis in CASES:
        m = PipeModel(Pipe(), Field(P=40.0), Pattern(None), Numerics(modes=modes, basis=basis))
        args = m.rhs_args(14.0)
        y = 0.3 * np.random.default_rng(modes).normal(size=2 * modes)
        dy, J = np.empty(2 * modes), np.empty((2 * modes, 2 * modes))
        calls = max(200, 40000 // modes**2)
        t_rhs = best_time(pipe_rhs, (0.0, y, args, dy), calls, opts.repeat)
        t_jac = best_time(pipe_jacobian, (0.0, y, args, dy, J), calls, opts.repeat)
        ratio = t_jac / t_rhs
        print(f"{modes:>3} {basis:>10} {m.grid.size:>4} {t_rhs * 1e6:>8.1f} {t_jac * 1e6:>8.1f} "
              f"{ratio:>8.2f} {2 * 2 * modes / ratio:>12.1f}")  # fmt: skip
        if modes == 16:
            verdict = "met" if ratio <= 3.0 else "NOT met"
            print(f"    target (N = 16, at most 3x one right-hand side): {ratio:.2f}x, {verdict}")


if __name__ == "__main__":
    main()
