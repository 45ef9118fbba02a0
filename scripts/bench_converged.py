"""The price of a converged answer against the paper's discretization (issue 20, targets), in
one process, warm, each pair measured side by side:

    .venv/bin/python scripts/bench_converged.py [--repeat 3] [--skip-continuation]

- steady state: the uniform pipe at P = 40, U = 14 converged (`target=1e-3`: Legendre,
  N chosen, on Radau IIA) against the same case at the paper's N = 4 (target: at most 8x);
- continuation: the uniform pipe at P = 40 continued over U 10 to 16 as `hmspipe continue`
  does by default (orbits.continue_converged at the target 1e-3: the whole run at the N
  the steady states and U_cr suggest, checked at N - 4 and N - 2 by orbits.checks, and
  again at N + 2 until the estimate meets the target; all on Legendre), and one run on
  Legendre N = 16, against one run at the paper's N = 4 (DOP853; target: at most 3x); and
  the paper preset's own price, N = 4 with its estimate from N = 6 and 8 (where its torus
  vanishes the checks make the whole runs at 6 and 8).

Prints the CPU model, each time (minimum of --repeat runs, the steady pair of at least 5
taken alternately, the N = 4 continuation --repeat times before the others and again after
them; the machine may be shared) and the ratios. The times are only read as
ratios: both sides of a pair run in this same process.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import cpu_model  # noqa: E402

from hmspipe import Field, Numerics, Pattern, Pipe, orbits, simulate  # noqa: E402
from hmspipe.kernels import warm_up  # noqa: E402


def best(fn, repeat: int) -> tuple[float, object]:
    out = fn()  # warm: compile or load the cache
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def best_pair(fa, fb, repeat: int) -> tuple[float, object, float, object]:
    """best() of two functions measured alternately, so that a drift of the machine's speed
    (a shared host) falls on both sides of the ratio alike."""
    oa, ob = fa(), fb()
    ta, tb = [], []
    for _ in range(repeat):
        for fn, times in ((fa, ta), (fb, tb)):
            t = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t)
            oa, ob = (out, ob) if fn is fa else (oa, out)
    return min(ta), oa, min(tb), ob


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-continuation", action="store_true")
    opts = ap.parse_args()
    warm_up()
    print(f"CPU: {cpu_model()}")
    field = Field(P=40.0)

    def paper():
        return simulate(Pipe(), field, Pattern(), Numerics(), U=14.0)

    def converged():
        return simulate(Pipe(), field, Pattern(), Numerics(), U=14.0, target=1e-3)

    t4, s4, tc, sc = best_pair(paper, converged, max(opts.repeat, 5))
    print(f"steady state, P = 40, U = 14: N = 4 {t4:.3f} s (theta max {s4.theta_tip_max_deg:.4f}"
          f" deg); converged {tc:.3f} s (N = {sc.modes_used}, {sc.basis_used}, theta max "
          f"{sc.theta_tip_max_deg:.4f} deg, estimate {sc.error_estimate:.1e})")  # fmt: skip
    ratio = tc / t4
    print(f"    converged / N = 4: {ratio:.1f}x (target at most 8x: "
          f"{'met' if ratio <= 8.0 else 'NOT met'})")  # fmt: skip
    if opts.skip_continuation:
        return
    rng = (10.0, 16.0)

    def cont(num):
        return lambda: orbits.continue_branch(Pipe(), field, Pattern(), num, rng)

    def ladder(**kw):
        return lambda: orbits.continue_converged(Pipe(), field, Pattern(), Numerics(), rng, **kw)

    repeat = max(1, opts.repeat - 2)
    b4 = best(cont(Numerics()), opts.repeat)[0]  # the baseline: cheap, taken before and after
    b16 = best(cont(Numerics(modes=16, basis="legendre")), repeat)[0]
    bc, brc = best(ladder(target=1e-3), 1)
    bp, brp = best(ladder(), 1)
    b4 = min(b4, best(cont(Numerics()), opts.repeat)[0])
    tr = brc.truncation
    print(f"continuation, P = 40, U 10 to 16: N = 4 {b4:.2f} s; Legendre N = 16 {b16:.2f} s; "
          f"the default (target 1e-3) {bc:.2f} s (runs at N = {tr['modes']}, estimate "
          f"{tr['estimate']:.1e}, {'met' if tr['met'] else 'NOT met'}); the paper preset with "
          f"its estimate (N = 4, 6, 8) {bp:.2f} s; the default's parts: whole runs and checks "
          f"{', '.join(f'{w:.1f}' for w in tr['wall_s'])} s")  # fmt: skip
    for name, t in (("Legendre N = 16", b16), ("the default", bc), ("the paper preset", bp)):
        ratio = t / b4
        print(f"    {name} / one run at N = 4: {ratio:.1f}x (target at most 3x: "
              f"{'met' if ratio <= 3.0 else 'NOT met'})")  # fmt: skip
    torus = [b for b in brp.bifurcations if b["kind"] == "torus"]
    print(f"    the paper preset's torus: {[(round(b['U'], 5), b['status']) for b in torus]}")


if __name__ == "__main__":
    main()
