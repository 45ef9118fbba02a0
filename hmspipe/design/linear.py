"""U_cr of a pattern of the family and its exact gradient in the coefficients (and in P).

U_cr is where the critical eigenvalue Omega of the pencil Q(Omega; U, c) (boundary.Pencil's
form of Eq. 27) crosses the imaginary axis, so dU_cr/dc_k = -Re(dOmega/dc_k) / Re(dOmega/dU),
with dOmega/dp = -w^H Q_p v / w^H Q_Omega v for the right and left null vectors v, w of Q
(eigenvalue perturbation). Q_c is exact too: Mbar, K, K_gamma and K_m1 are linear in the
material laws mu, J, T, lam sampled on the grid (galerkin.PipeModel.linear_of), and the laws'
derivatives in c_k follow from Eqs. (1)-(3): lam' = b_k, phi' = phi0 b_k,
J' = E'(phi) phi' / E(phi0), Gam' = (1 - r) phi' / rho(phi0), mu' = (1 - beta) Gam',
T' = (1 - beta) (1 - r) phi0 int_s^1 b_k / rho(phi0). Q_P = K_m1 (Eq. 24). A design that
also moves phi0 (at fixed groups) or P (family.Space) has their directions too: phi0's
material derivative (phi0_derivative) and Q_P.

U_cr is the least of the crossings of the modes, and where two modes cross together it is
not differentiable (a max-min of eigenvalues: the optimum of a design often sits there). So
each flutter mode whose eigenvalue at U_cr lies within NEAR_CRITICAL of the axis has its own
crossing U_j (Newton on the bordered g(i omega; U) = 0 from that eigenvalue) with its own
gradient (Evaluation.modes), and problem.optimize maximizes t under t <= U_j for them all
(the epigraph form, smooth where U_cr is not). U_cr also jumps where a mode whose growth rate
has a local maximum near the axis at some U* near or below U_cr touches it (a loss and a
regain are born there: the S-shaped boundaries of Gregory and Paidoussis); each mode's
maximum, with its gradient dRe(Omega)/dc at U* (the U* term vanishes at a maximum), is
Evaluation.touches, and the optimizer keeps them below the axis. A maximum already above the
axis is a window of flutter; where it is thinner than the U_cr scan's step, the scan steps
over it, and U_cr is the window's loss (first_loss), found from that maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..boundary import Borders, bordered
from ..errors import HmspipeError
from ..galerkin import PipeModel
from ..params import Field, Material, Numerics, Pipe, density, young_ratio
from .family import Bernstein, Space, as_space


class DesignError(HmspipeError):
    """A design that cannot be evaluated (no flutter within U_max, say)."""


@dataclass
class Evaluation:
    """U_cr of one design, its gradient in the coefficients and in P, kind and frequency."""

    c: np.ndarray
    U_cr: float
    gradient: np.ndarray
    kind: str
    frequency: float
    dU_dP: float = float("nan")
    modes: list = None  # (U_j, gradient_j, omega_j) of the critical and near-critical modes
    touches: list = None  # (Re Omega*, gradient, U*, |Omega*|) of growth maxima near the axis

    @property
    def value(self) -> float:
        return self.U_cr


def evaluate(pipe: Pipe, field_: Field, numerics: Numerics, family: Bernstein | Space, c,
             U_max: float = 40.0) -> Evaluation:  # fmt: skip
    """U_cr of lam = family(c) and its exact gradient (see the module); for a Space, c is its
    x (the coefficients, then the free parameters, which replace the scene's)."""
    from ..stability import DIVERGENCE, FLUTTER, LinearStability

    space = as_space(family)
    c = np.asarray(c, dtype=float)
    pipe, field_, pattern = space.at(c, pipe, field_)
    ls = LinearStability(pipe, field_, pattern, numerics)
    r, bumps, U, frequency, windows = onset(ls, U_max)
    if r.kind not in (FLUTTER, DIVERGENCE):
        raise DesignError(f"no loss of stability up to U = {U_max:g} for this pattern")
    if r.U_cr <= 0.0:
        raise DesignError("the hanging state is unstable already without flow (U_cr = 0)")
    model = ls.model
    lin = model.linear
    P = field_.P
    if frequency:  # the crossing polished by Newton, for its null vectors
        found = mode_crossing(lin, P, U, frequency)
        if found is not None and abs(found[0] - U) <= 1e-8 * U:
            U, frequency = found[0], found[1]
    om = 1j * frequency if frequency else 0.0
    Q = om * om * lin.Mbar + om * (U * lin.G1 + lin.D) + lin.stiffness(U, P)
    _, v, w = bordered(Q, Borders.at(Q))
    derivs = [(None if dm is None else model.linear_of(dm, material_only=True), dP)
              for dm, dP in directions(model, pipe, space)]  # fmt: skip

    def Q_p(om, d, dP):
        """dQ along one direction: a material derivative d (its matrices) and dP."""
        out = dP * lin.K_m1
        return out if d is None else out + om * om * d.Mbar + d.K + d.K_gamma + P * d.K_m1

    def gradient(om, v, w, U):
        den = w.conj() @ (2.0 * om * lin.Mbar + (U * lin.G1 + lin.D)) @ v
        dom_dU = -(w.conj() @ (om * lin.G1 + 2.0 * U * lin.K_U1) @ v) / den

        def dU(Qp) -> float:
            return float(-(-(w.conj() @ Qp @ v) / den).real / dom_dU.real)

        return np.array([dU(Q_p(om, d, dP)) for d, dP in derivs]), dU(lin.K_m1)

    grad, dP = gradient(om, v, w, U)
    modes = [(U, grad, frequency)]
    later = [(r.U_cr, r.frequency)] if windows else []  # the scan's crossing, now above U
    later += [(Uw, ww) for Uw, ww in windows if Uw > U]
    for Uj, wj in later:
        if wj:
            Qj = -wj * wj * lin.Mbar + 1j * wj * (Uj * lin.G1 + lin.D) + lin.stiffness(Uj, P)
            _, vj, wwj = bordered(Qj, Borders.at(Qj))
            modes.append((Uj, gradient(1j * wj, vj, wwj, Uj)[0], wj))
    if frequency:
        for omega_j in near_critical(np.ravel(ls.eigenvalues(U)), frequency):
            found = mode_crossing(lin, P, U, omega_j)
            if found is not None and all(abs(found[1] - m[2]) > 1e-6 * m[2] for m in modes):
                Uj, wj, vj, ww = found
                modes.append((Uj, gradient(1j * wj, vj, ww, Uj)[0], wj))
    touches = []
    for Us, z, _ in bumps:
        Qs = z * z * lin.Mbar + z * (Us * lin.G1 + lin.D) + lin.stiffness(Us, P)
        _, vs, ws = bordered(Qs, Borders.at(Qs))
        den = ws.conj() @ (2.0 * z * lin.Mbar + (Us * lin.G1 + lin.D)) @ vs
        g = np.array([float((-(ws.conj() @ Q_p(z, d, dP) @ vs) / den).real)
                      for d, dP in derivs])  # fmt: skip
        touches.append((float(z.real), g, Us, abs(z)))
    kind = FLUTTER if windows else r.kind
    return Evaluation(c=c, U_cr=U, gradient=grad, kind=kind, frequency=frequency,
                      dU_dP=dP, modes=modes, touches=touches)  # fmt: skip


def onset(ls, U_max: float) -> tuple:
    """(r, bumps, U, frequency, windows): the scan's U_cr r (LinearStability), the growth
    maxima near the axis (growth_maxima) and the first loss of stability (first_loss)."""
    from ..stability import DIVERGENCE, FLUTTER

    r = ls.critical_flow_velocity(U_max=U_max)
    if r.kind not in (FLUTTER, DIVERGENCE) or not r.U_cr > 0.0:
        return r, [], r.U_cr, r.frequency, []
    bumps = growth_maxima(ls, r.U_cr)
    return (r, bumps, *first_loss(r, bumps))


def first_loss(r, bumps) -> tuple[float, float, list]:
    """(U, frequency, windows) of the first loss of stability: the scan's crossing r, or the
    loss crossing of a window of flutter it stepped over (a bump of growth_maxima above the
    axis below r.U_cr, thinner than the scan's step); windows lists those (U, omega)."""
    windows = sorted((loss for _, _, loss in bumps if loss is not None
                      and loss[0] < r.U_cr * (1.0 - 1e-12)), key=lambda uw: uw[0])  # fmt: skip
    if windows and windows[0][0] < r.U_cr:
        return windows[0][0], windows[0][1], windows
    return r.U_cr, r.frequency, []


TOUCH_SCAN = 80  # U values of the scan for growth maxima up to U_cr
TOUCH_ABOVE = 0.02  # and this far beyond it (relative): a bump there is born below U_cr soon


def growth_maxima(ls, U_cr: float) -> list:
    """(U*, Omega*, loss) of the local maxima in U of each flutter mode's growth rate (each
    mode followed, LinearStability.loci) on (0, (1 + TOUCH_ABOVE) U_cr) that come within
    NEAR_CRITICAL Im Omega of the axis (either side): a scan, each of its intervals where a
    mode is that near the axis scanned again TOUCH_FINE times finer, then golden-section
    refinement on the followed eigenvalue. A mode other than the critical one can have its
    maximum just beside U_cr (P = 100: a pair at Im 50 peaks at Re -0.4 just above the
    critical crossing, and a step of the coefficients of 3e-3 brings it across, U_cr falling
    by 0.04; P = 150: a pair at Im 66 is above the axis on [17.102, 17.126] only, between
    two points of the U_cr scan). A maximum above the axis is a window of flutter: `loss` is
    its loss crossing (U, omega), else None; so the touch a design keeps below the axis
    passes through it continuously."""
    top = (1.0 + TOUCH_ABOVE) * U_cr
    U = np.linspace(0.0, top, TOUCH_SCAN + 2)[1:]
    paths = ls.loci(U)
    out: list = []
    for j in range(paths.shape[1]):
        z = paths[:, j]
        _maxima_along(ls, U, z, U_cr, out)
        near = (z.imag > 0.0) & (np.abs(z.real) < NEAR_CRITICAL * z.imag)
        for i in np.flatnonzero(near[:-1] | near[1:]):
            fine = np.linspace(U[i], U[i + 1], TOUCH_FINE + 1)
            ev = ls.eigenvalues(fine)
            ev = ev.real + 1j * np.abs(ev.imag)
            zf = np.empty(fine.size, dtype=complex)
            zf[0] = z[i]
            for m in range(1, fine.size):
                zf[m] = ev[m][int(np.argmin(np.abs(ev[m] - zf[m - 1])))]
            _maxima_along(ls, fine, zf, U_cr, out)
    return out


TOUCH_FINE = 40  # points of the finer scan of an interval where a mode is near the axis


def _maxima_along(ls, U: np.ndarray, z: np.ndarray, U_cr: float, out: list) -> None:
    """growth_maxima's local maxima of one followed eigenvalue sampled at U (z), refined
    and classified, appended to out where they are new."""
    re, im = z.real, z.imag
    for k in range(1, U.size - 1):
        if not (re[k] >= re[k - 1] and re[k] >= re[k + 1] and im[k] > 0.0
                and re[k] > -2.0 * NEAR_CRITICAL * im[k]):  # fmt: skip
            continue
        Us, zs = _followed_maximum(ls, U[k - 1], U[k + 1], z[k], 1e-9 * U_cr)
        fresh = all(abs(Us - u) > 1e-6 * U_cr or abs(zs - w) > 1e-6 * abs(zs)
                    for u, w, _ in out)  # fmt: skip
        if not (abs(zs.real) < NEAR_CRITICAL * zs.imag and fresh):
            continue
        if zs.real < 0.0:
            out.append((Us, zs, None))
            continue
        left = np.flatnonzero(re[:k] < 0.0)  # a window: above the axis, as continuous as
        if left.size:  # below it; its loss from the last stable sample before the maximum
            a = int(left[-1])
            out.append((Us, zs, _loss_crossing(ls, U[a], z[a], Us, zs)))


def _loss_crossing(ls, a: float, za: complex, b: float, zb: complex) -> tuple[float, float]:
    """(U, omega) where the followed eigenvalue, stable at a (za) and unstable at b (zb),
    crosses the axis: bisection, each midpoint's eigenvalue the one nearest the mean of the
    bracket's, to 1e-13 relative."""
    while b - a > 1e-13 * b:
        m = 0.5 * (a + b)
        ev = np.ravel(ls.eigenvalues(m))
        ev = ev.real + 1j * np.abs(ev.imag)
        z = complex(ev[int(np.argmin(np.abs(ev - 0.5 * (za + zb))))])
        if z.real < 0.0:
            a, za = m, z
        else:
            b, zb = m, z
    return 0.5 * (a + b), 0.5 * (za.imag + zb.imag)


def _followed_maximum(ls, a: float, b: float, z0: complex, tol: float) -> tuple:
    """(U*, Omega*) of the maximum of Re Omega on [a, b] for the eigenvalue that is z0 inside
    it, by golden sections, each step's eigenvalue the one nearest the last."""
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    z = complex(z0)

    def growth(u: float) -> float:
        nonlocal z
        ev = np.ravel(ls.eigenvalues(u))
        z = complex(ev[int(np.argmin(np.abs(ev - z)))])
        return z.real

    while b - a > tol:
        x1, x2 = b - phi * (b - a), a + phi * (b - a)
        if growth(x1) >= growth(x2):
            b = x2
        else:
            a = x1
    Us = 0.5 * (a + b)
    growth(Us)
    return Us, complex(z.real, abs(z.imag))


NEAR_CRITICAL = 0.02  # a pair with Re Omega > -NEAR_CRITICAL Im Omega at U_cr is tracked too


def near_critical(ev: np.ndarray, omega_cr: float) -> list:
    """The frequencies of the flutter pairs near the axis at U_cr, the critical one left out."""
    ev = ev[ev.imag > 0.0]
    pick = ev[(ev.real > -NEAR_CRITICAL * ev.imag) & (np.abs(ev.imag - omega_cr) >
                                                       1e-6 * omega_cr)]  # fmt: skip
    return [float(z.imag) for z in pick]


def mode_crossing(lin, P, U0, omega0, tol=1e-12, iterations=30):
    """(U, omega, v, w) where the pair near i omega0 at U0 crosses the axis: Newton on the
    bordered g(i omega; U) = 0 (two real equations in U and omega), or None."""
    U, om = float(U0), float(omega0)

    def Q(U, om):
        z = 1j * om
        return z * z * lin.Mbar + z * (U * lin.G1 + lin.D) + lin.stiffness(U, P)

    br = Borders.at(Q(U, om))
    for _ in range(iterations):
        z = 1j * om
        g, v, w = bordered(Q(U, om), br)
        gU = -(w.conj() @ (z * lin.G1 + 2.0 * U * lin.K_U1) @ v)
        gw = -(w.conj() @ (1j * (2.0 * z * lin.Mbar + U * lin.G1 + lin.D)) @ v)
        A = np.array([[gU.real, gw.real], [gU.imag, gw.imag]])
        try:
            dU, dw = np.linalg.solve(A, [-g.real, -g.imag])
        except np.linalg.LinAlgError:
            return None
        U, om = U + dU, om + dw
        if abs(dU) <= tol * (1.0 + abs(U)) and abs(dw) <= tol * (1.0 + abs(om)):
            g, v, w = bordered(Q(U, om), br)
            return (U, om, v, w) if U > 0 and om > 0 else None
    return None


def material_derivatives(model: PipeModel, pipe: Pipe, family: Bernstein, s=None
                         ) -> list[Material]:  # fmt: skip
    """The derivatives of the material laws in each coefficient c_k (Eqs. 1-3; the module), on
    the model's grid or at the points s."""
    s = model.grid.s if s is None else np.asarray(s, dtype=float)
    lam = model.pattern.values(s)
    r = pipe.density_ratio
    rho0 = density(pipe.phi0, r)
    dE = young_slope(pipe.phi0 * lam)
    out = []
    for bk, tk in zip(family.basis(s), family.tail_integral(s), strict=True):
        dphi = pipe.phi0 * bk
        dgam = (1.0 - r) * dphi / rho0
        dT = (1.0 - pipe.beta) * (1.0 - r) * pipe.phi0 * tk / rho0
        out.append(Material(s=s, J=dE * dphi / young_ratio(pipe.phi0), Gam=dgam,
                            mu=(1.0 - pipe.beta) * dgam, T=dT, lam=bk))  # fmt: skip
    return out


def phi0_derivative(model: PipeModel, pipe: Pipe, s=None) -> Material:
    """The derivative of the material laws in phi0 at fixed lam and fixed groups (Eqs. 1-3,
    16): phi = phi0 lam, so J' = (E'(phi) lam - J E'(phi0)) / E(phi0),
    Gam' = (1 - r) (lam - Gam) / rho(phi0), mu' = (1 - beta) Gam',
    T' = (1 - beta) int_s^1 Gam'; all vanish for a uniform lam (phi0 then changes nothing)."""
    s = model.grid.s if s is None else np.asarray(s, dtype=float)
    pattern = model.pattern
    lam = pattern.values(s)
    r, phi0 = pipe.density_ratio, pipe.phi0
    rho0 = density(phi0, r)
    J = young_ratio(phi0 * lam) / young_ratio(phi0)
    gam = density(phi0 * lam, r) / rho0
    dJ = (young_slope(phi0 * lam) * lam - J * young_slope(phi0)) / young_ratio(phi0)
    dgam = (1.0 - r) * (lam - gam) / rho0
    tail_lam = pattern.integral_from(s)
    tail_gam = (r * (1.0 - s) + (1.0 - r) * phi0 * tail_lam) / rho0
    dT = (1.0 - pipe.beta) * (1.0 - r) * (tail_lam - tail_gam) / rho0
    return Material(s=s, J=dJ, Gam=dgam, mu=(1.0 - pipe.beta) * dgam, T=dT,
                    lam=np.zeros_like(s))  # fmt: skip


def directions(model: PipeModel, pipe: Pipe, space: Space, s=None) -> list:
    """(material derivative or None, dP) along each variable of the space: the coefficients'
    material derivatives, then phi0's, then P's (no material change, dP = 1)."""
    out = [(dm, 0.0) for dm in material_derivatives(model, pipe, space.family, s)]
    for name in space.free:
        out.append((phi0_derivative(model, pipe, s), 0.0) if name == "phi0" else (None, 1.0))
    return out


def young_slope(phi) -> np.ndarray:
    """d/dphi of E(phi) / E0 = exp(2.5 phi / (1 - 1.35 phi)) (Eq. 1)."""
    phi = np.asarray(phi, dtype=float)
    return young_ratio(phi) * 2.5 / (1.0 - 1.35 * phi) ** 2
