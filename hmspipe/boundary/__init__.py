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

The parts, one algorithm a module: base (the names and the plain results), pencil (Q and
its bordering), defining (the defining systems, Newton, the tangent, the Bogdanov-Takens
system), curves (one curve by continuation), events (its special points, l1), regions (the
shading grid), hard_flutter (the folds of cycles from the generalized Hopf points) and run
(the entry points). The package imports its parts when they are first used: reading the
names (as the store and the plots do) loads no model.
"""

from __future__ import annotations

from ..lazy import lazy_names

_PARTS = {
    "base": ("HOPF_CURVE", "FOLD_CURVE", "CYCLE_FOLD_CURVE", "FOLD_IN_Q", "CROSSING", "HOPF_HOPF",
             "ZERO_HOPF", "BOGDANOV_TAKENS", "BAUTIN", "STABLE", "FLUTTERING", "DIVERGING",
             "BoundaryError", "CurvePoint", "Curve", "Boundaries"),
    "pencil": ("Pencil", "Borders", "bordered"),
    "defining": ("bogdanov_takens", "growth_slope", "other_eigenvalues"),
    "curves": ("CurveOptions", "follow"),
    "events": ("lyapunov_of",),
    "regions": ("REGION_Q", "REGION_U", "stability_regions"),
    "hard_flutter": ("cycle_fold_curves",),
    "run": ("SEEDS", "default_seeds", "boundaries", "converged_boundaries"),
}  # fmt: skip
_WHERE = {name: part for part, names in _PARTS.items() for name in names}
__all__ = sorted(_WHERE)


__getattr__, __dir__ = lazy_names(__name__, _WHERE, globals(), __all__)
