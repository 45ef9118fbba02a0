"""A design problem and its optimum: an objective over the coefficients of the family (U_cr to
maximize, or a figure of the cycle at a flow above onset to minimize), the constraints a user
states, SLSQP from several starts, and the optimum's certificate.

Each quantity (U_cr, a cycle figure at U, the mean of lam) is one object with `value` and
`gradient` at c, cached per c, so that the objective and the constraints of SLSQP, which ask
for the same points, cost one evaluation each. The certificate is the KKT residual: the
multipliers mu >= 0 of the active constraints (bounds included) that best cancel the
objective's gradient, by non-negative least squares, and what is left of it; 0 at a KKT point,
and the multipliers say how much the optimum would gain per unit of each bound relaxed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..params import Field, Numerics, Pattern, Pipe
from .cycles import CYCLE_FIGURES, CycleFigure
from .family import Bernstein, Space, as_space
from .linear import DesignError, evaluate, onset

N_SCAN = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0)  # 1 - s^n scanned
QUANTITIES = ("U_cr", "mean_lam", *CYCLE_FIGURES)
ACTIVE_TOL = 1e-6  # a constraint within this (relative) of its bound is active
CERTIFIED = 1e-4  # a KKT residual (relative) below this certifies a local optimum
PROBE_DIRECTIONS = 16  # random feasible directions of the probe of an uncertified optimum
PROBE_STEPS = (1e-2, 1e-3, 1e-4)  # their lengths, relative to each variable's range
PROBE_ROUNDS = 3  # SLSQP restarted from the probe's best step at most this often
MAX_ITERATIONS = 150  # of each SLSQP run
PROBE_GAIN = 1e-9  # a probe's gain (relative) that is worth a restart
MODE_SLOTS = 3  # modes of U_cr the optimizer sees at once (linear.evaluate)


@dataclass(frozen=True)
class Bound:
    """A constraint `quantity <= value` (upper) or `>= value` (lower); a cycle figure's at U."""

    quantity: str
    value: float
    upper: bool
    U: float | None = None

    @property
    def label(self) -> str:
        at = f" at U = {self.U:g}" if self.U is not None else ""
        return f"{self.quantity}{at} {'<=' if self.upper else '>='} {self.value:g}"


@dataclass
class Design:
    """The optimum found: its variables (the coefficients, then any free parameters),
    objective, the constraints' values, the certificate, the starts and their ends, the
    baselines and every evaluation."""

    space: Space
    objective: str
    U: float | None
    x: np.ndarray
    value: float
    gradient: np.ndarray
    constraints: list  # (Bound, value at the optimum)
    certificate: float  # the KKT residual (kkt_residual's scale)
    multipliers: dict  # label of each active constraint -> its multiplier
    starts: list
    baselines: dict  # 'uniform' and 'best 1 - s^n' -> their objective (and n)
    history: list = field(default_factory=list)  # (objective, {constraint: value}, c)
    cycle_stable: bool | None = None  # a cycle objective's cycle at the optimum is stable
    probe: dict | None = None  # an uncertified U_cr optimum's sampled neighbourhood (probe())

    @property
    def family(self) -> Bernstein:
        return self.space.family

    @property
    def c(self) -> np.ndarray:
        """The coefficients of lam."""
        return self.space.coefficients(self.x)

    @property
    def free(self) -> dict:
        """The free parameters' values at the optimum."""
        return self.space.values(self.x)

    @property
    def pattern(self) -> Pattern:
        return self.family.pattern(self.c)

    def at(self, pipe: Pipe, field_: Field) -> tuple:
        """(pipe, field) of the optimum: the scene's with the free parameters' values."""
        return self.space.at(self.x, pipe, field_)[:2]

    @property
    def active(self) -> list:
        return list(self.multipliers)


class Quantities:
    """The quantities of one problem at x (a Space's variables), each evaluated once per x."""

    def __init__(self, pipe, field_, numerics, family, U_max):
        self.pipe, self.field, self.numerics = pipe, field_, numerics
        self.space = as_space(family)
        self.U_max = U_max
        self._cycles: dict = {}
        self._cache: dict = {}
        self.stable: dict = {}  # (figure, U, c) -> the cycle's stability

    def cycle(self, name: str, U: float) -> CycleFigure:
        key = (name, float(U))
        if key not in self._cycles:
            self._cycles[key] = CycleFigure(self.pipe, self.field, self.numerics, self.space,
                                            U, name)  # fmt: skip
        return self._cycles[key]

    def modes(self, c, distinct: bool = False) -> list:
        """[(U_j, gradient_j)] of the critical and near-critical modes, the lowest crossing
        first, repeated to MODE_SLOTS entries (distinct: as found)."""
        c = np.asarray(c, dtype=float)
        key = ("modes", None, c.tobytes())
        if key not in self._cache:
            self.get("U_cr", c)
        found = self._cache[key]
        if distinct:
            return found
        return (found + [found[-1]] * MODE_SLOTS)[:MODE_SLOTS]

    def touch(self, c) -> tuple:
        """(Re Omega*, gradient, |Omega*|) of the growth maximum near U_cr nearest the axis
        (linear.evaluate's touches), or (-1, 0, 1) where none is near."""
        c = np.asarray(c, dtype=float)
        key = ("touch", None, c.tobytes())
        if key not in self._cache:
            self.get("U_cr", c)
        return self._cache[key]

    def get(self, name: str, c, U: float | None = None):
        """(value, gradient) of a quantity at c."""
        c = np.asarray(c, dtype=float)
        key = (name, U if name in CYCLE_FIGURES else None, c.tobytes())
        if key not in self._cache:
            if name == "U_cr":
                e = evaluate(self.pipe, self.field, self.numerics, self.space, c, self.U_max)
                out = (e.U_cr, e.gradient)
                self._cache["modes", None, c.tobytes()] = sorted(
                    [(Uj, gj) for Uj, gj, _ in e.modes], key=lambda mg: mg[0]
                )[:MODE_SLOTS]
                self._cache["touch", None, c.tobytes()] = max(
                    [(v, g, a) for v, g, _, a in e.touches],
                    key=lambda vg: vg[0],
                    default=(-1.0, np.zeros(c.size), 1.0),
                )
            elif name == "mean_lam":
                out = (
                    self.space.mean(c, self.pipe.phi0),
                    self.space.mean_gradient(c, self.pipe.phi0),
                )
            else:
                e = self.cycle(name, U)(c)
                out = (e.value, e.gradient)
                self.stable[name, U, c.tobytes()] = e.stable
            self._cache[key] = out
        return self._cache[key]


def kkt_residual(grad_min: np.ndarray, active_grads: dict) -> tuple[float, dict]:
    """The KKT residual of a minimization at a point: |grad f + sum mu_i grad h_i|_inf over
    mu >= 0 (h_i <= 0 the active constraints), relative to the largest of |grad f|_inf and
    the |mu_i grad h_i|_inf (the terms that cancel: a steep constraint's gradient, known to
    its relative accuracy, leaves a residual in proportion), and the mu_i."""
    from scipy.optimize import nnls

    scale = max(float(np.max(np.abs(grad_min))), 1e-300)
    if not active_grads:
        return float(np.max(np.abs(grad_min))) / scale, {}
    G = np.array(list(active_grads.values())).T
    mu, _ = nnls(G, -grad_min)
    res = grad_min + G @ mu
    scale = max(scale, float(np.max(np.abs(G) * mu[None, :])))
    return float(np.max(np.abs(res))) / scale, {k: float(m) for k, m in
                                                zip(active_grads, mu, strict=True)}  # fmt: skip


def optimize(pipe: Pipe, field_: Field, numerics: Numerics, coefficients: int = 8, *,
             objective: str = "U_cr", U: float | None = None, bounds=(), lam_range=(0.0, 1.0),
             free=None, starts: int = 3, U_max: float = 40.0, first=None, progress=None
             ) -> Design:  # fmt: skip
    """The best pattern of `coefficients` Bernstein coefficients (lam_range bounding each
    coefficient, hence lam), and of the parameters in `free` ({'phi0' or 'P': (low, high)},
    family.Space) within their ranges: U_cr maximized, or a cycle figure at U minimized,
    under `bounds` (a list of Bound), by SLSQP from `starts` starts: `first` if given (the
    variables of a coarser N's optimum), then uniform, the best 1 - s^n of N_SCAN, lam = 1/2
    and a ramp (each scaled into a mean bound where one is given; the free parameters at the
    scene's values, clipped into their ranges).

    U_cr enters in the epigraph form (linear.evaluate): maximizing U_cr is maximizing t under
    t <= U_j(c) for the critical and near-critical modes j (MODE_SLOTS of them, the lowest
    crossings first), and U_cr >= b is U_j(c) >= b for each; so SLSQP sees both sides of a
    point where two modes cross together."""
    from scipy.optimize import minimize

    if objective not in ("U_cr", *CYCLE_FIGURES):
        raise DesignError(f"unknown objective {objective!r}; choose from U_cr, "
                          f"{', '.join(CYCLE_FIGURES)}")  # fmt: skip
    if objective != "U_cr" and U is None:
        raise DesignError(f"the objective {objective} needs the flow U of its cycle")
    free = dict(free or {})
    fam = Bernstein(coefficients - 1)
    space = Space(fam, tuple(free))
    m = space.size
    lo, hi = lam_range
    ranges = [(float(a), float(b)) for a, b in (free[f] for f in space.free)]
    low = np.array([lo] * fam.size + [a for a, _ in ranges])
    high = np.array([hi] * fam.size + [b for _, b in ranges])
    q = Quantities(pipe, field_, numerics, space, U_max)
    epigraph = objective == "U_cr"

    def coef(x):
        return np.clip(x[:m], low, high)

    def pad(g):
        return np.concatenate([g, [0.0]]) if epigraph else g

    history: list = []

    def record(c):
        v = q.get(objective, c, U)[0]
        if not history or not np.array_equal(history[-1][2], c):
            cons = {b.label: q.get(b.quantity, c, b.U)[0] for b in bounds}
            history.append((v, cons, c.copy()))
            if progress is not None:
                progress(v, cons, c)
        return v

    if epigraph:

        def fun(x):
            record(coef(x))
            return -x[m]

        def jac(x):
            return np.concatenate([np.zeros(m), [-1.0]])
    else:

        def fun(x):
            return record(coef(x))

        def jac(x):
            return q.get(objective, coef(x), U)[1]

    cons = []
    if epigraph or any(b.quantity == "U_cr" for b in bounds):
        cons.append({"type": "ineq", "fun": lambda x: -q.touch(coef(x))[0],
                     "jac": lambda x: -pad(q.touch(coef(x))[1])})  # fmt: skip
    if epigraph:
        for j in range(MODE_SLOTS):
            cons.append({"type": "ineq",
                         "fun": lambda x, j=j: q.modes(coef(x))[j][0] - x[m],
                         "jac": lambda x, j=j: np.concatenate([q.modes(coef(x))[j][1],
                                                               [-1.0]])})  # fmt: skip
    for b in bounds:
        if b.quantity == "U_cr":
            for j in range(MODE_SLOTS):
                cons.append({"type": "ineq",
                             "fun": lambda x, j=j, b=b: q.modes(coef(x))[j][0] - b.value,
                             "jac": lambda x, j=j: pad(q.modes(coef(x))[j][1])})  # fmt: skip
            continue
        sg = -1.0 if b.upper else 1.0  # SLSQP: fun(x) >= 0
        cons.append({"type": "ineq",
                     "fun": lambda x, b=b, sg=sg: sg * (q.get(b.quantity, coef(x), b.U)[0]
                                                        - b.value),
                     "jac": lambda x, b=b, sg=sg: sg * pad(q.get(b.quantity, coef(x),
                                                                 b.U)[1])})  # fmt: skip
    q0 = q if not free else Quantities(pipe, field_, numerics, fam, U_max)
    baselines, firsts = _baselines(pipe, field_, numerics, fam, objective, U, q0, U_max)
    firsts = [space.point(c0, pipe, field_) for c0 in firsts]
    if first is not None:
        firsts.insert(0, np.asarray(first, dtype=float))
    mean_max = min((b.value for b in bounds if b.quantity == "mean_lam" and b.upper),
                   default=None)  # fmt: skip
    box = list(zip(low, high, strict=True)) + ([(None, None)] if epigraph else [])

    def run(c0, label=None) -> tuple:
        """SLSQP from c0: (end, objective, feasible, start, iterations, message)."""
        try:
            x0 = np.concatenate([c0, [q.modes(c0)[0][0]]]) if epigraph else c0
            res = minimize(fun, x0, jac=jac, method="SLSQP", bounds=box, constraints=cons,
                           options={"maxiter": MAX_ITERATIONS, "ftol": 1e-12})  # fmt: skip
            c_end = coef(res.x)
            feasible = all(_slack(q, b, c_end) >= -1e-6 * max(1.0, abs(b.value))
                           for b in bounds)  # fmt: skip
            return (c_end, q.get(objective, c_end, U)[0], feasible, c0, res.nit,
                    res.message if label is None else f"{label}: {res.message}")  # fmt: skip
        except DesignError as e:
            return (None, math.nan, False, c0, 0, str(e))

    ends = []
    for c0 in firsts[:starts]:
        c0 = np.clip(c0, low, high)
        if mean_max is not None and space.mean(c0, pipe.phi0) > mean_max:
            c0[: fam.size] *= mean_max / space.mean(c0, pipe.phi0)
        ends.append(run(c0))
    sign = -1.0 if epigraph else 1.0

    def best_end() -> tuple:
        good = [e for e in ends if e[0] is not None and e[2]]
        if not good:
            raise DesignError("no start reached a feasible design: "
                              + "; ".join(str(e[5]) for e in ends))  # fmt: skip
        return max(good, key=lambda e: -sign * e[1])

    best = best_end()

    def certified(e) -> bool:
        return _certificate(q, e[0], e[1], objective, U, bounds, low, high, epigraph)[0] \
            <= CERTIFIED  # fmt: skip

    sampled, polished = None, False
    for _ in range(PROBE_ROUNDS if epigraph else 0):  # a U_cr optimum the KKT test cannot
        if certified(best):  # certify: probed, and SLSQP restarted from any better step, or
            break  # once from the optimum itself (a fresh quasi-Newton model)
        sampled = probe(pipe, field_, numerics, space, best[0], best[1], low, high, bounds,
                        U_max)  # fmt: skip
        if sampled["best_gain"] > PROBE_GAIN * abs(best[1]):
            y = np.asarray(sampled["best_x"], dtype=float)
            ends.append((y, q.get(objective, y, U)[0], True, best[0], 0,
                         "the probe's best step"))  # fmt: skip
            ends.append(run(y, "from the probe's best step"))
        elif not polished:
            ends.append(run(best[0], "again from the optimum"))
            polished = True
        else:
            break
        best, sampled = best_end(), None
    if epigraph and sampled is None and not certified(best):
        sampled = probe(pipe, field_, numerics, space, best[0], best[1], low, high, bounds,
                        U_max)  # fmt: skip
    c = best[0]
    value, grad = q.get(objective, c, U)
    cert, mult = _certificate(q, c, value, objective, U, bounds, low, high, epigraph)
    stable = q.stable.get((objective, U, c.tobytes()))
    if sampled is not None:
        sampled = {k: v for k, v in sampled.items() if k != "best_x"}
    return Design(
        probe=sampled,
        space=space, objective=objective, U=U, x=c, value=value, gradient=grad,
        constraints=[(b, q.get(b.quantity, c, b.U)[0]) for b in bounds], certificate=cert,
        multipliers=mult, baselines=baselines, history=history, cycle_stable=stable,
        starts=[{"start": [float(x) for x in e[3]], "value": float(e[1]), "feasible": e[2],
                 "iterations": int(e[4]), "message": str(e[5])} for e in ends],
    )  # fmt: skip


def _certificate(q, c, value, objective, U, bounds, low, high, epigraph
                 ) -> tuple[float, dict]:  # fmt: skip
    """The KKT residual of the problem as SLSQP saw it (in (x, t) for the epigraph form, where
    each mode within ACTIVE_TOL of U_cr is an active constraint t <= U_j), and the
    multipliers."""
    m = c.size
    pad = (lambda g: np.concatenate([g, [0.0]])) if epigraph else (lambda g: g)
    active = {}
    for k, label in enumerate(q.space.labels):
        e = np.eye(m)[k]
        tol = ACTIVE_TOL * max(1.0, abs(high[k]))
        if c[k] <= low[k] + tol:
            active[f"{label} >= {low[k]:g}"] = pad(-e)
        if c[k] >= high[k] - tol:
            active[f"{label} <= {high[k]:g}"] = pad(e)
    modes = q.modes(c, distinct=True)
    if epigraph or any(b.quantity == "U_cr" for b in bounds):
        v, g, size = q.touch(c)
        if v >= -ACTIVE_TOL * size:  # Re Omega* within ACTIVE_TOL |Omega*| of the axis
            active["a growth maximum near U_cr at the axis"] = pad(g)
    if epigraph:
        for Uj, gj in modes:
            if Uj - value <= ACTIVE_TOL * max(1.0, value):
                active[f"mode crossing U = {Uj:.7g}"] = np.concatenate([-gj, [1.0]])
    for b in bounds:
        if b.quantity == "U_cr":
            for Uj, gj in modes:
                if Uj - b.value <= ACTIVE_TOL * max(1.0, abs(b.value)):
                    active[f"{b.label} (mode crossing U = {Uj:.7g})"] = pad(-gj)
        elif _slack(q, b, c) <= ACTIVE_TOL * max(1.0, abs(b.value)):
            g = q.get(b.quantity, c, b.U)[1]
            active[b.label] = pad(g if b.upper else -g)
    if epigraph:
        grad_min = np.concatenate([np.zeros(m), [-1.0]])
    else:
        grad_min = q.get(objective, c, U)[1]
    return kkt_residual(grad_min, active)


def probe(pipe, field_, numerics, space, x, value, low, high, bounds, U_max) -> dict:
    """Where the KKT test cannot certify a U_cr optimum (U_cr not differentiable there: two
    flutter pairs coalescing at the crossing, say), the evidence that it is a local maximum
    all the same: U_cr at x + h d for PROBE_DIRECTIONS random directions d (scaled to each
    variable's range, clipped into the box, those that break a mean bound left out) and the
    steps h of PROBE_STEPS; the largest gain found, absolute and relative to U_cr."""
    from ..stability import LinearStability

    rng = np.random.default_rng(0)
    width = np.maximum(high - low, 1e-12)
    means = [b for b in bounds if b.quantity == "mean_lam"]
    best, best_x, tried = -math.inf, x, 0
    for _ in range(PROBE_DIRECTIONS):
        d = rng.normal(size=x.size)
        d /= np.linalg.norm(d)
        for h in PROBE_STEPS:
            y = np.clip(x + h * d * width, low, high)
            if any((space.mean(y, pipe.phi0) - b.value) * (1 if b.upper else -1) > 0
                   for b in means):  # fmt: skip
                continue
            u = onset(LinearStability(*space.at(y, pipe, field_), numerics), U_max)[2]
            if math.isfinite(u):
                tried += 1
                if u - value > best:
                    best, best_x = u - value, y
    return {"directions": PROBE_DIRECTIONS, "steps": list(PROBE_STEPS), "evaluated": tried,
            "best_gain": best, "relative_gain": best / value if value else math.nan,
            "best_x": best_x}  # fmt: skip


def _slack(q: Quantities, b: Bound, c) -> float:
    v = q.get(b.quantity, c, b.U)[0]
    return b.value - v if b.upper else v - b.value


def _baselines(pipe, field_, numerics, fam, objective, U, q, U_max):
    """The objective of uniform, the best 1 - s^n by U_cr (with its objective for a U_cr
    design), and the starts: uniform, that 1 - s^n, 1/2, a ramp."""
    from ..stability import LinearStability

    ucr = {}
    for n in N_SCAN:
        ucr[n] = LinearStability(pipe, field_, Pattern(n), numerics).critical_flow_velocity(
            U_max).U_cr  # fmt: skip
    n_best = max(ucr, key=lambda n: ucr[n] if math.isfinite(ucr[n]) else -1.0)
    ones = np.ones(fam.size)
    fitted = fam.coefficients_of(lambda s: 1.0 - s**n_best)
    out = {"uniform": {"value": float(q.get(objective, ones, U)[0])},
           "best_power": {"n": n_best, "U_cr": ucr[n_best]}}  # fmt: skip
    if objective == "U_cr":
        out["best_power"]["value"] = ucr[n_best]
    firsts = [ones, fitted, np.full(fam.size, 0.5), np.linspace(1.0, 0.2, fam.size)]
    return out, firsts


def truncation_of(pipe, field_, numerics, family, objective, U, c, U_max) -> tuple:
    """The objective of family(c) (a Space's x) at N, N + 2 and N + 4 and its truncation
    estimate (the figures' rule: d1 + d2 + the tail of convergence.tail_estimate)."""
    from dataclasses import replace

    from .. import schema
    from ..convergence import tail_estimate
    from ..stability import LinearStability

    values, modes = [], []
    if numerics.modes + 4 > schema.MAX_MODES:  # no N + 4 to compare with: not estimated
        return values, modes, math.inf
    for k in (0, 2, 4):
        n = numerics.modes + k
        num = replace(numerics, modes=n, quadrature=None)
        if objective == "U_cr":  # values only: the gradients are not needed here
            ls = LinearStability(*as_space(family).at(c, pipe, field_), num)
            values.append(onset(ls, U_max)[2])
        else:
            cf = CycleFigure(pipe, field_, num, family, U, objective)
            values.append(cf(c, gradient=False).value)
        modes.append(n)
    d1, d2 = abs(values[1] - values[0]), abs(values[2] - values[1])
    return values, modes, d1 + d2 + tail_estimate(d1, d2, modes[1], modes[2])


def converged(pipe: Pipe, field_: Field, numerics: Numerics, coefficients: int, target: float,
              *, progress=None, **kw) -> tuple[Design, list]:  # fmt: skip
    """optimize() at numerics' N, then again at N + 2, N + 4, ... from the last optimum,
    until the objective of the optimum meets `target` by its truncation estimate
    (truncation_of) or N reaches schema.MAX_MODES; returns the last design and the stages
    [(N, objective, estimate)]. numerics is put on the target's (Legendre) basis."""
    from dataclasses import replace

    from .. import schema
    from ..convergence import target_numerics

    num = target_numerics(numerics)
    stages: list = []
    first = None
    objective, U = kw.get("objective", "U_cr"), kw.get("U")
    while True:
        d = optimize(pipe, field_, num, coefficients, first=first, progress=progress,
                     **(kw | ({"starts": 1} if first is not None else {})))  # fmt: skip
        est = truncation_of(pipe, field_, num, d.space, objective, U, d.x,
                            kw.get("U_max", 40.0))[2]  # fmt: skip
        stages.append((num.modes, d.value, est))
        if est <= target * abs(d.value) or num.modes + 2 > schema.MAX_MODES:
            return d, stages
        first = d.x
        num = replace(num, modes=num.modes + 2, quadrature=None)
