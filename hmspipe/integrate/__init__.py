"""Time integrators for y' = f(t, y) given as a numba kernel; they know nothing of pipes.

- dopri5: explicit Dormand-Prince 5(4) in numba, dense output, PI control, stiffness test.
- dop853: explicit Dormand-Prince 8(5,3) in numba, lazy 7th-order dense output, stiffness test.
- radau5: implicit Radau IIA of order 5 in numba after Hairer's RADAU5 (simplified Newton
  on the transformed system, Jacobian and LU reuse, collocation dense output): the stiff path.
- explicit: the drivers every one-step method shares (to output times; until the Poincare
  section settles); the name is historical, radau5 uses them too.
- radau: scipy's Radau IIA driven by the numba kernel, kept as a cross-check
  (integrator 'scipy_radau') and for scripts/work_precision.py.
"""

from . import base, dop853, dopri5, explicit, radau5

__all__ = ["base", "dop853", "dopri5", "explicit", "radau5"]
