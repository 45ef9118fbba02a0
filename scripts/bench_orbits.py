"""Limit cycles by shooting and continuation (hmspipe.orbits) against the brute-force steady
state (hmspipe.simulate), measured in one run.

    .venv/bin/python scripts/bench_orbits.py [--U 6.21] [--workers 2] [--check]

(a) Near the onset (default U = 6.21, U_cr = 6.20497 at N = 4, the paper's pipe, uniform,
    P = 0): hmspipe.simulate against one shot orbit (the Hopf point, its normal-form guess
    and Newton; and the branch continued from the Hopf point). At its defaults simulate's
    motion watch stops the slow approach early as a transient (no figures); it is run again
    with the watch off (classify_after = t_max = 6000) and settle tol 1e-6, 1e-7, 1e-8 (rtol
    1e-8, 1e-9, 1e-10), so that it settles as far as it can. Both are compared with a
    reference orbit at rtol 1e-12 (steady.figure_change: the largest relative change of the
    figures), so the cost is compared at a known accuracy.
    Target: the orbit >= 10x cheaper than the most accurate settled simulate, and at least
    as accurate.
(b) Fig. 6 of the paper by continuation: uniform and n = 5, P = 0 and 40, U 6 to 16, N = 4;
    the four diagrams (hanging state, Hopf point, cycles, their bifurcations) serially and
    on --workers processes. Target < 10 s on 2 cores. Lists the bifurcations found.

BLAS is pinned to one thread per process. Times are after compilation (the numba cache is
loaded once per process; a pool worker's first case includes loading it, reported apart).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import replace  # noqa: E402

CASES = [(P, n) for n in (None, 5.0) for P in (0.0, 40.0)]
U_RANGE = (6.0, 16.0)


def label_of(P, n) -> str:
    return f"{'uniform' if n is None else f'n = {n:g}'}, P = {P:g}"


def warm() -> float:
    """Load (or compile) the entry points: a tiny shoot and a short continuation."""
    from hmspipe import Field, Numerics, Pattern, Pipe, orbits, steady

    t0 = time.perf_counter()
    system = orbits.pipe_system(Pipe(), Field(), Pattern(), Numerics())
    h = orbits.hopf(system)
    y0, T, U = h.guess(h.U + 0.01)
    orbits.shoot(system, y0, T, U)
    steady.simulate(Pipe(), Field(), Pattern(), Numerics(modes=1), U=1.0)
    return time.perf_counter() - t0


def bench_onset(U: float) -> list:
    """Rows (method, wall s, kernel evaluations, error vs the reference, note)."""
    from hmspipe import Field, Numerics, Pattern, Pipe, SettleOptions, orbits, steady

    case = (Pipe(), Field(), Pattern(), Numerics())
    rows = []
    sims = []
    t0 = time.perf_counter()
    res = steady.simulate(*case, U=U)
    rows.append(["simulate, defaults", time.perf_counter() - t0, res.evaluations, None,
                 f"{res.status} at tau = {res.t_end:.0f}"])  # fmt: skip
    sims.append(res)
    # without the motion watch, so that the slow approach runs until it settles
    for tol in (1e-6, 1e-7, 1e-8):
        # rtol 1e-2 tol at most, so that the settling tolerance asked for is the one that runs
        # (steady.settle_above_noise keeps it at 10 rtol at least)
        rtol = min(1e-8, 1e-2 * tol)
        long = replace(case[3], t_max=6000.0, rtol=rtol, atol=1e-2 * rtol)
        settle = SettleOptions(classify_after=long.t_max, tol=tol)
        t0 = time.perf_counter()
        res = steady.simulate(*case[:3], long, U=U, settle=settle)
        rows.append([f"simulate, watch off, settle tol {tol:g}", time.perf_counter() - t0,
                     res.evaluations, None, f"{res.status} at tau = {res.t_end:.0f}"])  # fmt: skip
        sims.append(res)

    orbit = None
    for rtol in (1e-10, 1e-8):
        opts = orbits.OrbitOptions(rtol=rtol, atol=rtol * 1e-2)
        t0 = time.perf_counter()
        system = orbits.pipe_system(*case)
        h = orbits.hopf(system, options=opts)
        y0, T, _ = h.guess(U)
        o = orbits.shoot(system, y0, T, U, options=opts)
        rows.append([f"hopf + shoot, rtol {rtol:g}", time.perf_counter() - t0,
                     system.evaluations, o, f"{o.iterations} linearizations + {o.broyden} "
                     f"Broyden steps, trivial multiplier error {o.trivial_error:.1e}"])  # fmt: skip
        orbit = orbit or o
    # continued points: from the orbit shot at U = U_cr + 1e-3 to U, steps of at most 5e-4
    system = orbits.pipe_system(*case)
    y0, T, U_start = h.guess(h.U + 1e-3)
    start = orbits.shoot(system, y0, T, U_start)
    t0 = time.perf_counter()
    ev0 = system.evaluations
    opts = orbits.ContinuationOptions(detect=False, ds=5e-4, ds_max=5e-4)
    br = orbits.continuation(system, (U_start, U), start=start, continuation_options=opts)
    cyc = br.points[1:]  # the start is not a continued point
    wall = time.perf_counter() - t0
    note = f"{len(cyc)} points from U = {U_start:.4f}: {wall / len(cyc):.3f} s a point"
    figs = {k: cyc[-1][k] for k in steady.FIGURES}
    rows.append(["continued point", wall / len(cyc), (system.evaluations - ev0) // len(cyc),
                 figs, note])  # fmt: skip

    tight = orbits.OrbitOptions(rtol=1e-12, atol=1e-14, tol=1e-12)
    ref = orbits.shoot(system, orbit.y0, orbit.period, U, options=tight)
    b = steady.SteadyState("periodic", U=U, **ref.figures)
    for row, res in zip(rows, sims + [None] * (len(rows) - len(sims)), strict=True):
        if res is not None:
            row[3] = steady.figure_change(res, b) if res.status == "periodic" else math.inf
        else:
            figs = row[3].figures if isinstance(row[3], orbits.Orbit) else row[3]
            row[3] = steady.figure_change(steady.SteadyState("periodic", U=U, **figs), b)
    return rows, ref, h


def diagram(case) -> dict:
    """One Fig. 6 diagram by continuation (in a worker: includes its first-call costs)."""
    from hmspipe import Field, Numerics, Pattern, Pipe, orbits

    P, n = case
    t0 = time.perf_counter()
    br = orbits.continue_branch(Pipe(), Field(P=P), Pattern(n), Numerics(), U_RANGE)
    return {
        "case": case,
        "wall_s": time.perf_counter() - t0,
        "hopf": br.hopf,
        "bifurcations": [(b["kind"], b["U"], b["critical"]) for b in br.bifurcations],
        "cycles": sum(p["kind"] == "cycle" for p in br.points),
        "branches": br.branches,
        "stable_to": max(
            (p["U"] for p in br.points if p["kind"] == "cycle" and p["stable"]), default=None
        ),
    }


def _worker_init():
    warm()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--U", type=float, default=6.21, help="flow velocity near the onset")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = ap.parse_args(argv)
    missed = 0

    t_warm = warm()
    print(f"warm-up (numba cache load or compile): {t_warm:.2f} s\n")

    rows, ref, h = bench_onset(args.U)
    hd = h.to_dict()
    print(f"(a) near the onset: U = {args.U:g}, Hopf point U_cr = {hd['U']:.9f} "
          f"({hd['criticality']}, l1 = {hd['l1']:.4g}); reference orbit (rtol 1e-12): "
          f"theta_tip max {ref.figures['theta_tip_max_deg']:.6f} deg, period "
          f"{ref.period:.9f}, leading multiplier {ref.floquet.nontrivial[0]:.6f}")  # fmt: skip
    print(f"| {'method':<40} | {'wall s':>7} | {'f evals':>9} | {'error':>8} | note")
    print(f"|{'-' * 42}|{'-' * 9}|{'-' * 11}|{'-' * 10}|------")
    for name, wall, ev, err, note in rows:
        e = f"{err:8.1e}" if math.isfinite(err) else "   none "
        print(f"| {name:<40} | {wall:7.3f} | {ev:9d} | {e} | {note}")
    settled = [r for r in rows[:4] if math.isfinite(r[3])]
    sim = min(settled, key=lambda r: r[3])  # the most accurate simulate
    shots = [r for r in rows[4:] if r[3] <= sim[3]]
    shot = min(shots, key=lambda r: r[1])  # the cheapest orbit at least as accurate
    ratio = sim[1] / shot[1]
    ok = ratio >= 10
    missed += not ok
    print(f"most accurate simulate ({sim[0]}, error {sim[3]:.1e}) / cheapest orbit at least "
          f"as accurate ({shot[0]}, error {shot[3]:.1e}): {ratio:.1f}x in wall time, "
          f"{sim[2] / shot[2]:.1f}x in kernel evaluations (target >= 10x: "
          f"{'yes' if ok else 'NO'}); simulate at its defaults (no figures) / that orbit: "
          f"{rows[0][1] / shot[1]:.1f}x\n")  # fmt: skip

    t0 = time.perf_counter()
    serial = [diagram(c) for c in CASES]
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, initializer=_worker_init) as pool:
        t_ready = time.perf_counter() - t0
        parallel = list(pool.map(diagram, CASES))
    t_par = time.perf_counter() - t0
    print(f"(b) Fig. 6 by continuation, U {U_RANGE[0]:g} to {U_RANGE[1]:g}, N = 4")
    print(f"| {'case':<20} | {'U_cr':>10} | {'l1':>10} | {'cycles':>6} | {'wall s':>7} | "
          f"{'stable to U':>11} | bifurcations (kind, U, critical multiplier)")  # fmt: skip
    for r in serial:
        bifs = "; ".join(f"{k} {U:.6f} {c:.4f}" for k, U, c in r["bifurcations"] if k != "hopf")
        st = f"{r['stable_to']:.4f}" if r["stable_to"] is not None else "-"
        print(f"| {label_of(*r['case']):<20} | {r['hopf']['U']:10.6f} | {r['hopf']['l1']:10.3e} "
              f"| {r['cycles']:6d} | {r['wall_s']:7.2f} | {st:>11} | {bifs or 'none'}")  # fmt: skip
    cases = ", ".join(f"{r['wall_s']:.2f}" for r in parallel)
    print(f"whole diagram: serial {t_serial:.2f} s; on {args.workers} processes "
          f"{t_par:.2f} s (of which {t_ready:.2f} s starting the pool; "
          f"cases {cases} s)")  # fmt: skip
    for a, b in zip(serial, parallel, strict=True):
        if [x[:2] for x in a["bifurcations"]] != [x[:2] for x in b["bifurcations"]]:
            print(f"  note: {label_of(*a['case'])} differs between the serial and parallel runs")
    ok = t_par < 10.0
    missed += not ok
    print(f"target < 10 s on {args.workers} cores: {'yes' if ok else 'NO'}")
    return 1 if (args.check and missed) else 0


if __name__ == "__main__":
    raise SystemExit(main())
