"""Does `--target 1e-3` keep its word? True error against independent references, and the
estimate against the true error (issue 11).

    python scripts/converged_accuracy.py [--target 1e-3] [--jobs 2] [--out FILE.md]

For a matrix of cases (uniform and graded magnetization, P = 0, 20, 40, U from just above
the onset to 16, both bases, beta 0.142 and 0.25):

- steady states: hmspipe.simulate(..., target=TOL) against a reference on the Legendre basis
  at N_REF modes, itself checked twice: against N_REF - 4 modes (the change must be far below
  the target: the reference is converged) and against a second, independent implementation
  of the time integrator (scipy's Radau on the same kernel: the time integration is not
  what is being measured). The error is
  the project's figure metric (largest relative change of period and extrema, each scaled
  by its oscillation), for the figures returned against the reference's.
- U_cr: LinearStability with a target against the independent Chebyshev w-form collocation
  of tests/wform_reference.py.

A row passes when the true error is below the target and the estimate is not below the true
error. Prints a Markdown table (and writes it to --out).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

N_REF = 24

# (label, beta, P, n (None: uniform), U, basis asked)
STEADY = [
    ("uniform, P 0, U 7", 0.142, 0.0, None, 7.0, "cantilever"),
    ("uniform, P 0, U 12", 0.142, 0.0, None, 12.0, "cantilever"),
    ("uniform, P 0, U 16", 0.142, 0.0, None, 16.0, "cantilever"),
    ("uniform, P 20, U 12", 0.142, 20.0, None, 12.0, "cantilever"),
    ("uniform, P 40, U 10.5 (onset 10.26)", 0.142, 40.0, None, 10.5, "cantilever"),
    ("uniform, P 40, U 14", 0.142, 40.0, None, 14.0, "cantilever"),
    ("n = 5, P 20, U 12", 0.142, 20.0, 5.0, 12.0, "cantilever"),
    ("n = 5, P 40, U 11 (onset 10.62)", 0.142, 40.0, 5.0, 11.0, "cantilever"),
    ("n = 5, P 40, U 14", 0.142, 40.0, 5.0, 14.0, "cantilever"),
    ("n = 5, P 40, U 14, Legendre", 0.142, 40.0, 5.0, 14.0, "legendre"),
    ("uniform, P 0, U 12, Legendre", 0.142, 0.0, None, 12.0, "legendre"),
    ("beta 0.25, uniform, P 0, U 12", 0.25, 0.0, None, 12.0, "cantilever"),
    ("beta 0.25, n = 5, P 40, U 14", 0.25, 40.0, 5.0, 14.0, "cantilever"),
]
UCR = [
    ("U_cr uniform, P 0", 0.142, 0.0, None),
    ("U_cr uniform, P 40", 0.142, 40.0, None),
    ("U_cr n = 5, P 40", 0.142, 40.0, 5.0),
    ("U_cr beta 0.25, uniform, P 40", 0.25, 40.0, None),
]


def steady_row(case, target):
    from hmspipe import Field, Numerics, Pattern, Pipe, simulate
    from hmspipe.steady import figure_change

    label, beta, P, n, U, basis = case
    pipe, field, pattern = Pipe(beta=beta), Field(P=P), Pattern(n)
    t = time.perf_counter()
    res = simulate(pipe, field, pattern, Numerics(basis=basis), U=U, target=target)
    wall = time.perf_counter() - t
    ref_num = Numerics(modes=N_REF, basis="legendre", integrator="radau")
    ref = simulate(pipe, field, pattern, ref_num, U=U)
    coarser = simulate(pipe, field, pattern, replace(ref_num, modes=N_REF - 4), U=U)
    other = simulate(pipe, field, pattern, replace(ref_num, integrator="scipy_radau"), U=U)
    true = figure_change(res, ref)
    est = res.error_estimate if res.error_estimate is not None else float("nan")
    ok = true < target and est >= true
    return (f"| {label} | {res.status} | {res.basis_used} {res.modes_used} | {est:.2e} | "
            f"{true:.2e} | {figure_change(coarser, ref):.1e} | {figure_change(other, ref):.1e} "
            f"| {wall:.2f} | {'ok' if ok else 'FAIL'} |"), ok  # fmt: skip


def ucr_row(case, target):
    from wform_reference import critical_flow_velocity

    from hmspipe import Field, Numerics, Pattern, Pipe
    from hmspipe.stability import LinearStability

    label, beta, P, n = case
    t = time.perf_counter()
    r = LinearStability(Pipe(beta=beta), Field(P=P), Pattern(n), Numerics()).converged(target)
    wall = time.perf_counter() - t
    ref = critical_flow_velocity(beta, gamma=18.9, alpha=0.0018, P=P, n=n)[0]
    true = abs(r.U_cr - ref) / ref
    est = r.truncation / r.U_cr
    ok = true < target and est >= true
    return (f"| {label} | {r.kind} | {r.inputs['basis']} {r.inputs['modes']} | {est:.2e} | "
            f"{true:.2e} | w-form | | {wall:.2f} | {'ok' if ok else 'FAIL'} |"), ok  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", type=float, default=1e-3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="docs/converged_accuracy.md")
    a = ap.parse_args()
    head = [f"Target {a.target:g}; steady references: Legendre N = {N_REF} (checked against "
            f"N = {N_REF - 4} and against scipy's Radau), U_cr reference: the w-form.", "",
            "| case | status | basis, N returned | estimate | true error | reference vs "
            "N - 4 | reference vs scipy Radau | wall s | |", "|---|---|---|---:|---:|---:|---:|"
            "---:|---|"]  # fmt: skip
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(steady_row, STEADY, [a.target] * len(STEADY)))
        rows += list(ex.map(ucr_row, UCR, [a.target] * len(UCR)))
    lines = head + [r for r, _ in rows]
    failed = sum(not ok for _, ok in rows)
    lines += ["", f"{len(rows)} cases, {failed} failed"]
    text = "\n".join(lines) + "\n"
    print(text)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text("# Converged answers: estimate against true error\n\n"
                           "Generated by `scripts/converged_accuracy.py`.\n\n" + text)  # fmt: skip
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
