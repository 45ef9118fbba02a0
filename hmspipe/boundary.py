"""Boundaries of the stable hanging state in two parameters (U, q) by continuation of their
defining systems, not by grids: Hopf (flutter) curves and fold (divergence) curves, with the
folds of a curve in q (where an S-shape begins and ends), every crossing at given q (loss and
regain), Hopf-Hopf and zero-Hopf points, and the first Lyapunov coefficient along a Hopf curve
with the generalized Hopf (Bautin) points where it changes sign.

The linear problem is the quadratic pencil of Eq. (27),
Q(Omega; U, q) = Omega^2 Mbar + Omega (U G1 + D) + K + K_gamma + U^2 K_U1 + P K_m1
(galerkin.LinearMatrices), for q any scalar parameter of the pipe, the field or the pattern.
Its boundaries are found by MatCont's minimally extended systems (Govaerts, Numerical
Methods for Bifurcations of Dynamical Equilibria, SIAM 2000, Secs. 4.4 and 10.2; Kuznetsov,
Elements of Applied Bifurcation Theory, 3rd ed., Sec. 10.2): with borders b, c fixed from a
point nearby, g solves [[Q, b], [c^H, 0]] [v; g] = [0; 1], so that g = 0 exactly where Q is
singular. A Hopf curve is g(i omega; U, q) = 0 (two real equations in U, q, omega), a fold
curve g(0; U, q) = 0 (one real equation in U, q); the derivatives of g are
g_p = -w^H Q_p v with w from the adjoint bordered system. Each curve is followed by
pseudo-arclength continuation (tangent: the null vector of the Jacobian) with Newton's
corrector, from the crossings at a seed value of q (stability.LinearStability's every
crossing), both ways to the ends of the q range or to where the curve leaves the U range.

Test functions along a curve (located by the secant method along the arclength):
- fold in q: the q component of the tangent changes sign;
- crossing at q_k: q - q_k (the curve's points at the q values asked for);
- Hopf-Hopf (zero-Hopf on a Hopf curve, or fold-Hopf on a fold curve): the largest real part
  of the other eigenvalues (all but the critical pair, or the critical zero) changes sign;
- Bogdanov-Takens: omega -> 0 on a Hopf curve (it ends on a fold curve);
- generalized Hopf: the first Lyapunov coefficient l1 (orbits.first_lyapunov on the nonlinear
  kernel) changes sign.

Nothing here writes files: curves are plain dataclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import HmspipeError
from .galerkin import PipeModel
from .params import Field, Numerics, Pattern, Pipe

HOPF_CURVE, FOLD_CURVE = "flutter", "divergence"  # a Hopf curve, a fold curve
CYCLE_FOLD_CURVE = "cycle_fold"  # folds of cycles: the edge of the band of hard flutter
FOLD_IN_Q, CROSSING, HOPF_HOPF, ZERO_HOPF = "fold_q", "crossing", "hopf_hopf", "zero_hopf"
BOGDANOV_TAKENS, BAUTIN = "bogdanov_takens", "generalized_hopf"
TOL = 1e-11  # Newton's tolerance on g (relative to the size of Q)
Q_STEP = 1e-6  # relative step of the central difference in q, where q enters non-linearly


class BoundaryError(HmspipeError):
    """A boundary that cannot be followed (no start, a corrector that does not converge)."""


class Pencil:
    """Q(Omega; U, q) of one pipe, field and pattern, q one named scalar (the others fixed).

    Where each matrix is a combination of 1, q and sqrt(q) (P, gamma, alpha linearly; beta
    through the mass per length beta + (1 - beta) Gamma, the tension and the Coriolis
    matrix 2 sqrt(beta) G1: galerkin.PipeModel.linear), the matrices are fitted once from
    three builds over q_range, the fit checked at a fourth q to 1e-12 (three coefficients:
    a fourth value off the fit shows a dependence outside the basis), and Q and its q
    derivative are exact and cheap; elsewhere (phi0, n) every q rebuilds the matrices and
    the derivative is a central difference of them."""

    BASIS = (lambda q: 1.0, lambda q: q, lambda q: math.sqrt(max(q, 0.0)))
    D_BASIS = (lambda q: 0.0, lambda q: 1.0, lambda q: 0.5 / math.sqrt(max(q, 1e-300)))

    def __init__(self, pipe: Pipe, field_: Field, pattern: Pattern, numerics: Numerics,
                 q: str, q_range=None):  # fmt: skip
        self.pipe, self.field, self.pattern, self.numerics, self.q = (
            pipe, field_, pattern, numerics, q)  # fmt: skip
        self._cache: dict = {}
        self._last: tuple | None = None
        self.base = PipeModel(pipe, field_, pattern, numerics).linear
        self.fit = None
        if q not in ("P", "n") and q_range is not None:
            self.fit = self._fitted(q_range)

    def _fitted(self, q_range):
        lo, hi = min(q_range), max(q_range)
        if not hi > lo:
            return None
        at = [lo + f * (hi - lo) for f in (0.0, 0.5, 1.0)]
        try:
            built = [self._built(q) for q in at]
            checks = [lo + 0.37 * (hi - lo)]
            wanted = [self._built(q) for q in checks]
        except HmspipeError:
            return None
        V = np.array([[f(q) for f in self.BASIS] for q in at])
        coef = []
        for k in range(5):
            stack = np.stack([b[k] for b in built])
            c = np.tensordot(np.linalg.inv(V), stack, axes=(1, 0))
            for q, want in zip(checks, wanted, strict=True):
                got = np.tensordot(np.array([f(q) for f in self.BASIS]), c, axes=(0, 0))
                if np.max(np.abs(got - want[k])) > 1e-12 * max(1.0, np.max(np.abs(want[k]))):
                    return None
            coef.append(c)
        return coef

    def value(self) -> float:
        """The q of the pipe this pencil was made for."""
        if self.q == "n":
            return float(self.pattern.degree)
        return float(getattr(self.field if self.q == "P" else self.pipe, self.q))

    def objects(self, q: float):
        """The pipe, field and pattern at q."""
        if self.q == "P":
            return self.pipe, replace(self.field, P=q), self.pattern
        if self.q == "n":
            return self.pipe, self.field, Pattern(q)
        return replace(self.pipe, **{self.q: q}), self.field, self.pattern

    def _built(self, q: float):
        pipe, fld, pat = self.objects(q)
        b = PipeModel(pipe, fld, pat, self.numerics).linear
        return (b.Mbar, b.G1, b.D, b.K + b.K_gamma + fld.P * b.K_m1, b.K_U1)

    def matrices(self, q: float):
        """(Mbar, G1, D, K0, K_U1) at q: Q = O^2 Mbar + O (U G1 + D) + K0 + U^2 K_U1."""
        if self.q == "P":
            b = self.base
            return b.Mbar, b.G1, b.D, b.K + b.K_gamma + q * b.K_m1, b.K_U1
        if self.fit is not None:
            if self._last is None or self._last[0] != q:  # Newton asks thrice for one q
                f = [g(q) for g in self.BASIS]
                self._last = (q, tuple(f[0] * c[0] + f[1] * c[1] + f[2] * c[2] for c in self.fit))
            return self._last[1]
        key = float(q)
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = self._built(q)
        return self._cache[key]

    def d_dq(self, q: float):
        """The derivatives of matrices(q) in q."""
        if self.q == "P":
            z = np.zeros_like(self.base.K)
            return z, z, z, self.base.K_m1, z
        if self.fit is not None:
            f = [g(q) for g in self.D_BASIS]
            return tuple(f[1] * c[1] + f[2] * c[2] for c in self.fit)
        h = Q_STEP * max(abs(q), 1.0)
        a, b = self.matrices(q + h), self.matrices(q - h)
        return tuple((x - y) / (2.0 * h) for x, y in zip(a, b, strict=True))

    def Q(self, om: complex, U: float, q: float) -> np.ndarray:
        M, G, D, K0, KU = self.matrices(q)
        return om * om * M + om * (U * G + D) + K0 + U * U * KU

    def eigenvalues(self, U: float, q: float) -> np.ndarray:
        """Every Omega of the pencil (its companion linearization)."""
        M, G, D, K0, KU = self.matrices(q)
        n = M.shape[0]
        Minv = np.linalg.inv(M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ (K0 + U * U * KU)
        A[n:, n:] = -Minv @ (U * G + D)
        return np.linalg.eigvals(A)


@dataclass
class Borders:
    """The borders b, c of the extended matrix, from the singular vectors of Q near the curve
    (kept while they keep it well conditioned)."""

    b: np.ndarray
    c: np.ndarray

    @classmethod
    def at(cls, Qm: np.ndarray) -> Borders:
        u, _, vh = np.linalg.svd(Qm)
        return cls(b=u[:, -1].copy(), c=vh[-1].conj().copy())


def bordered(Qm: np.ndarray, br: Borders):
    """g and the right and left vectors v, w of [[Q, b], [c^H, 0]]: g_p = -w^H Q_p v."""
    n = Qm.shape[0]
    B = np.zeros((n + 1, n + 1), dtype=complex)
    B[:n, :n], B[:n, n], B[n, :n] = Qm, br.b, br.c.conj()
    rhs = np.zeros(n + 1, dtype=complex)
    rhs[n] = 1.0
    x = np.linalg.solve(B, rhs)
    y = np.linalg.solve(B.conj().T, rhs)
    return x[n], x[:n], y[:n]


@dataclass
class CurvePoint:
    """A point of a boundary: U, q, omega (0 on a fold curve), the tangent, the count of the
    other eigenvalues with Re(Omega) > 0 (0: the curve bounds the stable region here), and
    the first Lyapunov coefficient (Hopf curves, where computed)."""

    U: float
    q: float
    omega: float
    tangent: np.ndarray
    unstable: int
    others: float  # the largest real part of the other eigenvalues
    label: str = ""
    l1: float = math.nan
    U_error: float = math.nan  # its change at N + 2 (labelled points)
    growth_slope: float = math.nan  # dRe(Omega)/dU of the critical eigenvalue: > 0 a loss
    amplitude: float = math.nan  # a fold of cycles: its cycle's tip rotation maximum (deg)

    @property
    def direction(self) -> str:
        """Along U at fixed q: 'loss' where the critical eigenvalue enters Re > 0 ('' on a
        curve of folds of cycles, where the hanging state does not change)."""
        if not math.isfinite(self.growth_slope):
            return ""
        return "loss" if self.growth_slope > 0 else "regain"


@dataclass
class Curve:
    kind: str  # HOPF_CURVE, FOLD_CURVE or CYCLE_FOLD_CURVE
    points: list
    special: list = field(default_factory=list)  # dicts kind, U, q, omega (, l1)
    stop: str = ""
    folds: list = field(default_factory=list, repr=False)  # a cycle fold curve's CycleFolds

    def at_q(self, q: float) -> list:
        """The curve's points labelled as crossings at q (every one: S-shapes give several)."""
        return [p for p in self.points if p.label == CROSSING and abs(p.q - q) <= 1e-12 *
                max(1.0, abs(q))]  # fmt: skip


class _Defining:
    """The minimally extended system of one curve kind: z = (U, q, omega) for Hopf (two real
    equations), (U, q) for a fold (one)."""

    def __init__(self, pencil: Pencil, kind: str):
        self.p, self.kind = pencil, kind
        self.borders: Borders | None = None

    def _parts(self, z):
        U, q = z[0], z[1]
        om = 1j * z[2] if self.kind == HOPF_CURVE else 0.0
        return U, q, om

    def residual_and_jacobian(self, z):
        U, q, om = self._parts(z)
        Qm = self.p.Q(om, U, q)
        if self.borders is None:
            self.borders = Borders.at(Qm)
        g, v, w = bordered(Qm, self.borders)
        M, G, D, K0, KU = self.p.matrices(q)
        dM, dG, dD, dK0, dKU = self.p.d_dq(q)
        dQ_dU = om * G + 2.0 * U * KU
        dQ_dq = om * om * dM + om * (U * dG + dD) + dK0 + U * U * dKU

        def dg(Qp):
            return -(w.conj() @ Qp @ v)

        cols = [dg(dQ_dU), dg(dQ_dq)]
        if self.kind == HOPF_CURVE:
            dQ_dw = 1j * (2.0 * om * M + (U * G + D))
            cols.append(dg(dQ_dw))
            F = np.array([g.real, g.imag])
            J = np.array([[c.real for c in cols], [c.imag for c in cols]])
        else:
            F = np.array([g.real])
            J = np.array([[c.real for c in cols]])
        return F, J, np.linalg.norm(Qm, 1)

    def refresh_borders(self, z) -> None:
        U, q, om = self._parts(z)
        self.borders = Borders.at(self.p.Q(om, U, q))


def _null(J: np.ndarray) -> np.ndarray:
    """The unit null vector of a (k x (k + 1)) Jacobian."""
    _, _, vh = np.linalg.svd(J)
    t = vh[-1]
    return t / np.linalg.norm(t)


def _newton(dfn: _Defining, z0: np.ndarray, t: np.ndarray | None, ref=None, S=None,
            it_max=12):  # fmt: skip
    """Newton on F(z) = 0 with the arclength condition t . (z - ref) / S = 0, or with q
    fixed (t None). Returns z or None."""
    z = z0.astype(float).copy()
    S = np.ones(z.size) if S is None else S
    for _ in range(it_max):
        F, J, scale = dfn.residual_and_jacobian(z)
        if t is None:  # q fixed
            A = np.vstack([J, np.eye(z.size)[1]])
            rhs = np.concatenate([F, [0.0]])
        else:
            A = np.vstack([J, t / S])
            rhs = np.concatenate([F, [t @ ((z - ref) / S)]])
        try:
            dz = np.linalg.solve(A, -rhs)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(dz)):
            return None
        z = z + dz
        if np.linalg.norm(dz / S) <= 1e-12 * (1.0 + np.linalg.norm(z / S)):
            F, _, scale = dfn.residual_and_jacobian(z)
            return z if np.max(np.abs(F)) <= 1e3 * TOL * scale else None
    F, _, scale = dfn.residual_and_jacobian(z)
    return z if np.max(np.abs(F)) <= 1e3 * TOL * scale else None


def _tangent(dfn: _Defining, z, S, along=None) -> np.ndarray:
    """The unit tangent in the scaled variables z / S, oriented along `along`."""
    _, J, _ = dfn.residual_and_jacobian(z)
    t = _null(J * S[None, :])
    return -t if along is not None and t @ along < 0 else t


def other_eigenvalues(pencil: Pencil, kind: str, z) -> np.ndarray:
    """The eigenvalues at z but the critical ones: the pair +-i omega (Hopf) or the one
    nearest 0 (fold)."""
    ev = pencil.eigenvalues(z[0], z[1])
    for target in (1j * z[2], -1j * z[2]) if kind == HOPF_CURVE else (0.0,):
        ev = np.delete(ev, int(np.argmin(np.abs(ev - target))))
    return ev


def _others(pencil: Pencil, kind: str, z) -> tuple[int, float]:
    """The count of the other eigenvalues with Re > 0, and their largest real part."""
    ev = other_eigenvalues(pencil, kind, z)
    re = ev.real
    return int(np.sum(re > 1e-9 * (1.0 + np.abs(ev)))), float(np.max(re)) if re.size else -math.inf


@dataclass(frozen=True)
class CurveOptions:
    ds: float = 0.02  # first step along the arclength, in the scaled variables
    ds_min: float = 1e-7
    ds_max: float = 0.25
    max_points: int = 2000
    min_cos: float = 0.95  # a step whose tangent turns more than this is halved
    max_correction: float = 0.5  # and one whose corrector moves more than this times ds (a
    # jump to another branch: the S-shaped curves' two sides lie close near their folds)


def _scales(z, q_range) -> np.ndarray:
    """Scaled variables: U and omega by their size, q by a tenth of its range."""
    qs = max(abs(q_range[1] - q_range[0]) / 10.0, 1e-12)
    out = [max(1.0, abs(z[0])), qs]
    return np.array(out + ([max(1.0, abs(z[2]))] if z.size == 3 else []))


def follow(pencil: Pencil, kind: str, start, q_range, U_range, q_at=(),
           options: CurveOptions | None = None, lyapunov=None) -> Curve:  # fmt: skip
    """The curve of `kind` through start = (U, q[, omega]) both ways, within q_range and
    U_range, with its special points and its points at the q values q_at; lyapunov: a
    function of a Hopf point z = (U, q, omega) -> l1 (None: not computed)."""
    opts = options or CurveOptions()
    dfn = _Defining(pencil, kind)
    z0 = _newton(dfn, np.asarray(start, float), None)
    if z0 is None:
        raise BoundaryError(f"no {kind} point near U = {start[0]:g}, q = {start[1]:g}")
    S = _scales(z0, q_range)
    t0 = _tangent(dfn, z0, S)
    if t0[1] < 0:
        t0 = -t0
    halves = []
    for sign in (1.0, -1.0):
        dfn.refresh_borders(z0)
        halves.append(_march(dfn, kind, z0, sign * t0, S, q_range, U_range, opts))
    (fwd, why_f), (back, why_b) = halves
    pts = [(z, -t) for z, t in reversed(back[1:])] + fwd
    curve = Curve(kind=kind, points=[], stop=f"q falling: {why_b}; q rising: {why_f}")
    for z, t in pts:
        n_un, top = _others(pencil, kind, z)
        curve.points.append(CurvePoint(U=z[0], q=z[1], omega=z[2] if kind == HOPF_CURVE else 0.0,
                                       tangent=t, unstable=n_un, others=top))  # fmt: skip
    for p in curve.points:
        if any(abs(p.q - qk) <= 1e-12 * max(1.0, abs(qk)) for qk in q_at):
            p.label = CROSSING
    _locate_events(curve, dfn, pencil, S, q_at, lyapunov, U_range)
    for p in curve.points:
        if p.label:
            p.growth_slope = growth_slope(pencil, kind, p)
    return curve


def growth_slope(pencil: Pencil, kind: str, p: CurvePoint) -> float:
    """dRe(Omega)/dU of the critical eigenvalue at a curve point: -w^H Q_U v / w^H Q_O v with
    v, w the right and left null vectors of Q (eigenvalue perturbation of the pencil)."""
    om = 1j * p.omega if kind == HOPF_CURVE else 0.0
    Qm = pencil.Q(om, p.U, p.q)
    _, v, w = bordered(Qm, Borders.at(Qm))
    M, G, D, _, KU = pencil.matrices(p.q)
    num = w.conj() @ (om * G + 2.0 * p.U * KU) @ v
    den = w.conj() @ (2.0 * om * M + (p.U * G + D)) @ v
    return float((-num / den).real)


def _march(dfn, kind, z0, t, S, q_range, U_range, opts):
    out = [(z0.copy(), t.copy())]
    z, ds = z0, opts.ds
    qlo, qhi = min(q_range), max(q_range)
    ulo, uhi = min(U_range), max(U_range)
    stop = "max_points"
    while len(out) < opts.max_points:
        pred = z + ds * S * t
        znew = _newton(dfn, pred, t, pred, S)
        tn = None if znew is None else _tangent(dfn, znew, S, t)
        if znew is None or tn @ t < opts.min_cos or \
                np.linalg.norm((znew - pred) / S) > opts.max_correction * ds:  # fmt: skip
            ds *= 0.5
            if ds < opts.ds_min:
                stop = "the corrector failed"
                break
            dfn.refresh_borders(z)
            continue
        if kind == HOPF_CURVE and znew[2] <= 1e-9:  # omega through 0: the curve ends
            out.append(_omega_zero(dfn, z, znew, S, t))
            stop = "omega -> 0 (Bogdanov-Takens)"
            break
        z, t = znew, tn
        out.append((z.copy(), t.copy()))
        if not (qlo <= z[1] <= qhi):
            stop = "the end of the q range"
            break
        if not (ulo <= z[0] <= uhi):
            stop = "the end of the U range"
            break
        ds = min(opts.ds_max, ds * 1.5)
        if len(out) % 8 == 0:
            dfn.refresh_borders(z)
    return out, stop


def bogdanov_takens(pencil: Pencil, U: float, q: float, it_max: int = 30):
    """(U, q) of the Bogdanov-Takens point near (U, q), or None: the pencil singular at
    Omega = 0 (g = 0, the fold curve) with a double zero, the Jordan chain's condition
    h = w^H Q_Omega(0) v = w^H (U G1 + D) v = 0 (v, w the right and left null vectors of
    the bordered system; h scaled by |v| |w| |U G1 + D|). Newton in (U, q) with central
    differences. The Hopf system cannot locate the point itself: at omega = 0 its Im part
    vanishes identically, so the fold curve is a solution set of it too, and the Hopf
    curve meets it at the Bogdanov-Takens point, a singular point of that system."""
    br = Borders.at(pencil.Q(0.0, U, q))

    def F(z):
        g, v, w = bordered(pencil.Q(0.0, z[0], z[1]), br)
        M, G, D, _, _ = pencil.matrices(z[1])
        A = z[0] * G + D
        h = (w.conj() @ A @ v) / (np.linalg.norm(w) * np.linalg.norm(v) * np.linalg.norm(A))
        return np.array([g.real, h.real])

    z = np.array([U, q], dtype=float)
    steps = 1e-7 * np.maximum(1.0, np.abs(z))
    for _ in range(it_max):
        f0 = F(z)
        J = np.empty((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = steps[j]
            J[:, j] = (F(z + e) - F(z - e)) / (2.0 * steps[j])
        try:
            dz = np.linalg.solve(J, -f0)
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        if np.all(np.abs(dz) <= 1e-12 * np.maximum(1.0, np.abs(z))):
            return float(z[0]), float(z[1])
    return None


def _omega_zero(dfn, za, zb, S, t_a):
    """(z, tangent) of the Bogdanov-Takens point where the Hopf curve's omega reaches 0
    between its points za and zb (omega(zb) <= 0 < omega(za); past the point the Hopf system
    goes on as its mirror image, omega -> -omega, turning back in (U, q)): from the chord's
    zero of omega, refined by bogdanov_takens (the chord's point where that fails), with
    za's tangent t_a (the mirror image's turn is no fold in q of the curve)."""
    f = float(za[2]) / (float(za[2]) - float(zb[2])) if za[2] != zb[2] else 1.0
    guess = za + f * (zb - za)
    bt = bogdanov_takens(dfn.p, float(guess[0]), float(guess[1]))
    z = guess.copy()
    if bt is not None and np.all(np.abs((np.array(bt) - guess[:2]) / S[:2]) <= 1.0):
        z[:2] = bt
    z[2] = 0.0
    return z, t_a.copy()


def _secant(fn, a: float, b: float, fa: float, fb: float, tol=1e-13, it_max=60) -> float:
    """A zero of fn in [a, b] (fa fb < 0) by the Illinois method."""
    side = 0
    for _ in range(it_max):
        c = (a * fb - b * fa) / (fb - fa)
        fc = fn(c)
        if abs(fc) == 0.0 or abs(b - a) <= tol * (1.0 + abs(c)):
            return c
        if fc * fb < 0:
            a, fa = b, fb
            side = 0
        else:
            fa *= 0.5 if side == -1 else 1.0
            side = -1
        b, fb = c, fc
    return b


def _other_is_real(pencil: Pencil, kind: str, z) -> bool:
    """Whether the other eigenvalue nearest the imaginary axis at z is real: its imaginary
    part round-off, or the eigenvalue itself near 0 (at a Bogdanov-Takens point on a fold
    curve the second zero makes a Jordan block, whose computed eigenvalues split by about
    sqrt(round-off, or of the distance to the point where it is located) into a pair with
    a small imaginary part)."""
    ev = other_eigenvalues(pencil, kind, z)
    near = ev[int(np.argmin(np.abs(ev.real)))]
    scale = 1.0 + float(np.max(np.abs(ev)))
    return abs(near.imag) <= 1e-6 * (1.0 + abs(near)) or abs(near) <= 1e-4 * math.sqrt(scale)


def _locate_events(curve: Curve, dfn, pencil, S, q_at, lyapunov, U_range) -> None:
    """Between each two points: folds in q, crossings at q_at, Hopf-Hopf or zero-Hopf, and
    sign changes of l1, each located on the segment (the curve re-solved across the chord
    at the Illinois method's fraction); the located points join the curve with their label."""
    kind = curve.kind
    pts = curve.points
    if lyapunov is not None and kind == HOPF_CURVE:
        for p in pts:
            p.l1 = lyapunov(np.array([p.U, p.q, p.omega]))

    def vec(p):
        return np.array([p.U, p.q] + ([p.omega] if kind == HOPF_CURVE else []))

    tests = [(FOLD_IN_Q, lambda z, t, p: t[1])]
    tests += [(CROSSING, lambda z, t, p, qk=qk: z[1] - qk) for qk in q_at]
    tests.append(
        (
            HOPF_HOPF if kind == HOPF_CURVE else ZERO_HOPF,
            lambda z, t, p: p.others if p is not None else _others(pencil, kind, z)[1],
        )
    )
    if lyapunov is not None and kind == HOPF_CURVE:
        tests.append((BAUTIN, lambda z, t, p: p.l1 if p is not None else lyapunov(z)))
    extra = []
    for a, b in zip(pts, pts[1:], strict=False):
        za, zb = vec(a), vec(b)
        chord = (zb - za) / S
        n = chord / np.linalg.norm(chord)

        def on(s, za=za, zb=zb, n=n, ta=a.tangent):
            ref = za + s * (zb - za)
            z = _newton(dfn, ref, n, ref, S)
            return (None, None) if z is None else (z, _tangent(dfn, z, S, ta))

        for label, test in tests:
            fa, fb = test(za, a.tangent, a), test(zb, b.tangent, b)
            if not (np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0):
                continue
            if label == CROSSING:  # q is known: Newton at that q from the chord's point
                z0 = za + fa / (fa - fb) * (zb - za)
                z0[1] = za[1] - fa  # q_k itself
                z = _newton(dfn, z0, None)
                t = None if z is None else _tangent(dfn, z, S, a.tangent)
            else:

                def f(s, test=test):
                    z, t = on(s)
                    return math.nan if z is None else test(z, t, None)

                z, t = on(_secant(f, 0.0, 1.0, fa, fb))
            if z is None:
                continue
            if not (min(U_range) <= z[0] <= max(U_range)):
                continue
            n_un, top = _others(pencil, kind, z)
            if label in (HOPF_HOPF, ZERO_HOPF):  # what crosses: a pair, or a real eigenvalue
                label = ZERO_HOPF if (kind == HOPF_CURVE) == _other_is_real(pencil, kind, z) \
                    else HOPF_HOPF  # fmt: skip
                if kind == FOLD_CURVE and label == HOPF_HOPF:
                    label = BOGDANOV_TAKENS  # two real eigenvalues at 0 on a fold curve
                    bt = bogdanov_takens(pencil, float(z[0]), float(z[1]))
                    if bt is not None:
                        z = np.array(bt)
            p = CurvePoint(U=z[0], q=z[1], omega=z[2] if kind == HOPF_CURVE else 0.0,
                           tangent=t, unstable=n_un, others=top, label=label)  # fmt: skip
            if lyapunov is not None and kind == HOPF_CURVE:
                p.l1 = lyapunov(z)
            extra.append((a, p))
    for a, p in reversed(extra):
        curve.points.insert(curve.points.index(a) + 1, p)
    for p in curve.points:
        if p.label and p.label != CROSSING:
            curve.special.append({"kind": p.label, "U": p.U, "q": p.q, "omega": p.omega,
                                  "l1": p.l1})  # fmt: skip
    if kind == HOPF_CURVE and curve.points and curve.points[-1].omega <= 1e-9:
        last = curve.points[-1]
        curve.special.append({"kind": BOGDANOV_TAKENS, "U": last.U, "q": last.q, "omega": 0.0,
                              "l1": math.nan})  # fmt: skip


def lyapunov_of(pencil: Pencil):
    """z = (U, q, omega) -> the first Lyapunov coefficient of the hanging state at the Hopf
    point z (Kuznetsov's formula on the nonlinear kernel: orbits.first_lyapunov): negative
    for a soft (supercritical) onset, positive for a hard one."""
    from .orbits import pipe_system
    from .orbits.hopf_point import first_lyapunov

    def l1(z) -> float:
        U, q, om = float(z[0]), float(z[1]), float(z[2])
        system = pipe_system(*pencil.objects(q), pencil.numerics, linear=False)
        y = np.zeros(system.n)
        A = system.jacobian4(y, U)
        lam, V = np.linalg.eig(A)
        k = int(np.argmin(np.abs(lam - 1j * om)))
        v = V[:, k] / np.linalg.norm(V[:, k])
        lamT, W = np.linalg.eig(A.T)
        p = W[:, int(np.argmin(np.abs(lamT - lam[k].conj())))]
        p = p / np.conj(np.vdot(p, v))
        return first_lyapunov(system, y, U, A, float(lam[k].imag), v, p)

    return l1


def _hard_stretch(points: list, i: int):
    """The points of a Hopf curve from its generalized Hopf point points[i] into the side
    where l1 > 0, while q moves one way, l1 stays positive and the curve bounds the stable
    state; and the q where the folds of cycles are started: the stretch's end, or midway to
    the next generalized Hopf point. None where there is no such side."""
    for step in (1, -1):
        j = i + step
        if not (0 <= j < len(points)) or not points[j].l1 > 0 or points[j].q == points[i].q:
            continue
        sense = math.copysign(1.0, points[j].q - points[i].q)
        out, next_gh = [points[i]], None
        while 0 <= j < len(points):
            p = points[j]
            if (p.q - out[-1].q) * sense <= 0.0 or p.unstable != 0:
                break
            if not p.l1 > 0:
                next_gh = p
                break
            out.append(p)
            j += step
        if len(out) < 2:
            return None
        q_end = out[-1].q if next_gh is None else 0.5 * (points[i].q + next_gh.q)
        return out, q_end
    return None


def cycle_fold_curves(pencil: Pencil, curves: list, q_range, q_at=(), options=None) -> list:
    """From each generalized Hopf point of a Hopf curve where it bounds the stable state,
    the curve of folds of cycles into the side where the onset is hard
    (orbits.cycle_folds.cycle_fold_curve, started at the far end of that side's stretch of
    the Hopf curve within q_range, or midway to the next generalized Hopf point): the edge
    of the bistable band between it and the Hopf curve. Its last point is the generalized
    Hopf point, whose special record gets the second Lyapunov coefficient l2 (and
    l2_error), or the reason why no fold was found (`cycle_folds`)."""
    from .orbits import pipe_system
    from .orbits.base import OrbitError
    from .orbits.cycle_folds import cycle_fold_curve

    def system_at(q):
        return pipe_system(*pencil.objects(q), pencil.numerics, linear=False)

    def same(a, b):
        return abs(a - b) <= 1e-12 * max(1.0, abs(b))

    out = []
    for c in curves:
        if c.kind != HOPF_CURVE:
            continue
        for i, gh in enumerate(c.points):
            if gh.label != BAUTIN or gh.unstable != 0:
                continue
            sp = next((x for x in c.special if x["kind"] == BAUTIN and same(x["q"], gh.q)), {})
            found = _hard_stretch(c.points, i)
            if found is None:
                sp["cycle_folds"] = "no stretch of hard onset that bounds the stable state"
                continue
            pts, q_start = found
            q_start = min(max(q_start, min(q_range)), max(q_range))
            order = np.argsort([p.q for p in pts])
            qs = np.array([pts[k].q for k in order])
            Us = np.array([pts[k].U for k in order])
            try:
                cur = cycle_fold_curve(system_at, q_start,
                                       {"U": gh.U, "q": gh.q, "omega": gh.omega},
                                       lambda q, qs=qs, Us=Us: float(np.interp(q, qs, Us)),
                                       q_at=q_at, options=options)  # fmt: skip
            except OrbitError as exc:
                sp["cycle_folds"] = str(exc)
                continue
            sp["l2"], sp["l2_error"] = cur.l2, cur.l2_error
            points = [CurvePoint(U=f.U, q=f.q, omega=2.0 * math.pi / f.period, tangent=None,
                                 unstable=0, others=math.nan,
                                 label=CROSSING if any(same(f.q, x) for x in q_at) else "",
                                 amplitude=f.figures.get("theta_tip_max_deg", math.nan))
                      for f in cur.folds]  # fmt: skip
            points.append(CurvePoint(U=gh.U, q=gh.q, omega=gh.omega, tangent=None, unstable=0,
                                     others=math.nan, label=BAUTIN, amplitude=0.0))  # fmt: skip
            out.append(Curve(CYCLE_FOLD_CURVE, points, stop=(
                f"{pencil.q} = {q_start:.6g}: started on the branch of cycles from the Hopf "
                f"point; {pencil.q} = {cur.stop}"), folds=cur.folds))  # fmt: skip
    return out


@dataclass
class Boundaries:
    """Every boundary curve found over q_range (Hopf and fold curves), and the inputs."""

    q: str
    q_range: tuple
    U_range: tuple
    curves: list
    seeds: list
    inputs: dict = field(default_factory=dict)
    wall_s: float = 0.0
    regions: tuple | None = None  # (q values, U values, code (q, U)): stability_regions

    def crossings_at(self, q: float) -> list:
        """Every crossing of the stability boundary at q: (U, kind, frequency), by U."""
        out = []
        for c in self.curves:
            out += [(p.U, c.kind, p.omega) for p in c.at_q(q)]
        return sorted(out)


REGION_Q, REGION_U = 61, 81  # the grid of stability_regions
STABLE, FLUTTERING, DIVERGING = 0, 1, 2  # its codes


def stability_regions(pencil: Pencil, q_range, U_range, nq: int = REGION_Q,
                      nU: int = REGION_U) -> tuple:  # fmt: skip
    """(q, U, code): the linear stability of the hanging state on an nq x nU grid, code
    STABLE, FLUTTERING (the eigenvalue of largest growth, beyond round-off, is complex) or
    DIVERGING (it is real). A picture of the regions between the curves for the figure's
    shading; the curves themselves are continued, not read off this grid."""
    from .crossings import NOISE
    from .stability import LinearStability

    q = np.linspace(min(q_range), max(q_range), nq)
    U = np.linspace(min(U_range), max(U_range), nU)
    code = np.zeros((nq, nU), dtype=np.int8)
    for i, qi in enumerate(q):
        ev = LinearStability(*pencil.objects(float(qi)), pencil.numerics).eigenvalues(U)
        g = ev.real - NOISE * (1.0 + np.abs(ev))
        k = np.argmax(g, axis=-1)
        top = np.take_along_axis(ev, k[:, None], axis=-1)[:, 0]
        unstable = np.take_along_axis(g, k[:, None], axis=-1)[:, 0] > 0.0
        code[i] = np.where(~unstable, STABLE, np.where(np.abs(top.imag) > NOISE * (
            1.0 + np.abs(top)), FLUTTERING, DIVERGING))  # fmt: skip
    return q, U, code


SEEDS = 5  # q values, evenly over the range, where every crossing starts a curve


def default_seeds(lo: float, hi: float, q_at=()) -> list:
    """Where the curves are started: SEEDS values evenly over [lo, hi] (a curve that crosses
    none of them within the U range is not found), and the q values asked for where they
    are no more than SEEDS (each seed costs a U_cr search, a ladder with a target)."""
    extra = [float(x) for x in q_at] if len(q_at) <= SEEDS else []
    out: list = []
    for x in sorted(extra + np.linspace(lo, hi, SEEDS).tolist()):  # one of each value
        if not out or abs(x - out[-1]) > 1e-12 * max(1.0, abs(x)):
            out.append(x)
    return out


def boundaries(pipe: Pipe, field_: Field, pattern: Pattern, numerics: Numerics, q: str,
               q_range, U_range=(0.0, 30.0), q_at=(), seeds=None, lyapunov: bool = True,
               options: CurveOptions | None = None, starts=None, regions: bool = False,
               cycle_folds: bool = False) -> Boundaries:  # fmt: skip
    """The Hopf and fold curves of the hanging state in (U, q) over q_range: each started
    from the crossings (stability.every_crossing) at the seed values of q (default:
    default_seeds; starts: {seed: crossings} found already, at this N or near
    it), a crossing already on a traced curve skipped; the curves' points at q_at and at the
    seeds labelled as crossings; regions: also the grid of stability_regions (for a
    figure's shading); cycle_folds (with lyapunov): also the curves of folds of cycles from
    the generalized Hopf points (cycle_fold_curves), their points at q_at labelled."""
    import time

    from .stability import LinearStability

    t0 = time.perf_counter()
    lo, hi = float(min(q_range)), float(max(q_range))
    seeds = default_seeds(lo, hi, q_at) if seeds is None else list(seeds)
    marks = sorted(set(float(x) for x in list(q_at) + seeds))
    pencil = Pencil(pipe, field_, pattern, numerics, q, (lo, hi))
    l1 = lyapunov_of(pencil) if lyapunov else None
    curves: list[Curve] = []
    for qs in seeds:
        if starts is not None and qs in starts:
            found = starts[qs]
        else:
            ls = LinearStability(*pencil.objects(qs), numerics)
            found = ls.critical_flow_velocity(U_max=max(U_range)).crossings
        for cr in found:
            kind = FOLD_CURVE if cr.kind == "divergence" else HOPF_CURVE
            guess = (cr.U, qs, cr.frequency) if kind == HOPF_CURVE else (cr.U, qs)
            start = _newton(_Defining(pencil, kind), np.asarray(guess, float), None)
            if start is None:
                continue
            known = any(c.kind == kind and any(abs(p.U - start[0]) <= 1e-6 * max(1.0, p.U)
                                               for p in c.at_q(qs)) for c in curves)  # fmt: skip
            if known or not (min(U_range) <= start[0] <= max(U_range)):
                continue
            try:
                curves.append(follow(pencil, kind, start, (lo, hi), U_range, marks, options,
                                     l1 if kind == HOPF_CURVE else None))  # fmt: skip
            except BoundaryError:
                continue
    if cycle_folds and l1 is not None:
        curves += cycle_fold_curves(pencil, curves, (lo, hi), q_at)
    from .params import as_dict

    regions = stability_regions(pencil, (lo, hi), U_range) if regions else None
    return Boundaries(q=q, q_range=(lo, hi), U_range=tuple(U_range), curves=curves,
                      seeds=seeds, inputs=as_dict(pipe, field_, pattern) | {
                          "modes": numerics.modes, "basis": numerics.basis},
                      wall_s=time.perf_counter() - t0, regions=regions)  # fmt: skip


def _seed_ladder(pen: Pencil, base: Numerics, s: float, target: float, u_max: float,
                 first_modes: int) -> tuple[list, int]:  # fmt: skip
    """(every crossing, N) at the seed q = s: stability's ladder (N raised by 2 until the
    tail from the last two changes of U_cr is below target |U_cr|, from first_modes), its
    first rung a scan and each later one Newton on the defining system from the last
    rung's U_cr (q held), then every crossing by a scan at the final N. Where that scan's
    first loss is not the ladder's U_cr (a lower crossing came in) or Newton fails,
    stability's ladder of scans decides."""
    from . import schema
    from .convergence import tail_estimate
    from .crossings import DIVERGENCE, LOSS, every_crossing
    from .stability import STABLE, LinearStability

    objs = pen.objects(s)
    num = replace(base, modes=max(base.modes, int(first_modes)), quadrature=None)

    def scans():
        r = LinearStability(*objs, base).converged(target, U_max=u_max, first_modes=first_modes,
                                                   crossing_xtol=1e-6)  # fmt: skip
        return r.crossings, r.truncation_modes

    first = LinearStability(*objs, num)._critical(u_max, schema.DU, schema.XTOL)
    if first.kind == STABLE:
        return scans()
    kind = FOLD_CURVE if first.kind == DIVERGENCE else HOPF_CURVE
    z = np.array([first.U_cr, s] + ([first.frequency] if kind == HOPF_CURVE else []))
    changes: list[float] = []
    while True:
        if num.modes + 2 > schema.MAX_MODES:
            return scans()
        num = replace(num, modes=num.modes + 2, quadrature=None)
        zn = _newton(_Defining(Pencil(*objs, num, pen.q), kind), z, None)
        if zn is None:
            return scans()
        changes.append(abs(zn[0] - z[0]))
        z = zn
        if len(changes) >= 2 and tail_estimate(changes[-2], changes[-1], num.modes - 2,
                                                num.modes) <= target * abs(z[0]):  # fmt: skip
            break
    ls = LinearStability(*objs, num)
    found = every_crossing(ls, *ls.scan(u_max, schema.DU), 1e-6)
    if not found or found[0].direction != LOSS or abs(found[0].U - z[0]) > 1e-5 * z[0]:
        return scans()
    return found, num.modes


def converged_boundaries(
    pipe: Pipe,
    field_: Field,
    pattern: Pattern,
    numerics: Numerics,
    q: str,
    q_range,
    target: float | None = None,
    **kw,
) -> Boundaries:
    """boundaries() with their truncation error: with a target, on the Legendre basis at the
    largest N at which U_cr meets the target at the seeds (stability's ladder, each seed's
    from the N of the seeds before it, its crossings refined by the curves' Newton); then every
    crossing of every curve, and every fold of cycles, re-solved at N + 2 (q held) and its
    U's change stored as `U_error` on the point (inf where it is not found there)."""
    import time

    from .convergence import target_numerics

    t0 = time.perf_counter()
    lo, hi = float(min(q_range)), float(max(q_range))
    seeds = kw.get("seeds") or default_seeds(lo, hi, kw.get("q_at", ()))
    kw["seeds"] = seeds
    if target is not None:
        base = target_numerics(numerics)
        pen = Pencil(pipe, field_, pattern, base, q)
        u_max = max(kw.get("U_range", (0.0, 30.0)))
        starts, modes = {}, base.modes
        for s in seeds:  # each ladder from where the last ended, less the two rungs it needs
            starts[s], n = _seed_ladder(pen, base, s, target, u_max, modes - 4)
            modes = max(modes, n)
        numerics = replace(base, modes=modes, quadrature=None)
        kw["starts"] = starts  # Newton takes them to N
    out = boundaries(pipe, field_, pattern, numerics, q, (lo, hi), **kw)
    finer = replace(numerics, modes=numerics.modes + 2, quadrature=None)
    fine = Pencil(pipe, field_, pattern, finer, q, (lo, hi))
    for c in out.curves:
        if c.kind == CYCLE_FOLD_CURVE:
            _cycle_fold_errors(c, fine, numerics.modes)
            continue
        dfn = _Defining(fine, c.kind)
        for p in c.points:
            if p.label != CROSSING:
                continue
            z0 = np.array([p.U, p.q] + ([p.omega] if c.kind == HOPF_CURVE else []))
            dfn.borders = None
            z = _newton(dfn, z0, None)
            p.U_error = abs(z[0] - p.U) if z is not None else math.inf
    out.inputs |= {"modes": numerics.modes, "basis": numerics.basis, "target": target}
    out.wall_s = time.perf_counter() - t0
    return out


def _cycle_fold_errors(c: Curve, fine: Pencil, modes: int) -> None:
    """Each fold of cycles of c re-located at N + 2 at its q (orbits.cycle_folds.fold_error),
    its U's change stored as U_error (inf where it is not found there)."""
    from .orbits import pipe_system
    from .orbits.cycle_folds import fold_error

    for p, f in zip(c.points, c.folds, strict=False):
        system = pipe_system(*fine.objects(f.q), fine.numerics, linear=False)
        p.U_error = fold_error(f, system, modes, fine.numerics.modes)
