"""hmspipe: nonlinear dynamics and stability of hanging hard-magnetic soft pipes conveying fluid.

Reproduces and extends Dehrouyeh-Semnani, "Nonlinear geometrically exact dynamics of
fluid-conveying cantilevered hard magnetic soft pipe with uniform and nonuniform
magnetizations". Every layer is usable without the CLI.
"""

import os as _os

__version__ = "0.1.0"

# One BLAS thread unless the user chose otherwise: hmspipe's matrices are small (2N <= 80),
# and a second thread only spins; on a loaded 2-core machine a Radau step at Legendre N = 22
# took 9.9 ms with two OpenBLAS threads and 1.9 ms with one (numpy reads these on import).
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

_LAZY = {
    "HmspipeError": "errors",
    "ParameterError": "errors",
    "StoreError": "errors",
    "Field": "params",
    "Numerics": "params",
    "Pattern": "params",
    "Pipe": "params",
    "SettleOptions": "params",
    "LinearStability": "stability",
    "StabilityResult": "stability",
    "critical_flow_velocity": "stability",
    "simulate": "steady",
    "SteadyState": "steady",
    "stability_map": "runner",
    "eigenvalue_loci": "runner",
}


def __getattr__(name):
    """Everything is imported when first used: `import hmspipe` (and the command's entry,
    which installs its signal handlers first) costs nothing; simulate loads numba, the maps
    xarray."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'hmspipe' has no attribute {name!r}")


__all__ = [
    "SettleOptions",
    "SteadyState",
    "simulate",
    "Field",
    "HmspipeError",
    "LinearStability",
    "Numerics",
    "ParameterError",
    "Pattern",
    "Pipe",
    "StabilityResult",
    "StoreError",
    "critical_flow_velocity",
    "eigenvalue_loci",
    "stability_map",
]
