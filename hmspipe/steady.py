"""From a start near the hanging state to a steady state, and its figures (paper Sec. 5).

The motion is integrated until it settles on a limit cycle (Poincare section at the maxima of
the tip rotation, integrate.sections), dies out to an equilibrium, or runs out of time. A
settled cycle is then resolved once more from its section point over exactly one period, at
`n_phase` equally spaced phases, and the figures of the paper are taken from those samples:
max/min of the tip rotation (deg), of eta = y(1) and zeta = x(1) - 1 (Eq. 4), and of the
stress sigma = J theta_s + alpha theta_st (Eq. 28), with its envelope along s. Extrema over the
phase are refined by Fourier interpolation of the periodic samples.

Nothing here raises for a case that cannot be computed: the result has status 'failed' and
the reason, so that a sweep records it and goes on.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from . import kernels, schema
from .basis import STIFF_LEGENDRE
from .convergence import tail_estimate, target_numerics
from .galerkin import PipeModel
from .integrate import base, sections
from .observe import CYCLE, EQUILIBRIUM, MOTION, Observer, observe
from .params import Field, Numerics, Pattern, Pipe, SettleOptions

OUTPUTS = schema.SERIES_GROUPS
# the figures of a steady state: extrema over one period (and over the pipe for sigma)
FIGURES = tuple(o.name for o in schema.steady_scalars() if o.figure)
EXTREMA = tuple(k for k in FIGURES if k != "period")
_VALUES = {o.name: o for o in schema.steady_scalars() if o.name not in ("status", "reason")}
_SCALE = {k: schema.OUTPUT[k].scale for k in FIGURES}

__all__ = ["EXTREMA", "FIGURES", "SettleOptions", "SteadyState", "simulate"]


class SteadyState:
    """The steady state of one case: its status, and every scalar output of the schema as an
    attribute (None where the status gives none; keyword arguments set them); series by
    name in `series`, over `phase` and `s`."""

    def __init__(self, status: str, reason: str = "", U: float = math.nan, **values):
        unknown = set(values) - set(_VALUES)
        if unknown:
            raise TypeError(f"not outputs of a steady state: {', '.join(sorted(unknown))}")
        self.status, self.reason, self.U = status, reason, U
        self.values = {name: o.initial for name, o in _VALUES.items()} | values
        self.state: np.ndarray | None = None
        self.s: np.ndarray | None = None
        self.phase: np.ndarray | None = None
        self.series: dict = {}
        self.tip_phi: np.ndarray | None = None

    def __repr__(self) -> str:
        figures = ", ".join(
            f"{k}={self.values[k]!r}" for k in FIGURES if self.values[k] is not None
        )
        return f"SteadyState({self.status!r}, U={self.U!r}{', ' if figures else ''}{figures})"

    def __getattr__(self, name):
        if name in _VALUES:
            return self.__dict__["values"].get(name)
        raise AttributeError(f"'SteadyState' object has no attribute {name!r}")

    def __setattr__(self, name, value):
        if name in _VALUES:
            self.values[name] = value
        else:
            object.__setattr__(self, name, value)

    @property
    def modes(self) -> int:
        """Galerkin modes of this result (raised above the asked N to meet a target)."""
        return self.values["modes_used"]

    @modes.setter
    def modes(self, n: int) -> None:
        self.values["modes_used"] = n

    def summary(self, strict: bool = True) -> dict:
        """The scalar outputs in schema order; strict: JSON-ready (NaN and inf become None;
        otherwise an infinite estimate, such as a status that changes with N, stays inf)."""
        out = {"status": self.status, "reason": self.reason, "U": self.U}
        out.update({k: self.values.get(k) for k in _VALUES})
        for k, v in out.items():
            if isinstance(v, np.generic):
                v = v.item()
            if isinstance(v, float) and not math.isfinite(v) and (strict or math.isnan(v)):
                v = None
            out[k] = v
        return out

    def warm_start(self, perturbation_deg: float) -> np.ndarray | None:
        """The start of the next case along U: the settled cycle's section state; from an
        equilibrium, that state plus the usual small first-mode kick (a state at rest stays
        at rest)."""
        if self.state is None or self.status == "failed":
            return None
        y = np.array(self.state, dtype=float)
        if self.status in ("stable", "static"):
            y[0] += np.deg2rad(perturbation_deg) / self.tip_phi[0]
        return y


def _first_mode_start(model: PipeModel, deg: float) -> np.ndarray:
    n = model.modes
    y0 = np.zeros(2 * n)
    y0[0] = np.deg2rad(deg) / model.tip.phi[0, 0]
    return y0


def _equilibrium(model: PipeModel, args, p0: np.ndarray):
    """Static state near p0: p''(p, p' = 0) = 0 by Powell's hybrid method, accepted when
    its residual is small (close to the answer hybr may report "no progress")."""
    from scipy.optimize import root

    n = model.modes

    def accel(p):
        y = np.concatenate([p, np.zeros(n)])
        return kernels.rhs_value(0.0, y, args)[n:]

    scale = 1e-10 * (1.0 + np.max(np.abs(accel(np.zeros(n)))) + np.max(np.abs(model.linear.K)))
    for start in (p0, np.zeros(n)):
        sol = root(accel, start, method="hybr", tol=1e-14)
        if np.all(np.isfinite(sol.x)) and np.max(np.abs(accel(sol.x))) < scale:
            if start is p0 or np.max(np.abs(p0)) < 1e-3:
                return sol.x
    return p0


_MODEL_CACHE: dict = {}


def _model(pipe, field, pattern, numerics) -> PipeModel:
    key = (
        pipe,
        field,
        pattern,
        numerics.modes,
        numerics.quadrature,
        numerics.roots,
        numerics.basis,
    )
    m = _MODEL_CACHE.get(key)
    if m is None:
        if len(_MODEL_CACHE) > 64:
            _MODEL_CACHE.clear()
        m = _MODEL_CACHE[key] = PipeModel(pipe, field, pattern, numerics)
    return m


def simulate(
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
    *,
    U: float,
    initial: np.ndarray | None = None,
    outputs=(),
    settle: SettleOptions | None = None,
    truncation: bool = False,
    target: float | None = None,
    progress=None,
) -> SteadyState:
    """Integrate one case to its steady state (never raises for a case that fails).

    truncation: also run N + 2 and N + 4 modes and estimate the modal truncation error of
    the figures (result.truncation_error, see _with_truncation); target: converge instead,
    raising N until the estimate is below target, on the Legendre basis
    (numerics_for_target); result.modes_used and result.basis_used say what ran. progress
    (optional) is called with each result as its N finishes.
    """
    t_start = time.perf_counter()
    pipe, field = pipe or Pipe(), field or Field()
    pattern, numerics = pattern or Pattern(), numerics or Numerics()
    opts = settle or SettleOptions()
    bad = [o for o in outputs if o not in OUTPUTS]
    if bad:
        raise ValueError(f"unknown outputs {bad}; choose from {', '.join(OUTPUTS)}")
    U = schema.FLOW.check(U, "U")
    if target is not None:
        numerics = numerics_for_target(numerics, target)
    numerics = numerics.with_tolerances()
    opts = settle_above_noise(opts, numerics.rtol)
    res = _run_once(pipe, field, pattern, numerics, U, initial, outputs, opts)
    if progress is not None:
        progress(res)
    endless = res.status == "not_settled" and conservative(pipe, U)  # no ladder, no target
    if (truncation or target is not None) and not endless:
        res = _with_truncation(res, pipe, field, pattern, numerics, U, outputs, opts, target,
                               progress, t_start + opts.wall_limit)  # fmt: skip
    res.error_estimate = error_estimate(res)
    est = res.error_estimate
    if target is not None and res.status != "failed" and not endless and \
            not (est is not None and est <= target):  # fmt: skip
        note = (f"target {target:g} not met: estimate {est:.2g} at N = {res.modes}"
                if est is not None else f"target {target:g} not met")  # fmt: skip
        res.reason = f"{res.reason}; {note}" if res.reason else note
    res.wall_s = time.perf_counter() - t_start
    return res


NOISE_FACTOR = 10.0  # successive cycles of a settled motion differ by about rtol


def settle_above_noise(opts: SettleOptions, rtol: float) -> SettleOptions:
    """The settling options with tol raised to NOISE_FACTOR rtol where it is below: cycle
    to cycle, a settled motion still moves by the time-integration error, about rtol, and a
    tolerance at that level passes by chance or never (the graded pipe n = 5, P = 40,
    U = 11 at N = 28 and rtol 1e-6 ran to tau = 2000 with tol 1e-6; DOPRI5 at rtol 1e-4 on
    the paper's case, docs/work_precision.md)."""

    floor = min(NOISE_FACTOR * rtol, 0.1)
    return opts if opts.tol >= floor else replace(opts, tol=floor)


def numerics_for_target(numerics: Numerics, target: float) -> Numerics:
    """The numerics a target runs with: the Legendre basis (convergence.target_numerics) and
    the target's time tolerances (params.time_tolerances)."""
    return target_numerics(numerics).with_tolerances(target)


def error_estimate(res: SteadyState) -> float | None:
    """One number per case: the settling estimate, the period-closure mismatch and the modal
    truncation estimate (all relative) added; None where the case has no figures."""
    if res.status == "failed" or res.theta_tip_max_deg is None:
        return None
    parts = [v for v in (res.settle_error, res.closure_error, res.truncation_error)
             if v is not None]  # fmt: skip
    return float(sum(parts)) if parts else None


def _run_once(pipe, field, pattern, numerics, U, initial, outputs, opts) -> SteadyState:
    res = SteadyState(status="failed", U=U)
    try:
        model = _model(pipe, field, pattern, numerics)
        res.tip_phi = model.tip.phi[:, 0]
        res.basis_used = numerics.basis
        _simulate(res, model, numerics, U, initial, outputs, opts)
    except Exception as exc:  # a case must never bring the batch down
        res.status, res.reason = "failed", f"{type(exc).__name__}: {exc}"
    res.modes = numerics.modes
    return res


FIGURE_ROUNDOFF = 1e-14  # a relative change at or below this is the figures' round-off


def figure_change(a: SteadyState, b: SteadyState) -> float:
    """Largest relative change of the figures from a to b (inf if the status changes), each
    relative to the size of b's figure and of the figures its schema entry scales it by (the
    other end of a max/min pair: the size of the oscillation). A change at or below
    FIGURE_ROUNDOFF is none: the hanging state's figures are 0 at every N up to what is
    left of the decayed transient (0 at N = 6, 2.8e-322 at N = 8 for the paper's pipe at
    U = 5), and those remnants, read as changes 0 then 2.8e-310, were a series that does
    not converge (an infinite truncation estimate: "changes kind with N")."""
    if a.status != b.status or a.status in ("failed",):
        return math.inf
    worst = 0.0
    for k in FIGURES:
        va, vb = getattr(a, k), getattr(b, k)
        if va is None and vb is None:
            continue
        if va is None or vb is None:
            return math.inf
        scale = max([abs(vb), 1e-12] + [abs(getattr(b, o) or 0.0) for o in _SCALE[k]])
        change = abs(va - vb) / scale
        if change > FIGURE_ROUNDOFF:
            worst = max(worst, change)
    return worst


RUNG_PERIODS = 500  # periods of the coarser cycle a target's finer rung started on it may run


def _finer(res, pipe, field, pattern, numerics, U, outputs, opts, capped=False):
    """The same case with N + 2 modes, started from res's cycle (zeros for the new modes).
    capped (a target's rung): one started on res's cycle integrates RUNG_PERIODS of its
    periods at most, not t_max. Started within the truncation change of its own cycle, it
    settles in 3 to 30 of them (P = 40, U = 14; P = 0, 0.05 above the onset); one that has
    not by then is not settled, and the rung above starts from rest, with the whole t_max
    and the watch that classifies a motion that does not settle. Uncapped, at P = 0,
    U = 25 the rung N = 10 integrated 2000 tau (264 s, 4 million steps) to end
    quasi-periodic between cycles of 1 and 30 maxima at N = 8 and 12."""

    finer = replace(numerics, modes=res.modes + 2, quadrature=None)
    if finer.basis == "legendre" and finer.modes >= STIFF_LEGENDRE and finer.integrator == "auto":
        finer = replace(finer, integrator="radau")  # its outlier eigenvalues make it stiff
    start, run = None, finer
    if res.state is not None and res.status == "periodic":
        start = np.zeros(2 * finer.modes)
        n = res.modes
        start[:n], start[finer.modes : finer.modes + n] = res.state[:n], res.state[n:]
        if capped and res.period:
            run = replace(finer, t_max=min(finer.t_max, RUNG_PERIODS * res.period))
    return finer, _run_once(pipe, field, pattern, run, U, start, outputs, opts)


def _time_errors(res: SteadyState) -> float:
    """The settling and period-closure parts of a result's error estimate."""
    return sum(v for v in (res.settle_error, res.closure_error)
               if v is not None and not math.isnan(v))  # fmt: skip


RUNG_SETTLE_SHARE = 1e-2  # of the last change: how closely a target's finer rung settles
RUNG_TARGET_SHARE = 0.1  # of the target: the loosest settling of a rung


def rung_settle_tol(tol: float, target: float, changes: list, below: SteadyState,
                    below_tol: float) -> float:  # fmt: skip
    """The settling tolerance of a target's next rung: what its figures are read for is the
    change from the rung below, about the last change or less, so its settling error
    should be RUNG_SETTLE_SHARE of that, and never more than RUNG_TARGET_SHARE of the
    target; the tolerance is that over the rung below's ratio of settling error to its own
    tolerance (`below`, settled to `below_tol`: the same pipe settles at about the same
    rate at N + 2), and never tighter than settle.tol (`tol`). A rung starts from the
    coarser cycle, off by the change, and where it settles fast (about 10x a period for the
    uniform pipe at P = 40, U = 14) the low rungs, whose changes are 1e-1 to 1e-2, stop a
    period or two sooner; near the onset, where a cycle settles slowly and its settling
    error is many times its tolerance, they settle as closely as before. The rungs the
    estimate ends on follow a change near the target; a rung's own settling estimate is
    part of error_estimate either way. A rung above one that is no cycle starts from rest
    and settles to tol."""
    err = below.settle_error
    if below.status != "periodic" or err is None or not math.isfinite(err):
        return tol  # a rung that starts from rest (no cycle below) settles as any case does
    last = changes[-1] if changes else math.inf
    slow = max(err / below_tol, 1.0)
    return max(tol, min(RUNG_SETTLE_SHARE * last, RUNG_TARGET_SHARE * target) / slow)


RUNG_CYCLES = 4  # sections a target's finer rung sees before its settling is tested


def _with_truncation(res, pipe, field, pattern, numerics, U, outputs, opts, target,
                     progress=None, deadline=math.inf):  # fmt: skip
    """Modal truncation estimate from three or more N (N, N + 2, N + 4, ...; each finer run
    starts from the coarser cycle), never from one step: one change understates the error
    where the series converges slowly (algebraically: the uniform pipe under the field).

    Without a target the result is that of the N asked for, and its truncation_error is the
    two changes seen plus the tail estimated from them (tail_estimate). With a target the
    modes are raised by 2 until the whole estimate of the finest result (the tail plus its
    settling and closure errors, error_estimate) meets it (or N = MAX_MODES), and the finest
    result is returned. Its rungs after the first start from the coarser cycle, which is
    within the truncation change of theirs: RUNG_CYCLES sections (three cycles, the fewest
    from which the settling estimate's two changes are read) replace settle.min_cycles
    there, as the settling estimate still bounds what is left of the transient, and each
    settles to what its change needs (rung_settle_tol).

    The runs share the case's wall-time limit (settle.wall_limit, from `deadline`): each
    finer run gets what is left, and none starts once it is spent (a chaotic motion's
    figures do not converge in N, and its ladder would otherwise climb to MAX_MODES at
    the limit a rung); the result then says so."""
    seq, changes = [res], []
    last_tol = opts.tol  # the settling tolerance seq[-1] ran with
    rung = opts if target is None else replace(opts, min_cycles=min(opts.min_cycles, RUNG_CYCLES))
    spent = ""
    while True:
        last = seq[-1]
        if last.status == "failed" or last.modes + 2 > schema.MAX_MODES:
            break
        left = deadline - time.perf_counter()
        if left <= 0.0:
            spent = f"the wall-time limit {opts.wall_limit:g} s was spent by N = {last.modes}"
            break
        budget = rung if left >= rung.wall_limit else replace(rung, wall_limit=left)
        if target is not None:
            budget = replace(budget, tol=rung_settle_tol(opts.tol, target, changes, last,
                                                         last_tol))  # fmt: skip
        numerics, finer = _finer(last, pipe, field, pattern, numerics, U, outputs, budget,
                                 capped=target is not None)  # fmt: skip
        last_tol = budget.tol
        changes.append(figure_change(last, finer))
        seq.append(finer)
        if progress is not None:
            progress(finer)
        if finer.status == "failed":
            break
        if len(changes) >= 2:
            tail = tail_estimate(changes[-2], changes[-1], seq[-2].modes, seq[-1].modes)
            if target is None or tail + _time_errors(finer) <= target:
                break
    out = seq[0] if target is None else next((r for r in reversed(seq) if r.status !=
                                              "failed"), seq[0])  # fmt: skip
    for r in seq:
        if r is not out:
            out.steps += r.steps
            out.evaluations += r.evaluations
    if target is None and any(r.status != out.status for r in seq[1:]):
        finer = ", ".join(f"N = {r.modes} {r.status}" for r in seq[1:])
        note = f"{finer}: the {out.status} motion at N = {out.modes} is not confirmed"
        out.reason = f"{out.reason}; {note}" if out.reason else note
    if seq[-1].status == "failed" and seq[-1] is not out:
        spent = (f"the wall-time limit {opts.wall_limit:g} s was spent in the run at "
                 f"N = {seq[-1].modes}" if seq[-1].reason.startswith("wall-time limit")
                 else f"N = {seq[-1].modes} failed: {seq[-1].reason}")  # fmt: skip
    if spent and out.status != "failed":
        out.reason = f"{out.reason}; {spent}" if out.reason else spent
    if out.status == "failed" or len(changes) < 2 or seq[-1].status == "failed":
        # a target without two changes is not met, even with no finer run made at all
        known = changes or target is not None
        out.truncation_error = math.inf if out.status != "failed" and known else None
        return out
    tail = tail_estimate(changes[-2], changes[-1], seq[-2].modes, seq[-1].modes)
    out.truncation_error = (sum(changes) + tail) if target is None else tail
    return out


_FAILURES = (base.STEP_UNDERFLOW, base.NONFINITE, base.RHS_FAILED, base.MAX_STEPS)


def _simulate(res, model, numerics, U, initial, outputs, opts):
    """Run one model to its steady state and fill res: status, then the figures."""
    n = model.modes
    args = model.rhs_args(U)
    c = np.concatenate([model.tip.phi[:, 0], np.zeros(n)])
    y = (
        _first_mode_start(model, opts.perturbation_deg)
        if initial is None
        else np.array(initial, dtype=float).copy()
    )
    if y.shape != (2 * n,) or not np.all(np.isfinite(y)):
        res.reason = f"initial state must be {2 * n} finite numbers"
        return
    if conservative(model.pipe, U) and not _at_rest(args, y, opts):
        res.status, res.reason, res.state = "not_settled", CONSERVATIVE, y
        return
    num = numerics
    watch = Watch(args, num, opts) if opts.classify_after < num.t_max else None
    run = kernels.settle(args, y, c, num.integrator, num.rtol, num.atol, num.t_max, opts,
                         watch=watch)  # fmt: skip
    res.integrator, res.stiff_switch = run.integrator, run.stiff_switch
    res.steps, res.rejected, res.evaluations = run.steps, run.rejected, run.evaluations
    res.t_end = run.t
    status, t = run.status, run.t
    if status in _FAILURES:
        res.status, res.reason = "failed", base.STATUS_TEXT[status] + f" at tau = {t:.4g}"
        return
    if status == base.TIME_LIMIT:
        res.status = "failed"
        res.reason = f"wall-time limit {opts.wall_limit:g} s reached at tau = {t:.4g}"
        return
    obs = Observer.of(model)
    ev, nev = run.ev, run.nev
    if "poincare" in outputs:
        res.series["section_theta_deg"] = _section_series(ev, nev)
    if status == sections.DECAYED:
        _equilibrium_figures(res, model, obs, args, run.y[:n], outputs)
        res.motion, res.motion_confident = "static", True
        return
    if status in (sections.CLASSIFIED, sections.TIME_UP) and watch is not None \
            and watch.motion is not None:  # fmt: skip
        if _motion_figures(res, run, watch, obs, args, num, outputs):
            return
    if status == sections.TIME_UP:
        res.status = "not_settled"
        res.reason = f"no settled cycle by tau = {numerics.t_max:g}"
        if nev < 3:
            res.reason += " (fewer than 3 cycles seen)"
            res.state = run.y.copy()
            return
        T = ev[nev - 1, 0] - ev[nev - 2, 0]
        y_sec = run.y.copy()
        res.settle_error = float(sections.cycle_change(ev, nev - 1, 1) if nev >= 3 else math.nan)
        t_sec = t
    else:
        res.multiplicity = int(run.out[0])
        T = float(run.out[1])
        res.settle_error = float(sections.settle_estimate(run.out[2], run.out[3]))
        t_sec = float(run.out[4])
        y_sec = run.y_sec
    res.period = T
    phase = np.linspace(0.0, 1.0, opts.n_phase + 1)
    # the settled period itself where the run kept it (radau5), else the next one integrated
    Y = kernels.last_cycle(run, t_sec - T + T * phase) if res.status != "not_settled" else None
    if Y is None:
        Y = kernels.sample(run, args, y_sec, t_sec + T * phase, num.integrator, num.rtol,
                           num.atol)  # fmt: skip
    if Y is None:
        res.status, res.reason = "failed", "could not resolve the final period"
        return
    scale = np.max(np.abs(Y), axis=0) + 1e-300
    res.closure_error = float(np.max(np.abs(Y[-1] - Y[0]) / scale))
    seen = observe(obs, Y[:-1], CYCLE, outputs)
    if not seen.finite:
        res.status, res.reason = "failed", "non-finite figures from the final period"
        return
    res.values.update(seen.figures)
    res.series.update(seen.series)
    if res.status != "not_settled":
        res.status = "periodic"
        m = res.multiplicity
        res.reason = f"{m} local maxima of the tip rotation per period" if m > 1 else ""
        res.motion, res.motion_confident = "periodic", True
        res.motion_f1, res.motion_n_frequencies = 1.0 / T, 1
    res.state = y_sec.copy()
    res.s = obs.s
    res.phase = phase[:-1]


CONSERVATIVE = (
    "no dissipation (U = 0, alpha = 0): the motion keeps the energy of its start "
    "and has no steady state"
)


def conservative(pipe: Pipe, U: float) -> bool:
    """Whether nothing dissipates: without flow and Kelvin-Voigt damping the pipe under
    gravity and the field is a conservative system (the work of the fluid and of the
    damping, delta W_f and delta W_d of Eq. 14, vanish; docs/MODEL.md Sec. 6.3 gives its
    energy), so a motion started off an equilibrium neither decays nor settles on a cycle.
    Integrated, its maxima still shrink at times (a beating of the modes, and Radau's
    damping of the stiff ones), and the decay test read that as a decay to the hanging
    state ('stable' at U = 0, alpha = 0 from N = 6, after 100 s of steps)."""
    return U == 0.0 and pipe.alpha == 0.0


def _at_rest(args, y, opts) -> bool:
    """Whether y is an equilibrium to the integrator's own test of rest (settle.still_tol)."""
    dy = kernels.rhs_value(0.0, y, args)
    return bool(np.max(np.abs(dy)) < opts.still_tol * (1.0 + np.max(np.abs(y))))


def _section_series(ev, nev) -> np.ndarray:
    """The last SECTION_POINTS maxima of the tip rotation (deg), NaN before the first."""
    out = np.full(schema.SECTION_POINTS, np.nan)
    k = min(nev, out.size)
    if k:
        out[out.size - k :] = np.rad2deg(ev[nev - k : nev, sections.EV_MAX])
    return out


class Watch:
    """Recognises a motion that does not settle (issue of motion that never settles): from
    `classify_after` on, the tip rotation is sampled uniformly (16 samples per period of the
    last cycle seen, from the dense output: the steps are unchanged) and, every block of
    samples, hmspipe.motion.classify looks at the last WINDOW periods with the Poincare
    section of the events. The run stops as soon as the evidence is confident for a torus,
    for chaos (with the largest Lyapunov exponent by Benettin's method, computed only when
    the spectrum is broadband), or for a transient too slow to settle before t_max."""

    SAMPLES_PER_PERIOD = 16
    WINDOW = 80  # periods of the dominant line classified at once
    MIN_PERIODS = 60

    def __init__(self, args, numerics, opts):
        self.args, self.num, self.opts = args, numerics, opts
        self.start = opts.classify_after
        self.t_max = numerics.t_max
        self.t0 = None
        self.dt = 0.0
        self.x = np.empty(0)
        self.motion = None
        self.lyapunov = None
        self.t_last = 0.0
        self.seen = 0  # samples taken in all
        self.next = 0  # classify again once this many are seen
        self.deadline = math.inf  # the case's wall-time limit (kernels.settle sets it)

    def spacing(self, ev, nev) -> float:
        if nev < 4:
            return 0.0
        T = float(np.median(np.diff(ev[nev - 4 : nev, sections.EV_T])))
        return T / self.SAMPLES_PER_PERIOD if T > 0 else 0.0

    def take(self, t0, dt, samples, ev, nev, y, final=False) -> bool:
        from . import motion

        if self.t0 is None:
            self.t0, self.dt = t0, dt
        self.x = np.concatenate([self.x, samples])
        keep = self.WINDOW * self.SAMPLES_PER_PERIOD * 2
        if self.x.size > keep:
            self.t0 += (self.x.size - keep) * self.dt
            self.x = self.x[-keep:]
        self.seen += samples.size
        periods = self.x.size / self.SAMPLES_PER_PERIOD
        if periods < 8 or (not final and (periods < self.MIN_PERIODS or self.seen < self.next)):
            return False
        self.next = 1.5 * self.seen  # classify at geometrically spaced lengths: cost O(log t)
        t = self.t0 + self.dt * np.arange(self.x.size)
        self.t_last = float(t[-1])
        inside = ev[:nev, sections.EV_T] >= t[0]
        sec = ev[:nev][inside]
        try:
            m = motion.classify(t, self.x, section_times=sec[:, sections.EV_T],
                                section_values=sec[:, sections.EV_MAX],
                                section_minima=sec[:, sections.EV_MIN],
                                lyapunov=self.lyapunov)  # fmt: skip
            undecided = m.kind in ("chaotic", "quasi_periodic") and not m.confident
            if undecided and self.lyapunov is None:  # the exponent decides: chaos or a torus
                self.lyapunov = self._lyapunov(y, 1.0 / max(m.details.get("f_dom", 1.0), 1e-9))
                m = motion.classify(t, self.x, section_times=sec[:, sections.EV_T],
                                    section_values=sec[:, sections.EV_MAX],
                                    section_minima=sec[:, sections.EV_MIN],
                                    lyapunov=self.lyapunov)  # fmt: skip
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            return False
        self.motion = m
        if not m.confident:
            return False
        if m.kind in ("quasi_periodic", "chaotic"):
            return True
        if m.kind == "transient" and m.envelope is not None:
            return self.t_last + m.envelope.time_to_settle > self.t_max
        return False

    def _lyapunov(self, y, period):
        """Benettin's exponent on the pipe's flow over each renormalisation: DOP853, or Radau
        IIA in a stiff space (basis.stiff_space), where DOP853's step is bound by stability
        (P = -20, U = 3.8, Legendre N = 10: the exponent took 294 s of a 308 s run). None
        where the case's wall-time limit comes first (the run then ends there, failed)."""
        from . import motion
        from .basis import stiff_space

        num = self.num
        rtol = min(num.rtol, 1e-10)
        solve = kernels.solve_radau5 if stiff_space(num) else kernels.solve853

        def advance(state, dt):
            if time.perf_counter() > self.deadline:
                raise TimeoutError
            Y = np.zeros((2, state.size))
            solve(self.args, 0.0, state, np.array([0.0, dt]), rtol, rtol * 1e-2, 0.5, 10**6, Y,
                  np.zeros(5))  # fmt: skip
            return Y[1]

        n_steps = int(self.WINDOW * 2)
        try:
            return motion.largest_lyapunov(
                advance,
                np.array(y, dtype=float),
                0.5 * period,
                n_steps,
                d0=1e-7 * max(1.0, float(np.max(np.abs(y)))),
            )
        except TimeoutError:
            return None


def _motion_figures(res, run, watch, obs, args, num, outputs) -> bool:
    """A motion that does not settle, recognised: its kind and evidence, and its envelope
    (max and min of the tip figures and of the stress) over the time observed; no period.
    False where the watch saw a cycle (the settling rule decides those)."""
    m = watch.motion
    fields = m.as_dict()
    kinds = ("quasi_periodic", "chaotic", "transient")
    if m.kind not in kinds and run.status == sections.CLASSIFIED:
        return False
    for k in ("motion", "motion_confident", "motion_f1", "motion_f2", "motion_n_frequencies",
              "motion_lyapunov", "motion_lyapunov_error", "motion_decay_rate",
              "motion_broadband"):  # fmt: skip
        v = fields[k]
        setattr(res, k, None if isinstance(v, float) and math.isnan(v) else v)
    if m.kind not in kinds:
        return False
    res.status = m.kind
    sure = "" if m.confident else " (not confirmed)"
    res.reason = f"{m.evidence}{sure}; stopped at tau = {run.t:.4g}"[:250]
    # envelope: the tip rotation over the window watched, and full states over a stretch
    T = 1.0 / max(float(m.details.get("f_dom", 0.0)) or 1.0 / (16 * watch.dt), 1e-12)
    times = run.t + np.arange(0.0, min(30.0 * T, 20.0), T / 16)
    Y = kernels.sample(run, args, run.y.copy(), times, num.integrator, num.rtol, num.atol)
    if Y is None:
        res.status, res.reason = "failed", "could not sample the motion's envelope"
        return True
    seen = observe(obs, Y, MOTION, outputs, theta_seen=watch.x)
    res.values.update(seen.figures)
    res.series.update(seen.series)
    res.period = None
    res.state = run.y.copy()
    res.s = obs.s
    return True


def _equilibrium_figures(res, model, obs, args, p_end, outputs):
    """A motion that died out: the equilibrium it reached and its figures."""
    n = model.modes
    p_eq = _equilibrium(model, args, p_end)
    Y = np.concatenate([p_eq, np.zeros(n)])[None, :]
    res.status = "stable" if np.max(np.abs(p_eq)) < 1e-7 else "static"
    res.reason = (
        "decays to the hanging state"
        if res.status == "stable"
        else "settles to a deflected equilibrium"
    )
    res.period = None
    seen = observe(obs, Y, EQUILIBRIUM, outputs)
    res.values.update(seen.figures)
    res.series.update(seen.series)
    res.state = Y[0]
    res.settle_error = 0.0
    res.motion, res.motion_confident = "static", True
    if "envelope" in outputs:
        res.s = obs.s
