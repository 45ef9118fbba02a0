"""Three small pieces of scipy without the cost of importing the packages that hold them.

`import scipy.optimize` takes about 0.35 s (it loads linprog, the minimizers and more), three
times what `hmspipe stability` needs for one U_cr, and `import scipy.integrate` about 0.5 s
more, for the table of DOP853 coefficients alone. Brent's root finder and the linear sum
assignment live in small compiled modules of their own, the coefficients in a plain module;
they are loaded here from their files without their package's __init__, and the public
import is used whenever that fails (another scipy layout), so the numbers are scipy's in
either case.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import math
import os
from functools import cache

_RTOL = 4 * 2.220446049250313e-16  # scipy's smallest rtol for brentq


@cache
def _compiled(name: str):
    """scipy.optimize.<name> loaded from its extension file, or None."""
    try:
        import scipy

        folder = os.path.join(os.path.dirname(scipy.__file__), "optimize")
        files = [f for f in os.listdir(folder) if f.startswith(name + ".") and f.endswith(
            tuple(importlib.machinery.EXTENSION_SUFFIXES))]  # fmt: skip
        if not files:
            return None
        full = f"scipy.optimize.{name}"
        loader = importlib.machinery.ExtensionFileLoader(full, os.path.join(folder, files[0]))
        spec = importlib.util.spec_from_loader(full, loader)
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
        return module
    except Exception:  # noqa: BLE001  (any layout we do not know: use the public API)
        return None


def dop853_coefficients():
    """scipy.integrate._ivp.dop853_coefficients (the constants of Hairer's DOP853)."""
    try:
        import scipy

        path = os.path.join(os.path.dirname(scipy.__file__), "integrate", "_ivp",
                            "dop853_coefficients.py")  # fmt: skip
        spec = importlib.util.spec_from_file_location("_hmspipe_dop853_coefficients", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        module.A, module.C, module.E3, module.E5, module.D  # noqa: B018  (all there?)
        return module
    except Exception:  # noqa: BLE001  (another layout: the public import)
        from scipy.integrate._ivp import dop853_coefficients

        return dop853_coefficients


def brentq(f, a: float, b: float, xtol: float = 2e-12, rtol: float = _RTOL, maxiter=100):
    """scipy.optimize.brentq(f, a, b, xtol, rtol, maxiter): a root of f in [a, b]."""
    module = _compiled("_zeros")
    if module is None:
        from scipy.optimize import brentq as public

        return public(f, a, b, xtol=xtol, rtol=rtol, maxiter=maxiter)

    def checked(x):
        v = f(x)
        if math.isnan(v):
            raise ValueError(f"the function value at x={x} is NaN")
        return v

    return module._brentq(checked, a, b, xtol, max(rtol, _RTOL), maxiter, (), False, True)


def linear_sum_assignment(cost):
    """scipy.optimize.linear_sum_assignment(cost): (rows, cols) of the cheapest matching."""
    module = _compiled("_lsap")
    if module is None:
        from scipy.optimize import linear_sum_assignment as public

        return public(cost)
    return module.linear_sum_assignment(cost)
