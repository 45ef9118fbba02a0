"""Why the Legendre basis needs N = 9 for U_cr to 1e-6 (uniform P = 40), and what other trial
spaces of the same size give.

    python scripts/basis_alternatives.py

Prints (beta 0.142, gamma 18.9, alpha 0.0018, uniform magnetization, P = 40):
  1. the Legendre coefficients of the converged flutter mode theta(s) at U_cr (N = 24): the
     best any N-dimensional polynomial space can do is set by the coefficients past degree N;
  2. the relative U_cr error against N for: Legendre (= any polynomial basis vanishing at the
     clamp), Legendre in a Kosloff-Tal-Ezer mapped variable (alpha 0.5, 0.8), and N - 2
     Legendre functions plus sin(k s), 1 - cos(k s) for fixed k = 6, 8, 10, 12.
The alternative bases are swapped in through galerkin.make_basis (an experiment, not an
option of the tool); their Phi = int_0^s phi is integrated numerically.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from numpy.polynomial import legendre

from hmspipe import galerkin
from hmspipe.basis import BasisValues, LegendreBasis
from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability

CASE = dict(pipe=Pipe(), field=Field(P=40.0), pattern=Pattern(None))
_XG, _WG = legendre.leggauss(80)


class MappedLegendre:
    """phi_n = P_n(g) + P_(n-1)(g), g = arcsin(a x) / arcsin(a), x = 2 s - 1."""

    def __init__(self, modes: int, a: float):
        self.modes, self.a = modes, a

    def _values(self, s):
        xi = 2.0 * s - 1.0
        a = self.a
        x = np.arcsin(a * xi) / np.arcsin(a)
        dx = a / np.sqrt(1.0 - (a * xi) ** 2) / np.arcsin(a)
        n = np.arange(1, self.modes + 1)
        eye = np.eye(self.modes + 2)
        V = legendre.legvander(x, self.modes + 1).T
        dP = np.array([legendre.legval(x, legendre.legder(eye[k])) for k in range(self.modes + 1)])
        return V[n] + V[n - 1], 2.0 * dx * (dP[n] + dP[n - 1])

    def __call__(self, s) -> BasisValues:
        s = np.asarray(s, dtype=float)
        phi, dphi = self._values(s)
        Phi = np.array([self._values(0.5 * sk * (_XG + 1.0))[0] @ (0.5 * sk * _WG) for sk in s]).T
        return BasisValues(phi=phi, dphi=dphi, d2phi=np.zeros_like(phi), Phi=Phi)


class TrigEnriched:
    """N - 2 Legendre functions and sin(k s), 1 - cos(k s)."""

    def __init__(self, modes: int, k: float):
        self.modes, self.k = modes, k

    def __call__(self, s) -> BasisValues:
        s = np.asarray(s, dtype=float)
        L, k = LegendreBasis(self.modes - 2)(s), self.k
        sn, cs = np.sin(k * s), np.cos(k * s)
        return BasisValues(
            phi=np.vstack([L.phi, sn, 1.0 - cs]),
            dphi=np.vstack([L.dphi, k * cs, k * sn]),
            d2phi=np.zeros((self.modes, s.size)),
            Phi=np.vstack([L.Phi, (1.0 - cs) / k, s - sn / k]),
        )


@contextmanager
def trial_space(factory):
    original = galerkin.make_basis
    galerkin.make_basis = lambda name, modes, roots="exact": factory(modes)
    try:
        yield
    finally:
        galerkin.make_basis = original


def ucr(modes: int, quadrature=None) -> float:
    num = Numerics(modes=modes, basis="legendre", quadrature=quadrature)
    return LinearStability(numerics=num, **CASE).critical_flow_velocity().U_cr


def main() -> None:
    ls = LinearStability(numerics=Numerics(modes=24, basis="legendre"), **CASE)
    res = ls.critical_flow_velocity()
    ref = res.U_cr
    A = ls._companion(ref)[0]
    w, V = np.linalg.eig(A)
    i = int(np.argmax(w.real))
    p = V[:24, i]
    a = np.zeros(25, complex)
    a[1:] += p
    a[:-1] += p
    a = np.abs(a) / np.abs(a).max()
    k = np.sqrt((ref**2 + np.sqrt(ref**4 + 4 * w[i].imag ** 2)) / 2)
    print(f"U_cr = {ref:.9f}, Omega = {w[i].imag:.4f} i, k from k^4 - U^2 k^2 - Omega^2: {k:.2f}")
    print("Legendre coefficients of theta: "
          + ", ".join(f"{d}: {a[d]:.1e}" for d in range(4, 14)))  # fmt: skip
    modes = range(4, 11)
    print("\n| trial space | " + " | ".join(f"N = {n}" for n in modes) + " |")
    print("|---|" + "---:|" * len(modes))
    rows = [("Legendre (any polynomial basis)", None)]
    rows += [(f"mapped Legendre, a = {a_}", lambda n, a_=a_: MappedLegendre(n, a_))
             for a_ in (0.5, 0.8)]  # fmt: skip
    rows += [(f"Legendre + sin, cos at k = {k_:g}", lambda n, k_=k_: TrigEnriched(n, k_))
             for k_ in (6.0, 8.0, 10.0, 12.0)]  # fmt: skip
    for label, factory in rows:
        if factory is None:
            errs = [abs(ucr(n) - ref) / ref for n in modes]
        else:
            with trial_space(factory):
                errs = [abs(ucr(n, quadrature=64) - ref) / ref for n in modes]
        print(f"| {label} | " + " | ".join(f"{e:.1e}" for e in errs) + " |")


if __name__ == "__main__":
    main()
