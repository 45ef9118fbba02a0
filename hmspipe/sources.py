"""Which source files a module's compiled code depends on, and their fingerprint.

numba keys a cached function by its own bytecode and closure variables only, not by the
functions it calls, so a cached entry point would load a stale kernel after rhs.py or an
integrator changed. hmspipe.kernels closes its entry points over `fingerprint()` of its own
file: any change to a source it imports, followed transitively through the package, misses
the cache and recompiles. The list is read from the sources, never kept by hand. The store
records the same number (provenance) without importing numba.
"""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def compiled_sources(module_file: str | Path) -> list[Path]:
    """The module and every module of the package it imports at its top level, followed
    transitively."""
    seen: dict[Path, None] = {}
    todo = [Path(module_file).resolve()]
    while todo:
        path = todo.pop()
        if path in seen or not path.is_file():
            continue
        seen[path] = None
        for node in ast.parse(path.read_text()).body:
            if not (isinstance(node, ast.ImportFrom) and node.level > 0):
                continue
            base = path.parent
            for _ in range(node.level - 1):
                base = base.parent
            parts = node.module.split(".") if node.module else []
            target = base.joinpath(*parts)
            if target.is_dir():
                todo.append(target / "__init__.py")
                todo.extend(target / f"{a.name}.py" for a in node.names)
            elif parts:
                todo.append(target.with_suffix(".py"))
            else:
                todo.extend(base / f"{a.name}.py" for a in node.names)
    return sorted(p for p in seen if PACKAGE in p.parents)


def fingerprint(module_file: str | Path) -> int:
    """A 60-bit hash of the sources `module_file` depends on."""
    h = hashlib.sha256()
    for path in compiled_sources(module_file):
        h.update(path.read_bytes())
    return int(h.hexdigest()[:15], 16)


def kernels_fingerprint() -> int:
    """The fingerprint the cached numba entry points of hmspipe.kernels carry."""
    return fingerprint(PACKAGE / "kernels.py")
