"""What the commands print: the text of a steady state, a U_cr map, eigenvalue loci, branches,
boundaries and a sweep's summary (hmspipe.cli calls these; no physics here)."""

from __future__ import annotations

import math

from . import schema
from .config import case_objects


def describe_branches(br) -> str:
    def err(v) -> str:
        return "" if v is None else (" (changes kind with N)" if math.isinf(v) else
                                     f" +- {v:.1e}")  # fmt: skip

    lines = []
    h = br.hopf
    if h:
        l1 = h.get("l1", float("nan"))
        lines.append(f"Hopf point at U = {h['U']:.7f}{err(h.get('U_error'))}, frequency "
                     f"{h['frequency']:.6f}, {h.get('criticality', '')} "
                     f"(l1 = {l1:.3g})")  # fmt: skip
    tr = br.truncation or {}
    for b in br.branches:
        if b["origin"].startswith("deflected"):  # a buckled pipe: not the hanging state
            pts = br.branch_points(b["id"])
            ends = " to ".join(f"{p['theta_tip_max_deg']:.3f} deg at U = {p['U']:g}"
                               for p in (pts[0], pts[-1]))  # fmt: skip
            lines.append(f"branch {b['id']}: from the {b['origin']}, {b['stop']}; tip "
                         f"rotation {ends}")  # fmt: skip
        elif not b["stop"].startswith(("reached U", "left the U range")):
            lines.append(f"branch {b['id']} ({b['kind']}s from the {b['origin']}) ended: "
                         f"{b['stop']}")  # fmt: skip
    for b in br.bifurcations:
        text = f"{b['kind']:>16s} at U = {b['U']:.6f}"
        if b.get("status") == "vanishing":
            text += (f": VANISHING at N = {tr['modes'][-1]} (an artefact of N = {br.modes}; "
                     f"there {b.get('instead', '')})")  # fmt: skip
        else:
            text += err(b.get("U_error"))
        lines.append(text + f" (branch {b.get('branch', 0)})")
    for b in tr.get("vanished", []):
        lines.append(f"{b['kind']:>16s} at U = {b['U']:.6f} at N = {b['modes']} only: VANISHING "
                     f"at N = {br.modes} (there {b['instead']})")  # fmt: skip
    unsought = [n for n in tr.get("modes", [])[:-1] if n not in tr.get("vanished_searched", [])]
    if tr.get("target") is not None and unsought:
        lines.append(f"the runs at N = {', '.join(map(str, unsought))} check this run's "
                     "cycles and bifurcations (one only they have is not sought)")  # fmt: skip
    for note in tr.get("checks_failed", []):
        lines.append(note)
    n_st = sum(bool(p.get("stable")) for p in br.points)
    lines.append(f"{len(br.points)} points on {len(br.branches)} branches ({n_st} stable), "
                 f"{br.wall_s:.2f} s")  # fmt: skip
    if n_st == 0 and br.points:
        lines.append("nothing stable on these branches: the motion is elsewhere ('hmspipe "
                     "stability' says how the hanging state is lost, 'hmspipe simulate' "
                     "integrates the motion)")  # fmt: skip
    if tr:
        modes = ", ".join(str(m) for m in tr["modes"])
        lines.append(f"truncation estimate (largest, relative; runs at N = {modes}): "
                     f"{tr['estimate']:.2e}")  # fmt: skip
        if tr.get("target") is not None and not tr["met"]:
            lines.append(f"NOT CONVERGED: the target {tr['target']:g} was not met up to "
                         f"N = {br.modes}" + (f" ({tr['stopped']})" if tr.get("stopped")
                                              else ""))  # fmt: skip
        elif (words := schema.not_converged(tr["estimate"], br.modes)) is not None:
            lines.append(words)
    return "\n".join(lines)


def sweep_summary(summary: dict) -> str:
    counts = ", ".join(f"{v} {k}" for k, v in sorted(summary["counts"].items())) or "none"
    state = "complete" if summary["complete"] else "incomplete (--resume to finish)"
    what = (f"{summary['cases']} cases ({summary['computed']} computed in this run): "
            f"{counts}" if summary.get("unit", "cases") == "cases" else counts)  # fmt: skip
    text = f"{what}; {summary['wall_s']:.1f} s; store {summary['store']} {state}"
    if summary.get("lost"):
        from .runner import MAX_ATTEMPTS

        text += (f"\n{summary['lost']} tasks lost their worker {MAX_ATTEMPTS} times and were "
                 "not recorded; --resume runs them again")  # fmt: skip
    if summary.get("truncation_max") is not None:
        runs = "N - 4, N - 2, N at each case's N" if summary.get("target") else "N, N + 2, N + 4"
        text += f"\nlargest modal truncation estimate of the figures (from {runs}): "
        text += f"{summary['truncation_max']:.2e}"
        if (words := schema.not_converged(summary["truncation_max"])) is not None:
            text += f"\n{words}"
    if summary.get("ucr_truncation_max") is not None:
        how = "the tail of the target's N" if summary.get("target") else "N against 2N"
        text += (f"\nlargest truncation estimate of U_cr (relative; {how}): "
                 f"{summary['ucr_truncation_max']:.2e}")  # fmt: skip
        if (words := schema.not_converged(summary["ucr_truncation_max"])) is not None:
            text += f"\n{words}"
    return text


def describe_steady(res, target: float | None = None) -> str:
    head = f"{res.status}" + (f" ({res.reason})" if res.reason else "")
    lines = [head]
    if res.status in ("periodic", "not_settled") and res.period is not None:
        lines.append(f"  period                 {res.period:.6f}")
    if res.theta_tip_max_deg is not None:
        lines += [
            f"  tip rotation (deg)     max {res.theta_tip_max_deg:+.5f}   "
            f"min {res.theta_tip_min_deg:+.5f}",
            f"  eta = y(1)             max {res.eta_tip_max:+.6f}   min {res.eta_tip_min:+.6f}",
            f"  zeta = x(1) - 1        max {res.zeta_tip_max:+.6f}   min {res.zeta_tip_min:+.6f}",
            f"  stress sigma           max {res.sigma_max:+.5f}   min {res.sigma_min:+.5f}",
        ]  # fmt: skip
    if res.truncation_error is not None:
        lines.append(
            f"  modal truncation       {res.truncation_error:.2e} (figures at N = {res.modes}, "
            f"estimated from {'N - 4, N - 2, N' if target else 'N, N + 2, N + 4'})"
        )
    if res.error_estimate is not None:
        lines.append(f"  error estimate         {res.error_estimate:.2e} (relative)")
    if (words := schema.not_converged(res.error_estimate, res.modes)) is not None:
        lines.append(f"  {words}")
    err = res.settle_error if res.settle_error is not None else float("nan")
    if res.steps == 0 and res.t_end == 0:
        return "\n".join(lines + [f"  not integrated, {res.wall_s:.3f} s"])
    lines.append(
        f"  {res.integrator}: {res.steps} steps ({res.rejected} rejected), tau = {res.t_end:.4g}, "
        f"settle error {err:.1e}, {res.wall_s:.3f} s"
    )
    return "\n".join(lines)


def describe(
    config: dict, modes: int | None = None, basis: str | None = None, varying: str | None = None
) -> str:
    """One line of a scene's pipe, field, pattern and discretization; `varying` names the
    parameter a command runs over (a boundary's q), whose scene value would mislead."""
    num = config["numerics"]
    lam = "1 - s^n" if varying == "n" else case_objects(config, {})[2].label
    return (f"{describe_pipe(config, varying)}, lam = {lam}, N = {modes or num['modes']} "
            f"({basis or num['basis']}, {num['roots']} roots)")  # fmt: skip


def describe_pipe(config: dict, varying: str | None = None) -> str:
    """The pipe and the field of a scene, without its pattern and discretization (and
    without the parameter named `varying`)."""
    p, f = config["pipe"], config["field"]
    values = [(k, p[k]) for k in ("beta", "gamma", "alpha", "phi0")] + [("P", f["P"])]
    return ", ".join(f"{k} {v:g}" for k, v in values if k != varying)


def map_text(ds) -> str:
    """A row per case: its parameters, the first crossing (U_cr, frequency, kind) and how many
    crossings (losses and regains) its U range has."""
    names = list(ds.U_cr.dims)
    lines = ["  ".join(f"{k:>10}" for k in names)
             + f"  {'U_cr':>11}  {'frequency':>10}  {'kind':<10}  crossings"]  # fmt: skip
    table = ds[["U_cr", "frequency", "kind", "crossings"]].to_dataframe().reset_index()
    for row in table.itertuples(index=False):
        vals = "  ".join(f"{getattr(row, k):>10.5g}" for k in names)
        lines.append(f"{vals}  {row.U_cr:>11.6f}  {row.frequency:>10.4f}  {row.kind:<10}  "
                     f"{row.crossings}")  # fmt: skip
    return "\n".join(lines)


def loci_text(ds) -> str:
    import numpy as np

    U = ds.U.values
    pick = np.unique(np.linspace(0, U.size - 1, min(U.size, 11)).astype(int))
    modes = ds.mode.values[: min(4, ds.mode.size)]
    lines = [f"{'U':>8}  " + "  ".join(f"{'Omega_' + str(m):>22}" for m in modes)]
    for i in pick:
        cells = [
            f"{ds.Omega_real.values[i, m - 1]:+10.4f}{ds.Omega_imag.values[i, m - 1]:+10.4f}j"
            for m in modes
        ]
        lines.append(f"{U[i]:8.3f}  " + "  ".join(f"{c:>22}" for c in cells))
    return "\n".join(lines)


CURVE_NAMES = {
    "flutter": "Hopf (flutter)",
    "divergence": "fold (divergence)",
    "cycle_fold": "folds of cycles (the edge of hard flutter)",
}


def _special_errors(sp: dict) -> tuple[str, str, str]:
    """A special point's truncation error as text: its changes of U and of q at N + 2, or a
    note that it is not there (a truncation artefact, or moved far); '' where none."""
    dU, dq = sp.get("U_error", math.nan), sp.get("q_error", math.nan)
    if dU == math.inf:
        return (
            "",
            "",
            "; not found at N + 2: not converged (raise --modes, or let the target set N)",
        )
    if not math.isfinite(dU):
        return "", "", ""
    return f" +- {dU:.1e}", f" +- {dq:.1e}", ""


def describe_boundaries(b, at) -> str:
    from .boundary import CYCLE_FOLD_CURVE, HOPF_CURVE

    lines = [f"{len(b.curves)} boundary curves in (U, {b.q}) over {b.q} = {b.q_range[0]:g} to "
             f"{b.q_range[1]:g}, {b.wall_s:.2f} s"]  # fmt: skip
    for k, c in enumerate(b.curves):
        lines.append(f"curve {k}: {CURVE_NAMES[c.kind]}, {len(c.points)} points; ends: {c.stop}")
        if c.kind == CYCLE_FOLD_CURVE:
            lost = [p for p in c.points if p.U_error == math.inf]
            if lost:
                lines.append(
                    f"  at {b.q} = {min(p.q for p in lost):.6g} to "
                    f"{max(p.q for p in lost):.6g} the fold is not found at N + 2: "
                    "not converged there (raise --modes, or let the target set N)"
                )
        for sp in c.special:
            l1 = f", l1 = {sp['l1']:.2g}" if math.isfinite(sp.get("l1", math.nan)) else ""
            if math.isfinite(sp.get("l2", math.nan)):
                l1 += f", l2 = {sp['l2']:.4g} +- {sp['l2_error']:.1g}"
            eU, eq, note = _special_errors(sp)
            lines.append(f"  {sp['kind']:>18s} at U = {sp['U']:.6f}{eU}, {b.q} = {sp['q']:.6g}"
                         f"{eq}, frequency {sp['omega']:.5g}{l1}{note}")  # fmt: skip
            if sp.get("cycle_folds"):
                lines.append(f"  {'':>18s} no folds of cycles: {sp['cycle_folds']}")
    for qk in at:
        found = []
        for c in b.curves:
            if c.kind == CYCLE_FOLD_CURVE:
                for p in c.at_q(qk):
                    err = f" +- {p.U_error:.1e}" if math.isfinite(p.U_error) else (
                        " (not found at N + 2)" if p.U_error == math.inf else "")  # fmt: skip
                    found.append((p.U, f"  U = {p.U:.7f}{err}: fold of cycles, the edge of "
                                       "hard flutter: from here to the Hopf point a stable "
                                       "cycle coexists with the stable hanging state (tip "
                                       f"rotation {p.amplitude:.4g} deg at the fold)"))  # fmt: skip
                continue
            for p in c.at_q(qk):
                side = "bounds the stable state" if p.unstable == 0 else (
                    f"{p.unstable} other eigenvalues unstable")  # fmt: skip
                onset = ""
                if c.kind == HOPF_CURVE and math.isfinite(p.l1):
                    onset = ", soft (l1 < 0)" if p.l1 < 0 else ", hard (l1 > 0)"
                err = f" +- {p.U_error:.1e}" if math.isfinite(p.U_error) else ""
                found.append((p.U, f"  U = {p.U:.7f}{err}: {p.direction}, {c.kind}, frequency "
                                   f"{p.omega:.5g}{onset}; {side}"))  # fmt: skip
        folds = sum(c.kind == CYCLE_FOLD_CURVE and bool(c.at_q(qk)) for c in b.curves)
        lines.append(f"{b.q} = {qk:g}: {len(found) - folds} crossings"
                     + (f", {folds} fold of cycles" if folds else ""))  # fmt: skip
        lines += [t for _, t in sorted(found)]
    return "\n".join(lines)
