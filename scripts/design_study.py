"""What issue 22 asks the design to show, computed and checked in one run:

    .venv/bin/python scripts/design_study.py [--quick] [--out docs/design_study.md]

1. P = 40 (beta 0.142, gamma 18.9, alpha 0.0018, phi0 0.2): the best 1 - s^n (n scanned on a
   fine grid, then refined by Brent's method on dU_cr/dn), the U_cr design at 8, 12 and 16
   Bernstein coefficients (default target 1e-3), each optimum's U_cr re-checked by the
   independent w-form (tests/wform_reference.py, the same polynomial lam), its certificate
   and active bounds; and the limit the growing families approach: lam = 1 on [0, s0] and 0
   beyond (a table with a ramp of width 2e-3) at N = 20 and 28 over s0.
2. The stress-constrained design at U = 14: the least stress maximum of the cycle at a U_cr
   of at least the uniform pipe's, 6 and 8 coefficients, with the converged steady state
   (hmspipe.steady) of the optimum and of uniform.
3. Over P: the 12-coefficient U_cr design against uniform at each P of a scan, and where
   grading of any shape in the family stops helping.
4. Run time: the 12-coefficient converged U_cr design (the issue's 5-minute budget), against
   one converged U_cr evaluation measured in the same run, with the CPU model.

Writes a Markdown report (default docs/design_study.md) and prints it.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from _bench import cpu_model  # noqa: E402
from wform_reference import critical_flow_velocity as wform_ucr  # noqa: E402

from hmspipe import Field, Numerics, Pattern, Pipe  # noqa: E402
from hmspipe.design import Bernstein, Bound, checked, converged  # noqa: E402
from hmspipe.errors import HmspipeError  # noqa: E402
from hmspipe.runner.design import start_numerics as runner_start  # noqa: E402
from hmspipe.stability import LinearStability  # noqa: E402

TARGET = 1e-3


def bernstein_polynomial(c) -> np.polynomial.Polynomial:
    s, one = np.polynomial.Polynomial([0.0, 1.0]), np.polynomial.Polynomial([1.0])
    m = len(c) - 1
    return sum((ck * math.comb(m, k) * s**k * (one - s) ** (m - k) for k, ck in enumerate(c)),
               np.polynomial.Polynomial([0.0]))  # fmt: skip


def start_numerics(field) -> Numerics:
    return runner_start(Pipe(), field, Pattern(), Numerics(), TARGET)


def ucr(field, pattern, num) -> float:
    return LinearStability(Pipe(), field, pattern, num).critical_flow_velocity().U_cr


def best_power(field, num) -> tuple[float, float]:
    """The best n of 1 - s^n: a grid over n, then golden-section refinement to 1e-6 in n."""
    grid = np.concatenate([np.arange(1.0, 30.01, 0.5)])
    vals = [ucr(field, Pattern(float(n)), num) for n in grid]
    k = int(np.nanargmax(vals))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    while b - a > 1e-6:
        x1, x2 = b - g * (b - a), a + g * (b - a)
        if ucr(field, Pattern(x1), num) >= ucr(field, Pattern(x2), num):
            b = x2
        else:
            a = x1
    n = 0.5 * (a + b)
    return n, ucr(field, Pattern(n), num)


def section_power_and_designs(lines, quick):
    field = Field(P=40.0)
    num = start_numerics(field)
    n_best, u_best = best_power(field, num)
    u0 = ucr(field, Pattern(), num)
    lines += ["## 1. The largest U_cr at P = 40", "",
              f"Uniform U_cr = {u0:.7f}; the best 1 - s^n is n = {n_best:.4f} with U_cr = "
              f"{u_best:.7f} ({100 * (u_best / u0 - 1):+.3f} %), at N = {num.modes} "
              f"(Legendre, the default target's N).", "",
              "| coefficients | N | U_cr | estimate | w-form U_cr | over uniform | over best "
              "1 - s^n | KKT residual | active constraints | lam |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---|---|"]  # fmt: skip
    for k in (8, 12) if quick else (8, 12, 16):
        d, stages = converged(Pipe(), field, num, k, TARGET, starts=3)
        doc = checked(d, Pipe(), field, replace(num, modes=stages[-1][0]), 40.0)
        ref, _ = wform_ucr(0.142, P=40.0, n=bernstein_polynomial(d.c), n_cheb=64)
        fam = Bernstein(k - 1)
        s = np.linspace(0, 1, 401)
        lam = d.c @ fam.basis(s)
        full = s[lam >= 0.5]
        shape = f"lam >= 1/2 on [{full.min():.2f}, {full.max():.2f}]" if full.size else "-"
        lines.append(f"| {k} | {doc['modes']} | {doc['U_cr']:.7f} | {doc['U_cr_error']:.1e} | "
                     f"{ref:.7f} | {100 * (doc['U_cr'] / u0 - 1):+.3f} % | "
                     f"{100 * (doc['U_cr'] / u_best - 1):+.3f} % | {doc['certificate']:.1e} | "
                     f"{len(doc['active'])} | {shape} |")  # fmt: skip
        print(lines[-1], flush=True)
    lines += ["", "The limit of ever more coefficients: lam = 1 on [0, s0], 0 beyond (a table "
              "with a ramp of width 2e-3; a discontinuous lam converges only algebraically in "
              "N, so both N are shown):", "", "| s0 | U_cr, N = 20 | U_cr, N = 28 |",
              "|---:|---:|---:|"]  # fmt: skip
    for s0 in (0.76, 0.78, 0.8, 0.82, 0.84) if not quick else (0.8,):
        pat = Pattern(lam=f"table:0,1;{s0},1;{s0 + 0.002},0;1,0")
        row = [ucr(field, pat, Numerics(modes=n, basis="legendre")) for n in (20, 28)]
        lines.append(f"| {s0:.2f} | {row[0]:.5f} | {row[1]:.5f} |")
        print(lines[-1], flush=True)
    lines.append("")


def section_stress(lines, quick):
    field = Field(P=40.0)
    num = start_numerics(field)
    u0 = ucr(field, Pattern(), num)
    lines += ["## 2. The least stress of the cycle at U = 14 with U_cr >= uniform's", "",
              f"P = 40; the bound U_cr >= {u0:.7f} (uniform at N = {num.modes}).", "",
              "| coefficients | N | sigma_max (design) | estimate | steady optimum | steady "
              "uniform | U_cr | KKT residual | coefficients | time |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]  # fmt: skip
    for k in (6,) if quick else (6, 8):
        t0 = time.perf_counter()
        d, stages = converged(Pipe(), field, num, k, TARGET, objective="sigma_max", U=14.0,
                              bounds=[Bound("U_cr", u0, upper=False)], starts=3)  # fmt: skip
        wall = time.perf_counter() - t0
        doc = checked(d, Pipe(), field, replace(num, modes=stages[-1][0]), 40.0, target=TARGET)
        st = doc["steady"]
        lines.append(f"| {k} | {stages[-1][0]} | {d.value:.5f} | {stages[-1][2]:.1e} | "
                     f"{st['optimum']['sigma_max']:.5f} (N = {st['optimum']['modes']}) | "
                     f"{st['uniform']['sigma_max']:.5f} (N = {st['uniform']['modes']}) | "
                     f"{doc['U_cr']:.6f} | {doc['certificate']:.1e} | "
                     + ", ".join(f"{c:.3f}" for c in d.c) + f" | {wall:.0f} s |")  # fmt: skip
        print(lines[-1], flush=True)
    lines.append("")


def section_over_P(lines, quick):
    lines += ["## 3. Over P: where grading helps (12 coefficients)", "",
              "| P | N | uniform U_cr | best design U_cr | gain | best 1 - s^n (n) | KKT residual "
              "| active |", "|---:|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    Ps = (0.0, 40.0, 100.0) if quick else (0.0, 10.0, 20.0, 40.0, 60.0, 80.0, 100.0, 150.0)
    for P in Ps:
        field = Field(P=P)
        try:
            num = start_numerics(field)
            d, stages = converged(Pipe(), field, num, 12, TARGET, starts=3)
        except HmspipeError as exc:
            lines.append(f"| {P:g} | | | no design: {exc} | | | | |")
            continue
        u0 = d.baselines["uniform"]["value"]
        bp = d.baselines["best_power"]
        lines.append(f"| {P:g} | {stages[-1][0]} | {u0:.6f} | {d.value:.6f} | "
                     f"{100 * (d.value / u0 - 1):+.3f} % | {bp['U_cr']:.6f} ({bp['n']:g}) | "
                     f"{d.certificate:.1e} | {len(d.active)} |")  # fmt: skip
        print(lines[-1], flush=True)
    lines.append("")


def section_time(lines):
    """Whole processes, as a user runs them: the design against one converged U_cr."""
    import subprocess

    exe = str(Path(sys.executable).parent / "hmspipe")

    def run(*args) -> float:
        t0 = time.perf_counter()
        subprocess.run([exe, *args], check=True, capture_output=True)
        return time.perf_counter() - t0

    one = min(run("stability", "--P", "40") for _ in range(3))
    wall = run("design", "--P", "40", "--coefficients", "12")
    lines += ["## 4. Run time", "", f"CPU: {cpu_model()}; whole processes, one core each.", "",
              f"- `hmspipe stability --P 40` (one converged U_cr): {one:.2f} s",
              f"- `hmspipe design --P 40 --coefficients 12` (converged, 3 starts): {wall:.1f} s, "
              f"{wall / one:.1f}x the first (budget: 5 minutes on 2 cores)", ""]  # fmt: skip
    print("\n".join(lines[-4:]), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases (a smoke run)")
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "design_study.md"))
    opts = ap.parse_args()
    lines = ["# Design of the magnetization: the study of issue 22", "",
             f"Made by `python scripts/design_study.py` ({time.strftime('%Y-%m-%d')}); "
             f"CPU: {cpu_model()}. beta 0.142, gamma 18.9, alpha 0.0018, phi0 0.2; every "
             f"design converged to the target {TARGET:g} (N raised on the Legendre basis "
             "until the optimum's objective meets it).", ""]  # fmt: skip
    section_power_and_designs(lines, opts.quick)
    section_stress(lines, opts.quick)
    section_over_P(lines, opts.quick)
    section_time(lines)
    Path(opts.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {opts.out}")


if __name__ == "__main__":
    main()
