"""Design of the magnetization: the polarity pattern lam(s) that delays flutter most (the
paper's closing proposal, Sec. 5), over a smooth finite family, with exact gradients.

The family is the Bernstein polynomials of degree m: lam(s) = sum_k c_k b_k(s),
b_k = C(m, k) s^k (1 - s)^(m - k); with 0 <= c_k <= 1 every lam lies in [0, 1] (the b_k are
a partition of unity), and the mean particle fraction is phi0 mean(lam) = phi0 sum_k c_k /
(m + 1).

The gradient of U_cr is exact: U_cr is where the critical eigenvalue Omega of the pencil
Q(Omega; U, c) (boundary.Pencil's form of Eq. 27) crosses the imaginary axis, so
dU_cr/dc_k = -Re(dOmega/dc_k) / Re(dOmega/dU), with dOmega/dp = -w^H Q_p v / w^H Q_Omega v
for the right and left null vectors v, w of Q (eigenvalue perturbation). Q_c is exact too:
Mbar, K, K_gamma and K_m1 are linear in the material laws mu, J, T, lam sampled on the grid
(galerkin.PipeModel.linear_of), and the laws' derivatives in c_k follow from Eqs. (1)-(3):
lam' = b_k, phi' = phi0 b_k, J' = E'(phi) phi' / E(phi0), Gam' = (1 - r) phi' / rho(phi0),
mu' = (1 - beta) Gam', T' = (1 - beta) (1 - r) phi0 int_s^1 b_k / rho(phi0).

`optimize` maximizes U_cr by SLSQP from several starts (uniform, the best 1 - s^n of a
scan, the mid-point), under 0 <= c <= 1 and, if asked, a bound on the mean of lam, and
reports the optimum with its certificate (the projected gradient: zero at a KKT point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .boundary import Borders, bordered
from .errors import HmspipeError
from .galerkin import PipeModel
from .params import Field, Material, Numerics, Pattern, Pipe, density

N_SCAN = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0)  # 1 - s^n scanned


class DesignError(HmspipeError):
    """A design that cannot be evaluated (no flutter within U_max, say)."""


@dataclass(frozen=True)
class Bernstein:
    """lam(s) = sum_k c_k b_k(s) of degree m = len(c) - 1."""

    degree: int

    @property
    def size(self) -> int:
        return self.degree + 1

    def basis(self, s) -> np.ndarray:
        """b_k(s), shape (m + 1, len(s))."""
        s = np.asarray(s, dtype=float)
        m = self.degree
        k = np.arange(m + 1)[:, None]
        return np.array([math.comb(m, j) for j in range(m + 1)])[:, None] * s**k * \
            (1.0 - s) ** (m - k)  # fmt: skip

    def tail_integral(self, s) -> np.ndarray:
        """int_s^1 b_k, shape (m + 1, len(s)): 1 / (m + 1) less int_0^s b_k, which is
        (1 / (m + 1)) sum_{j > k} b_{j, m+1}(s)."""
        up = Bernstein(self.degree + 1).basis(s)
        csum = np.cumsum(up[::-1], axis=0)[::-1]  # sum over j >= i
        return (1.0 - csum[1:]) / (self.degree + 1)

    def expression(self, c) -> str:
        """lam as an expression hmspipe.pattern parses (its own text, exact to the digit)."""
        m = self.degree
        terms = [f"{float(ck)!r}*{math.comb(m, k)}*s^{k}*(1-s)^{m - k}"
                 for k, ck in enumerate(c) if ck != 0.0]  # fmt: skip
        return " + ".join(terms) if terms else "0*s"

    def pattern(self, c) -> Pattern:
        return Pattern(lam=self.expression(c))

    def coefficients_of(self, fn, n_fit: int = 200) -> np.ndarray:
        """The least-squares Bernstein coefficients of a function of s (clipped to [0, 1]):
        exact for a polynomial of degree <= m."""
        s = np.linspace(0.0, 1.0, n_fit)
        B = self.basis(s).T
        c, *_ = np.linalg.lstsq(B, fn(s), rcond=None)
        return np.clip(c, 0.0, 1.0)


@dataclass
class Evaluation:
    """U_cr of one design, its gradient in the coefficients, kind and frequency."""

    c: np.ndarray
    U_cr: float
    gradient: np.ndarray
    kind: str
    frequency: float


def evaluate(pipe: Pipe, field_: Field, numerics: Numerics, family: Bernstein, c,
             U_max: float = 40.0) -> Evaluation:  # fmt: skip
    """U_cr of lam = family(c) and its exact gradient (see the module)."""
    from .stability import DIVERGENCE, FLUTTER, LinearStability

    c = np.asarray(c, dtype=float)
    pattern = family.pattern(c)
    ls = LinearStability(pipe, field_, pattern, numerics)
    r = ls.critical_flow_velocity(U_max=U_max)
    if r.kind not in (FLUTTER, DIVERGENCE):
        raise DesignError(f"no loss of stability up to U = {U_max:g} for this pattern")
    model = ls.model
    lin = model.linear
    U = r.U_cr
    om = 1j * r.frequency if r.kind == FLUTTER else 0.0
    P = field_.P
    K0 = lin.K + lin.K_gamma + P * lin.K_m1
    Q = om * om * lin.Mbar + om * (U * lin.G1 + lin.D) + K0 + U * U * lin.K_U1
    _, v, w = bordered(Q, Borders.at(Q))
    Q_om = 2.0 * om * lin.Mbar + (U * lin.G1 + lin.D)
    den = w.conj() @ Q_om @ v
    dom_dU = -(w.conj() @ (om * lin.G1 + 2.0 * U * lin.K_U1) @ v) / den
    grad = np.empty(family.size)
    for k, dm in enumerate(material_derivatives(model, pipe, family)):
        d = model.linear_of(dm, material_only=True)
        Qc = om * om * d.Mbar + d.K + d.K_gamma + P * d.K_m1
        dom_dc = -(w.conj() @ Qc @ v) / den
        grad[k] = -dom_dc.real / dom_dU.real
    return Evaluation(c=c, U_cr=U, gradient=grad, kind=r.kind, frequency=r.frequency)


def material_derivatives(model: PipeModel, pipe: Pipe, family: Bernstein) -> list[Material]:
    """The derivatives of the material laws on the model's grid in each coefficient c_k
    (Eqs. 1-3; the module)."""
    s = model.grid.s
    m = model.mat
    phi = pipe.phi0 * m.lam
    r = pipe.density_ratio
    rho0 = density(pipe.phi0, r)
    e0 = young_ratio_of(pipe.phi0)
    dE = young_slope(phi)
    B, tails = family.basis(s), family.tail_integral(s)
    out = []
    for bk, tk in zip(B, tails, strict=True):
        dphi = pipe.phi0 * bk
        dgam = (1.0 - r) * dphi / rho0
        dT = (1.0 - pipe.beta) * (1.0 - r) * pipe.phi0 * tk / rho0
        out.append(Material(s=s, J=dE * dphi / e0, Gam=dgam, mu=(1.0 - pipe.beta) * dgam,
                            T=dT, lam=bk))  # fmt: skip
    return out


def young_ratio_of(phi):
    from .params import young_ratio

    return young_ratio(phi)


def young_slope(phi) -> np.ndarray:
    """d/dphi of exp(2.5 phi / (1 - 1.35 phi)) (Eq. 1)."""
    phi = np.asarray(phi, dtype=float)
    return young_ratio_of(phi) * 2.5 / (1.0 - 1.35 * phi) ** 2


@dataclass
class Design:
    """The optimum found: its coefficients, U_cr, pattern, certificate, the starts and
    their ends, the baselines (uniform and the best 1 - s^n) and the history."""

    family: Bernstein
    best: Evaluation
    certificate: float  # the largest component of the projected gradient (0 at a KKT point)
    active: list  # 'lower k', 'upper k', 'mean'
    starts: list
    uniform: float
    best_n: tuple  # (n, U_cr)
    history: list = field(default_factory=list)
    mean_max: float | None = None

    @property
    def pattern(self) -> Pattern:
        return self.family.pattern(self.best.c)


def projected_gradient(c, g, mean_max=None, tol=1e-7) -> tuple[float, list]:
    """The largest ascent left at c within 0 <= c <= 1 and mean(c) <= mean_max: the
    gradient's components along the free directions (those not held by an active bound,
    less the mean constraint's multiple where it is active). 0 at a KKT point."""
    n = c.size
    lower, upper = c <= tol, c >= 1.0 - tol
    active = [f"lower {k}" for k in np.flatnonzero(lower)] + \
        [f"upper {k}" for k in np.flatnonzero(upper)]  # fmt: skip
    g = g.copy()
    free = ~(lower & (g < 0)) & ~(upper & (g > 0))
    if mean_max is not None and np.sum(c) / n >= mean_max - tol and free.any():
        active.append("mean")
        mu = max(0.0, float(np.mean(g[free])))
        g = g - mu
        free = ~(lower & (g < 0)) & ~(upper & (g > 0))
    return float(np.max(np.abs(g[free]))) if free.any() else 0.0, active


def optimize(pipe: Pipe, field_: Field, numerics: Numerics, coefficients: int = 8,
             mean_max: float | None = None, starts: int = 3, U_max: float = 40.0,
             progress=None) -> Design:  # fmt: skip
    """Maximize U_cr over the Bernstein patterns with `coefficients` coefficients (see the
    module) from `starts` starts: uniform, the best 1 - s^n of N_SCAN, then the mid-point
    c = 1/2 and more evenly graded ones."""
    from scipy.optimize import minimize

    from .stability import LinearStability

    fam = Bernstein(coefficients - 1)
    ucr_n = {}
    for n in N_SCAN:
        r = LinearStability(pipe, field_, Pattern(n), numerics).critical_flow_velocity(U_max)
        ucr_n[n] = r.U_cr
    best_n = max(ucr_n.items(), key=lambda kv: kv[1] if math.isfinite(kv[1]) else -1.0)
    uniform = LinearStability(pipe, field_, Pattern(), numerics).critical_flow_velocity(U_max)
    firsts = [np.ones(fam.size), fam.coefficients_of(lambda s: 1.0 - s ** best_n[0])]
    firsts += [np.full(fam.size, 0.5), np.linspace(1.0, 0.2, fam.size)]
    history: list = []
    cache: dict = {}

    def ev(c):
        key = tuple(np.round(c, 15))
        if key not in cache:
            cache[key] = evaluate(pipe, field_, numerics, fam, c, U_max)
            history.append((cache[key].U_cr, c.copy()))
            if progress is not None:
                progress(cache[key])
        return cache[key]

    cons = []
    if mean_max is not None:
        cons.append({"type": "ineq", "fun": lambda c: mean_max - np.mean(c),
                     "jac": lambda c: -np.ones_like(c) / c.size})  # fmt: skip
    ends = []
    for c0 in firsts[:starts]:
        if mean_max is not None and np.mean(c0) > mean_max:
            c0 = c0 * (mean_max / np.mean(c0))
        try:
            res = minimize(lambda c: -ev(c).U_cr, c0, jac=lambda c: -ev(c).gradient,
                           method="SLSQP", bounds=[(0.0, 1.0)] * fam.size, constraints=cons,
                           options={"maxiter": 200, "ftol": 1e-12})  # fmt: skip
            ends.append((ev(np.clip(res.x, 0.0, 1.0)), c0, res.nit, res.message))
        except DesignError:
            continue
    if not ends:
        raise DesignError("no start could be evaluated")
    best = max(ends, key=lambda e: e[0].U_cr)[0]
    cert, active = projected_gradient(best.c, best.gradient, mean_max)
    return Design(family=fam, best=best, certificate=cert, active=active,
                  starts=[{"start": list(map(float, c0)), "U_cr": e.U_cr, "iterations": it,
                           "message": str(msg)} for e, c0, it, msg in ends],
                  uniform=uniform.U_cr, best_n=best_n, history=history,
                  mean_max=mean_max)  # fmt: skip


def checked(d: Design, pipe: Pipe, field_: Field, numerics: Numerics, U_max: float) -> dict:
    """The design as `hmspipe design --json` prints it: the optimum, its certificate, the
    baselines, its U_cr at N + 2 and N + 4 (the truncation of the answer) and every crossing
    of the optimal pipe up to U_max (a regain or a divergence just above U_cr)."""
    from dataclasses import replace

    from . import schema
    from .stability import LinearStability

    finer = []
    for k in (2, 4):
        num = replace(numerics, modes=min(numerics.modes + k, schema.MAX_MODES), quadrature=None)
        finer.append((num.modes, LinearStability(pipe, field_, d.pattern, num)
                      .critical_flow_velocity(U_max).U_cr))  # fmt: skip
    every = LinearStability(pipe, field_, d.pattern, numerics).critical_flow_velocity(U_max)
    return {
        "U_cr": d.best.U_cr, "kind": d.best.kind, "frequency": d.best.frequency,
        "coefficients": [float(c) for c in d.best.c], "pattern": d.pattern.lam,
        "mean_lam": float(np.mean(d.best.c)), "mean_max": d.mean_max,
        "gradient": [float(g) for g in d.best.gradient],
        "certificate": d.certificate, "active": d.active, "uniform_U_cr": d.uniform,
        "best_n": {"n": d.best_n[0], "U_cr": d.best_n[1]}, "starts": d.starts,
        "evaluations": len(d.history), "modes": numerics.modes, "basis": numerics.basis,
        "finer": [{"modes": m, "U_cr": u} for m, u in finer],
        "crossings": [{"U": c.U, "direction": c.direction, "kind": c.kind,
                       "frequency": c.frequency} for c in every.crossings],
    }  # fmt: skip


def described(doc: dict) -> list[str]:
    """The lines `hmspipe design` prints for a checked() design."""
    gain_u = 100.0 * (doc["U_cr"] / doc["uniform_U_cr"] - 1.0)
    n, u_n = doc["best_n"]["n"], doc["best_n"]["U_cr"]
    bound = f", mean lam <= {doc['mean_max']:g}" if doc["mean_max"] is not None else ""
    lines = [f"best U_cr = {doc['U_cr']:.7f} ({doc['kind']}, frequency {doc['frequency']:.5g}) "
             f"with {len(doc['coefficients'])} Bernstein coefficients{bound}",
             f"  {gain_u:+.3f} % over uniform ({doc['uniform_U_cr']:.7f}), "
             f"{100.0 * (doc['U_cr'] / u_n - 1.0):+.4f} % over the best 1 - s^n "
             f"(n = {n:g}: {u_n:.7f})",
             "  coefficients " + ", ".join(f"{c:.4f}" for c in doc["coefficients"])
             + f" (mean lam {doc['mean_lam']:.4f})",
             f"  certificate: projected gradient {doc['certificate']:.1e}; active: "
             + (", ".join(doc["active"]) or "none"),
             "  at finer N: " + ", ".join(f"N = {f['modes']}: {f['U_cr']:.7f}"
                                          for f in doc["finer"]),
             f"  {len(doc['starts'])} starts, {doc['evaluations']} evaluations; their ends: "
             + ", ".join(f"{st['U_cr']:.7f}" for st in doc["starts"])]  # fmt: skip
    later = doc["crossings"][1:]
    if later:
        lines.append(
            "  NOTE: the optimal pipe crosses again above U_cr: "
            + ", ".join(f"{c['direction']} ({c['kind']}) at {c['U']:.5f}" for c in later)
        )
    return lines
