"""The optimum re-checked and reported: U_cr of the optimal pipe at N + 2 and N + 4 (the
truncation of the answer), every crossing of it up to U_max (a regain or a divergence just
above U_cr), for a cycle objective the converged steady state of the optimum and of uniform
at the design's U, and the JSON and the lines `hmspipe design` prints."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..params import Field, Numerics, Pattern, Pipe
from .linear import onset
from .problem import CERTIFIED, Design

COALESCING = 1e-2  # another eigenvalue this near the critical one (relative) at U_cr


def checked(d: Design, pipe: Pipe, field_: Field, numerics: Numerics, U_max: float,
            target: float | None = None) -> dict:  # fmt: skip
    """The design as `hmspipe design --json` prints it (the module)."""
    from .. import schema
    from ..convergence import tail_estimate
    from ..stability import LinearStability

    scene = (pipe, field_)
    pipe, field_ = d.at(pipe, field_)  # the scene's, with the free parameters' optimum
    every, _, u_first, f_first, windows = onset(
        LinearStability(pipe, field_, d.pattern, numerics), U_max)  # fmt: skip
    finer = []
    for k in (2, 4):
        if numerics.modes + k <= schema.MAX_MODES:
            num = replace(numerics, modes=numerics.modes + k, quadrature=None)
            finer.append((num.modes, onset(LinearStability(pipe, field_, d.pattern, num),
                                           U_max)[2]))  # fmt: skip
    if len(finer) == 2:
        d1, d2 = abs(finer[0][1] - u_first), abs(finer[1][1] - finer[0][1])
        u_error = d1 + d2 + tail_estimate(d1, d2, finer[0][0], finer[1][0])
    else:  # no N + 4 to compare with: not estimated
        u_error = float("inf")
    doc = {
        "objective": d.objective, "U": d.U, "value": d.value,
        "U_cr": u_first, "kind": "flutter" if windows else every.kind, "frequency": f_first,
        "windows": [{"U": u, "frequency": w} for u, w in windows],
        "U_cr_error": u_error, "target": target, "cycle_stable": d.cycle_stable,
        "coefficients": [float(c) for c in d.c], "pattern": d.pattern.lam, "free": d.free,
        "phi0": pipe.phi0, "P": field_.P,
        "mean_lam": d.family.mean(d.c),
        "gradient": [float(g) for g in d.gradient],
        "constraints": [{"constraint": b.label, "value": float(v)} for b, v in d.constraints],
        "certificate": d.certificate, "active": d.multipliers, "probe": d.probe,
        "separation": _separation(pipe, field_, d.pattern, numerics, u_first, f_first),
        "baselines": d.baselines, "starts": d.starts, "evaluations": len(d.history),
        "modes": numerics.modes, "basis": numerics.basis,
        "finer": [{"modes": m, "U_cr": u} for m, u in finer],
        "crossings": [{"U": c.U, "direction": c.direction, "kind": c.kind,
                       "frequency": c.frequency} for c in every.crossings],
    }  # fmt: skip
    if d.objective != "U_cr":
        pats = (("optimum", (pipe, field_), d.pattern), ("uniform", scene, Pattern()))
        doc["steady"] = {name: _steady(*at, pat, numerics, d.U, d.objective, target)
                         for name, at, pat in pats}  # fmt: skip
    return doc


def _separation(pipe, field_, pattern, numerics, U, frequency) -> float | None:
    """|Omega' - Omega_cr| / |Omega_cr| at U_cr for the eigenvalue Omega' nearest the critical
    one (a flutter onset): near 0 where two pairs coalesce at the crossing, and U_cr is not
    differentiable there (the gradient of a simple eigenvalue does not exist)."""
    from ..stability import LinearStability

    if not frequency:
        return None
    ev = np.ravel(LinearStability(pipe, field_, pattern, numerics).eigenvalues(U))
    ev = ev[ev.imag > 0.0]
    k = int(np.argmin(np.abs(ev - 1j * frequency)))
    others = np.delete(ev, k)
    return float(np.min(np.abs(others - ev[k])) / abs(ev[k])) if others.size else None


def _steady(pipe, field_, pattern, numerics, U, figure, target) -> dict:
    """The design's figure of a pattern by hmspipe.steady (an independent path: a settled
    simulation, not the shooting the design used), converged to `target` if given."""
    from ..steady import simulate

    res = simulate(pipe, field_, pattern, replace(numerics, quadrature=None), U=U,
                   target=target, truncation=target is None)  # fmt: skip
    return {
        "status": res.status,
        figure: res.values.get(figure),
        "error_estimate": res.error_estimate,
        "modes": res.modes_used,
    }


def public(doc: dict) -> dict:
    """A checked() design without its optimizer history (the JSON and the store's report)."""
    return {k: v for k, v in doc.items() if k != "history"}


def described(doc: dict) -> list[str]:
    """The lines `hmspipe design` prints for a checked() design."""
    base = doc["baselines"]
    n, u_n = base["best_power"]["n"], base["best_power"]["U_cr"]
    k = len(doc["coefficients"])
    if doc["objective"] == "U_cr":
        u0 = base["uniform"]["value"]
        lines = [f"best U_cr = {doc['U_cr']:.7f} ({doc['kind']}, frequency "
                 f"{doc['frequency']:.5g}) with {k} Bernstein coefficients",
                 f"  {100.0 * (doc['U_cr'] / u0 - 1.0):+.3f} % over uniform ({u0:.7f}), "
                 f"{100.0 * (doc['U_cr'] / u_n - 1.0):+.4f} % over the best 1 - s^n "
                 f"(n = {n:g}: {u_n:.7f})"]  # fmt: skip
    else:
        v0 = base["uniform"]["value"]
        lines = [f"least {doc['objective']} at U = {doc['U']:g}: {doc['value']:.6g} with {k} "
                 f"Bernstein coefficients ({100.0 * (doc['value'] / v0 - 1.0):+.2f} % against "
                 f"uniform's {v0:.6g}); U_cr = {doc['U_cr']:.7f} ({doc['kind']})"]  # fmt: skip
    lines.append("  coefficients " + ", ".join(f"{c:.4f}" for c in doc["coefficients"])
                 + f" (mean lam {doc['mean_lam']:.4f})")  # fmt: skip
    if doc.get("free"):
        lines.append("  free parameters at the optimum: " + ", ".join(
            f"{k} = {v:.6g}" for k, v in doc["free"].items())
            + " (the baselines at the scene's values)")  # fmt: skip
    for c in doc["constraints"]:
        lines.append(f"  constraint {c['constraint']}: {c['value']:.7g}")
    act = ", ".join(f"{k} ({v:.3g})" for k, v in doc["active"].items()) or "none"
    lines.append(f"  certificate: KKT residual {doc['certificate']:.1e}; active (multiplier): "
                 f"{act}")  # fmt: skip
    if not doc["certificate"] <= CERTIFIED:
        sep = doc.get("separation")
        why = (f"two flutter pairs coalesce at the crossing (the nearest eigenvalue "
               f"{sep:.1e} away, relative), where U_cr has no gradient and no KKT point "
               "exists" if sep is not None and sep < COALESCING else
               "U_cr is not smooth there (a second loss of stability is born near U_cr, or "
               "two modes cross together)")  # fmt: skip
        lines.append(f"  NOT CERTIFIED: the KKT residual is above {CERTIFIED:g}; {why}; the "
                     "value is the best the optimizer saw")  # fmt: skip
        pr = doc.get("probe")
        if pr and pr["evaluated"]:
            lines.append(f"  probed instead: {pr['evaluated']} feasible steps (of "
                         f"{pr['directions']} random directions, {pr['steps'][-1]:g} to "
                         f"{pr['steps'][0]:g} of each range) raise U_cr by at most "
                         f"{pr['best_gain']:.1e} ({pr['relative_gain']:.1e} relative)"
                         + (": none raises it" if pr["best_gain"] <= 0 else ""))  # fmt: skip
    lines.append("  U_cr at finer N: " + (", ".join(
        f"N = {f['modes']}: {f['U_cr']:.7f}" for f in doc["finer"]) or "none (N at its cap)")
        + f" (estimated error {doc['U_cr_error']:.1e})")  # fmt: skip
    if doc.get("stages"):
        lines.append("  converged in N: " + ", ".join(
            f"N = {st['modes']}: {st['value']:.7g} (estimate {st['estimate']:.1e})"
            for st in doc["stages"]))  # fmt: skip
    for name, st in doc.get("steady", {}).items():
        est, value = st["error_estimate"], st[doc["objective"]]
        lines.append(f"  steady state of the {name} at U = {doc['U']:g} (hmspipe.steady, N = "
                     f"{st['modes']}): {st['status']}"
                     + (f", {doc['objective']} = {value:.6g}" if value is not None else "")
                     + (f" (estimated error {est:.1e})" if est is not None else ""))  # fmt: skip
    if doc.get("cycle_stable") is False:
        lines.append(f"  NOTE: the optimum's cycle at U = {doc['U']:g} is unstable (a hard "
                     "onset's branch): the pipe settles elsewhere; see its steady "
                     "state")  # fmt: skip
    stages, target = doc.get("stages"), doc.get("target")
    if stages and target is not None and not stages[-1]["estimate"] <= target * abs(
            stages[-1]["value"]):  # fmt: skip
        lines.append(f"  NOT CONVERGED: the target {target:g} was not met up to N = "
                     f"{stages[-1]['modes']}")  # fmt: skip
    lines.append(f"  {len(doc['starts'])} starts, {doc['evaluations']} evaluations; their ends: "
                 + ", ".join(f"{st['value']:.7g}" + ("" if st["feasible"] else " (infeasible)")
                             for st in doc["starts"]))  # fmt: skip
    if doc.get("windows"):
        lines.append("  NOTE: a window of flutter thinner than the U_cr scan's step opens at U = "
                     + ", ".join(f"{w['U']:.7f}" for w in doc["windows"])
                     + f" (found by the growth maxima); U_cr is its loss, the scan's crossing "
                     f"{doc['crossings'][0]['U']:.7f} comes after")  # fmt: skip
    later = doc["crossings"][1:]
    if later:
        lines.append("  NOTE: the optimal pipe crosses again above U_cr: " + ", ".join(
            f"{c['direction']} ({c['kind']}) at {c['U']:.5f}" for c in later))  # fmt: skip
    return lines


def lam_on(doc: dict, s) -> np.ndarray:
    """lam(s) of a checked design at the points s."""
    return Pattern(lam=doc["pattern"]).values(np.asarray(s, dtype=float))
