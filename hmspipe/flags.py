"""The command line's plumbing, apart from its commands (hmspipe.cli): schema parameters as
click options, the flags given as a scene's sections and sweep axes, the U_cr search's
limits, one answer's way to a store, JSON and text, and the progress meter."""

from __future__ import annotations

import json
import math
import os
import sys

import click

from . import schema
from .config import ConfigError, axis_count, axis_values

PIPE_KEYS = ("pipe.beta", "pipe.gamma", "pipe.alpha", "pipe.phi0", "field.P", "pattern.n",
             "pattern.lam", "numerics.modes", "numerics.roots", "numerics.basis")  # fmt: skip
SIMULATE_KEYS = ("field.angle_deg", "numerics.rtol", "numerics.atol", "numerics.t_max",
                 "numerics.quadrature", "numerics.integrator", "settle.wall_limit",
                 "numerics.truncation", "numerics.target")  # fmt: skip


def dest_of(key: str) -> str:
    return key.replace(".", "__")


def option_of(p: schema.Param, ranged: bool, default=None):
    """A click option for a schema parameter: its flag, help and default shown from the schema
    (the value stays None unless given, so the scene's own default applies)."""
    shown = p.default
    text = p.help + (" (a range start:stop:count or a list a,b,c)" if ranged else "")
    if shown is not None:
        text += f"  [default: {shown}]"
    kw = {"help": text, "show_default": False}
    if p.kind == schema.BOOL:
        return click.option(p.flag, dest_of(p.key), default=default, **kw)
    if p.kind == schema.CHOICE:
        return click.option(p.flag, dest_of(p.key), type=click.Choice(p.choices), **kw)
    return click.option(p.flag, dest_of(p.key), default=None, **kw)


def schema_options(keys, ranged: bool):
    def wrap(f):
        for key in reversed(keys):
            p = schema.FLOW if key == "U" else schema.BY_KEY[key]
            f = option_of(p, ranged and p.axis and p.kind != schema.LAM)(f)
        return f

    return wrap


def given_values(kwargs: dict, keys) -> dict:
    """The flags given (key -> raw text), the others left to the scene's defaults."""
    return {k: kwargs.pop(dest_of(k)) for k in keys if kwargs.get(dest_of(k)) is not None}


def flag_of(key: str) -> str:
    p = schema.FLOW if key == "U" else schema.BY_KEY[key]
    return p.flag.split("/", 1)[0]


def split_flags(given: dict, one_value: bool):
    """Flags -> (section values, sweep axes): a flag with several values is an axis (its
    values are built by the scene's validation, after its size is known from the counts)."""
    sections, sweep = {}, {}
    for key, raw in given.items():
        p = schema.FLOW if key == "U" else schema.BY_KEY[key]
        if not p.axis:
            sections[key] = raw
            continue
        try:
            count = axis_count(raw, p.axis_key)
        except ValueError as exc:
            raise ConfigError(f"{flag_of(key)}: {exc}") from None
        if count > 1 and one_value:
            raise ConfigError(f"{flag_of(key)}: one value only (use 'hmspipe sweep' for ranges)")
        if count > 1 or key == "U":
            sweep[p.axis_key] = raw
            continue
        try:
            (value,) = axis_values(raw, p.axis_key)
        except ValueError as exc:
            raise ConfigError(f"{flag_of(key)}: {exc}") from None
        sections[key] = value
    return sections, sweep


def search_limits(U_max, dU) -> tuple[float, float]:
    """The U_cr scan's limit and step, checked against their schema entries (the defaults
    are theirs)."""
    from .errors import ParameterError

    p_max, p_du = schema.SEARCH
    try:
        u_max = p_max.check(p_max.default if U_max is None else U_max, "U_max")
        du = p_du.check(p_du.default if dU is None else dU, "dU")
    except ParameterError as exc:
        flag = p_max.flag if exc.name == "U_max" else p_du.flag
        raise ConfigError(f"{flag}: {exc.text()}") from None
    if not (du <= u_max and u_max / du <= schema.SCAN_POINTS):
        raise ConfigError(f"{p_du.flag}: {dU!r} is out of range: {p_du.allowed}")
    return u_max, du


def check_output(output, force: bool) -> None:
    """-o refused before anything is computed (unwritable, of another kind, a full disk)."""
    from .store import check_output as refused

    refused(output, force)


class Answer:
    """What a command computed, in the forms it can leave: a store (`dataset`), one JSON
    object (`json`) and text (`text`, None for none), and its exit code; each made only when
    asked for."""

    def __init__(self, dataset, json, text, code: int = 0):
        self.dataset, self.json, self.text, self.code = dataset, json, text, code


def deliver(answer: Answer, output, as_json: bool) -> None:
    """The one result -> store -> print path of the commands: the store first (a closed
    pipe on stdout loses nothing), then JSON or text, then where the store went."""
    if output:
        from .store import write_dataset

        write_dataset(answer.dataset(), output)
    if as_json:
        click.echo(answer.json())
    elif (text := answer.text()) is not None:
        click.echo(text)
    if output:
        click.echo(f"wrote {output}", err=as_json)
    if answer.code:
        raise SystemExit(answer.code)


def max_cases_option(what: str):
    return click.option("--max-cases", type=click.IntRange(min=1), default=None,
                        help=f"refuse {what} of more cases than this "
                        f"[default: {schema.MAX_CASES:,}]")  # fmt: skip


FORCE = click.option("--force", is_flag=True, help="replace an existing hmspipe store at -o")
PAPER = click.option(
    "--paper", is_flag=True,
    help=f"the paper's discretization (N = {schema.FIRST_MODES}, Eq. 19) instead of N chosen "
    f"for the target (numerics: paper)",
)  # fmt: skip


def with_preset(sections: dict, paper: bool) -> dict:
    if paper:
        sections["numerics.preset"] = "paper"
    return sections


MAX_WORKERS = max(8, 4 * (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                          else (os.cpu_count() or 1)))  # fmt: skip


class Meter:
    """Progress of one long computation on stderr: a line rewritten on a terminal, a line
    every ten seconds otherwise; silent with quiet."""

    def __init__(self, quiet: bool = False, stream=None):
        import time

        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.quiet, self._time = quiet, time.perf_counter
        self.t0 = self.last = self._time()

    def __call__(self, text: str) -> None:
        if self.quiet:
            return
        now = self._time()
        line = f"{text}  ({now - self.t0:.0f} s)"
        if self.tty:
            print(f"\r\033[K{line}", end="", file=self.stream, flush=True)
        elif now - self.last >= 10.0:
            print(line, file=self.stream, flush=True)
            self.last = now

    def close(self) -> None:
        if self.tty and not self.quiet:
            print("\r\033[K", end="", file=self.stream, flush=True)


def not_the_scene(store, scene) -> None:
    """-o naming the scene file itself is refused, whatever the flags."""
    try:
        same = store.exists() and os.path.samefile(store, scene)
    except OSError:
        same = False
    if same:
        raise ConfigError(f"-o {store}: is the scene file itself; name the store otherwise")


def strict_json(obj) -> str:
    """JSON (RFC 8259) of nested data: NaN and +-inf become null (n = inf is 'uniform')."""
    import numpy as np

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    return json.dumps(clean(obj), default=str, allow_nan=False)
