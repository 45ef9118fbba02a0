"""Work-precision study of the post-flutter steady states: error against wall time.

    .venv/bin/python scripts/work_precision.py [--quick] [--jobs 2] [--out out/work_precision]

Four cases (beta 0.142, gamma 18.9, phi0 0.2, cantilever basis unless said):
  A  uniform, P = 0, U = 12, alpha 0.0018, N = 4 (the paper's post-flutter pipe);
  B  graded lam = 1 - s^5, P = 40, U = 14, alpha 0.0018, N = 4;
  C  stiff: uniform, P = 0, U = 12, alpha 0.1, N = 10 (the 'auto' integrator switches to the
     implicit path there: the Kelvin-Voigt term puts eigenvalues near -alpha l_N^4 / mu);
  D  the converged answer: uniform, P = 40, U = 14, where the paper's basis converges
     slowly (the field acts at the tip): `--target` 1e-2 .. 1e-4 and fixed N on both bases,
     against Legendre N = 24 on the implicit path (error: the figure metric of
     steady.figure_change), each target with the estimate it reported.
The figures compared in A to C are the maximum tip rotation (deg), the period and the stress maximum
sigma_max of the settled limit cycle, each as a relative error.

Time integration (fixed N, default quadrature Q, atol = 1e-2 rtol throughout), for rtol =
1e-3 .. 1e-11 and seven integrators on the same numba right-hand side (kernels.rhs_value and,
for the implicit methods, kernels.rhs_jacobian):
  ours dopri5   hmspipe's Dormand-Prince 5(4) path, stiffness switch off (integrator='dopri5');
  ours dop853   hmspipe's Dormand-Prince 8(5,3) path, stiffness switch off (integrator='dop853';
                what 'auto' runs at rtol <= 1e-7 on a non-stiff case);
  ours radau    hmspipe's implicit path, Radau IIA of order 5 in numba (integrator='radau');
  ours auto     (case C only; in A and B it is 'ours dopri5') the default, which hands over
                to the implicit path when the explicit method detects stiffness;
  scipy RK45, DOP853, Radau, LSODA   scipy's OdeSolver stepped one step at a time by the
                driver of hmspipe's implicit path (integrate/radau.py, with method=...: the
                same settling rule) and the final period resolved by solve_ivp with the same
                method and tolerances (radau.sample); the figures are taken by the
                same post-processing as hmspipe.steady (its _Observer and extrema helpers).
Every run starts from the same 1 degree first-mode state and settles with the default
SettleOptions (tol 1e-6, raised to 10 rtol where rtol is looser: steady.settle_above_noise,
for scipy's methods too). Its time-integration error is measured against the reference
"hmspipe at rtol 1e-12, atol 1e-14, the same settling rule": same model, same settling, so
what is left is the integrator. Wall time is the best of --repeat runs (default 2) after a
warm-up run of each (case, integrator); runs longer than --repeat-below seconds are timed once.
Explicit methods on the stiff case C take a step set by stability, not accuracy, whatever the
tolerance: they are run at every other tolerance only, with a per-run wall cap (--cap).

The settling rule leaves its own error (a limit cycle approached geometrically is declared
settled when successive cycles differ by less than 1e-6): it is measured once per case as the
change of the reference when the settling tolerance is tightened to 1e-10 (the "tight"
reference) and drawn as a floor in the figure. The reference itself is cross-checked against
the implicit path at rtol 1e-11 (a row of the sweep) and, for A and B, against the independent
numpy/scipy implementation scripts/reference_numpy.py (RK45, rtol 1e-10, same 2 x 16-point
Gauss grid).

Discretization (rtol 1e-11, atol 1e-13, cases A and B): N = 2, 4, 6, 8, 10 with the cantilever
and the Legendre basis, each on the default grid Q(N) and on 2 Q(N), against a converged
reference: Legendre N = 18 on 2 Q(18) points. Legendre N = 14 (the first choice of the brief)
and cantilever N = 14, 18, 22, all on 2 Q(N), are reported beside it as checks: Legendre 14
is still 2e-4 off in sigma_max, while Legendre 18 and cantilever 22 agree to ~1e-5. The
high-N runs (N >= 14) use the implicit path at rtol 1e-9: the Legendre series is stiff there
(max |eig(Mbar^-1 K)| ~ 3e8 at N = 14, 100 times the cantilever's), so Dormand-Prince is
stability-bound (64 s for Legendre 14); the implicit path's time-integration error at 1e-9
is ~1e-11 (the sweep), far below the differences measured here. Case C is case A with more
damping; its explicit steps are stability-bound at high N, so it is left out of the modal
study.

Every run uses t_max = 100 instead of hmspipe's 2000: the references settle by tau ~ 7, and a
run that has not settled by 100 (500 cycles) would not count anyway.

Output: out/work_precision/table.md (markdown tables, also printed), work_precision.png
(log-log error against wall time, one row of panels per case, one line per integrator, and a
row for the modal convergence and one for case D) and results.json (every record).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402
from multiprocessing import get_context  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from hmspipe import kernels, steady  # noqa: E402
from hmspipe.basis import STIFF_LEGENDRE  # noqa: E402
from hmspipe.galerkin import PipeModel, default_quadrature  # noqa: E402
from hmspipe.integrate import radau, sections  # noqa: E402
from hmspipe.integrate.base import TIME_LIMIT  # noqa: E402
from hmspipe.integrate.radau import KernelProblem  # noqa: E402
from hmspipe.params import Field, Numerics, Pattern, Pipe  # noqa: E402
from hmspipe.steady import SettleOptions, simulate  # noqa: E402

FIGURES = ("theta_tip_max_deg", "period", "sigma_max")
SHORT = {"theta_tip_max_deg": "tip", "period": "period", "sigma_max": "sigma"}
REF_RTOL, REF_ATOL = 1e-12, 1e-14
TIGHT_SETTLE = 1e-10
DISC_RTOL = 1e-11  # N <= 10, integrator 'auto'
HIGH_MODES, HIGH_RTOL = 14, 1e-9  # N >= 14: the implicit path at rtol 1e-9 (see docstring)
DISC_REF = ("legendre", 18)
DISC_CHECKS = (("legendre", 14), ("cantilever", 14), ("cantilever", 18), ("cantilever", 22))
T_MAX = 100.0  # the references settle by tau ~ 7; hmspipe's default t_max is 2000
OURS = {
    "ours dopri5": "dopri5",
    "ours dop853": "dop853",
    "ours radau": "radau",
    "ours auto": "auto",
}
SCIPY = {
    "scipy RK45": "RK45",
    "scipy DOP853": "DOP853",
    "scipy Radau": "Radau",
    "scipy LSODA": "LSODA",
}
EXPLICIT = ("ours dopri5", "ours dop853", "scipy RK45", "scipy DOP853")


@dataclass(frozen=True)
class Case:
    key: str
    label: str
    pipe: Pipe
    field: Field
    pattern: Pattern
    U: float
    modes: int
    stiff: bool = False


CASES = {
    "A": Case("A", "uniform, P = 0, U = 12, N = 4", Pipe(), Field(P=0.0), Pattern(None), 12.0, 4),
    "B": Case(
        "B", "graded n = 5, P = 40, U = 14, N = 4", Pipe(), Field(P=40.0), Pattern(5.0), 14.0, 4
    ),
    "C": Case(
        "C",
        "stiff: uniform, P = 0, U = 12, alpha = 0.1, N = 10",
        Pipe(alpha=0.1),
        Field(P=0.0),
        Pattern(None),
        12.0,
        10,
        stiff=True,
    ),
}


def integrators_of(case: Case) -> list[str]:
    names = ["ours dopri5", "ours dop853", "ours radau", *SCIPY]
    if case.stiff:
        names.insert(3, "ours auto")
    return names


# ----------------------------------------------------------------------------------------
# one steady state, by hmspipe or by a scipy method


def _record(status, wall, nfev, steps, figs=None, note=""):
    rec = {"status": status, "wall_s": wall, "nfev": nfev, "steps": steps, "note": note}
    for k in FIGURES:
        rec[k] = None if figs is None else figs.get(k)
    return rec


def ours_steady_state(
    case,
    integrator,
    rtol,
    atol,
    *,
    modes=None,
    quadrature=None,
    basis="cantilever",
    settle=None,
    cap=300.0,
):
    """hmspipe.steady.simulate for a case; a record with the figures and the wall time."""
    num = Numerics(
        modes=modes or case.modes,
        quadrature=quadrature,
        basis=basis,
        rtol=rtol,
        atol=atol,
        integrator=integrator,
        t_max=T_MAX,
    )
    opts = replace(settle or SettleOptions(), wall_limit=cap)
    t0 = time.perf_counter()
    r = simulate(case.pipe, case.field, case.pattern, num, U=case.U, settle=opts)
    wall = time.perf_counter() - t0
    figs = {k: None if getattr(r, k) is None else float(getattr(r, k)) for k in FIGURES}
    note = r.integrator + (" (switched)" if r.stiff_switch else "")
    if r.multiplicity > 1:
        note += f", multiplicity {r.multiplicity}"
    if r.status == "failed":
        note += ", " + r.reason
    return _record(r.status, wall, r.evaluations, r.steps, figs, note)


_MODELS: dict = {}


def _model(case: Case) -> PipeModel:
    m = _MODELS.get(case.key)
    if m is None:
        m = _MODELS[case.key] = PipeModel(
            case.pipe, case.field, case.pattern, Numerics(modes=case.modes)
        )
    return m


_SCIPY_STATUS = {
    sections.PERIODIC: "periodic",
    sections.DECAYED: "decayed",
    sections.TIME_UP: "not_settled",
    TIME_LIMIT: "capped",
}


def _settle_scipy(problem, method, y0, phi_tip, rtol, atol, opts, t_max, deadline):
    """Step scipy's `method` from y0 until hmspipe's settling rule is met: the driver of
    hmspipe's implicit path (integrate.radau.run_sections) with another scipy method. A
    maximum of the tip rotation e = phi_tip . p is where de/dt changes sign from + to -,
    located by brentq on the solver's dense output; sections.check_events decides. de/dt and
    the rest test use the solver's own f(t, y) where it keeps one (RK45, DOP853, Radau) and an
    extra evaluation per step for LSODA, which keeps none.
    Returns (status, steps, out, y_sec) with out = [m, period, change, change before, t_sec].
    """
    n = phi_tip.size
    c = np.concatenate([phi_tip, np.zeros(n)])
    out = np.zeros(5)
    code, _, _, _, y_sec, steps = radau.run_sections(
        problem, 0.0, y0, c, np.zeros((4096, 3)), 0, t_max, rtol, atol, opts.tol,
        opts.min_cycles, opts.decay_amp, opts.still_tol, deadline, out, method=method,
    )  # fmt: skip
    return _SCIPY_STATUS.get(code, "failed"), steps, out, y_sec


def scipy_steady_state(case, method, rtol, atol, *, settle=None, cap=300.0, t_max=T_MAX):
    """The steady state of a case by scipy's `method` on hmspipe's numba right-hand side
    (with hmspipe's settling rule, its tolerance kept above the integration noise)."""
    opts = steady.settle_above_noise(settle or SettleOptions(), rtol)
    t0 = time.perf_counter()
    model = _model(case)
    n = model.modes
    problem = KernelProblem(kernels.rhs_value, kernels.rhs_jacobian, model.rhs_args(case.U))
    phi_tip = model.tip.phi[:, 0].copy()
    y0 = np.zeros(2 * n)
    y0[0] = np.deg2rad(opts.perturbation_deg) / phi_tip[0]
    status, steps, out, y_sec = _settle_scipy(
        problem, method, y0, phi_tip, rtol, atol, opts, t_max, t0 + cap
    )
    if status != "periodic":
        return _record(status, time.perf_counter() - t0, problem.nfev, steps)
    T, t_sec = float(out[1]), float(out[4])
    times = t_sec + T * np.linspace(0.0, 1.0, opts.n_phase + 1)
    Y = radau.sample(problem, y_sec, times, rtol, atol, method=method)
    if Y is None:
        return _record("failed", time.perf_counter() - t0, problem.nfev, steps,
                       note="could not resolve the final period")  # fmt: skip
    from hmspipe import observe

    seen = observe.observe(observe.Observer.of(model), Y[:-1], observe.CYCLE)
    figs = {"theta_tip_max_deg": seen.figures["theta_tip_max_deg"], "period": T,
            "sigma_max": seen.figures["sigma_max"]}  # fmt: skip
    note = f"multiplicity {int(out[0])}" if out[0] > 1 else ""
    return _record("periodic", time.perf_counter() - t0, problem.nfev, steps, figs, note)


def steady_state(case, integrator, rtol, atol, cap):
    if integrator in OURS:
        return ours_steady_state(case, OURS[integrator], rtol, atol, cap=cap)
    return scipy_steady_state(case, SCIPY[integrator], rtol, atol, cap=cap)


# ----------------------------------------------------------------------------------------
# tasks (each runs in a worker process; records are plain dicts)


def _warm():
    kernels.warm_up()


def task_sweep(case_key, integrator, tolerances, repeat, repeat_below, cap):
    """One integrator on one case over the tolerances: best-of-`repeat` wall times."""
    case = CASES[case_key]
    steady_state(case, integrator, 1e-3, 1e-5, cap)  # warm-up (model, caches, imports)
    rows = []
    for rtol in tolerances:
        rec = steady_state(case, integrator, rtol, 1e-2 * rtol, cap)
        for _ in range(repeat - 1):
            if rec["wall_s"] > repeat_below or rec["status"] != "periodic":
                break
            again = steady_state(case, integrator, rtol, 1e-2 * rtol, cap)
            if any(again[k] != rec[k] for k in FIGURES):
                rec["note"] += " (repeat differs)"
            rec["wall_s"] = min(rec["wall_s"], again["wall_s"])
        rows.append(dict(rec, case=case_key, integrator=integrator, rtol=rtol))
    return "sweep", rows


def task_reference(case_key):
    """The time-integration reference (default settling) and the tight-settling one."""
    case = CASES[case_key]
    out = {}
    for name, tol in (("ref", SettleOptions().tol), ("tight", TIGHT_SETTLE)):
        rec = ours_steady_state(
            case, "auto", REF_RTOL, REF_ATOL, settle=SettleOptions(tol=tol), cap=600.0
        )
        out[name] = dict(rec, case=case_key)
    return "reference", out


def task_numpy_reference(case_key):
    """scripts/reference_numpy.py at rtol 1e-10 on the hmspipe grid (2 panels of 16 for N = 4)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from reference_numpy import reference_steady_state

    case = CASES[case_key]
    Q = default_quadrature(case.modes)
    r = reference_steady_state(
        case.pipe, case.field, case.pattern, case.U, case.modes, 1e-10, 1e-12, Q, panels=Q // 16
    )
    figs = {
        "theta_tip_max_deg": r.get("theta_tip_max_deg"),
        "period": r.get("period"),
        "sigma_max": r.get("sigma_max_fine"),
    }
    rec = _record(r["status"], r["wall_s"], r["nfev"], 0, figs, f"Q = {Q}, RK45 rtol 1e-10")
    return "numpy", dict(rec, case=case_key)


def task_discretization(case_key, modes, basis, factor):
    case = CASES[case_key]
    Q = factor * default_quadrature(modes)
    if modes >= HIGH_MODES:
        integrator, rtol = "radau", HIGH_RTOL
    else:
        integrator, rtol = "auto", DISC_RTOL
    rec = ours_steady_state(
        case, integrator, rtol, 1e-2 * rtol, modes=modes, quadrature=Q, basis=basis, cap=300.0
    )
    rec["note"] += f", rtol {rtol:g}"
    return "disc", dict(rec, case=case_key, modes=modes, basis=basis, Q=Q, factor=factor)


# the converged answer (case D): error against the converged figures, not the N = 4 ones
CONV = Case("D", "converged: uniform, P = 40, U = 14", Pipe(), Field(P=40.0), Pattern(None),
            14.0, 4)  # fmt: skip
CONV_REF = (24, 1e-9)  # Legendre N = 24 on the implicit path at rtol 1e-9, atol 1e-2 rtol
CONV_CHECK = 20  # the same at N = 20: how far the reference series still moves
CONV_TARGETS = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
CONV_FIXED = (("cantilever", 4), ("cantilever", 8), ("cantilever", 12), ("cantilever", 16),
              ("legendre", 8), ("legendre", 12), ("legendre", 16), ("legendre", 20))  # fmt: skip


def _conv_record(r, wall, **extra):
    return dict(status=r.status, wall_s=wall, nfev=r.evaluations, steps=r.steps,
                modes=r.modes_used, basis=r.basis_used, estimate=r.error_estimate,
                figures={k: getattr(r, k) for k in steady.FIGURES}, **extra)  # fmt: skip


def task_converged(kind, value, repeat):
    """Case D one way: 'target' (simulate with target=value at the default numerics), 'fixed'
    (value = (basis, N), no truncation estimate, default tolerances; the implicit path for
    Legendre N >= 6 as a target takes it) or 'reference' (value = N, rtol CONV_REF[1]).
    Best of `repeat` wall times."""
    case = CONV
    if kind == "target":

        def run():
            return simulate(case.pipe, case.field, case.pattern, Numerics(), U=case.U,
                            target=value)  # fmt: skip
    else:
        basis, N = ("legendre", value) if kind == "reference" else value
        rtol = CONV_REF[1] if kind == "reference" else None
        integ = "radau" if basis == "legendre" and N >= STIFF_LEGENDRE else "auto"
        num = Numerics(modes=N, basis=basis, integrator=integ, rtol=rtol,
                       atol=None if rtol is None else 1e-2 * rtol)  # fmt: skip

        def run():
            return simulate(case.pipe, case.field, case.pattern, num, U=case.U)

    walls, r = [], None
    for _ in range(repeat if kind != "reference" else 1):
        t0 = time.perf_counter()
        r = run()
        walls.append(time.perf_counter() - t0)
    return "converged", _conv_record(r, min(walls), kind=kind, value=value)


def _run(task):
    fn, args = task
    t0 = time.perf_counter()
    kind, res = globals()[fn](*args)
    return kind, res, (fn, args[:3], time.perf_counter() - t0)


# ----------------------------------------------------------------------------------------
# errors, tables, figure


def rel_err(a, b):
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return math.nan
    return abs(a - b) / max(abs(b), 1e-300)


def errors(rec, ref):
    return {k: rel_err(rec[k], ref[k]) for k in FIGURES}


def _e(x):
    return "-" if x is None or not math.isfinite(x) else f"{x:.1e}"


def reference_section(refs, numpy_refs, sweep):
    lines = ["## References", ""]
    lines.append(
        f"Reference = hmspipe, integrator 'auto', rtol {REF_RTOL:g}, atol {REF_ATOL:g}, default "
        f"settling (tol 1e-6). Tight = the same with settling tol {TIGHT_SETTLE:g}; their "
        "difference is the settling error of the default rule (a floor under every "
        "total error below). Cross-checks: hmspipe's implicit path at rtol 1e-11 and "
        "scripts/reference_numpy.py (independent numpy model, RK45 rtol 1e-10, same grid; its "
        "sigma_max is taken on 2001 points, hmspipe's on 201 with parabolic refinement)."
    )
    lines += [
        "",
        "| case | run | status | integrator | wall s | tip max (deg) | period | "
        "sigma_max | err tip | err period | err sigma |",
        "|---" * 11 + "|",
    ]
    for key, r in refs.items():
        ref = r["ref"]
        rows = [("reference", ref), ("tight settling", r["tight"])]
        rad = [
            s
            for s in sweep
            if s["case"] == key
            and s["integrator"] == "ours radau"
            and math.isclose(s["rtol"], 1e-11)
        ]
        if rad:
            rows.append(("ours radau, rtol 1e-11", rad[0]))
        if key in numpy_refs:
            rows.append(("reference_numpy.py", numpy_refs[key]))
        for name, rec in rows:
            err = errors(rec, ref)
            vals = " | ".join("-" if rec[k] is None else f"{rec[k]:.12g}" for k in FIGURES)
            errs = " | ".join(_e(err[k]) for k in FIGURES)
            lines.append(
                f"| {key} | {name} | {rec['status']} | {rec['note']} | "
                f"{rec['wall_s']:.2f} | {vals} | {errs} |"
            )
    return lines


def sweep_section(case, rows, ref, tight):
    lines = ["", f"## Case {case.key}: {case.label}", ""]
    lines.append(
        "err = time-integration error (relative, against the reference with the same settling "
        "rule); total = largest relative error of the three against the tight reference "
        "(time integration + settling). f evals count a Jacobian as 2n + 1."
    )
    lines += [
        "",
        "| integrator | rtol | status | wall s | f evals | err tip | err period | "
        "err sigma | total | note |",
        "|---" * 10 + "|",
    ]
    for r in rows:
        err = errors(r, ref)
        tot = max(errors(r, tight).values())
        lines.append(
            f"| {r['integrator']} | {r['rtol']:.0e} | {r['status']} | {r['wall_s']:.3f} | "
            f"{r['nfev']} | " + " | ".join(_e(err[k]) for k in FIGURES) + f" | {_e(tot)} | "
            f"{r['note']} |"
        )
    return lines


def disc_section(key, rows, refs):
    case = CASES[key]
    ref = refs["ref"]
    lines = ["", f"## Discretization, case {key}: {case.label.rsplit(',', 1)[0]}", ""]
    lines.append(
        f"N <= 10: rtol {DISC_RTOL:g}, atol 1e-2 rtol, integrator 'auto'; N >= {HIGH_MODES}: "
        f"the implicit path at rtol {HIGH_RTOL:g} (see the script's docstring). Relative error "
        f"against the reference {DISC_REF[0]} N = {DISC_REF[1]}, Q = {ref['Q']}; the rows "
        "marked 'check' are the other high-N runs (how far each series still moves)."
    )
    lines += [
        "",
        "| basis | N | Q | status | wall s | err tip | err period | err sigma | note |",
        "|---" * 9 + "|",
    ]
    for r in [*rows, ref, *refs["checks"]]:
        err = errors(r, ref)
        note = r["note"]
        if r is ref:
            note += " (reference)"
        elif r["modes"] >= HIGH_MODES:
            note += " (check)"
        lines.append(
            f"| {r['basis']} | {r['modes']} | {r['Q']} | {r['status']} | {r['wall_s']:.2f} | "
            + " | ".join(_e(err[k]) for k in FIGURES)
            + f" | {note} |"
        )
    return lines


def converged_section(conv):
    """Case D: true error (the figure metric of steady.figure_change against the reference)
    and, for a target, the estimate it reported, against wall time."""
    from hmspipe.steady import SteadyState, figure_change

    ref = next(r for r in conv if r["kind"] == "reference" and r["value"] == CONV_REF[0])
    check = next(r for r in conv if r["kind"] == "reference" and r["value"] == CONV_CHECK)

    def state(rec):
        return SteadyState(rec["status"], **rec["figures"])

    R = state(ref)
    for r in conv:
        r["true"] = figure_change(state(r), R)
    lines = ["", f"## Case D: the converged answer ({CONV.label})", ""]
    lines.append(
        f"Error = the largest relative change of the figures (period, extrema of tip "
        f"rotation, eta, zeta and stress, each scaled by its oscillation: steady.figure_change) "
        f"against the reference, Legendre N = {CONV_REF[0]} on the implicit path at rtol "
        f"{CONV_REF[1]:g} (it differs from N = {CONV_CHECK} by {check['true']:.1e}). "
        "Targets run at the default numerics (the target picks the basis, N and the time "
        "tolerances); the fixed-N rows at the default tolerances, without a truncation "
        "estimate. Wall times: best of --repeat, one core."
    )
    lines += ["", "| run | basis | N | status | wall s | f evals | estimate | true error |",
              "|---" * 8 + "|"]  # fmt: skip
    for r in conv:
        if r["kind"] == "reference":
            continue
        name = f"--target {r['value']:g}" if r["kind"] == "target" else "fixed N"
        est = "-" if r["kind"] != "target" or r["estimate"] is None else _e(r["estimate"])
        lines.append(
            f"| {name} | {r['basis']} | {r['modes']} | {r['status']} | "
            f"{r['wall_s']:.3f} | {r['nfev']} | {est} | {_e(r['true'])} |"
        )
    return lines


STYLE = {
    "ours dopri5": ("tab:blue", "o", "-"),
    "ours dop853": ("tab:olive", "P", "-"),
    "ours radau": ("tab:orange", "s", "-"),
    "ours auto": ("tab:cyan", "*", "-"),
    "scipy RK45": ("tab:green", "^", "--"),
    "scipy DOP853": ("tab:red", "v", "--"),
    "scipy Radau": ("tab:purple", "D", "--"),
    "scipy LSODA": ("tab:brown", "x", "--"),
}
FLOOR = 1e-16


def _converged_panel(ax, conv):
    for label, pick, style in (
        ("--target", lambda r: r["kind"] == "target", ("k", "*", "-")),
        ("cantilever, fixed N", lambda r: r["kind"] == "fixed" and r["basis"] == "cantilever",
         ("tab:blue", "o", "--")),
        ("legendre, fixed N", lambda r: r["kind"] == "fixed" and r["basis"] == "legendre",
         ("tab:red", "s", "--")),
    ):  # fmt: skip
        rows = sorted((r for r in conv if pick(r) and r["status"] == "periodic"),
                      key=lambda r: r["wall_s"])  # fmt: skip
        c, m, ls = style
        x = [r["wall_s"] for r in rows]
        ax.loglog(x, [max(r["true"], FLOOR) for r in rows], ls, color=c, marker=m, ms=5,
                  lw=1, label=f"{label}: true error")  # fmt: skip
        for r in rows:
            ax.annotate(f"{r['modes']}", (r["wall_s"], max(r["true"], FLOOR)), fontsize=6)
        if label == "--target":
            ax.loglog(x, [r["estimate"] for r in rows], "o", color=c, mfc="none", ms=7,
                      label="--target: its estimate")  # fmt: skip
    ax.set_title(f"D: {CONV.label}\nerror against the converged answer (labels: N)", fontsize=8)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("relative error (figure metric)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6)


def make_figure(path, sweep, refs, disc, disc_refs, conv=()):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in CASES if k in refs]
    extra = 2 if conv else 1
    fig, axes = plt.subplots(len(keys) + extra, 3, figsize=(14, 3.6 * (len(keys) + extra)),
                             squeeze=False)  # fmt: skip
    if conv:
        _converged_panel(axes[-1, 0], conv)
        axes[-1, 1].axis("off")
        axes[-1, 2].axis("off")
    for i, key in enumerate(keys):
        ref, tight = refs[key]["ref"], refs[key]["tight"]
        settle_err = errors(ref, tight)
        for j, k in enumerate(FIGURES):
            ax = axes[i, j]
            for name in integrators_of(CASES[key]):
                rows = [
                    r
                    for r in sweep
                    if r["case"] == key and r["integrator"] == name and r["status"] == "periodic"
                ]
                if not rows:
                    continue
                x = [r["wall_s"] for r in rows]
                y = [max(errors(r, ref)[k], FLOOR) for r in rows]
                c, m, ls = STYLE[name]
                ax.loglog(x, y, ls, color=c, marker=m, ms=4, lw=1, label=name)
            ax.axhline(
                max(settle_err[k], FLOOR),
                color="k",
                ls=":",
                lw=1,
                label="settling error (default rule)",
            )
            ax.set_title(f"{key}: {CASES[key].label}\n{SHORT[k]}", fontsize=8)
            ax.set_xlabel("wall time (s)")
            ax.set_ylabel(f"relative error of {SHORT[k]}")
            ax.grid(True, which="major", alpha=0.3)
        axes[i, 0].legend(fontsize=6)
    row = axes[len(keys)]
    for j, key in enumerate(k for k in ("A", "B") if k in disc_refs):
        ax = row[j]
        ref = disc_refs[key]["ref"]
        for basis, c in (("cantilever", "tab:blue"), ("legendre", "tab:red")):
            for factor in (1, 2):
                rows = [
                    r
                    for r in disc
                    if r["case"] == key
                    and r["basis"] == basis
                    and r["factor"] == factor
                    and r["status"] == "periodic"
                ]
                x = [r["modes"] for r in rows]
                for k, ls in zip(FIGURES, ("-", "--", ":"), strict=True):
                    y = [max(errors(r, ref)[k], FLOOR) for r in rows]
                    if factor == 1:
                        ax.semilogy(
                            x, y, ls, color=c, marker="o", ms=4, label=f"{basis}, {SHORT[k]}"
                        )
                    else:
                        ax.semilogy(x, y, "o", color=c, mfc="none", ms=8)
        ax.set_title(
            f"modal convergence, case {key} vs {DISC_REF[0]} N = {DISC_REF[1]}\n"
            "lines: Q(N); open circles: 2 Q(N)",
            fontsize=8,
        )
        ax.set_xlabel("modes N")
        ax.set_ylabel("relative error")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    ax = row[2]
    for key, mk in (("A", "o"), ("B", "s")):
        if key not in disc_refs:
            continue
        for basis, c in (("cantilever", "tab:blue"), ("legendre", "tab:red")):
            rows = [
                r
                for r in disc
                if r["case"] == key
                and r["basis"] == basis
                and r["factor"] == 1
                and r["status"] == "periodic"
            ]
            if rows:
                ref = disc_refs[key]["ref"]
                x = [r["wall_s"] for r in rows]
                y = [max(max(errors(r, ref).values()), FLOOR) for r in rows]
                ax.loglog(x, y, "-", color=c, marker=mk, ms=4, label=f"{key}, {basis}, Q(N)")
    ax.set_title(f"discretization error vs wall time (rtol {DISC_RTOL:g}, N = 2..10)", fontsize=8)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("relative error")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


# ----------------------------------------------------------------------------------------


def build_tasks(a):
    tolerances = [10.0**-k for k in range(3, 12)]
    modes = [2, 4, 6, 8, 10]
    if a.quick:
        tolerances = [1e-4, 1e-7, 1e-10]
        modes = [2, 6, 10]
    tasks = []
    cost = {
        "scipy Radau": 5,
        "ours radau": 5,
        "scipy LSODA": 3,
        "scipy RK45": 2,
        "scipy DOP853": 2,
        "ours dopri5": 1,
        "ours dop853": 1,
        "ours auto": 2,
    }
    for key in (k for k in a.cases if k in CASES):
        case = CASES[key]
        tasks.append((30 if case.stiff else 3, ("task_reference", (key,))))
        if not case.stiff and not a.quick:
            tasks.append((4, ("task_numpy_reference", (key,))))
        for name in integrators_of(case):
            tols = tolerances
            if case.stiff and name in EXPLICIT:
                tols = tolerances[::2]
                weight = 40
            else:
                weight = cost[name] * (4 if case.stiff else 1)
            tasks.append(
                (weight, ("task_sweep", (key, name, tols, a.repeat, a.repeat_below, a.cap)))
            )
        if case.stiff:
            continue
        for basis, N in (DISC_REF, *(() if a.quick else DISC_CHECKS)):
            tasks.append((10, ("task_discretization", (key, N, basis, 2))))
        for basis in ("cantilever", "legendre"):
            for N in modes:
                for factor in (1, 2):
                    weight = 0.2 * N / 4 * (4 if basis == "legendre" else 1)
                    tasks.append((weight, ("task_discretization", (key, N, basis, factor))))
    if "D" in a.cases:
        tasks.append((60, ("task_converged", ("reference", CONV_REF[0], 1))))
        tasks.append((40, ("task_converged", ("reference", CONV_CHECK, 1))))
        for t in CONV_TARGETS if not a.quick else (1e-2, 1e-3):
            tasks.append((4, ("task_converged", ("target", t, a.repeat))))
        for bn in CONV_FIXED if not a.quick else CONV_FIXED[::3]:
            tasks.append((bn[1] / 4, ("task_converged", ("fixed", bn, a.repeat))))
    tasks.sort(key=lambda t: -t[0])
    return [t[1] for t in tasks]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points (a smoke test)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--cases", default="A,B,C,D")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per point (best is kept)")
    ap.add_argument(
        "--repeat-below", type=float, default=5.0, help="runs longer than this (s) are timed once"
    )
    ap.add_argument("--cap", type=float, default=45.0, help="wall cap of one sweep run (s)")
    ap.add_argument("--out", default="out/work_precision")
    a = ap.parse_args()
    a.cases = [k.strip().upper() for k in a.cases.split(",")]
    if a.quick:
        a.repeat, a.cap = 1, 20.0
    t_start = time.perf_counter()
    tasks = build_tasks(a)
    sweep, refs, numpy_refs, disc, conv, task_times = [], {}, {}, [], [], []
    with ProcessPoolExecutor(a.jobs, mp_context=get_context("spawn"), initializer=_warm) as ex:
        for kind, res, timing in ex.map(_run, tasks):
            task_times.append(timing)
            if kind == "sweep":
                sweep += res
            elif kind == "reference":
                refs[res["ref"]["case"]] = res
            elif kind == "numpy":
                numpy_refs[res["case"]] = res
            elif kind == "converged":
                conv.append(res)
            else:
                disc.append(res)
    order = {n: i for i, n in enumerate(STYLE)}
    sweep.sort(key=lambda r: (r["case"], order[r["integrator"]], -r["rtol"]))
    disc.sort(key=lambda r: (r["case"], r["basis"], r["modes"], r["factor"]))
    disc_refs = {}
    for key in sorted({r["case"] for r in disc}):
        high = [r for r in disc if r["case"] == key and r["modes"] >= HIGH_MODES]
        ref = next(r for r in high if (r["basis"], r["modes"]) == DISC_REF)
        disc_refs[key] = {"ref": ref, "checks": [r for r in high if r is not ref]}
    disc_all = disc
    disc = [r for r in disc if r["modes"] < HIGH_MODES]

    lines = ["# Work-precision study", ""]
    lines.append(
        f"Generated by `scripts/work_precision.py{' --quick' if a.quick else ''}` "
        f"({a.jobs} worker processes, one thread each; wall times are indicative on a shared "
        "machine). beta 0.142, gamma 18.9, phi0 0.2; atol = 1e-2 rtol; start 1 deg in the first "
        "mode; default SettleOptions (tol 1e-6) unless said. Relative errors."
    )
    lines += [""] + reference_section(refs, numpy_refs, sweep)
    for key in (k for k in a.cases if k in CASES):
        rows = [r for r in sweep if r["case"] == key]
        lines += sweep_section(CASES[key], rows, refs[key]["ref"], refs[key]["tight"])
    for key in sorted(disc_refs):
        lines += disc_section(key, [r for r in disc if r["case"] == key], disc_refs[key])
    if conv:
        conv.sort(key=lambda r: (r["kind"] != "target", r["basis"], r["wall_s"]))
        lines += converged_section(conv)
    task_times.sort(key=lambda x: -x[2])
    slow = ", ".join(f"{fn[5:]} {args} {dt:.0f} s" for fn, args, dt in task_times[:6])
    lines += ["", f"Total run time {time.perf_counter() - t_start:.0f} s; slowest tasks: {slow}."]
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text(text)
    raw = {"references": refs, "numpy_reference": numpy_refs, "sweep": sweep, "disc": disc_all,
           "converged": conv}  # fmt: skip
    (out / "results.json").write_text(json.dumps(raw, indent=1, default=float))
    make_figure(out / "work_precision.png", sweep, refs, disc, disc_refs, conv)
    print(f"wrote {out / 'table.md'} and {out / 'work_precision.png'}")


if __name__ == "__main__":
    main()
