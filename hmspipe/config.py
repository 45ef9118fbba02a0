"""Scenes: YAML files that describe a sweep, validated before any work starts.

Configuration is layered (as in pyro2): the defaults below, then the scene file, then
command-line overrides (`--set numerics.rtol=1e-9`). The resolved configuration is what runs
and what is stored beside the results. Every error names the file, the key and, where YAML
gives it, the line: `scene.yaml:7: numerics.rtl: unknown key (did you mean 'rtol'?)`.

A scene (all sections optional except `sweep`, which needs `U`):

    pipe:     {beta: 0.142, gamma: 18.9, alpha: 0.0018, phi0: 0.2, density_ratio: 0.1287}
    field:    {P: 0.0, angle_deg: 0.0}
    pattern:  {n: uniform}                 # or a number n > 0 for lam = 1 - s^n
    numerics: {modes: null, quadrature: null, roots: exact, basis: cantilever,
               rtol: null, atol: null,   # 1e-8 and 1e-10; target / 1000 with a target
               t_max: 2000.0, integrator: auto,
               truncation: true,         # with a fixed N: N vs N + 2, N + 4
               target: null,             # 1e-3 unless modes fixes N: raise N until met
               preset: null}             # or paper (numerics: paper): N = 4, Eq. (19)
    settle:   {tol: 1.0e-6, min_cycles: 6, n_phase: 256, decay_amp: 1.0e-4,
               wall_limit: 300.0, perturbation_deg: 1.0}
    initial:  {state: null}                # or 2N numbers [p, p'] to start every case from
    sweep:    {U: "8:14:7", P: [0, 40], n: [uniform, 5]}   # axes: see SWEEP_AXES
                                           # (no U, with outputs [linear_ucr]: a U_cr map)
    continuation: {direction: none}        # none | up | down | both (warm start along U)
    outputs:  [envelope, traces]           # see OUTPUT_NAMES
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from . import schema
from .errors import HmspipeError, ParameterError
from .params import Field, Numerics, Pattern, Pipe, SettleOptions, time_tolerances

SWEEP_AXES = schema.AXES
OUTPUT_NAMES = schema.SCENE_OUTPUTS
DEFAULTS = schema.scene_defaults()
MAX_SCENE_BYTES = 4 << 20  # a scene file (long axes are ranges, start:stop:count)
MAX_DEPTH = 32  # nesting of a scene's mappings and lists (a real scene has three levels)
MAX_NODES = 1_000_000  # values of a scene once its YAML aliases are expanded


class _Loader(yaml.SafeLoader):
    """YAML 1.1 safe loader without base-60 numbers, so that `U: 6:14:9` stays the string
    of a range (YAML 1.1 reads it as the integer 22449)."""


_INT = re.compile(r"^[-+]?(0|[1-9][0-9_]*)$|^0x[0-9a-fA-F_]+$|^0o?[0-7_]+$")
_FLOAT = re.compile(
    r"^[-+]?(\.[0-9]+|[0-9][0-9_]*(\.[0-9_]*)?)([eE][-+]?[0-9]+)?$|^[-+]?\.(inf|Inf|INF)$"
    r"|^\.(nan|NaN|NAN)$"
)
_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in rules if not tag.endswith((":int", ":float"))]
    for first, rules in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:int", _INT, list("-+0123456789"))
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


class ConfigError(HmspipeError):
    """A scene that cannot run: the message names the file, the key and the line."""

    exit_code = 2


def _suggest(key: str, valid) -> str:
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(valid)})"


class _Lines:
    """Line numbers of the keys of a YAML document, by dotted path."""

    def __init__(self, node):
        self.lines: dict[str, int] = {}
        self.duplicate: tuple[str, int] | None = None  # the first key given twice
        self._seen: set[int] = set()
        self._walk(node, "")

    def _walk(self, node, prefix):
        if id(node) in self._seen:  # an alias: its lines are those of its anchor
            return
        if isinstance(node, yaml.MappingNode | yaml.SequenceNode):
            self._seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                path = f"{prefix}.{k.value}" if prefix else str(k.value)
                if path in self.lines and self.duplicate is None:
                    self.duplicate = (path, k.start_mark.line + 1)
                self.lines.setdefault(path, k.start_mark.line + 1)
                self._walk(v, path)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                self.lines[f"{prefix}[{i}]"] = v.start_mark.line + 1
                self._walk(v, f"{prefix}[{i}]")

    def get(self, path: str) -> int | None:
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path.rsplit(".", 1)[0] if "." in path else ""
        return None


@dataclass
class Scene:
    """A validated, resolved scene: the configuration and the axes of its cases."""

    config: dict
    axes: dict  # name -> list of values (n: inf for uniform)
    source: str = ""
    path: str = ""
    directions: tuple = ()
    outputs: tuple = ()
    stability_only: bool = False  # no U axis: a map of U_cr only (paper Figs. 4 and 5)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values()) + (
            (len(self.directions),) if self.directions else ()
        )

    @property
    def n_cases(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    def reordered(self, names: list[str]) -> Scene:
        """The same scene with its axes in the order given (the same computation, hash(),
        filed in another layout)."""
        from dataclasses import replace

        config = dict(self.config) | {"sweep": {k: self.config["sweep"][k] for k in names}}
        return replace(self, config=config, axes={k: self.axes[k] for k in names})

    def hash(self) -> str:
        """Identity of the computation (what a store holds), independent of formatting and
        of the order of the axes (which is the layout of its store, not what it computes).
        The variables its store holds are part of it: a store or journal written by a
        version that stored other variables is not this computation's and is not resumed
        (its records would lack what this version writes)."""
        held = (schema.linear_outputs() + schema.linear_series() if self.stability_only
                else schema.steady_scalars() + schema.series_of(self.outputs))  # fmt: skip
        blob = json.dumps([self.config, sorted(o.name for o in held)], sort_keys=True,
                          default=str)  # fmt: skip
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def load_scene(path: str | Path, overrides: list[str] | None = None,
               max_cases: int | None = None) -> Scene:  # fmt: skip
    """Read, layer and validate a scene file; raise ConfigError with file, key and line."""
    path = Path(path)
    name = str(path)
    try:
        if path.is_file() and path.stat().st_size > MAX_SCENE_BYTES:
            raise ConfigError(f"{name}: {path.stat().st_size / 2**20:.1f} MiB; a scene is at "
                              f"most {MAX_SCENE_BYTES >> 20} MiB (a long axis is a range, "
                              "start:stop:count)")  # fmt: skip
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{name}: cannot read the scene ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{name}: not a text (YAML) file") from None
    return parse_scene(text, name, overrides, max_cases)


def _prescan(text: str, name: str) -> None:
    """Refuse, from the stream of YAML events and before anything is built, a scene nested
    deeper than MAX_DEPTH (the composer recurses) or holding more than MAX_NODES values once
    its aliases are expanded (an alias bomb: nine aliases of nine aliases ... is 9^9 values
    from a few lines). A YAML syntax error is left to the loader, which names its line."""
    if len(text) > MAX_SCENE_BYTES:
        raise ConfigError(f"{name}: a scene is at most {MAX_SCENE_BYTES >> 20} MiB (a long "
                          "axis is a range, start:stop:count)")  # fmt: skip
    sizes: dict[str, int] = {}  # anchor -> values it stands for
    open_: list[tuple[str | None, int]] = []  # the collections not closed yet
    total = 0
    try:
        for ev in yaml.parse(text, Loader=_Loader):
            line = ev.start_mark.line + 1 if ev.start_mark is not None else 0
            if isinstance(ev, yaml.MappingStartEvent | yaml.SequenceStartEvent):
                total += 1
                open_.append((ev.anchor, total))
                if len(open_) > MAX_DEPTH:
                    raise ConfigError(f"{name}:{line}: nested deeper than {MAX_DEPTH} levels")
            elif isinstance(ev, yaml.MappingEndEvent | yaml.SequenceEndEvent):
                anchor, start = open_.pop()
                if anchor is not None:
                    sizes[anchor] = total - start + 1
            elif isinstance(ev, yaml.ScalarEvent):
                total += 1
                if ev.anchor is not None:
                    sizes[ev.anchor] = 1
            elif isinstance(ev, yaml.AliasEvent):
                if any(a == ev.anchor for a, _ in open_):
                    raise ConfigError(f"{name}:{line}: the alias *{ev.anchor} lies inside its "
                                      "own anchor (a structure that contains itself)")  # fmt: skip
                total += sizes.get(ev.anchor, 1)
            if total > MAX_NODES:
                raise ConfigError(f"{name}:{line}: more than {MAX_NODES:,} values once its "
                                  "aliases are expanded")  # fmt: skip
    except yaml.YAMLError:
        return


def parse_scene(text: str, name: str = "<scene>", overrides: list[str] | None = None,
                max_cases: int | None = None) -> Scene:  # fmt: skip
    _prescan(text, name)
    try:
        node = yaml.compose(text, Loader=_Loader)
        data = yaml.load(text, Loader=_Loader)  # noqa: S506  (a SafeLoader subclass)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{name}{where}: not valid YAML ({exc.problem})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{name}: not valid YAML ({exc})") from None
    lines = _Lines(node) if node is not None else _Lines(None)
    overridden = [item.split("=", 1)[0].strip() for item in overrides or []]

    def fail(key: str, msg: str):
        plain = key.split("[", 1)[0]
        if any(plain == k or plain.startswith(k + ".") for k in overridden):
            raise ConfigError(f"--set {key}: {msg}")
        line = lines.get(key)
        where = f":{line}" if line else ""
        raise ConfigError(f"{name}{where}: {key}: {msg}")

    if lines.duplicate is not None:
        key, line = lines.duplicate
        raise ConfigError(f"{name}:{line}: {key}: given twice")

    if data is None:
        raise ConfigError(f"{name}: the scene is empty (it needs at least 'sweep: {{U: ...}}')")
    if not isinstance(data, dict):
        raise ConfigError(f"{name}: a scene is a mapping of sections, not a {type(data).__name__}")
    config = copy.deepcopy(DEFAULTS)
    for key, value in data.items():
        if key not in DEFAULTS:
            fail(str(key), "unknown key" + _suggest(key, DEFAULTS))
        _merge(config, key, value, fail)
    for item in overrides or []:
        _apply_override(config, item, name)
    return _validate(config, fail, text, name, max_cases=max_cases)


def _merge(config, key, value, fail):
    default = DEFAULTS[key]
    if key == "pattern" and isinstance(value, str | int | float) and not isinstance(value, bool):
        value = {"n": value} if isinstance(value, int | float) else {"lam": value}
    if key == "numerics" and isinstance(value, str):  # a preset by name: numerics: paper
        value = {"preset": value}
    if isinstance(default, dict) and key not in ("sweep",):
        if value is None:
            return
        if not isinstance(value, dict):
            fail(key, f"must be a mapping of {', '.join(default)}")
        for k, v in value.items():
            if k not in default:
                fail(f"{key}.{k}", "unknown key" + _suggest(k, default))
            config[key][k] = v
    elif key == "sweep":
        if not isinstance(value, dict) or not value:
            fail(key, "must map axes (" + ", ".join(SWEEP_AXES) + ") to values")
        for k, v in value.items():
            if k not in SWEEP_AXES:
                fail(f"sweep.{k}", "unknown axis" + _suggest(k, SWEEP_AXES))
            config["sweep"][k] = v
    elif key == "outputs":
        if value is None:
            value = []
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list):
            fail(key, "must be a list of " + ", ".join(OUTPUT_NAMES))
        for i, v in enumerate(value):
            if v not in OUTPUT_NAMES:
                fail(f"outputs[{i}]", f"unknown output {v!r}" + _suggest(v, OUTPUT_NAMES))
        config["outputs"] = list(dict.fromkeys(value))
    else:
        param = schema.BY_KEY[key]
        try:
            config[key] = param.check(param.default if value is None else value, key)
        except ParameterError as exc:
            fail(key, exc.text())


def _apply_override(config, item: str, name: str):
    """--set section.key=value (value parsed as YAML)."""
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected section.key=value")
    key, raw = item.split("=", 1)
    parts = key.strip().split(".")
    _prescan(raw, f"--set {key.strip()}")
    try:
        value = yaml.load(raw, Loader=_Loader)  # noqa: S506  (a SafeLoader subclass)
    except yaml.YAMLError:
        raise ConfigError(f"--set {item!r}: the value is not valid YAML") from None
    if parts[0] not in DEFAULTS:
        raise ConfigError(f"--set {key}: unknown section" + _suggest(parts[0], DEFAULTS))

    def fail(k, msg):
        raise ConfigError(f"--set {k}: {msg}")

    if len(parts) == 1:
        _merge(config, parts[0], value, fail)
    elif len(parts) == 2:
        _merge(config, parts[0], {parts[1]: value}, fail)
    else:
        raise ConfigError(f"--set {key}: use section.key=value")


_COUNT = re.compile(r"[0-9]+")


def range_parts(raw: str, counted: bool = True) -> tuple[str, str, int | None]:
    """The one range syntax: 'start:stop:count' (an axis: count values, both ends in) or,
    not counted, 'a:b' (an interval the continuation steps through itself, so that a count is
    refused rather than ignored). The ends come back as text for the caller's parameter to
    check; raises ValueError naming what is wrong."""
    parts = str(raw).split(":")
    if not counted:
        if len(parts) != 2:
            raise ValueError(f"{raw!r}: give the range as a:b (the continuation chooses its "
                             "own steps)")  # fmt: skip
        return parts[0].strip(), parts[1].strip(), None
    if len(parts) != 3:
        raise ValueError(f"{raw!r}: a range is start:stop:count")
    count = parts[2].strip()
    if not _COUNT.fullmatch(count):
        raise ValueError(f"{raw!r}: count must be a whole number >= 1")
    if int(count) < 1:
        raise ValueError(f"{raw!r}: the axis is empty (count < 1)")
    return parts[0].strip(), parts[1].strip(), int(count)


def axis_count(raw, axis: str = "") -> int:
    """How many values an axis has, from what it is written as alone (nothing is built):
    a scene's size is known, and refused, before any of its values exists. A pattern axis
    is a list (an expression may hold ',' and a table ':')."""
    if axis == "pattern":
        return len(raw) if isinstance(raw, list) else 1
    if isinstance(raw, str) and ":" in raw:
        return range_parts(raw)[2]
    if isinstance(raw, str) and "," in raw:
        return sum(1 for t in raw.split(",") if t.strip())
    if isinstance(raw, list):
        return len(raw)
    return 1


def axis_values(raw, axis: str, max_count: int | None = None) -> list:
    """The values of a sweep axis from a scene or a flag: 'start:stop:count' (inclusive),
    'a,b,c', a YAML list or one value; each typed and range-checked by the schema. Raises
    ValueError with the reason (the caller names the key or flag); n: 'uniform' is inf.
    An axis of more than max_count values (schema.MAX_CASES by default) is refused from its
    count, before it is built."""
    param = schema.axis_param(axis)
    count = axis_count(raw, axis)
    limit = max_count or schema.MAX_CASES
    if count > limit:
        raise ValueError(f"{count:,} values are more than the limit of {limit:,}")
    if axis == "pattern":
        values = raw if isinstance(raw, list) else [raw]
    elif isinstance(raw, str) and ":" in raw:
        a, b = (schema.Param("", 0.0).check(x, axis) for x in range_parts(raw)[:2])
        values = list(np.linspace(a, b, count))
    elif isinstance(raw, str) and "," in raw:
        values = [t for t in raw.split(",") if t.strip()]
    elif isinstance(raw, list):
        values = raw
    else:
        values = [raw]
    if not values:
        raise ValueError("the axis is empty")
    out = []
    for i, v in enumerate(values):
        if isinstance(v, str):
            v = v.strip()
        try:
            out.append(param.check(v, axis))
        except ParameterError as exc:
            where = f"[{i}]" if len(values) > 1 else ""
            raise _AxisError(where, exc.text()) from None
    if len(set(out)) != len(out):
        raise ValueError("values repeat")
    return out


class _AxisError(ValueError):
    """A bad value of an axis: where (an index, or ''), and why."""

    def __init__(self, where: str, why: str):
        self.where, self.why = where, why
        super().__init__(why)


def _check_counts(config, fail, max_cases: int | None) -> None:
    """Refuse a scene with more cases than max_cases (schema.MAX_CASES by default) from the
    counts of its axes, naming the longest axis."""
    limit = max_cases or schema.MAX_CASES
    counts = {}
    for axis, raw in config["sweep"].items():
        try:
            counts[axis] = axis_count(raw, axis)
        except ValueError as exc:
            fail(f"sweep.{axis}", str(exc))
    both = 2 if config["continuation"]["direction"] == "both" else 1
    total = math.prod(counts.values()) * both
    if total > limit:
        longest = max(counts, key=counts.get)
        fail(f"sweep.{longest}", f"{total:,} cases are more than the limit of {limit:,} "
             "(--max-cases raises it)")  # fmt: skip


def _validate(config, fail, text, name, one_case: bool = False,
              max_cases: int | None = None) -> Scene:  # fmt: skip
    """Type and range-check every key against the schema, then the rules between keys."""
    for sec, keys in schema.SECTIONS.items():
        for k in keys:
            key = f"{sec}.{k}"
            value = config[sec][k]
            if schema.BY_KEY[key].kind == schema.STATE:
                continue
            try:
                config[sec][k] = schema.BY_KEY[key].check(value, key)
            except ParameterError as exc:
                fail(key, exc.text())
    if config["pattern"]["n"] == math.inf:
        config["pattern"]["n"] = schema.UNIFORM
    _check_counts(config, fail, max_cases)
    axes = {}
    for axis, raw in config["sweep"].items():
        try:
            axes[axis] = axis_values(raw, axis, max_cases)
        except _AxisError as exc:
            fail(f"sweep.{axis}{exc.where}", exc.why)
        except ValueError as exc:
            fail(f"sweep.{axis}", str(exc))
    _resolve_pattern(config, axes, fail, _folder(name))
    stability_only = "U" not in axes
    if config.get("method") == "continuation" and (stability_only or len(axes["U"]) < 2):
        fail("method", "continuation needs a U axis of two or more values (its range)")
    if config.get("method") == "boundary":
        _check_boundary_axes(axes, fail)
    if stability_only and config["outputs"] != ["linear_ucr"]:
        fail("sweep", "needs the flow velocities U (or outputs: [linear_ucr] alone for a map)")
    if stability_only and not axes and not one_case:
        fail("sweep", "needs at least one axis")
    num = config["numerics"]
    _resolve_modes(num, "modes" in axes, fail)
    num["rtol"], num["atol"] = time_tolerances(num["rtol"], num["atol"], num["target"])
    state = config["initial"]["state"]
    if state is not None:
        if not isinstance(state, list) or not state:
            fail("initial.state", "must be a list of 2N numbers [p, p']")
        try:
            config["initial"]["state"] = [_real(x) for x in state]
        except ParameterError as exc:
            fail("initial.state", f"{exc.value!r} is not a finite number")
        sizes = {2 * m for m in axes.get("modes", [num["modes"]])}
        if len(sizes) > 1 or len(state) not in sizes:
            fail("initial.state", f"has {len(state)} numbers; 2N = {sorted(sizes)} needed")
    direction = config["continuation"]["direction"]
    if direction != "none" and len(axes.get("U", [])) < 2:
        fail("continuation.direction", "continuation along U needs at least two U values")
    directions = ("up", "down") if direction == "both" else ()
    for axis, values in axes.items():
        config["sweep"][axis] = [schema.UNIFORM if v == math.inf else v for v in values]
    return Scene(
        config=config,
        axes=axes,
        source=text,
        path=name,
        directions=directions,
        outputs=tuple(config["outputs"]),
        stability_only=stability_only,
    )


def _resolve_modes(num: dict, modes_axis: bool, fail) -> None:
    """Converged by default: a scene that fixes no N (numerics.modes, a modes axis or the
    paper preset) gets the target schema.DEFAULT_TARGET, its ladder starting at
    schema.FIRST_MODES; the paper preset is N = FIRST_MODES (or the N given) on the
    paper's basis, without a target. A fixed N keeps
    its truncation estimate. The resolved section says which ran (stored with the results)."""
    if num["preset"] == "paper":
        if num["target"] is not None:
            fail("numerics.target", "the paper preset fixes N; give one of preset and target")
        if num["basis"] != "cantilever":
            fail("numerics.basis", "the paper preset is the cantilever basis of Eq. (19)")
        if num["modes"] is None:
            num["modes"] = schema.FIRST_MODES
        return
    if num["modes"] is None and not modes_axis and num["target"] is None:
        num["target"] = schema.DEFAULT_TARGET
    if num["modes"] is None:
        num["modes"] = schema.FIRST_MODES


def _real(x) -> float:
    return schema.Param("initial.state", 0.0).check(x, "initial.state")


def _folder(name: str) -> Path:
    """Where a scene's relative files (a pattern's CSV table) lie: beside the scene file,
    or the current folder for the command line."""
    return Path(name).parent if name and not name.startswith("<") else Path.cwd()


def _check_boundary_axes(axes: dict, fail) -> None:
    """A `method: boundary` scene: the U axis (the range of the curves, two values or more)
    and one other axis q of schema.BOUNDARY_PARAMETERS with two finite values or more (its
    range; every crossing is listed at its values)."""
    if "U" not in axes or len(axes["U"]) < 2:
        fail("method", "boundary needs a U axis of two or more values (the range of U)")
    others = [k for k in axes if k != "U"]
    if len(others) != 1 or others[0] not in schema.BOUNDARY_PARAMETERS:
        fail(
            "sweep",
            "method: boundary needs U and exactly one other axis q, one of "
            f"{', '.join(schema.BOUNDARY_PARAMETERS)} (found: {', '.join(others) or 'none'})",
        )
    q = others[0]
    values = [float(v) for v in axes[q]]
    if len(values) < 2 or not all(math.isfinite(v) for v in values) or min(values) == max(values):
        fail(f"sweep.{q}", "method: boundary needs two or more finite values (q's range)")


def _resolve_pattern(config, axes: dict, fail, folder: Path) -> None:
    """Check every pattern of the scene (the section's and an axis's values) as a Pattern,
    and keep its code (a table's points, read here), so that the scene's hash holds the
    patterns themselves. One of pattern.n and pattern.lam, and one pattern axis at most."""
    sec = config["pattern"]
    by_axis = [a for a in schema.PATTERN_AXES if a in axes]
    if len(by_axis) > 1:
        fail("sweep.pattern", "n and pattern are both axes; sweep one of them")
    if sec["lam"] is not None and sec["n"] != schema.UNIFORM:
        fail("pattern.lam", "n and lam both set the pattern; give one of them")
    if by_axis and (sec["lam"] is not None or sec["n"] != schema.UNIFORM):
        fail(f"sweep.{by_axis[0]}", "the pattern is set by the axis and by the pattern section; "
             "give one of them")  # fmt: skip
    if sec["lam"] is not None:
        sec["lam"] = _pattern_code(sec["lam"], folder, fail, "pattern.lam")
    if "pattern" in axes:
        codes = [_pattern_code(v, folder, fail, f"sweep.pattern[{i}]")
                 for i, v in enumerate(axes["pattern"])]  # fmt: skip
        if len(set(codes)) != len(codes):
            fail("sweep.pattern", "values repeat")
        axes["pattern"] = codes


def _pattern_code(value, folder: Path, fail, key: str) -> str | None:
    try:
        p = Pattern.parse(value, folder)
    except ParameterError as exc:
        fail(key, exc.text())
    return None if p.uniform and key == "pattern.lam" else p.code


def _n(v):
    return None if v in (schema.UNIFORM, None) or v == math.inf else float(v)


def linear_search(config: dict) -> tuple[float, float]:
    """U_max and dU of the U_cr scan (hmspipe stability's flags; defaults for scenes)."""
    lin = config.get("linear", {})
    return (lin.get("U_max", schema.U_MAX), lin.get("dU", schema.DU))


def case_objects(config: dict, values: dict):
    """The parameter objects of one case: the resolved scene's sections with the case's axis
    values (the one place where a configuration becomes Pipe, Field, Pattern, Numerics and
    SettleOptions)."""
    sec = {k: dict(config[k]) for k in ("pipe", "field", "pattern", "numerics", "settle")}
    for axis, v in values.items():
        if axis != "U":
            p = schema.axis_param(axis)
            sec[p.section][p.name] = v
    pipe = Pipe(**sec["pipe"])
    field_ = Field(P=sec["field"]["P"], angle=math.radians(sec["field"]["angle_deg"]))
    lam = sec["pattern"]["lam"]
    pattern = Pattern.parse(lam) if lam is not None else Pattern(_n(sec["pattern"]["n"]))
    num = {k: v for k, v in sec["numerics"].items() if k not in ("truncation", "target", "preset")}
    num["modes"] = int(num["modes"])
    return pipe, field_, pattern, Numerics(**num), SettleOptions(**sec["settle"])


def scene_from_flags(sections: dict, sweep: dict, outputs=(), flags: dict | None = None,
                     max_cases: int | None = None):  # fmt: skip
    """A scene from command-line values (the commands' flags are overrides of the defaults):
    `sections` maps section.key to a value, `sweep` an axis to its raw values. An error names
    the flag (flags: section.key or axis -> flag; schema flags by default)."""
    flags = flags or {}

    def flag_of(key: str) -> str:
        plain = key.split("[", 1)[0]
        name = plain.split(".", 1)[1] if plain.startswith("sweep.") else plain
        if name in flags:
            return flags[name]
        p = schema.BY_KEY.get(name) or schema.BY_NAME.get(name.rsplit(".", 1)[-1])
        return (p.flag or name).split("/", 1)[0] if p is not None else name

    def fail(key: str, msg: str):
        raise ConfigError(f"{flag_of(key)}: {msg}")

    config = copy.deepcopy(DEFAULTS)
    for key, value in sections.items():
        sec, k = key.split(".", 1)
        config[sec][k] = value
    config["sweep"] = dict(sweep)
    config["outputs"] = list(outputs)
    return _validate(config, fail, "", "<command line>", one_case=True, max_cases=max_cases)


def interval(raw, flag: str = "--U") -> tuple[float, float]:
    """A range of U to continue over, 'a:b' with 0 <= a < b <= U_LIMIT (the continuation
    chooses its own steps, so a count is refused rather than ignored)."""
    try:
        ends = range_parts(raw, counted=False)[:2]
        lo, hi = (schema.FLOW.check(p, "U") for p in ends)
    except ParameterError as exc:
        raise ConfigError(f"{flag}: {exc.text()}") from None
    except ValueError as exc:
        raise ConfigError(f"{flag}: {exc}") from None
    if not lo < hi:
        raise ConfigError(f"{flag}: {raw!r}: give the range as a:b with a < b")
    return lo, hi
