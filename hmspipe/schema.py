"""Every parameter and every output of hmspipe, declared once.

A parameter is a key of a scene (`section.name`): its default, its kind, its allowed range
(as a predicate and as the text a person reads), the command-line flag that overrides it,
its units and long name, and whether a sweep may take it as an axis. An output is a variable
of a result: its dimensions beyond the case axes, units, long name, and the output groups of
a scene (`outputs: [...]`) that ask for it.

Everything else is derived from these two tables: the scene defaults and their validation
(hmspipe.config), the parameter objects' checks (hmspipe.params), the click options
(hmspipe.cli), the store's variables and attributes (hmspipe.store), the records a sweep
keeps and what `simulate --json` prints. To add a scalar figure of a steady state, declare it
in OUTPUTS and compute it in hmspipe.steady: nothing else changes.

This module imports nothing of hmspipe but the errors: it is the bottom layer.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .errors import ParameterError

MAX_MODES = 40  # Galerkin modes N: the largest the kernels and the truncation estimates take
# figures of the limit cycle a design (hmspipe.design) can minimize or bound, and what each is
DESIGN_FIGURES = {"sigma_max": "the stress maximum over the pipe and the period (Eq. 28)",
                  "theta_tip_max_deg": "the largest tip rotation over the period"}  # fmt: skip
RTOL, ATOL = 1e-8, 1e-10  # the time tolerances of a case without a target
TIME_SHARE = 1e-3  # a target's time tolerance: target * TIME_SHARE (params.time_tolerances)
UNIFORM = "uniform"  # the label of uniform magnetization (lam = 1, the limit n -> inf)
U_LIMIT = 1000.0  # the largest flow velocity: U_cr is 6 to 35 for P from 0 to 1000
MAX_CASES = 2_000_000  # cases of a scene, unless raised (--max-cases)
SCAN_POINTS = 10**6  # steps of the U_cr scan, U_max / dU, at most
NOT_CONVERGED = 1e-2  # a relative error estimate above this is said, in words, not converged
DEFAULT_TARGET = 1e-3  # the relative error every command converges to unless N is fixed
FIRST_MODES = 4  # the first N of a target's ladder (and the paper's N)


TO_CONVERGE = (f"without --modes and --paper N is chosen to meet {DEFAULT_TARGET:g} "
               "(or --target)")  # fmt: skip


def not_converged(estimate: float | None, modes: int | None = None,
                  advice: str = TO_CONVERGE) -> str | None:  # fmt: skip
    """The words for an answer whose relative error estimate exceeds NOT_CONVERGED, or None
    (below it, or no estimate): seven printed digits must say when they are not the pipe's,
    and how to get the pipe's. An infinite estimate is a result that changes kind with N."""
    if estimate is None or not estimate > NOT_CONVERGED:  # NaN: not estimated
        return None
    at = f" at N = {modes}" if modes else ""
    size = ("the result changes kind with N" if math.isinf(estimate)
            else f"estimated error {estimate:.1e} > {NOT_CONVERGED:g}")  # fmt: skip
    return f"NOT CONVERGED{at}: {size}; {advice}"


REAL, INT, CHOICE, BOOL, PATTERN, LAM, STATE, TEXT = (
    "real",
    "int",
    "choice",
    "bool",
    "n",
    "lam",
    "state",
    "text",
)


@dataclass(frozen=True)
class Param:
    """One scene key. `ok` tests an already-typed value; `allowed` says the range in words."""

    key: str
    default: object
    kind: str = REAL
    ok: Callable[[object], bool] | None = None
    allowed: str = ""
    help: str = ""
    units: str = "1"
    long_name: str = ""
    flag: str | None = None
    axis: bool = False
    choices: tuple = ()
    nullable: bool = False
    axis_name: str = ""  # its name as a sweep axis, where that is not `name`

    @property
    def section(self) -> str:
        return self.key.split(".", 1)[0] if "." in self.key else ""

    @property
    def name(self) -> str:
        return self.key.rsplit(".", 1)[-1]

    @property
    def axis_key(self) -> str:
        return self.axis_name or self.name

    def check(self, value, where: str | None = None):
        """The value typed and range-checked; ParameterError naming `where` (or the name)."""
        name = where or self.name
        if value is None:
            if self.nullable:
                return None
            raise ParameterError(name, value, self.allowed or "a value")
        v = _typed(self, value, name)
        if self.ok is not None and not self.ok(v):
            raise ParameterError(name, value, self.allowed)
        return v


def _typed(p: Param, value, name: str):
    if p.kind == BOOL:
        if not isinstance(value, bool):
            raise ParameterError(name, value, "true or false", "is not a flag")
        return value
    if p.kind == CHOICE:
        if not isinstance(value, str) or value not in p.choices:
            raise ParameterError(name, value, "one of " + ", ".join(p.choices), "is not a choice")
        return value
    if p.kind == TEXT:
        if not isinstance(value, str):
            raise ParameterError(name, value, "a string", "is not a string")
        return value
    if p.kind == LAM:  # the text of a pattern, checked as one by hmspipe.pattern
        if isinstance(value, bool) or not isinstance(value, str | int | float):
            raise ParameterError(name, value, p.allowed, "is not a pattern")
        return str(value).strip()
    if p.kind == PATTERN:
        if isinstance(value, str) and value.strip().lower() in (UNIFORM, "inf"):
            return math.inf
        v = _real(value, name, p)
        if math.isinf(v) and v > 0:
            return math.inf
        return v
    if p.kind == INT:
        v = _real(value, name, p)
        if not v.is_integer():
            raise ParameterError(name, value, p.allowed or "an integer", "is not an integer")
        return int(v)
    return _real(value, name, p)


def _real(value, name: str, p: Param) -> float:
    allowed = p.allowed or "a real number"
    if isinstance(value, bool):
        raise ParameterError(name, value, allowed, "is not a number")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(name, value, allowed, "is not a number") from None
    if math.isnan(v):
        raise ParameterError(name, value, allowed, "is not a number")
    if math.isinf(v) and p.kind != PATTERN:
        raise ParameterError(name, value, allowed, "is not finite")
    return v


def _fin(f):
    return lambda v: math.isfinite(v) and f(v)


# fmt: off
PARAMS: tuple[Param, ...] = (
    # the pipe and its fluid (Eq. 16; material grading Eqs. 1-3)
    Param("pipe.beta", 0.142, ok=lambda v: 0.0 < v < 1.0, allowed="0 < beta < 1",
          help="fluid mass ratio M / (M + m(phi0))", long_name="fluid mass ratio beta",
          flag="--beta", axis=True),
    Param("pipe.gamma", 18.9, ok=lambda v: v >= 0.0, allowed="gamma >= 0 (hanging pipe)",
          help="gravity parameter (M + m) g L^3 / (E I)", long_name="gravity parameter gamma",
          flag="--gamma", axis=True),
    Param("pipe.alpha", 0.0018, ok=lambda v: v >= 0.0, allowed="alpha >= 0",
          help="Kelvin-Voigt damping", long_name="Kelvin-Voigt damping alpha",
          flag="--alpha", axis=True),
    Param("pipe.phi0", 0.2, ok=lambda v: 0.0 < v <= 0.4, allowed="0 < phi0 <= 0.4",
          help="particle volume fraction at the clamp",
          long_name="particle volume fraction at the clamp phi0", flag="--phi0", axis=True),
    Param("pipe.density_ratio", 0.1287, ok=lambda v: v > 0.0, allowed="density_ratio > 0",
          help="rho_m / rho_e of polymer and particles (PDMS / NdFeB)",
          long_name="polymer to particle density ratio rho_m/rho_e", axis=True),
    # the field (Eq. 16, Sec. 4)
    Param("field.P", 0.0, allowed="a finite real number",
          help="magnetic parameter A L^2 B_r B_a / (E I mu0); negative: antiparallel field",
          long_name="magnetic parameter P", flag="--P", axis=True),
    Param("field.angle_deg", 0.0, ok=lambda v: -180.0 <= v <= 180.0,
          allowed="-180 <= angle_deg <= 180 (degrees)", units="degree",
          help="field inclination from the X-axis, degrees (Sec. 4)",
          long_name="field inclination from the X-axis", flag="--angle-deg"),
    # the polarity pattern lam = 1 - s^n (Eq. 3)
    Param("pattern.n", UNIFORM, kind=PATTERN, ok=lambda v: v > 0.0,
          allowed="n > 0, or 'uniform'", help="pattern lam = 1 - s^n, or 'uniform'",
          long_name="degree n of the polarity pattern 1 - s^n (inf: uniform)", flag="--n",
          axis=True),
    Param("pattern.lam", None, kind=LAM, nullable=True,
          allowed="uniform, an expression in s, a CSV file of s, lam, or table:s,lam;...",
          help="any pattern lam(s): an expression in s such as 'exp(-3*s)' or "
          "'min(1, 2*(1-s))' (numbers, s, pi, e, + - * / ^, exp log sqrt sin cos tanh abs "
          "min max), a CSV file of s, lam, or 'uniform'",
          long_name="polarity pattern lam(s)", flag="--pattern", axis=True,
          axis_name="pattern", units=""),
    # the discretization (Eqs. 18-20) and the time integration
    Param("numerics.preset", None, kind=CHOICE, choices=("paper",), nullable=True,
          help=f"paper: the paper's discretization (N = {FIRST_MODES}, the cantilever basis of "
          "Eq. 19, no target), for reproductions", flag="--preset"),
    Param("numerics.modes", None, kind=INT, ok=lambda v: 1 <= v <= MAX_MODES, nullable=True,
          allowed=f"an integer 1 <= modes <= {MAX_MODES}",
          help="Galerkin modes N: fixes N (the truncation estimate is still reported); "
          f"default: N chosen to meet the target, from N = {FIRST_MODES}",
          long_name="number of Galerkin modes N", flag="--modes", axis=True),
    Param("numerics.quadrature", None, kind=INT, ok=lambda v: 8 <= v <= 4096, nullable=True,
          allowed="an integer 8 <= q <= 4096", help="grid points along s (default from N)",
          flag="--quadrature"),
    Param("numerics.roots", "exact", kind=CHOICE, choices=("exact", "paper"),
          help="cantilever roots: exact, or rounded as in Eq. (20)", flag="--roots"),
    Param("numerics.basis", "cantilever", kind=CHOICE, choices=("cantilever", "legendre"),
          help="trial functions: the paper's Eq. (19), or Legendre (converges for every case)",
          flag="--basis"),
    Param("numerics.rtol", None, ok=lambda v: 1e-14 <= v <= 0.1, nullable=True,
          allowed="1e-14 <= rtol <= 0.1",
          help=f"relative tolerance [default: {RTOL:g}; target / {1 / TIME_SHARE:g} with a "
          "target]", flag="--rtol"),
    Param("numerics.atol", None, ok=lambda v: v > 0.0, nullable=True, allowed="atol > 0",
          help=f"absolute tolerance [default: {ATOL:g}; rtol with a target]", flag="--atol"),
    Param("numerics.t_max", 2000.0, ok=lambda v: v > 0.0, allowed="t_max > 0",
          help="longest dimensionless time to wait for settling", flag="--t-max"),
    Param("numerics.integrator", "auto", kind=CHOICE,
          choices=("auto", "dopri5", "dop853", "radau", "scipy_radau"),
          help="auto: DOP853 (DOPRI5 above rtol 1e-7), then Radau IIA (numba) once stiffness "
          "is detected; radau: Radau IIA throughout; scipy_radau: scipy's, as a cross-check",
          flag="--integrator"),
    Param("numerics.truncation", True, kind=BOOL,
          help="also run N + 2 and N + 4 modes: the modal truncation estimate of the figures "
          "(of U_cr: N against 2N)",
          flag="--truncation/--no-truncation"),
    Param("numerics.target", None, ok=lambda v: 0.0 < v < 1.0, nullable=True,
          allowed="0 < target < 1",
          help="raise N by 2 on the Legendre basis until the error estimate is below this "
          f"(relative) [default: {DEFAULT_TARGET:g} unless --modes or --paper fixes N]",
          flag="--target"),
    # how a steady state is recognised and resolved (hmspipe.steady)
    Param("settle.tol", 1e-6, ok=lambda v: 0.0 < v < 1.0, allowed="0 < tol < 1",
          help="cycle-to-cycle change of max, min and period that counts as settled "
          "(raised to 10 rtol where below: steady.settle_above_noise)"),
    Param("settle.min_cycles", 6, kind=INT, ok=lambda v: 3 <= v <= 10000,
          allowed="an integer 3 <= min_cycles <= 10000",
          help="cycles to see before settling is tested"),
    Param("settle.n_phase", 256, kind=INT, ok=lambda v: 16 <= v <= 8192,
          allowed="an integer 16 <= n_phase <= 8192", help="samples of the resolved period"),
    Param("settle.decay_amp", 1e-4, ok=lambda v: 0.0 < v <= 0.1, allowed="0 < decay_amp <= 0.1",
          units="rad", help="tip-rotation half-amplitude under which a shrinking motion "
          "has decayed"),
    Param("settle.wall_limit", 300.0, ok=lambda v: v > 0.0, allowed="wall_limit > 0 (s)",
          units="s", help="seconds before the case is recorded as failed",
          flag="--wall-limit"),
    Param("settle.classify_after", 100.0, ok=lambda v: v >= 0.0, allowed="classify_after >= 0",
          help="tau after which a motion that has not settled is sampled and classified "
          "(torus, chaos, slow transient), and stopped once recognised"),
    Param("settle.perturbation_deg", 1.0, ok=lambda v: 0.0 < abs(v) <= 90.0,
          allowed="0 < |perturbation_deg| <= 90", units="degree",
          help="tip rotation of the first-mode start"),
    # the start of every case, warm starts along U, a label
    Param("initial.state", None, kind=STATE, nullable=True,
          help="2N numbers [p_1..p_N, p'_1..p'_N] to start every case from"),
    Param("continuation.direction", "none", kind=CHOICE, choices=("none", "up", "down", "both"),
          help="warm start along U: each U starts from the previous state"),
    Param("name", "", kind=TEXT, help="a label"),
    Param("method", "integrate", kind=CHOICE, choices=("integrate", "continuation", "boundary"),
          help="integrate each case to its steady state, continue each line along U "
          "(hmspipe.orbits: branches, their stability and bifurcations), or continue the "
          "stability boundaries in (U, q) over the scene's U axis and its one other axis q "
          "(hmspipe.boundary: every crossing at q's values)"),
)
# fmt: on

# the parameters a stability boundary is continued in, besides U (hmspipe.boundary)
BOUNDARY_PARAMETERS = ("P", "beta", "gamma", "alpha", "phi0", "n")

# the flow velocity: the one axis of every dynamic scene (not a section key)
FLOW = Param(
    "U",
    None,
    ok=lambda v: 0.0 <= v <= U_LIMIT,
    allowed=f"0 <= U <= {U_LIMIT:g}",
    help="flow velocity U >= 0",
    long_name="dimensionless flow velocity U",
    flag="--U",
    axis=True,
)

# options of the linear search only (hmspipe stability), not scene keys
SEARCH = (
    Param("U_max", 30.0, ok=lambda v: 0.0 < v <= U_LIMIT, allowed=f"0 < U_max <= {U_LIMIT:g}",
          help="scan limit", flag="--U-max"),
    Param("dU", 0.05, ok=lambda v: v > 0.0, allowed=f"0 < dU <= U_max, U_max / dU <= "
          f"{SCAN_POINTS:.0e}", help="scan step in U", flag="--dU"),
)  # fmt: skip
# the defaults of the U_cr search, named once: every caller reads these
U_MAX, DU = (p.default for p in SEARCH)
XTOL = 1e-9  # U_cr is refined to this (absolute)

BY_KEY: dict[str, Param] = {p.key: p for p in PARAMS}
BY_NAME: dict[str, Param] = {p.name: p for p in PARAMS if p.section} | {"U": FLOW}
BY_NAME |= {p.axis_key: p for p in PARAMS if p.axis}
SECTIONS: dict[str, tuple[str, ...]] = {}
for _p in PARAMS:
    if _p.section:
        SECTIONS.setdefault(_p.section, ())
        SECTIONS[_p.section] += (_p.name,)
# the axes a sweep may take: U first, then the parameters marked as axes
AXES: tuple[str, ...] = ("U",) + tuple(p.axis_key for p in PARAMS if p.axis)
PATTERN_AXES = ("n", "pattern")  # the axes that set the pattern (one of them at most)


def default(key: str):
    return BY_KEY[key].default


def scene_defaults() -> dict:
    """The default scene (every section with every key), fresh each call."""
    out: dict = {}
    for p in PARAMS:
        if p.section:
            out.setdefault(p.section, {})[p.name] = p.default
        else:
            out[p.key] = p.default
    out["sweep"] = {}
    out["outputs"] = []
    return out


def axis_param(name: str) -> Param:
    return BY_NAME[name]


def check_axis_value(name: str, value, where: str | None = None):
    return axis_param(name).check(value, where or name)


# ---------------------------------------------------------------------------- outputs


@dataclass(frozen=True)
class Output:
    """A variable of a result. dims: beyond the case axes. groups: the scene outputs that ask
    for it ('steady' is every steady state, 'linear' every U_cr; the others are opt-in)."""

    name: str
    units: str
    long_name: str
    groups: tuple[str, ...] = ("steady",)
    dims: tuple[str, ...] = ()
    dtype: str = "f"  # f: float, i: integer, b: flag, s: text
    figure: bool = False  # a figure of the steady state: its modal truncation is estimated
    scale: tuple[str, ...] = ()  # figures whose size scales this one's change (with its own)
    default: object = None  # the value before a case computes it

    @property
    def initial(self):
        if self.default is not None:
            return self.default
        return {"i": 0, "b": False, "s": ""}.get(self.dtype)

    @property
    def scalar(self) -> bool:
        return not self.dims


# fmt: off
OUTPUTS: tuple[Output, ...] = (
    # the steady state (Sec. 5): status, then its figures over one period
    Output("status", "", "steady state: stable, static, periodic, quasi_periodic, chaotic, "
           "transient, not_settled or failed", dtype="s"),
    Output("reason", "", "why a case has its status", dtype="s"),
    Output("period", "1", "period of the steady oscillation (dimensionless time tau)",
           figure=True),
    Output("multiplicity", "1", "maxima of the tip rotation per period", dtype="i"),
    Output("theta_tip_max_deg", "degree", "maximum tip rotation over one period",
           figure=True, scale=("theta_tip_min_deg",)),
    Output("theta_tip_min_deg", "degree", "minimum tip rotation over one period",
           figure=True, scale=("theta_tip_max_deg",)),
    Output("eta_tip_max", "1", "maximum tip transverse displacement eta = y(1)",
           figure=True, scale=("eta_tip_min",)),
    Output("eta_tip_min", "1", "minimum tip transverse displacement eta = y(1)",
           figure=True, scale=("eta_tip_max",)),
    Output("zeta_tip_max", "1", "maximum tip longitudinal displacement zeta = x(1) - 1",
           figure=True, scale=("zeta_tip_min",)),
    Output("zeta_tip_min", "1", "minimum tip longitudinal displacement zeta = x(1) - 1",
           figure=True, scale=("zeta_tip_max",)),
    Output("theta_tip_mean_deg", "degree", "mean tip rotation over one period", figure=True,
           scale=("theta_tip_max_deg", "theta_tip_min_deg")),
    Output("theta_tip_rms_deg", "degree", "root mean square of the tip rotation over one "
           "period", figure=True, scale=("theta_tip_max_deg", "theta_tip_min_deg")),
    Output("sigma_max", "1", "maximum dimensionless stress J theta_s + alpha theta_st (Eq. 28)",
           figure=True, scale=("sigma_min",)),
    Output("sigma_min", "1", "minimum dimensionless stress J theta_s + alpha theta_st (Eq. 28)",
           figure=True, scale=("sigma_max",)),
    # the motion, told apart where it does not settle (hmspipe.motion)
    Output("motion", "", "kind of motion: static, periodic, quasi_periodic, chaotic, transient",
           dtype="s"),
    Output("motion_confident", "1", "1 if the motion's evidence met its tolerances", dtype="b"),
    Output("motion_f1", "1", "first base frequency of the tip rotation (cycles per tau)"),
    Output("motion_f2", "1", "second, incommensurate base frequency (cycles per tau)"),
    Output("motion_n_frequencies", "1", "number of incommensurate base frequencies", dtype="i"),
    Output("motion_lyapunov", "1", "largest Lyapunov exponent (1 / tau)"),
    Output("motion_lyapunov_error", "1", "95 % half-width of the largest Lyapunov exponent"),
    Output("motion_decay_rate", "1", "rate of the drift of the section maxima (1 / tau)"),
    Output("motion_broadband", "1", "share of the spectrum's power outside its lines"),
    # what the figures carry
    Output("settle_error", "1", "estimated relative distance to the limit cycle at settling"),
    Output("closure_error", "1", "relative mismatch of the state after one resolved period"),
    Output("truncation_error", "1", "estimated relative modal truncation error of the figures "
           "(from N, N + 2, N + 4)"),
    Output("error_estimate", "1", "relative error estimate: settling + closure + truncation"),
    Output("modes_used", "1", "Galerkin modes of the stored result (raised to meet a target)",
           dtype="i"),
    Output("basis_used", "", "trial functions of the stored result (chosen for a target)",
           dtype="s"),
    # the run
    Output("t_end", "1", "dimensionless time integrated", default=0.0),
    Output("steps", "1", "accepted integration steps", dtype="i"),
    Output("rejected", "1", "rejected integration steps", dtype="i"),
    Output("evaluations", "1", "right-hand side evaluations", dtype="i"),
    Output("integrator", "", "integrator(s) used", dtype="s"),
    Output("stiff_switch", "1", "1 if stiffness was detected and the implicit path took over",
           dtype="b"),
    Output("wall_s", "s", "wall time of the case", default=0.0),
    # one period, and the stress along the pipe (opt-in)
    Output("theta_tip_deg", "degree", "tip rotation over one period",
           groups=("traces", "trajectory"), dims=("phase",)),
    Output("eta_tip", "1", "tip transverse displacement over one period",
           groups=("traces", "trajectory"), dims=("phase",)),
    Output("zeta_tip", "1", "tip longitudinal displacement over one period",
           groups=("traces", "trajectory"), dims=("phase",)),
    Output("sigma_env_max", "1", "stress envelope along s: maximum over one period",
           groups=("envelope",), dims=("s",)),
    Output("sigma_env_min", "1", "stress envelope along s: minimum over one period",
           groups=("envelope",), dims=("s",)),
    Output("shape_x", "1", "deformed centreline X(s) over one period", groups=("shapes",),
           dims=("phase", "s")),
    Output("shape_y", "1", "deformed centreline Y(s) over one period", groups=("shapes",),
           dims=("phase", "s")),
    Output("sigma", "1", "dimensionless stress sigma(s, phase) over one period",
           groups=("stress_field",), dims=("phase", "s")),
    Output("section_theta_deg", "degree", "Poincare section: successive maxima of the tip "
           "rotation (the last ones seen)", groups=("poincare",), dims=("section",)),
    # linear stability (Sec. 3.2, Eq. 27)
    Output("U_cr", "1", "critical flow velocity U_cr", groups=("linear",)),
    Output("frequency", "1", "flutter frequency Im(Omega) at U_cr", groups=("linear",)),
    Output("kind", "", "kind of instability (flutter, divergence, stable up to U_max)",
           groups=("linear",), dtype="s"),
    Output("U_cr_truncation", "1", "modal truncation estimate of U_cr (|U_cr(N) - U_cr(2N)|)",
           groups=("linear",)),
    Output("growth_slope", "1", "d max Re(Omega) / dU at U_cr", groups=("linear",)),
    Output("mode", "1", "mode number (by |Omega| at U = 0)",
           groups=("linear",), dtype="i"),
    Output("crossings", "1", "crossings of max Re(Omega) = 0 up to U_max, losses and regains "
           "of stability", groups=("linear",), dtype="i"),
    Output("crossing_U", "1", "U of each loss or regain of stability, in order of U",
           groups=("linear",), dims=("crossing",)),
    Output("crossing_sign", "1", "+1 where stability is lost, -1 where it is regained",
           groups=("linear",), dims=("crossing",)),
    Output("crossing_frequency", "1", "frequency Im(Omega) of the critical eigenvalue at each "
           "crossing (0: divergence)", groups=("linear",), dims=("crossing",)),
    Output("Omega_real", "1", "growth rate Re(Omega)", groups=("loci",), dims=("mode",)),
    Output("Omega_imag", "1", "frequency Im(Omega)", groups=("loci",), dims=("mode",)),
)
OUTPUT: dict[str, Output] = {o.name: o for o in OUTPUTS}

# the opt-in groups a scene may name in `outputs:` (linear_ucr: U_cr of each line along U)
SCENE_OUTPUTS: tuple[str, ...] = ("envelope", "traces", "trajectory", "shapes", "stress_field",
                                  "poincare", "linear_ucr")  # fmt: skip
SERIES_GROUPS = SCENE_OUTPUTS[:-1]


def steady_scalars() -> tuple[Output, ...]:
    """The scalar outputs of every steady state, in the order they are printed and stored."""
    return tuple(o for o in OUTPUTS if o.scalar and "steady" in o.groups)


def series_of(groups) -> tuple[Output, ...]:
    """The series (non-scalar) outputs that the given scene output groups ask for."""
    gs = set(groups)
    return tuple(o for o in OUTPUTS if o.dims and gs.intersection(o.groups))


def linear_outputs() -> tuple[Output, ...]:
    """The scalar outputs of a U_cr search, in the order they are printed and stored."""
    return tuple(o for o in OUTPUTS if "linear" in o.groups and o.scalar)


def linear_series() -> tuple[Output, ...]:
    """The outputs of a U_cr search over its crossings (dimension `crossing`)."""
    return tuple(o for o in OUTPUTS if "linear" in o.groups and not o.scalar)


# extents of the series dimensions and the coordinates that are not parameters
S_POINTS = 201
SECTION_POINTS = 256
MAX_CROSSINGS = 8  # the crossings of Re(Omega) = 0 a map store holds per case (all are counted)
COORDS: dict[str, tuple[str, str]] = {
    "section": ("1", "index of a point of the Poincare section (the last one is newest)"),
    "crossing": ("1", "index of a crossing of Re(Omega) = 0, in order of U"),
    "s": ("1", "arc length from the clamp s"),
    "phase": ("1", "phase within one period (0 to 1)"),
    "mode": ("1", "mode number (by |Omega| at U = 0)"),
    "direction": ("", "direction of continuation along U"),
}


def attrs_of(name: str) -> dict | None:
    """units and long_name of a variable or coordinate, from the two tables."""
    if name in OUTPUT:
        o = OUTPUT[name]
        return {"units": o.units, "long_name": o.long_name}
    if name in COORDS:
        units, long_name = COORDS[name]
        return {"units": units, "long_name": long_name}
    p = BY_NAME.get(name)
    if p is not None:
        return {"units": p.units, "long_name": p.long_name or p.help}
    return None
