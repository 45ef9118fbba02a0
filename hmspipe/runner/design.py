"""A design study: hmspipe.design's optimum at each number of coefficients asked for (each
converged to the target when there is one), checked, with the eigenvalue loci of the best
optimum and of the baselines, and the store of it all (`hmspipe design -o`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..params import Field, Numerics, Pattern, Pipe

LOCI_POINTS = 61  # U values of the loci, 0 to LOCI_REACH U_cr
LOCI_REACH = 1.3
LOCI_MODES = 4  # the lowest eigenvalues (upper half plane) kept per U
S_POINTS = 201


@dataclass
class Study:
    """Designs at each count of coefficients, their checks and the loci."""

    docs: list
    loci: dict = field(default_factory=dict)
    best_power_n: float = 5.0
    inputs: dict = field(default_factory=dict)

    def dataset(self):
        from ..design.report import lam_on
        from ..store import design_dataset

        s = np.linspace(0.0, 1.0, S_POINTS)
        lams = np.array([lam_on(d, s) for d in self.docs])
        return design_dataset(self.docs, lams, self.loci, s,
                              Pattern(self.best_power_n).values(s), self.inputs)  # fmt: skip


def study(pipe: Pipe, field_: Field, numerics: Numerics, counts, *, target=None, U_max=40.0,
          loci: bool = False, progress=None, **kw) -> Study:  # fmt: skip
    """optimize (or converged, with a target) at each count in `counts`; every optimum
    checked (design.checked); loci of the best one, uniform and the best 1 - s^n if asked."""
    from ..design import checked, converged, optimize

    docs = []
    for k in counts:
        if target is not None:
            d, stages = converged(pipe, field_, numerics, k, target, U_max=U_max,
                                  progress=progress, **kw)  # fmt: skip
            num = _at(numerics, d, stages)
        else:
            d, stages, num = optimize(pipe, field_, numerics, k, U_max=U_max, progress=progress,
                                      **kw), [], numerics  # fmt: skip
        doc = checked(d, pipe, field_, num, U_max, target)
        doc["stages"] = [{"modes": m, "value": v, "estimate": e} for m, v, e in stages]
        doc["history"] = [(v, cons, [float(x) for x in c]) for v, cons, c in d.history]
        docs.append(doc)
    n_best = docs[0]["baselines"]["best_power"]["n"]
    out = Study(docs=docs, best_power_n=n_best, inputs={
        "pipe": pipe.__dict__, "P": field_.P, "angle": field_.angle, "counts": list(counts),
        "target": target, "U_max": U_max} | {k: v for k, v in kw.items() if k != "bounds"}
        | {"bounds": [b.label for b in kw.get("bounds", ())]})  # fmt: skip
    if loci:
        best = max(docs, key=lambda d: d["U_cr"] if d["objective"] == "U_cr" else -d["value"])
        num = numerics if target is None else _modes(numerics, best["modes"])
        top = LOCI_REACH * max(best["U_cr"], 1e-3)
        U = np.linspace(0.0, top, LOCI_POINTS)
        for name, pat in (("optimum", Pattern(lam=best["pattern"])), ("uniform", Pattern()),
                          (f"1 - s^{n_best:g}", Pattern(n_best))):  # fmt: skip
            out.loci[name] = (U, _loci(pipe, field_, pat, num, U))
    return out


def _at(numerics, d, stages) -> Numerics:
    from ..convergence import target_numerics

    return _modes(target_numerics(numerics), stages[-1][0])


def _modes(numerics, n) -> Numerics:
    from dataclasses import replace

    from ..convergence import target_numerics

    return replace(target_numerics(numerics), modes=int(n), quadrature=None)


def _loci(pipe, field_, pattern, numerics, U) -> np.ndarray:
    """The LOCI_MODES eigenvalues of lowest frequency Im(Omega) > 0 at each U (the flutter
    modes; the real ones of overdamped motion left out)."""
    from ..stability import LinearStability

    ls = LinearStability(pipe, field_, pattern, numerics)
    out = np.full((U.size, LOCI_MODES), np.nan + 0j)
    for i, u in enumerate(U):
        ev = ls.eigenvalues(float(u))
        ev = ev[ev.imag > 0.0]
        ev = ev[np.argsort(ev.imag)][:LOCI_MODES]
        out[i, : ev.size] = ev
    return out
