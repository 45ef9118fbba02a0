"""U_cr of a pattern of the family and its exact gradient in the coefficients (and in P).

U_cr is where the critical eigenvalue Omega of the pencil Q(Omega; U, c) (boundary.Pencil's
form of Eq. 27) crosses the imaginary axis, so dU_cr/dc_k = -Re(dOmega/dc_k) / Re(dOmega/dU),
with dOmega/dp = -w^H Q_p v / w^H Q_Omega v for the right and left null vectors v, w of Q
(eigenvalue perturbation). Q_c is exact too: Mbar, K, K_gamma and K_m1 are linear in the
material laws mu, J, T, lam sampled on the grid (galerkin.PipeModel.linear_of), and the laws'
derivatives in c_k follow from Eqs. (1)-(3): lam' = b_k, phi' = phi0 b_k,
J' = E'(phi) phi' / E(phi0), Gam' = (1 - r) phi' / rho(phi0), mu' = (1 - beta) Gam',
T' = (1 - beta) (1 - r) phi0 int_s^1 b_k / rho(phi0). Q_P = K_m1 (Eq. 24).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..boundary import Borders, bordered
from ..errors import HmspipeError
from ..galerkin import PipeModel
from ..params import Field, Material, Numerics, Pipe, density, young_ratio
from .family import Bernstein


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

    @property
    def value(self) -> float:
        return self.U_cr


def evaluate(pipe: Pipe, field_: Field, numerics: Numerics, family: Bernstein, c,
             U_max: float = 40.0) -> Evaluation:  # fmt: skip
    """U_cr of lam = family(c) and its exact gradient (see the module)."""
    from ..stability import DIVERGENCE, FLUTTER, LinearStability

    c = np.asarray(c, dtype=float)
    ls = LinearStability(pipe, field_, family.pattern(c), numerics)
    r = ls.critical_flow_velocity(U_max=U_max)
    if r.kind not in (FLUTTER, DIVERGENCE):
        raise DesignError(f"no loss of stability up to U = {U_max:g} for this pattern")
    model = ls.model
    lin = model.linear
    U = r.U_cr
    om = 1j * r.frequency if r.kind == FLUTTER else 0.0
    P = field_.P
    Q = om * om * lin.Mbar + om * (U * lin.G1 + lin.D) + lin.stiffness(U, P)
    _, v, w = bordered(Q, Borders.at(Q))
    den = w.conj() @ (2.0 * om * lin.Mbar + (U * lin.G1 + lin.D)) @ v
    dom_dU = -(w.conj() @ (om * lin.G1 + 2.0 * U * lin.K_U1) @ v) / den

    def dU(Qp) -> float:
        return float(-(-(w.conj() @ Qp @ v) / den).real / dom_dU.real)

    grad = np.empty(family.size)
    for k, dm in enumerate(material_derivatives(model, pipe, family)):
        d = model.linear_of(dm, material_only=True)
        grad[k] = dU(om * om * d.Mbar + d.K + d.K_gamma + P * d.K_m1)
    return Evaluation(c=c, U_cr=U, gradient=grad, kind=r.kind, frequency=r.frequency,
                      dU_dP=dU(lin.K_m1))  # fmt: skip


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


def young_slope(phi) -> np.ndarray:
    """d/dphi of E(phi) / E0 = exp(2.5 phi / (1 - 1.35 phi)) (Eq. 1)."""
    phi = np.asarray(phi, dtype=float)
    return young_ratio(phi) * 2.5 / (1.0 - 1.35 * phi) ** 2
