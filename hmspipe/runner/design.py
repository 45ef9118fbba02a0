"""A design study: hmspipe.design's optimum at each number of coefficients asked for (each
converged to the target when there is one), checked, with the eigenvalue loci of the best
optimum and of the baselines (uniform, 1 - s^5, the best 1 - s^n), their post-flutter
steady states over U (the paper's Fig. 6 line, hmspipe.steady) if asked, and the store of
it all (`hmspipe design -o`)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..params import Field, Numerics, Pattern, Pipe

LOCI_POINTS = 61  # U values of the loci, 0 to LOCI_REACH U_cr
LOCI_REACH = 1.3
LOCI_MODES = 4  # the lowest eigenvalues (upper half plane) kept per U
S_POINTS = 201
POST_POINTS = 200  # flows of the post-flutter lines at most
POST_FIGURES = ("theta_tip_max_deg", "sigma_max", "period")


@dataclass
class Study:
    """Designs at each count of coefficients, their checks and the loci."""

    docs: list
    loci: dict = field(default_factory=dict)
    post: dict = field(default_factory=dict)  # pattern name -> [SteadyState per U]
    post_U: np.ndarray | None = None
    best_power_n: float = 5.0
    inputs: dict = field(default_factory=dict)

    def dataset(self):
        from ..design.report import lam_on
        from ..store import design_dataset

        s = np.linspace(0.0, 1.0, S_POINTS)
        lams = np.array([lam_on(d, s) for d in self.docs])
        post = None
        if self.post:
            post = (self.post_U, {name: {k: np.array([_number(r.values.get(k)) for r in runs],
                                                       dtype=float) for k in POST_FIGURES}
                                  | {"status": np.array([r.status for r in runs], dtype=str),
                                     "error_estimate": np.array(
                                         [np.nan if r.error_estimate is None else
                                          r.error_estimate for r in runs], dtype=float)}
                                  for name, runs in self.post.items()})  # fmt: skip
        return design_dataset(self.docs, lams, self.loci, s,
                              Pattern(self.best_power_n).values(s), self.inputs,
                              post)  # fmt: skip


def study(pipe: Pipe, field_: Field, numerics: Numerics, counts, *, target=None, U_max=40.0,
          loci: bool = False, post_U=None, progress=None, **kw) -> Study:  # fmt: skip
    """optimize (or converged, with a target) at each count in `counts`; every optimum
    checked (design.checked); loci of the best one and the baselines if asked, and their
    steady states at the flows post_U (each converged to the target) if given."""
    from ..design import checked, converged, optimize

    docs = []
    for k in counts:
        if target is not None:
            d, stages = converged(pipe, field_, numerics, k, target, U_max=U_max,
                                  progress=progress, **kw)  # fmt: skip
            num = _modes(numerics, stages[-1][0])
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
    best = max(docs, key=lambda d: d["U_cr"] if d["objective"] == "U_cr" else -d["value"])
    optimal = (replace(pipe, phi0=best["phi0"]), replace(field_, P=best["P"]))
    scene = (pipe, field_)  # the baselines' (free parameters at the scene's values)
    patterns = {"optimum": (*optimal, Pattern(lam=best["pattern"])),
                "uniform": (*scene, Pattern()), "1 - s^5": (*scene, Pattern(5.0)),
                f"1 - s^{n_best:g}": (*scene, Pattern(n_best))}  # fmt: skip
    if loci:
        num = numerics if target is None else _modes(numerics, best["modes"])
        top = LOCI_REACH * max(best["U_cr"], 1e-3)
        U = np.linspace(0.0, top, LOCI_POINTS)
        for name, case in patterns.items():
            out.loci[name] = (U, _loci(*case, num, U))
    if post_U is not None and len(post_U):
        from ..steady import simulate

        out.post_U = np.asarray(post_U, dtype=float)
        for name, case in patterns.items():
            out.post[name] = [simulate(*case, numerics, U=float(u), target=target,
                                       truncation=target is None) for u in out.post_U]  # fmt: skip
    return out


def _modes(numerics, n) -> Numerics:
    """numerics on the target's basis at N = n."""
    from ..convergence import target_numerics

    return replace(target_numerics(numerics), modes=int(n), quadrature=None)


def start_numerics(pipe, field_, pattern, numerics, target) -> Numerics:
    """The N a design starts its ladder at: where the pipe's own U_cr meets the target (the
    numerics as they are without a target)."""
    from ..convergence import target_numerics
    from ..stability import LinearStability

    if target is None:
        return numerics
    num = target_numerics(numerics)
    return _modes(num, LinearStability(pipe, field_, pattern, num).converged(target)
                  .truncation_modes)  # fmt: skip


def design_from_flags(config: dict, U_max: float, *, coefficients: str, objective: str, at_U,
                      ucr_min, stress_max, amplitude_max, mean_max, lam_min: float,
                      lam_max: float, starts: int, loci: bool, post_flutter=None,
                      phi0_range=None, P_range=None) -> Study:  # fmt: skip
    """`hmspipe design`'s study from a resolved scene configuration and its flags (each bad
    flag a ConfigError naming it)."""
    from ..config import ConfigError, axis_values, case_objects
    from ..design import Bound
    from ..errors import ParameterError
    from ..schema import FLOW
    from ..stability import LinearStability

    counts = design_counts(coefficients)
    if not 0.0 <= lam_min < lam_max <= 1.0:
        raise ConfigError(f"--lam-min {lam_min:g} must be below --lam-max {lam_max:g}")
    cycle_bounds = [(name, v) for name, v in (("sigma_max", stress_max),
                    ("theta_tip_max_deg", amplitude_max)) if v is not None]  # fmt: skip
    if (objective != "U_cr" or cycle_bounds) and at_U is None:
        raise ConfigError("--at: the flow U of the cycle is needed for "
                          + (f"--objective {objective}" if objective != "U_cr" else
                             "--stress-max / --amplitude-max"))  # fmt: skip

    def flow(value, flag: str, more: str = "") -> float:
        try:
            return float(FLOW.check(value, "U"))
        except ParameterError as exc:
            raise ConfigError(f"{flag}: {exc.text()}{more}") from None

    if at_U is not None:
        at_U = flow(at_U, "--at")
    post_U = None
    if post_flutter is not None:
        try:
            post_U = axis_values(post_flutter, "U", max_count=POST_POINTS)
        except ValueError as exc:
            raise ConfigError(f"--post-flutter: {exc}") from None
    free = {name: free_range(text, name, flag) for name, text, flag in
            (("phi0", phi0_range, "--phi0-range"), ("P", P_range, "--P-range"))
            if text is not None}  # fmt: skip
    pipe, field_, pattern, numerics, _ = case_objects(config, {})
    target = config["numerics"]["target"]
    numerics = start_numerics(pipe, field_, pattern, numerics, target)
    bounds = [Bound(name, v, upper=True, U=at_U) for name, v in cycle_bounds]
    if mean_max is not None:
        bounds.append(Bound("mean_lam", mean_max, upper=True))
    if ucr_min == "uniform":
        ls = LinearStability(pipe, field_, pattern, numerics)
        bounds.append(Bound("U_cr", ls.critical_flow_velocity(U_max).U_cr, upper=False))
    elif ucr_min is not None:
        bounds.append(Bound("U_cr", flow(ucr_min, "--ucr-min", " (or 'uniform')"), upper=False))
    st = study(pipe, field_, numerics, counts, target=target, U_max=U_max, loci=loci,
               post_U=post_U,
               objective=objective, U=at_U, bounds=bounds, lam_range=(lam_min, lam_max),
               free=free, starts=starts)  # fmt: skip
    return st


def free_range(text: str, name: str, flag: str) -> tuple[float, float]:
    """--phi0-range / --P-range LOW:HIGH, each end a valid value of the parameter and
    LOW < HIGH, or a ConfigError naming the flag."""
    from .. import schema
    from ..config import ConfigError
    from ..errors import ParameterError

    low, sep, high = str(text).partition(":")
    if not sep:
        raise ConfigError(f"{flag}: {text!r}: give LOW:HIGH, the range {name} moves in")
    try:
        lo, hi = (float(schema.axis_param(name).check(v.strip(), flag)) for v in (low, high))
    except ParameterError as exc:
        raise ConfigError(f"{flag}: {exc.text()}") from None
    if not lo < hi:
        raise ConfigError(f"{flag}: {text!r}: LOW must be below HIGH")
    return lo, hi


def design_counts(text: str) -> list:
    """--coefficients: a count or counts, each 2 to 16."""
    from ..config import ConfigError

    try:
        counts = [int(v) for v in str(text).split(",")]
    except ValueError:
        raise ConfigError(f"--coefficients: {text!r}: give a count or counts, 8 or 8,12,16"
                          ) from None  # fmt: skip
    bad = [k for k in counts if not 2 <= k <= 16]
    if bad:
        raise ConfigError(f"--coefficients: {bad[0]} is not in 2 to 16")
    return counts


def _loci(pipe, field_, pattern, numerics, U) -> np.ndarray:
    """The LOCI_MODES lowest modes' eigenvalues over U, each followed continuously
    (LinearStability.loci: column j is mode j + 1 at U = 0)."""
    from ..stability import LinearStability

    return LinearStability(pipe, field_, pattern, numerics).loci(U)[:, :LOCI_MODES]


def _number(v) -> float:
    return np.nan if v is None else float(v)
