"""Convergence in the number of Galerkin modes: the tail of a sequence of changes, and
the basis a target climbs N on.

Used by steady (the figures of a steady state) and stability (U_cr) alike: a result at N
modes is followed by N + 2, N + 4, ..., and its distance from the converged answer is
estimated from the last two changes, never from one (docs/MODEL.md, Sec. 3.1; README,
"Accuracy").
"""

from __future__ import annotations

import math

SAFETY = 3.0  # Roache's factor of safety for an estimate from few grids (his GCI, Fs = 3)
# The relative precision of a located U (U_cr by brentq on the growth rate, a Hopf point by
# the secant, a curve's crossing by Newton): reproducible to about 1e-10 up to N = 30 on the
# Legendre basis (the stiff Jacobian's Re(lambda) is no better); tail_estimate's floor for
# a ladder of such U, whose changes stop shrinking once N has converged them
U_NOISE = 1e-8
# A change that falls by more than 20 times in one step of two modes is not extrapolated:
# such a drop can be one figure passing near its limit by chance, the next change as large
# again (the graded pipe at P = 40, U = 15.93: changes 1.0e-3, 2.8e-5, then 3.6e-5); its
# tail is SAFETY times the last change.
RHO_UNTRUSTED = 0.05


def tail_estimate(d_prev: float, d_last: float, n_prev: int, n_last: int,
                  floor: float = 0.0) -> float:  # fmt: skip
    """What the changes still to come add up to, from the last two changes of the figures
    (d_prev from n_prev - 2 to n_prev modes, d_last from n_last - 2 to n_last), under both
    models of convergence and taking the larger: geometric (d_last rho / (1 - rho), rho =
    d_last / d_prev) and algebraic (d ~ N^-p: the tail of steps of 2 is about
    d_last n_last / (2 (p - 1))); times SAFETY, and never below the last change itself (the
    figures of a Galerkin series do not converge monotonically, and two changes can
    undersell the next: checked against converged references in
    scripts/converged_accuracy.py). inf when the changes do not shrink. Where both changes
    are at or below `floor`, the precision of the values themselves, they are their solvers'
    noise (converged in N, the changes need not shrink, nor shrink like a series): the tail
    is that precision (or SAFETY times the last change, if larger). Where the last change is
    below RHO_UNTRUSTED times the one before, the rate is not trusted and the tail is SAFETY
    times the last change. Nor is the tail ever
    below that precision when only the last change is (the Hopf point of the graded pipe at
    P = 40: changes 1.3e-7 then 7e-10 gave 7e-10 where the w-form's U is 1.1e-9 away)."""
    if not (math.isfinite(d_prev) and math.isfinite(d_last)):
        return math.inf
    if d_last == 0.0:
        return floor
    if d_prev <= floor and d_last <= floor:
        return max(SAFETY * d_last, floor)
    if d_prev <= d_last:
        return math.inf
    rho = d_last / d_prev
    if rho < RHO_UNTRUSTED:  # a drop this sudden is a cancellation, not a rate to extrapolate
        return max(SAFETY * d_last, floor)
    geometric = d_last * rho / (1.0 - rho)
    p = math.log(d_prev / d_last) / math.log(n_last / n_prev)
    algebraic = d_last * n_last / (2.0 * (p - 1.0)) if p > 1.0 else math.inf
    return max(SAFETY * max(geometric, algebraic), d_last, floor)


TARGET_BASIS = "legendre"


def target_numerics(numerics):
    """The discretization a target climbs N on: the Legendre basis, asked for or not. It
    converges spectrally for every scene, where the paper's basis (phi''(1) = 0 for every
    term) converges algebraically wherever the field acts at the tip (P lam(1) != 0: the
    exact solution has J theta_ss(1) = P lam(1) sin theta(1); docs/MODEL.md, Sec. 2.3) and
    its truncation estimates stay loose elsewhere (the graded pipe at P = 40 near its onset
    ran the cantilever series to N = 40 without meeting 1e-3, with a true error of 2e-5;
    Legendre meets it at N = 14: docs/converged_accuracy.md)."""
    from dataclasses import replace

    if numerics.basis == TARGET_BASIS:
        return numerics
    return replace(numerics, basis=TARGET_BASIS, quadrature=None)
