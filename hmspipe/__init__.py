"""hmspipe: nonlinear dynamics and stability of hanging hard-magnetic soft pipes conveying fluid.

Reproduces and extends Dehrouyeh-Semnani, "Nonlinear geometrically exact dynamics of
fluid-conveying cantilevered hard magnetic soft pipe with uniform and nonuniform
magnetizations". Every layer is usable without the CLI.
"""

__version__ = "0.1.0"

from .errors import HmspipeError, ParameterError, StoreError  # noqa: E402
from .params import Field, Numerics, Pattern, Pipe, SettleOptions  # noqa: E402
from .stability import (  # noqa: E402
    LinearStability,
    StabilityResult,
    critical_flow_velocity,
)

_LAZY = {
    "simulate": "steady",
    "SteadyState": "steady",
    "stability_map": "store",
    "eigenvalue_loci": "store",
}


def __getattr__(name):
    """simulate loads numba, and the maps xarray, only when first used."""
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
