"""Limit cycles computed directly: shooting, Floquet multipliers, the Hopf point and its
criticality, and pseudo-arclength continuation in U with bifurcation detection.

Where hmspipe.steady integrates until the motion settles (slowly near the onset, where the
cycle attracts at the rate of the growth rate), this module solves for the periodic orbit
itself. Everything works for any autonomous system y' = f(y; U) given as a numba kernel
`rhs(t, y, args, dy) -> bool` with an argument tuple per parameter value (`System`); the pipe
is one such system (`pipe_system`), with the kernel of hmspipe.rhs.

Method (after the shooting and Floquet code of BifurcationKit.jl and AUTO; Kuznetsov,
Elements of Applied Bifurcation Theory, 3rd ed., Secs. 3.5, 10.2 and 10.6; Doedel's lecture
notes on numerical continuation):

- Flow and variational equations (hmspipe.orbit_kernels): DOP853 on Y = [y, Phi, psi],
  Phi' = J(y) Phi, psi' = J(y) psi + df/dU, with J applied column by column by central
  differences of the kernel (exact top half [0, I] for the pipe's y = [p, p']).
- Shooting: unknowns (y0, T) (or m segments x_0..x_{m-1} and T), residual
  [phi_{T/m}(x_k) - x_{k+1}, c . f(x_0)] with the phase condition c . f(x_0) = 0: the section
  at an extremum of the functional c . y, for the pipe the tip rotation theta_tip (the section
  hmspipe.steady uses; the start is put at a maximum). Newton with the bordered Jacobian
  [[M - I, f(y(T))], [c^T J(y0), 0]] from the variational equations, with backtracking.
- Floquet multipliers: eig(M); the trivial one is the eigenvalue closest to 1 (its distance
  from 1 measures the accuracy); the n - 1 others are computed from the Poincare map
  (I - f f^T / |f|^2) M restricted to f's orthogonal complement, so that a second multiplier
  near 1 (at a fold) is not confused with the trivial one.
- Hopf point: the equilibrium's critical pair on the imaginary axis by the secant method in U;
  the first Lyapunov coefficient l1 by Kuznetsov's formula (3.20) with the multilinear forms
  B, C of f at the equilibrium from fourth-order central differences of the kernel, evaluated
  at two step sizes (their difference is reported as l1_error).
- Continuation: pseudo-arclength in (x, U) in a weighted norm, tangent predictor (the null
  vector of [DF_x, DF_U]), quasi-Newton corrector (Broyden's update of the previous point's
  Jacobian; each step one plain integration of the orbit), a fresh linearization where it
  fails to contract and always one at the converged point, which gives the multipliers and
  the next tangent; step size from the corrector's work, the turn of the tangent and the
  change of the period; re-segmentation where the flow grows (multiple shooting). Shooting
  at fixed U uses the same corrector. Test functions between points: the U component of the
  tangent (folds), prod(mu - 1) (a real multiplier through +1), prod(mu + 1) (through -1:
  period doubling) and prod_{i<j}(mu_i mu_j - 1) (a complex pair through |mu| = 1: torus),
  each located by the Illinois method along the arclength on log |mu| of the critical
  multiplier (or the tangent's U component at a fold); at a period doubling the doubled
  branch is started from the eigenvector of the multiplier -1 with period 2T. Equilibria are
  continued the same way (f(y; U) = 0), with folds, branch points (det J) and Hopf points
  (prod_{i<j}(lambda_i + lambda_j)).

The parts, one algorithm a module (after BifurcationKit.jl's layout): base (names,
options, the error), system (a kernel as a vector field, and a System with its flow), pipe
(the pipe as one), spectra (Floquet multipliers, eigenvalues), shooting (periodic orbits),
equilibria, hopf_point (the Hopf point and its normal form), continuer (the extended system,
predictor, corrector, step, locator), kinds (the one table of bifurcation kinds: test
functions, locators, switching, labels), starts (the first point of each kind of branch),
run (a run's branches, step control and detection), branches (what a continuation found,
and the entry points) and cycle_folds (the folds of cycles followed in a second parameter
from a generalized Hopf point, and the second Lyapunov coefficient there). Nothing here
writes files or builds xarray objects: results are plain dataclasses, dicts and numpy
arrays. The package imports its parts when they are first used, so that reading the kinds
table (as the store and the plots do) loads no numerical kernel.
"""

from __future__ import annotations

import importlib

_PARTS = {
    "base": ("BRANCH_POINT", "CYCLE", "DEGENERATE", "EQUILIBRIUM", "FOLD", "HOPF", "HOPF_POINT",
             "PERIOD_DOUBLING", "SUBCRITICAL", "SUPERCRITICAL", "TORUS", "ContinuationOptions",
             "OrbitError", "OrbitOptions", "default_options"),
    "system": ("System",),
    "pipe": ("pipe_system",),
    "spectra": ("Floquet", "floquet"),
    "shooting": ("Orbit", "shoot"),
    "equilibria": ("Equilibrium", "equilibrium"),
    "hopf_point": ("Hopf", "first_lyapunov", "hopf"),
    "kinds": ("KINDS", "Kind"),
    "run": ("Bifurcation", "Branch"),
    "branches": ("Branches", "continuation", "continue_branch"),
    "ladder": ("continue_converged",),
    "truncation": ("annotate",),
    "cycle_folds": ("CycleFold", "CycleFoldCurve", "cycle_fold_curve"),
}  # fmt: skip
_WHERE = {name: part for part, names in _PARTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name):
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module 'hmspipe.orbits' has no attribute {name!r}")
