"""Time integrators for y' = f(t, y) given as a numba kernel; they know nothing of pipes.

- dopri5: explicit Dormand-Prince 5(4) in numba, dense output, PI control, stiffness test.
- dop853: explicit Dormand-Prince 8(5,3) in numba, lazy 7th-order dense output, stiffness test.
- explicit: the drivers both share (to output times; until the Poincare section settles).
- radau: the implicit path (scipy's Radau IIA driven by the numba kernel and its Jacobian).
"""

from . import base, dop853, dopri5, explicit

__all__ = ["base", "dop853", "dopri5", "explicit"]
