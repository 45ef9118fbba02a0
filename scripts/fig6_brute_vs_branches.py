"""Every brute-force periodic point of the Fig. 6 scene on a continued stable branch (issue 12).

    .venv/bin/python scripts/fig6_brute_vs_branches.py [--store out/fig6.h5] [--workers 2]
                                                       [--tol 1e-5] [--out FILE.md]

1. Brute force: `hmspipe sweep configs/fig6.yaml` (uniform and n = 5, P = 0 and 40, U 6 to
   16 in 41 steps, N = 4; each case integrated from a 1 degree first-mode start until it
   settles) into --store, reused if it is already there.
2. Continuation: hmspipe.orbits.continue_branch for each (P, n) of the scene over the same
   U range: the hanging state, the Hopf point, the cycles off it, their bifurcations.
3. For each brute-force case with status `periodic`, the continued cycle branches are read
   at its U: for every pair of consecutive cycle points whose U brackets it, the state and
   period are interpolated and the orbit shot at exactly that U (Newton at fixed U, the
   branch's own solver). The orbit whose tip-rotation maximum is nearest the brute-force
   one is taken; the point passes when that orbit is stable (every nontrivial multiplier
   inside the unit circle), was reached from a stable stretch of the branch, and the
   maximum tip rotation and the period agree with the brute force to --tol (relative).
4. The cases that are not periodic are listed with what the branches show at their U
   (stable cycle, unstable cycle and the bifurcation that made it so, no cycle).
5. Where the brute force depends on the direction of the sweep (the uniform pipe at
   P = 40 beyond its torus bifurcation), a warm-started sweep up and down over U 14.5 to 16
   is tabulated, for its jumps to be read against the folds of the continued branches.

The brute-force settling tolerance is 1e-6 (cycle to cycle), so the comparison measures
both methods' errors: agreement to 1e-5 says they found the same attractor.
Exit status 1 if a periodic point is off every stable branch.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

TOP = Path(__file__).resolve().parents[1]
SCENE = TOP / "configs" / "fig6.yaml"


def label_of(P, n) -> str:
    return f"{'uniform' if n is None else f'n = {n:g}'}, P = {P:g}"


def brute_force(store: Path, workers: int):
    """{(P, n): [(U, status, period, theta_tip_max_deg, reason), ...]} from the scene's store."""
    from hmspipe.store import open_store

    if not store.exists():
        store.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        cli = Path(sys.executable).parent / "hmspipe"
        subprocess.run([str(cli), "sweep", str(SCENE), "-o", str(store),
                        "--workers", str(workers), "--quiet"], check=True)  # fmt: skip
        print(f"brute force: {time.perf_counter() - t0:.1f} s")
    ds = open_store(store)
    out = {}
    for P in ds["P"].values:
        for n in ds["n"].values:
            key = (float(P), None if math.isinf(n) else float(n))
            rows = []
            for U in ds["U"].values:
                c = ds.sel(U=U, P=P, n=n)
                rows.append((float(U), str(c["status"].values), float(c["period"].values),
                             float(c["theta_tip_max_deg"].values),
                             str(c["reason"].values) if "reason" in c else ""))  # fmt: skip
            out[key] = rows
    return out


def _read(row, found, tol):
    """Fill row with the orbits found at its U and, for a periodic case, the nearest one."""
    U, amp_bf, T_bf = row["U"], row["amp_bf"], row["T_bf"]
    row["orbits"] = [(bid, st, o.stable, o.figures["theta_tip_max_deg"], o.period,
                      o.floquet.max_modulus) for bid, st, o in found]  # fmt: skip
    if row["status"] != "periodic":
        return
    if not found:
        row.update(ok=False, d_amp=math.nan, d_T=math.nan, stable=False, branch=None)
        return
    bid, _, o = min(found, key=lambda f: abs(f[2].figures["theta_tip_max_deg"] / amp_bf - 1)
                    + abs(f[2].period / T_bf - 1))  # fmt: skip
    d_amp = abs(o.figures["theta_tip_max_deg"] / amp_bf - 1.0)
    d_T = abs(o.period / T_bf - 1.0)
    row.update(branch=bid, d_amp=d_amp, d_T=d_T, stable=o.stable,
               ok=bool(o.stable and d_amp <= tol and d_T <= tol), U=U)  # fmt: skip


def _cycles_at(diagrams, system, U):
    """cycles_at over several continuations, each orbit labelled by where its branch came
    from (branch numbers restart in every continuation)."""
    return [(f"{label}, branch {bid}", st, o) for label, d in diagrams
            for bid, st, o in d.cycles_at(system, U)]  # fmt: skip


def check_case(args):
    """Continue one (P, n) from its Hopf point and read every brute-force case of it off
    the branches; a periodic case found on none of them starts a branch of its own
    (continued both ways from its brute-force cycle), and is read again."""
    from hmspipe import Field, Numerics, Pattern, Pipe, orbits, simulate

    (P, n), rows, tol, U_range = args
    t0 = time.perf_counter()
    pipe, field, pattern = Pipe(beta=0.142, gamma=18.9, alpha=0.0018), Field(P=P), Pattern(n)
    num = Numerics(modes=4)
    diagrams = [("off the Hopf point", orbits.continue_branch(pipe, field, pattern, num,
                                                            U_range))]  # fmt: skip
    t_cont = time.perf_counter() - t0
    system = orbits.pipe_system(pipe, field, pattern, num)
    results = []
    for U, status, T_bf, amp_bf, reason in rows:
        row = {"U": U, "status": status, "T_bf": T_bf, "amp_bf": amp_bf, "reason": reason}
        _read(row, _cycles_at(diagrams[:1], system, U), tol)
        results.append(row)
    extra = []
    for row in results:
        if row["status"] != "periodic" or row["ok"]:
            continue
        found = _cycles_at(diagrams[1:], system, row["U"])
        if not any(o.stable and abs(o.period / row["T_bf"] - 1) <= tol for _, _, o in found):
            start = simulate(pipe, field, pattern, num, U=row["U"], truncation=False)
            for end in U_range:
                try:
                    br = orbits.continue_branch(pipe, field, pattern, num, (row["U"], end),
                                                start=start)  # fmt: skip
                except orbits.OrbitError as exc:
                    extra.append((row["U"], end, None, str(exc)))
                    continue
                diagrams.append((f"from U = {row['U']:g} towards {end:g}", br))
                extra.append((row["U"], end, br, ""))
    for row in results:
        if row["status"] == "periodic" and row["ok"]:
            continue
        found = _cycles_at(diagrams, system, row["U"])
        _read(row, found, tol)
    bifs = [(b["kind"], b["U"]) for _, d in diagrams for b in d.bifurcations
            if b["kind"] != "hopf"]  # fmt: skip
    side = []
    for U0, end, br, err in extra:
        if br is None:
            side.append(f"from U = {U0:g} towards {end:g}: {err}")
            continue
        cyc = [p["U"] for p in br.points if p["kind"] == orbits.CYCLE]
        kinds = ", ".join(f"{b['kind']} at U = {b['U']:.5f}" for b in br.bifurcations) or "none"
        side.append(f"from the brute-force cycle at U = {U0:g} towards {end:g}: U "
                    f"{min(cyc):.4f} to {max(cyc):.4f}, {len(cyc)} points; bifurcations: "
                    f"{kinds}; stop: {br.branches[0]['stop']}")  # fmt: skip
    return {"case": (P, n), "hopf": diagrams[0][1].hopf, "bifurcations": bifs,
            "rows": results, "side": side, "t_cont": t_cont,
            "wall": time.perf_counter() - t0}  # fmt: skip


BOTH_SCENE = """name: fig6_both_directions
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.0018}
field: {P: 40}
numerics: {modes: 4}
sweep:
  U: 14.5:16:13
continuation: {direction: both}
outputs: [envelope]
"""


def both_directions(folder: Path, workers: int) -> list[str]:
    """The uniform pipe at P = 40 beyond its torus bifurcation, swept up and down with warm
    starts (continuation: {direction: both}): the table of both, for the folds to be read
    against."""
    from hmspipe.store import open_store

    scene, store = folder / "fig6_both.yaml", folder / "fig6_both.h5"
    if not store.exists():
        scene.write_text(BOTH_SCENE)
        cli = Path(sys.executable).parent / "hmspipe"
        subprocess.run([str(cli), "sweep", str(scene), "-o", str(store), "--workers",
                        str(workers), "--quiet"], check=True)  # fmt: skip
    ds = open_store(store)
    lines = ["## Uniform, P = 40, swept up and down (warm starts)", "",
             "`continuation: {direction: both}` over U 14.5 to 16 (step 0.125): each U starts "
             "from the state the previous one ended in.", "",
             "| U | up: status | maxima | tip max | period | down: status | maxima | tip max "
             "| period |", "|---" * 9 + "|"]  # fmt: skip

    def cells(c):
        T = float(c["period"].values)
        return (f"{c['status'].values} | {int(c['multiplicity'].values)} | "
                f"{float(c['theta_tip_max_deg'].values):.4f} | "
                + ("-" if math.isnan(T) else f"{T:.5f}"))  # fmt: skip

    for U in ds["U"].values:
        up, down = ds.sel(U=U, direction="up"), ds.sel(U=U, direction="down")
        lines.append(f"| {U:.3f} | {cells(up)} | {cells(down)} |")
    return lines + [""]


def _what_branches_show(row, bifs) -> str:
    if not row["orbits"]:
        return "no cycle on the continued branches at this U"
    parts = []
    for bid, _stretch, stable, amp, T, mod in row["orbits"]:
        word = "stable" if stable else f"unstable (|multiplier| {mod:.4f})"
        parts.append(f"{bid}: {word} cycle, tip max {amp:.4f} deg, period {T:.6f}")
    below = [f"{k} at U = {u:.4f}" for k, u in bifs if u <= row["U"]]
    if below:
        parts.append("after " + ", ".join(below))
    return "; ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default="out/fig6_brute.h5")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tol", type=float, default=1e-5)
    ap.add_argument("--out", default=None, help="also write the report (Markdown) here")
    a = ap.parse_args(argv)
    bf = brute_force(Path(a.store), a.workers)
    U_all = [r[0] for rows in bf.values() for r in rows]
    U_range = (min(U_all), max(U_all))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as pool:
        res = list(pool.map(check_case, [(k, v, a.tol, U_range) for k, v in bf.items()]))
    lines = [f"# Fig. 6: brute force against continuation (tolerance {a.tol:g})", "",
             "Generated by `scripts/fig6_brute_vs_branches.py` (N = 4, configs/fig6.yaml; "
             f"continuation and readings {time.perf_counter() - t0:.1f} s on {a.workers} "
             "processes).", ""]  # fmt: skip
    n_per, n_ok = 0, 0
    for r in res:
        P, n = r["case"]
        per = [x for x in r["rows"] if x["status"] == "periodic"]
        ok = [x for x in per if x["ok"]]
        n_per, n_ok = n_per + len(per), n_ok + len(ok)
        worst_a = max((x["d_amp"] for x in per), default=math.nan)
        worst_T = max((x["d_T"] for x in per), default=math.nan)
        bifs = ", ".join(f"{k} at U = {u:.5f}" for k, u in r["bifurcations"]) or "none"
        lines += [f"## {label_of(P, n)}", "",
                  f"Hopf point U = {r['hopf']['U']:.7f} ({r['hopf']['criticality']}); "
                  f"bifurcations on the cycles: {bifs}. Continuation {r['t_cont']:.2f} s.", "",
                  f"{len(ok)} of {len(per)} periodic brute-force points on a stable continued "
                  f"branch; largest relative differences: tip max {worst_a:.1e}, period "
                  f"{worst_T:.1e}.", ""]  # fmt: skip
        if r["side"]:
            lines += ["Branches continued from brute-force cycles found on no branch off the Hopf "
                      "point:", ""] + [f"- {x}" for x in r["side"]] + [""]  # fmt: skip
        bad = [x for x in per if not x["ok"]]
        for x in bad:
            lines.append(
                f"- OFF: U = {x['U']:.4f}: tip max {x['amp_bf']:.6f}, period "
                f"{x['T_bf']:.6f}: {_what_branches_show(x, r['bifurcations'])}"
            )
        other = [x for x in r["rows"] if x["status"] != "periodic"]
        if other:
            lines += ["", "Not periodic in the brute force:", ""]
            for x in other:
                if x["status"] in ("stable", "static") and not x["orbits"]:
                    continue
                lines.append(
                    f"- U = {x['U']:.4f} `{x['status']}` ({x['reason']}): "
                    f"{_what_branches_show(x, r['bifurcations'])}"
                )
            quiet = [x["U"] for x in other if x["status"] in ("stable", "static")
                     and not x["orbits"]]  # fmt: skip
            if quiet:
                lines.append(
                    f"- U = {min(quiet):.2f} to {max(quiet):.2f}: at rest, "
                    "and no cycle on the branches (below the Hopf point)"
                )
        lines.append("")
    lines.append(f"**{n_ok} of {n_per} periodic brute-force points lie on a stable continued "
                 f"branch to {a.tol:g}.**")  # fmt: skip
    lines += [""] + both_directions(Path(a.store).parent, a.workers)
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(text)
    return 0 if n_ok == n_per else 1


if __name__ == "__main__":
    sys.exit(main())
