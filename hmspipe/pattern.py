"""The magnetization pattern lam(s) (Eq. 3): one object, one codec, one label, one check.

A pattern is uniform (lam = 1, the paper's first case), the paper's graded family
lam = 1 - s^n, any expression in s, or a table of (s, lam) points interpolated linearly:

    Pattern()                       uniform
    Pattern(5.0)                    1 - s^5 (n = inf is uniform)
    Pattern(lam="exp(-3*s)")        an expression: numbers, s, pi, e, + - * / ^ (or **),
                                    parentheses, exp log sqrt sin cos tanh abs, min max,
                                    bernstein(c0, ..., cm) = sum c_k C(m,k) s^k (1-s)^(m-k)
    Pattern(lam="lam.csv")          a table from a CSV file (s, lam per line; s from 0 to 1)
    Pattern(lam="table:0,1;0.5,0.7;1,0.2")   the same points written out

`code` is the text that gives the pattern back (a table's code holds its points, so a store
or a scene's hash holds the table itself); `label` is how it is named ('uniform', '1 - s^5',
'exp(-3*s)', 'table lam.csv (12 points)'). Every pattern is checked where it is made: lam
finite and 0 <= lam <= 1 on [0, 1] (the particle fraction phi0 lam is a fraction), or a
ParameterError naming the pattern and the s where it fails. The expression is parsed here
(a small recursive-descent parser over a closed set of tokens), never evaluated as Python.

The material laws (hmspipe.params.material) use lam(s) and int_s^1 lam; everything else of
the model follows them.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ParameterError

UNIFORM = "uniform"
TABLE = "table:"
MAX_TEXT = 500  # characters of an expression
MAX_DEPTH = 40  # nesting of an expression
MAX_POINTS = 100_000  # points of a table
CHECK_POINTS = 4097  # where lam is checked on [0, 1] (with the table's own points)
ALLOWED = "finite and 0 <= lam(s) <= 1 for 0 <= s <= 1"


def _bernstein(s, c):
    """sum_k c_k C(m, k) s^k (1 - s)^(m - k), m = len(c) - 1 (de Casteljau: stable for any m)."""
    b = [np.broadcast_to(ck, s.shape).astype(float) for ck in c]
    for _ in range(1, len(b)):
        b = [(1.0 - s) * b[k] + s * b[k + 1] for k in range(len(b) - 1)]
    return b[0]


VARIADIC = -1  # a function of s and all its arguments at once
FUNCTIONS = {
    "bernstein": (_bernstein, VARIADIC),
    "exp": (np.exp, 1), "log": (np.log, 1), "sqrt": (np.sqrt, 1), "sin": (np.sin, 1),
    "cos": (np.cos, 1), "tanh": (np.tanh, 1), "abs": (np.abs, 1),
    "min": (np.minimum, 0), "max": (np.maximum, 0),
}  # fmt: skip
CONSTANTS = {"pi": math.pi, "e": math.e}
_TOKEN = re.compile(r"\s*(?:(\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)|(\*\*|[-+*/^(),])"
                    r"|([A-Za-z_]\w*))")  # fmt: skip


class ExpressionError(ValueError):
    """An expression that does not parse: why, and at which character."""


def _tokens(text: str) -> list[tuple[str, str, int]]:
    out, at = [], 0
    while at < len(text):
        if text[at:].strip() == "":
            break
        m = _TOKEN.match(text, at)
        if m is None or m.end() == at:
            bad = text[at:].lstrip()[:1]
            raise ExpressionError(f"{bad!r} at character {len(text) - len(text[at:].lstrip()) + 1} "
                                  "is not part of an expression")  # fmt: skip
        num, op, name = m.groups()
        kind = "num" if num is not None else ("op" if op is not None else "name")
        out.append((kind, num or op or name, m.start(m.lastindex) + 1))
        at = m.end()
    return out


class _Parser:
    """expr := term (+|- term)*; term := unary (*|/ unary)*; unary := (+|-) unary | power;
    power := atom (^ unary)?; atom := number | s | pi | e | name ( args ) | ( expr ).
    The tree is nested tuples; `_compile` makes a numpy function of it."""

    def __init__(self, text: str):
        self.toks = _tokens(text)
        self.i = 0
        self.depth = 0

    def peek(self):
        return self.toks[self.i] if self.i < len(self.toks) else ("end", "", 0)

    def take(self, value: str | None = None):
        tok = self.peek()
        if value is not None and tok[1] != value:
            where = f"at character {tok[2]}" if tok[0] != "end" else "at the end"
            raise ExpressionError(f"{value!r} expected {where}")
        self.i += 1
        return tok

    def parse(self):
        if not self.toks:
            raise ExpressionError("the expression is empty")
        tree = self.expr()
        if self.peek()[0] != "end":
            tok = self.peek()
            raise ExpressionError(f"{tok[1]!r} at character {tok[2]} was not expected")
        return tree

    def nested(self, f):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise ExpressionError(f"nested deeper than {MAX_DEPTH} levels")
        try:
            return f()
        finally:
            self.depth -= 1

    def expr(self):
        tree = self.term()
        while self.peek()[1] in ("+", "-"):
            op = self.take()[1]
            tree = (op, tree, self.term())
        return tree

    def term(self):
        tree = self.unary()
        while self.peek()[1] in ("*", "/"):
            op = self.take()[1]
            tree = (op, tree, self.unary())
        return tree

    def unary(self):
        if self.peek()[1] in ("+", "-"):
            op = self.take()[1]
            inner = self.nested(self.unary)
            return ("neg", inner) if op == "-" else inner
        return self.power()

    def power(self):
        base = self.atom()
        if self.peek()[1] in ("^", "**"):
            self.take()
            return ("^", base, self.nested(self.unary))
        return base

    def atom(self):
        kind, value, at = self.peek()
        if kind == "num":
            self.take()
            return ("num", float(value))
        if kind == "name":
            self.take()
            if value == "s":
                return ("s",)
            if value in CONSTANTS:
                return ("num", CONSTANTS[value])
            if value not in FUNCTIONS:
                names = ", ".join(["s", *CONSTANTS, *FUNCTIONS])
                raise ExpressionError(f"{value!r} at character {at} is not known (one of {names})")
            self.take("(")
            args = [self.nested(self.expr)]
            while self.peek()[1] == ",":
                self.take()
                args.append(self.nested(self.expr))
            self.take(")")
            arity = FUNCTIONS[value][1]
            if arity == VARIADIC:
                return ("call", value, args)
            if (arity and len(args) != arity) or (not arity and len(args) < 2):
                need = f"{arity} argument" if arity else "two or more arguments"
                raise ExpressionError(f"{value}() at character {at} takes {need}")
            return ("call", value, args)
        if value == "(":
            self.take()
            inner = self.nested(self.expr)
            self.take(")")
            return inner
        where = f"at character {at}" if kind != "end" else "at the end"
        raise ExpressionError(f"a number, s or '(' expected {where}")


def _evaluate(tree, s: np.ndarray) -> np.ndarray:
    kind = tree[0]
    if kind == "num":
        return np.full_like(s, tree[1])
    if kind == "s":
        return s
    if kind == "neg":
        return -_evaluate(tree[1], s)
    if kind == "call":
        fn, arity = FUNCTIONS[tree[1]]
        vals = [_evaluate(a, s) for a in tree[2]]
        if arity == VARIADIC:
            return fn(s, vals)
        out = vals[0]
        if len(vals) == 1:
            return fn(out)
        for v in vals[1:]:
            out = fn(out, v)
        return out
    a, b = _evaluate(tree[1], s), _evaluate(tree[2], s)
    if kind == "+":
        return a + b
    if kind == "-":
        return a - b
    if kind == "*":
        return a * b
    if kind == "/":
        return a / b
    return np.power(a, b)


@functools.lru_cache(maxsize=256)
def parse_expression(text: str):
    """The tree of an expression in s (ExpressionError if it does not parse)."""
    if len(text) > MAX_TEXT:
        raise ExpressionError(f"longer than {MAX_TEXT} characters")
    return _Parser(text).parse()


# ------------------------------------------------------------------------------- tables


def read_table(path: Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(s, lam) from a CSV file: two numbers per line (comma, semicolon or blanks between),
    '#' comments and one header line allowed; s increasing from 0 to 1."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or "not a text file"
        raise ParameterError("pattern", str(path), "a CSV file of s, lam", f"cannot be read "
                             f"({why})") from None  # fmt: skip
    s, lam = [], []
    for i, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in re.split(r"[,;\s]+", line) if p]
        try:
            a, b = (float(p) for p in parts)
        except ValueError:
            if not s and i == next(
                k for k, ln in enumerate(text.splitlines(), 1) if ln.split("#", 1)[0].strip()
            ):  # a header
                continue
            raise ParameterError("pattern", f"{path}:{i}", "two numbers s, lam per line",
                                 f"holds {line!r}") from None  # fmt: skip
        s.append(a)
        lam.append(b)
        if len(s) > MAX_POINTS:
            raise ParameterError("pattern", str(path), f"at most {MAX_POINTS:,} points",
                                 "has more points")  # fmt: skip
    return tuple(s), tuple(lam)


_TABLE = re.compile(r"^table(?:\(([^()]*)\))?:")


def table_code(s, lam, source: str = "") -> str:
    """A table's code: 'table:' (or 'table(NAME):', NAME its file) and the points s,lam;..."""
    head = f"table({source}):" if source else TABLE
    return head + ";".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(s, lam, strict=True))


def is_table(code: str) -> bool:
    return _TABLE.match(code) is not None


@functools.lru_cache(maxsize=64)
def _table_points(code: str) -> tuple[np.ndarray, np.ndarray]:
    pairs = [p for p in code[_TABLE.match(code).end() :].split(";") if p.strip()]
    try:
        pts = np.array([[float(x) for x in p.split(",")] for p in pairs], dtype=float)
    except ValueError:
        raise ParameterError("pattern", code[:40], "table:s,lam;s,lam;...", "does not "
                             "parse") from None  # fmt: skip
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
        raise ParameterError("pattern", code[:40], "two or more points s,lam", "is not that")
    return pts[:, 0], pts[:, 1]


# ------------------------------------------------------------------------------ Pattern

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


class _PatternCodec:
    """How a Pattern is read and written: its kind, label and code, and Pattern.parse (the
    text of a scene or a flag); the fields n and lam are Pattern's."""

    @property
    def uniform(self) -> bool:
        return self.n is None and self.lam is None

    @property
    def kind(self) -> str:
        if self.uniform:
            return UNIFORM
        if self.n is not None:
            return "power"
        return "table" if is_table(self.lam) else "expression"

    @property
    def label(self) -> str:
        """How the pattern is named in text, figures and stores."""
        if self.uniform:
            return UNIFORM
        if self.n is not None:
            return f"1 - s^{self.n:g}"
        if self.kind == "table":
            count = self.lam.count(";") + 1
            return f"table {self.source} ({count} points)" if self.source else \
                f"table ({count} points)"  # fmt: skip
        return self.lam

    @property
    def code(self) -> str:
        """The text that makes this pattern again (Pattern.parse(code))."""
        if self.uniform:
            return UNIFORM
        if self.n is not None:
            return f"1 - s^{self.n:.17g}"
        return self.lam

    @property
    def degree(self) -> float:
        """n of the paper's family: inf for uniform, NaN for a pattern outside it."""
        if self.uniform:
            return math.inf
        return self.n if self.n is not None else math.nan

    @classmethod
    def parse(cls, spec, folder: Path | None = None) -> Pattern:
        """A pattern from a scene's or a flag's text: 'uniform', an expression, a CSV file
        (relative to folder), or 'table:' points; a number is n of 1 - s^n."""
        if spec is None:
            return cls()
        if isinstance(spec, bool):
            raise ParameterError("pattern", spec, ALLOWED, "is not a pattern")
        if isinstance(spec, int | float):
            return cls(n=float(spec))
        text = str(spec).strip()
        if text.lower().endswith(".csv") and folder is not None and not Path(text).is_absolute():
            text = str(Path(folder) / text)
        return cls(lam=text)


class _PatternValues:
    """lam(s) of a Pattern and int_s^1 lam, and the check of its range where it is made."""

    def __call__(self, s) -> np.ndarray:
        return self.values(s)

    def values(self, s) -> np.ndarray:
        """lam at the points s."""
        s = np.asarray(s, dtype=float)
        if self.uniform:
            return np.ones_like(s)
        if self.n is not None:
            return 1.0 - s**self.n
        if self.kind == "table":
            x, y = _table_points(self.lam)
            return np.interp(s, x, y)
        with np.errstate(all="ignore"):
            out = _evaluate(parse_expression(self.lam), np.atleast_1d(s).astype(float))
        return np.broadcast_to(out, np.atleast_1d(s).shape).reshape(s.shape).astype(float)

    def integral_from(self, s) -> np.ndarray:
        """int_s^1 lam at the points s: in closed form for uniform and 1 - s^n, exactly for a
        table (it is piecewise linear), and for an expression by 16-point Gauss-Legendre on
        pieces of at most 1/64 (exact to rounding for polynomials of degree 31)."""
        s = np.asarray(s, dtype=float)
        if self.uniform:
            return 1.0 - s
        if self.n is not None:
            n = self.n
            return (1.0 - s) - (1.0 - s ** (n + 1.0)) / (n + 1.0)
        flat = s.ravel()
        if self.kind == "table":  # the integral of the linear interpolant, exactly
            x, y = _table_points(self.lam)
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(x))])
            k = np.clip(np.searchsorted(x, flat, side="right") - 1, 0, x.size - 2)
            t = flat - x[k]
            slope = (y[k + 1] - y[k]) / (x[k + 1] - x[k])
            return (cum[-1] - (cum[k] + y[k] * t + 0.5 * slope * t * t)).reshape(s.shape)
        knots = np.unique(np.concatenate([flat, [1.0]]))
        pieces = []
        for a, b in zip(knots[:-1], knots[1:], strict=True):
            k = max(1, math.ceil((b - a) * 64))
            edges = np.linspace(a, b, k + 1)
            pieces.append(edges)
        edges = np.unique(np.concatenate(pieces)) if pieces else np.array([1.0])
        lo, hi = edges[:-1], edges[1:]
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        pts = mid[:, None] + half[:, None] * _GL_X[None, :]
        piece = (self.values(pts) * _GL_W[None, :]).sum(axis=1) * half
        from_right = np.concatenate([np.cumsum(piece[::-1])[::-1], [0.0]])
        return from_right[np.searchsorted(edges, flat)].reshape(s.shape)

    # backwards-compatible names of the model's code
    def lam_integral_from(self, s) -> np.ndarray:
        return self.integral_from(s)

    def _check(self) -> None:
        s = np.linspace(0.0, 1.0, CHECK_POINTS)
        if self.kind == "table":
            s = np.union1d(s, _table_points(self.lam)[0])
        v = self.values(s)
        bad = ~np.isfinite(v) | (v < -1e-12) | (v > 1.0 + 1e-12)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ParameterError("pattern", self.label, ALLOWED,
                                 f"gives lam({s[k]:.6g}) = {v[k]:.6g}")  # fmt: skip


@dataclass(frozen=True)
class Pattern(_PatternCodec, _PatternValues):
    """The polarity pattern lam(s) (Eq. 3); see the module. n: the paper's 1 - s^n (None or
    inf: uniform); lam: any other pattern by its text (an expression, a CSV file, or
    'table:' points). At most one of the two. The codec is _PatternCodec, the function
    and its check _PatternValues."""

    n: float | None = None
    lam: str | None = None
    source: str = ""  # a table's file name, for its label

    def __post_init__(self):
        if self.n is not None and self.lam is not None:
            raise ParameterError("pattern", f"n = {self.n}, lam = {self.lam!r}",
                                 "n or lam, not both", "gives both")  # fmt: skip
        if self.n is not None:
            n = _power(self.n)
            object.__setattr__(self, "n", None if n == math.inf else n)
            return
        if self.lam is None:
            return
        text = str(self.lam).strip()
        if text.lower() in (UNIFORM, "inf"):
            object.__setattr__(self, "lam", None)
            return
        if text.lower().endswith(".csv") and not is_table(text):
            s, lam = read_table(Path(text))
            text = table_code(s, lam, self.source or Path(text).name)
        object.__setattr__(self, "lam", text)
        if is_table(text):
            object.__setattr__(self, "source", _TABLE.match(text).group(1) or "")
            s, lam = _table_points(text)
            if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
                raise ParameterError("pattern", self.label, "s increasing from 0 to 1",
                                     "has s that is not")  # fmt: skip
        else:
            try:
                parse_expression(text)
            except ExpressionError as exc:
                raise ParameterError("pattern", text, "", f"does not parse: {exc}") from None
        self._check()


def _power(n) -> float:
    if isinstance(n, str) and n.strip().lower() in (UNIFORM, "inf"):
        return math.inf
    try:
        v = float(n)
    except (TypeError, ValueError):
        raise ParameterError("n", n, "n > 0, or 'uniform'", "is not a number") from None
    if math.isnan(v) or not v > 0.0:
        raise ParameterError("n", n, "n > 0, or 'uniform'")
    return v
