"""Benchmark of the implicit path (issue 11): hmspipe's numba Radau IIA (integrate/radau5.py)
against scipy's Radau and LSODA on the same numba right-hand side, in one process.

    .venv/bin/python scripts/bench_implicit.py [--repeat 3] [--no-reference] [--cases ...]

Cases (beta 0.142, gamma 18.9, phi0 0.2, start 1 degree in the first mode, default
SettleOptions, rtol 1e-8, atol 1e-10):
  stiff     uniform, P = 0, U = 12, alpha = 0.1, N = 10, cantilever basis (work_precision.py's
            case C): to its settled limit cycle by
              ours radau   integrator 'radau' (radau5 throughout),
              ours auto    'auto' (DOP853 until stiffness is detected, then radau5),
              scipy Radau, scipy LSODA   scipy's OdeSolver on kernels.rhs_value and
                           kernels.rhs_jacobian, stepped by integrate.radau.run_sections under
                           the same settling rule and the final period resolved by the same
                           method (work_precision.scipy_steady_state, reused as it is);
            figures (tip rotation maximum, period, sigma_max) against a tight reference: the
            explicit DOP853 path at rtol 1e-12, atol 1e-14 (stability-bound steps; an
            independent method family). Targets: ours radau <= 0.2 s, faster than LSODA.
  legendre  uniform, P = 40, U = 14, alpha 0.0018, N = 18, Legendre basis: 'auto' and 'radau'
            (target <= 3 s), and once 'scipy_radau' (the old implicit path) as a cross-check of
            the figures.
  converged uniform, P = 40, U = 14, `--target 1e-3` (simulate(..., target=1e-3): N and the
            basis chosen, time tolerances target / 1000): target <= 0.5 s warm on one core.
            Beside it, in the same run, the same target with the tolerances given explicitly
            at the defaults (rtol 1e-8, atol 1e-10: what a target ran with before) and the
            issue's starting point, Legendre N = 12 without a truncation estimate. Each
            against a converged reference, Legendre N = 24 on the implicit path, by the
            project's figure metric (steady.figure_change), with the estimate beside it.
  paper     the paper's case (uniform, P = 0, U = 12, defaults: N = 4, 'auto' = DOP853): its
            wall time, which this work must not change.

Wall times are the minimum and the median of --repeat runs after one warm-up run of each
(the machine may be shared: the minimum is the figure to compare). numba's cache is loaded
by kernels.warm_up() before anything is timed.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import work_precision as wp  # noqa: E402

from hmspipe import kernels  # noqa: E402
from hmspipe.params import Field, Numerics, Pattern, Pipe  # noqa: E402
from hmspipe.steady import simulate  # noqa: E402

FIGURES = ("theta_tip_max_deg", "period", "sigma_max")
RTOL, ATOL = 1e-8, 1e-10
REF_RTOL, REF_ATOL = 1e-12, 1e-14


def _ours(pipe, field, numerics, U):
    t0 = time.perf_counter()
    r = simulate(pipe, field, Pattern(), numerics, U=U)
    wall = time.perf_counter() - t0
    rec = {k: getattr(r, k) for k in FIGURES}
    rec.update(status=r.status, wall=wall, nfev=r.evaluations, steps=r.steps,
               note=r.integrator + (" (switched)" if r.stiff_switch else ""))  # fmt: skip
    return rec


def _scipy(method):
    case = wp.CASES["C"]
    t0 = time.perf_counter()
    r = wp.scipy_steady_state(case, method, RTOL, ATOL, cap=120.0)
    rec = {k: r[k] for k in FIGURES}
    rec.update(status=r["status"], wall=time.perf_counter() - t0, nfev=r["nfev"],
               steps=r["steps"], note=r["note"])  # fmt: skip
    return rec


def timed(fn, repeat):
    """One warm-up run, then `repeat` runs: the last record with wall = [min, median]."""
    fn()
    recs = [fn() for _ in range(repeat)]
    walls = [r["wall"] for r in recs]
    for k in FIGURES:
        if any(r[k] != recs[0][k] for r in recs):
            recs[-1]["note"] += " (repeat differs)"
            break
    rec = recs[-1]
    rec["wall"] = (min(walls), statistics.median(walls))
    return rec


def rel_errors(rec, ref):
    out = {}
    for k in FIGURES:
        a, b = rec.get(k), ref.get(k)
        out[k] = float("nan") if a is None or b is None else abs(a / b - 1.0)
    return out


def table(title, rows, ref, ref_label):
    lines = ["", f"## {title}", ""]
    if ref is not None:
        lines.append(f"Relative errors against {ref_label}.")
        lines.append("")
    head = "| run | status | wall min s | wall median s | f evals | steps | "
    head += " | ".join(f"err {k}" for k in FIGURES) if ref is not None else " | ".join(FIGURES)
    lines += [head + " | note |", "|---" * (7 + len(FIGURES)) + "|"]
    for name, r in rows:
        w = r["wall"] if isinstance(r["wall"], tuple) else (r["wall"], r["wall"])
        if ref is not None:
            err = rel_errors(r, ref)
            vals = " | ".join(f"{err[k]:.1e}" for k in FIGURES)
        else:
            vals = " | ".join("-" if r[k] is None else f"{r[k]:.10g}" for k in FIGURES)
        lines.append(
            f"| {name} | {r['status']} | {w[0]:.3f} | {w[1]:.3f} | {r['nfev']} | {r['steps']} | "
            f"{vals} | {r['note']} |"
        )
    return lines


def stiff_case(repeat, reference):
    pipe, field = Pipe(alpha=0.1), Field(P=0.0)

    def ours(integrator, rtol=RTOL, atol=ATOL):
        num = Numerics(modes=10, integrator=integrator, rtol=rtol, atol=atol)
        return lambda: _ours(pipe, field, num, 12.0)

    rows = [
        ("ours radau (radau5)", timed(ours("radau"), repeat)),
        ("ours auto", timed(ours("auto"), repeat)),
        ("scipy Radau", timed(lambda: _scipy("Radau"), repeat)),
        ("scipy LSODA", timed(lambda: _scipy("LSODA"), repeat)),
    ]
    ref = None
    if reference:
        ref = ours("dop853", REF_RTOL, REF_ATOL)()
        rows.append((f"reference: ours dop853, rtol {REF_RTOL:g}", ref))
    lines = table(
        "stiff: uniform, P = 0, U = 12, alpha = 0.1, N = 10 (cantilever), rtol 1e-8",
        rows, ref, f"DOP853 at rtol {REF_RTOL:g}, atol {REF_ATOL:g} (same settling rule)",
    )  # fmt: skip
    best = {name: r["wall"][0] for name, r in rows if isinstance(r["wall"], tuple)}
    ours_t = best["ours radau (radau5)"]
    lines += [
        "",
        f"ours radau: {ours_t:.3f} s (target <= 0.2 s: {'met' if ours_t <= 0.2 else 'MISSED'}); "
        f"{best['scipy LSODA'] / ours_t:.1f} x faster than scipy LSODA, "
        f"{best['scipy Radau'] / ours_t:.1f} x faster than scipy Radau.",
    ]
    return lines


def legendre_case(repeat):
    pipe, field = Pipe(), Field(P=40.0)

    def ours(integrator):
        num = Numerics(modes=18, basis="legendre", integrator=integrator, rtol=RTOL, atol=ATOL)
        return lambda: _ours(pipe, field, num, 14.0)

    rows = [("ours radau (radau5)", timed(ours("radau"), repeat)),
            ("ours auto", timed(ours("auto"), repeat))]  # fmt: skip
    check = ours("scipy_radau")()
    rows.append(("scipy_radau (once)", check))
    lines = table("Legendre N = 18: uniform, P = 40, U = 14, rtol 1e-8", rows, check,
                  "scipy's Radau path (integrator 'scipy_radau'), as a cross-check")  # fmt: skip
    worst = max(r["wall"][0] for _, r in rows[:2])
    lines += ["", f"slowest of radau/auto: {worst:.2f} s (target <= 3 s: "
              f"{'met' if worst <= 3.0 else 'MISSED'})."]  # fmt: skip
    return lines


def converged_case(repeat, reference):
    from hmspipe.steady import figure_change

    pipe, field = Pipe(), Field(P=40.0)
    got = {}

    def run(name, numerics, **kw):
        def fn():
            t0 = time.perf_counter()
            r = simulate(pipe, field, Pattern(), numerics, U=14.0, **kw)
            got[name] = r
            rec = {k: getattr(r, k) for k in FIGURES}
            rec.update(status=r.status, wall=time.perf_counter() - t0, nfev=r.evaluations,
                       steps=r.steps, note=f"{r.basis_used} N = {r.modes_used}, "
                       f"estimate {r.error_estimate:.1e}")  # fmt: skip
            return rec

        return name, fn

    runs = [
        run("--target 1e-3", Numerics(), target=1e-3),
        run("--target 1e-3 --rtol 1e-8 --atol 1e-10", Numerics(rtol=RTOL, atol=ATOL), target=1e-3),
        run("legendre N = 12, no truncation", Numerics(modes=12, basis="legendre")),
    ]
    rows = [(name, timed(fn, repeat)) for name, fn in runs]
    lines = table("converged: uniform, P = 40, U = 14, --target 1e-3", rows, None, "")
    if reference:
        ref = simulate(pipe, field, Pattern(), Numerics(modes=24, basis="legendre",
                                                        integrator="radau"), U=14.0)  # fmt: skip
        lines += ["", "True error (figure metric) against Legendre N = 24 (radau5, rtol 1e-8):"]
        for name, _ in rows:
            r = got[name]
            est = "-" if r.error_estimate is None else f"{r.error_estimate:.1e}"
            lines.append(f"- {name}: true {figure_change(r, ref):.1e}, estimate {est}")
    best = rows[0][1]["wall"][0]
    lines += ["", f"--target 1e-3: {best:.3f} s (target <= 0.5 s: "
              f"{'met' if best <= 0.5 else 'MISSED'})."]  # fmt: skip
    return lines


def paper_case(repeat):
    rec = timed(lambda: _ours(Pipe(), Field(P=0.0), Numerics(), 12.0), repeat)
    return table("paper case: uniform, P = 0, U = 12, N = 4 (defaults, 'auto')",
                 [("ours auto", rec)], None, "")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per row (after a warm-up)")
    ap.add_argument("--no-reference", action="store_true", help="skip the tight reference")
    ap.add_argument("--cases", default="stiff,legendre,converged,paper")
    a = ap.parse_args()
    t_start = time.perf_counter()
    kernels.warm_up()
    lines = ["# Implicit path benchmark", "",
             f"`scripts/bench_implicit.py` (one process, one thread; warm-up "
             f"{time.perf_counter() - t_start:.1f} s). Wall times: minimum and median of "
             f"{a.repeat} runs after a warm-up run."]  # fmt: skip
    cases = [c.strip() for c in a.cases.split(",")]
    if "stiff" in cases:
        lines += stiff_case(a.repeat, not a.no_reference)
    if "legendre" in cases:
        lines += legendre_case(a.repeat)
    if "converged" in cases:
        lines += converged_case(a.repeat, not a.no_reference)
    if "paper" in cases:
        lines += paper_case(a.repeat)
    lines += ["", f"Total {time.perf_counter() - t_start:.0f} s."]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
