"""Speed of the nonlinear core, side by side with a plain numpy/scipy version of the same model.

    python scripts/bench_dynamics.py [--repeat 5]

Measures, in one run, on one core (OMP/OpenBLAS threads pinned to 1):
  (a) the right-hand side at N = 4: inside numba (as the integrator calls it) and from Python;
  (b) one post-flutter steady state (beta 0.142, gamma 18.9, alpha 0.0018, U = 12, P = 0,
      N = 4, rtol 1e-8), after compilation, best and median of --repeat runs, with the default
      integrator (auto: DOP853 at this tolerance) and with DOPRI5 alone;
  (c) the same steady state by scripts/reference_numpy.py (numpy right-hand side,
      scipy.integrate.solve_ivp RK45, same tolerance, same settling rule), and the relative
      differences of the figures.
Targets (issue 3): (a) < 3 us a call, (b) < 2 s, (c) >= 50x faster, figures equal to 1e-4.
The speed-up compares best times (the least disturbed run of each on a shared machine).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from hmspipe import kernels  # noqa: E402
from hmspipe.galerkin import PipeModel  # noqa: E402
from hmspipe.params import Field, Numerics, Pattern, Pipe  # noqa: E402
from hmspipe.rhs import pipe_rhs  # noqa: E402
from hmspipe.steady import simulate  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from reference_numpy import reference_steady_state  # noqa: E402

KEYS = ("period", "theta_tip_max_deg", "theta_tip_min_deg", "eta_tip_max", "eta_tip_min",
        "zeta_tip_max", "zeta_tip_min", "sigma_max", "sigma_min")  # fmt: skip


@njit
def _loop(y, args, dy, count):
    acc = 0.0
    for _ in range(count):
        y[0] += 1e-12
        pipe_rhs(0.0, y, args, dy)
        acc += dy[-1]
    return acc


def bench_rhs(count: int = 200_000) -> tuple[float, float]:
    m = PipeModel(Pipe(), Field(), Pattern(), Numerics(modes=4))
    args = m.rhs_args(12.0)
    y = np.array([0.8, -0.2, 0.05, -0.01, 3.0, -1.0, 0.5, 0.1])
    dy = np.zeros(8)
    _loop(y, args, dy, 10)
    t = time.perf_counter()
    _loop(y, args, dy, count)
    inside = (time.perf_counter() - t) / count
    kernels.rhs_value(0.0, y, args)
    t = time.perf_counter()
    for _ in range(count // 10):
        kernels.rhs_value(0.0, y, args)
    outside = (time.perf_counter() - t) / (count // 10)
    return inside, outside


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    inside, outside = bench_rhs()
    pipe, field, pattern = Pipe(), Field(P=0.0), Pattern(None)
    num = Numerics(modes=4, rtol=1e-8, atol=1e-10)
    simulate(pipe, field, pattern, num, U=12.0)  # compile or load the cache
    simulate(pipe, field, pattern, num5 := replace(num, integrator="dopri5"), U=12.0)
    walls, walls5, res = [], [], None
    for _ in range(args.repeat):
        t = time.perf_counter()
        res = simulate(pipe, field, pattern, num, U=12.0)
        walls.append(time.perf_counter() - t)
        t = time.perf_counter()
        res5 = simulate(pipe, field, pattern, num5, U=12.0)
        walls5.append(time.perf_counter() - t)
    ours, ours_median, ours5 = min(walls), statistics.median(walls), min(walls5)
    refs = [
        reference_steady_state(pipe, field, pattern, 12.0, modes=4, rtol=1e-8, atol=1e-10)
        for _ in range(max(1, args.repeat // 2))
    ]
    ref = refs[0]
    ref_wall = min(r["wall_s"] for r in refs)
    # the reference takes the stress extrema on 2001 points along s
    ref = dict(ref, sigma_max=ref["sigma_max_fine"], sigma_min=ref["sigma_min_fine"])
    print("| measurement | value | target |")
    print("|---|---:|---:|")
    print(f"| right-hand side N = 4, inside numba | {inside * 1e6:.2f} us | < 3 us |")
    print(f"| right-hand side N = 4, called from Python | {outside * 1e6:.2f} us | |")
    print(f"| steady state U = 12 (hmspipe, best of {args.repeat}) | {ours:.4f} s | < 2 s |")
    print(f"| steady state U = 12 (hmspipe, median) | {ours_median:.4f} s | |")
    print(f"| steady state U = 12 (hmspipe, DOPRI5 alone, best) | {ours5:.4f} s | |")
    print(f"| steady state U = 12 (numpy + solve_ivp RK45, best of {len(refs)}) "
          f"| {ref_wall:.3f} s | |")  # fmt: skip
    print(f"| speed-up | {ref_wall / ours:.0f}x | >= 50x |")
    print(f"| speed-up, DOPRI5 alone | {ref_wall / ours5:.0f}x | |")
    print()
    print("| figure | hmspipe | numpy reference | rel. difference |")
    print("|---|---:|---:|---:|")
    worst = 0.0
    for k in KEYS:
        a, b = getattr(res, k), ref[k]
        d = abs(a - b) / abs(b)
        worst = max(worst, d)
        print(f"| {k} | {a:.10g} | {b:.10g} | {d:.1e} |")
    print(f"\nworst relative difference {worst:.1e} (target 1e-4); hmspipe status {res.status}, "
          f"{res.integrator}, {res.steps} steps, {res.evaluations} evaluations "
          f"(DOPRI5 alone: {res5.steps} steps, {res5.evaluations} evaluations); "
          f"reference {ref['nfev']} evaluations")  # fmt: skip


if __name__ == "__main__":
    main()
