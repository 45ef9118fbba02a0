"""Names of a package imported from its parts when first used (PEP 562): reading a
package's light names must not load the heavy parts (xarray, the model) behind the others."""

from __future__ import annotations

import importlib


def lazy_names(package: str, where: dict, namespace: dict, names):
    """(__getattr__, __dir__) for the package `package` whose names in `where` (name -> the
    part, a submodule, that defines it) are imported on first use and then kept in
    `namespace` (the package's globals()); `names` is what dir() lists."""

    def __getattr__(name: str):
        part = where.get(name)
        if part is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{part}"), name)
        namespace[name] = value
        return value

    def __dir__():
        return list(names)

    return __getattr__, __dir__
