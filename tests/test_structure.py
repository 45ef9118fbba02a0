"""The package's layers: each module imports only modules of its own layer or below.

params -> model -> numerics -> analysis -> config -> store -> runner -> plot -> cli (DESIGN of the
project, docs in README "How it is built"). Imports are read from the sources (every
`import` and `from ... import` of hmspipe, at any depth), so a lazy import inside a function
counts as much as one at the top.
"""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "hmspipe"

LAYERS = {
    "errors": 0, "schema": 0, "scipy_core": 0, "sources": 0, "signals": 0, "lazy": 0,
    "params": 1, "pattern": 1,
    "basis": 2, "galerkin": 2,
    "rhs": 3, "integrate": 3, "kernels": 3,
    "observe": 3,
    "steady": 4, "stability": 4, "crossings": 4, "motion": 4, "orbits": 4, "convergence": 4,
    "boundary": 4, "design": 4,
    "orbit_kernels": 3,
    "config": 5,
    "store": 6,
    "runner": 7,
    "plot": 8,
    "cli": 9, "texts": 9, "flags": 9, "__init__": 9,
}  # fmt: skip


def _module_of(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    return ".".join(rel.parts)


def _imports(path: Path) -> set[str]:
    """hmspipe modules that `path` imports (first component below the package)."""
    here = path.relative_to(PACKAGE).parent.parts
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module and node.module.startswith("hmspipe"):
                    parts = node.module.split(".")[1:]
                else:
                    continue
            else:
                parts = list(here[: len(here) - (node.level - 1)])
                parts += node.module.split(".") if node.module else []
            if parts:
                out.add(parts[0])
            else:
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("hmspipe."):
                    out.add(a.name.split(".")[1])
    return out


def test_every_module_has_a_layer():
    top = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
           if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists()))}  # fmt: skip
    assert top <= set(LAYERS), sorted(top - set(LAYERS))


def test_no_module_imports_a_layer_above_it():
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        top = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        for target in _imports(path):
            if target in LAYERS and target != top and LAYERS[target] > LAYERS[top]:
                wrong.append(f"{_module_of(path)} -> {target}")
    assert not wrong, wrong


def test_no_import_cycle_between_modules():
    graph = {}
    for path in PACKAGE.rglob("*.py"):
        top = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        if top == "__init__":
            continue
        graph.setdefault(top, set()).update(t for t in _imports(path) if t != top and
                                            t != "__init__")  # fmt: skip
    state: dict[str, int] = {}

    def visit(node, trail):
        if state.get(node) == 1:
            raise AssertionError("cycle: " + " -> ".join([*trail, node]))
        if state.get(node) == 2:
            return
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, [*trail, node])
        state[node] = 2

    for node in sorted(graph):
        visit(node, [])


def test_the_integrators_know_nothing_of_pipes():
    for path in (PACKAGE / "integrate").glob("*.py"):
        assert not _imports(path) & {"galerkin", "basis", "params", "steady", "rhs"}, path
    assert not _imports(PACKAGE / "rhs.py") - {"errors"}


def test_the_store_document_names_every_output_and_axis():
    from hmspipe import schema

    doc = (PACKAGE.parent / "docs" / "STORE.md").read_text()
    missing = [o.name for o in schema.OUTPUTS if f"`{o.name}`" not in doc]
    missing += [a for a in schema.AXES if f"`{a}`" not in doc]
    assert not missing, missing


def test_a_new_process_loads_every_entry_point_from_numba_s_cache():
    """A cached entry point that closed over another dispatcher would compile again in every
    process (5 s per CLI call, per pool worker): after one warm-up, a second process must
    find all of them in the cache."""
    import subprocess
    import sys

    code = ("from hmspipe import kernels as k; k.warm_up(); "
            "fs = [k.rhs_value, k.rhs_jacobian, k.solve, k.solve853, k.run_sections, "
            "k.run_sections853, k.solve_radau5, k.run_sections_radau5]; "
            "print(sum(sum(f.stats.cache_misses.values()) for f in fs), "
            "sum(sum(f.stats.cache_hits.values()) for f in fs))")  # fmt: skip
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True).stdout.split()  # fmt: skip
    misses, hits = int(out[0]), int(out[1])
    assert misses == 0 and hits >= 8, out


def test_simulate_and_stability_without_a_store_do_not_load_the_store():
    """What a command does not use it does not import: without -o, simulate and stability
    write nothing, and xarray, pandas and h5py (0.3 to 0.4 s of a process's start) stay out;
    stability needs no numba kernel either."""
    import subprocess
    import sys

    for args, kernels in ((["stability", "--beta", "0.142", "--paper"], False),
                          (["simulate", "--U", "12", "--paper", "--quiet"], True)):  # fmt: skip
        code = (f"import sys; from hmspipe.cli import main; code = main({args!r}); "
                "print(code, *(m in sys.modules for m in ('xarray', 'pandas', 'h5py', "
                "'hmspipe.kernels')))")  # fmt: skip
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True).stdout.split()  # fmt: skip
        assert out[-5:] == ["0", "False", "False", "False", str(kernels)], (args, out[-5:])


def _hmspipe_imports(path: Path):
    """(module, name) for every `from <hmspipe module> import name` of path, and (module,
    attribute) for every attribute of an imported hmspipe module it reads."""
    here = path.relative_to(PACKAGE).parent.parts
    tree = ast.parse(path.read_text())
    modules = {}  # local name -> hmspipe module
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if not (node.module or "").startswith("hmspipe"):
                    continue
                parts = node.module.split(".")[1:]
            else:
                parts = list(here[: len(here) - (node.level - 1)])
                parts += node.module.split(".") if node.module else []
            for a in node.names:
                yield ".".join(parts), a.name
                modules[a.asname or a.name] = ".".join([*parts, a.name])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.value.id in modules:
                yield modules[node.value.id], node.attr


def test_no_module_takes_another_module_s_private_names():
    """What a module keeps to itself (a leading underscore) no other module reads: the
    figures of a state were computed by orbits through steady's _Observer and _cycle_figures
    (issue 19)."""
    bad = []
    for path in PACKAGE.rglob("*.py"):
        for module, name in _hmspipe_imports(path):
            if name.startswith("_") and not name.startswith("__"):
                bad.append(f"{path.relative_to(PACKAGE)}: {module}.{name}")
    assert not bad, bad


def test_every_figure_of_the_schema_is_observed_once():
    """The one observation of a state (hmspipe.observe) fills every figure output of the
    schema but the period, and nothing else: a new figure is its schema line and its rule."""
    from hmspipe import observe, schema

    figures = {o.name for o in schema.OUTPUTS if o.figure} - {"period"}
    assert figures == set(observe.FIGURES)


def test_a_bifurcation_kind_is_named_in_one_place():
    """The kinds are rows of hmspipe.orbits.kinds (their names constants of orbits.base):
    no other module spells a kind's name, so no if-chain on kind strings can grow back
    (issue 19: five such chains, a description in the store, marks in the plots)."""
    from hmspipe.orbits import kinds

    names = {k.name for k in kinds.KINDS} - {"hopf"}  # "hopf" also names the Hopf point
    own = {PACKAGE / "orbits" / "base.py", PACKAGE / "orbits" / "kinds.py"}
    bad = []
    for path in PACKAGE.rglob("*.py"):
        if path in own:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in names:
                bad.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {node.value!r}")
    assert not bad, bad
    # the store and the plots read the table
    from hmspipe.plot.branches import BIFURCATION_MARKS
    from hmspipe.store.branches import ATTRS

    assert set(BIFURCATION_MARKS) == names | {"hopf"}
    assert all(n in ATTRS["bifurcation_kind"][1] for n in names)
