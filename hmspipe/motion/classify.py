"""hmspipe.motion: classification."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .bases import Bases, independent_frequencies
from .lines import Lines, frequencies
from .lyapunov import Lyapunov
from .section import Envelope, Recurrence, envelope_trend, poincare_recurrence, section_maxima

KINDS = ("periodic", "static", "quasi_periodic", "chaotic", "transient")


@dataclass(frozen=True)
class Tolerances:
    """Thresholds of `classify` (all dimensionless unless stated).

    static_amplitude: absolute half peak-to-peak amplitude below which the series is at rest.
    periodic_tol: repeat tolerance of the section points (as the settling rule's 1e-6).
    transient_significance / transient_drift: a trend of the maxima is a transient if its
    drift exceeds this many times the scatter about the fit and this fraction of max |x|.
    rate_precision: a transient is confident when its rate is known to this relative error.
    broadband_torus / broadband_chaos: power outside the combination lines below which the
    spectrum is discrete (a torus), above which it is continuous (chaos).
    lyapunov_floor: an exponent below this many e-foldings per period of the dominant line is
    "zero" (a finite run cannot resolve slower divergence), lyapunov_k: a positive exponent
    must exceed lyapunov_k times its 95 % error bar.
    divergence_torus / divergence_chaos: neighbour divergence per section iterate below which
    the section is an isometric curve (torus), above which it is chaotic.
    prediction_torus: one-step nearest-neighbour prediction error (relative) of a curve.
    min_points / min_periods: section points and dominant periods needed for a confident torus.
    min_margin: a confident torus's bases must each be this many tolerances away from any
    combination of the others (unresolved pairs of close lines give spurious bases at ~1-2).
    """

    static_amplitude: float = 1e-8
    periodic_tol: float = 1e-6
    transient_significance: float = 10.0
    transient_drift: float = 1e-6
    rate_precision: float = 0.05
    broadband_torus: float = 1e-3
    broadband_chaos: float = 1e-2
    lyapunov_floor: float = 0.01
    lyapunov_k: float = 2.0
    divergence_torus: float = 0.05
    divergence_chaos: float = 0.1
    prediction_torus: float = 0.3
    min_points: int = 50
    min_periods: float = 50.0
    min_margin: float = 3.0


@dataclass
class Motion:
    """The classification of a motion and the numbers behind it.

    kind: one of KINDS; frequencies: the base frequencies (1 for a cycle, >= 2 for a torus);
    n_frequencies: their number (for chaos: however many independent lines were found, at
    most max_bases); lyapunov, lyapunov_error: largest exponent and 95 % half-width (None if
    not computed); recurrence: the section's `Recurrence`; decay_rate: the envelope's rate
    (> 0 decaying, < 0 growing; NaN if no trend fitted); broadband: power share outside the
    lines that are combinations of the bases; confident: every test of `kind` passed with its
    tolerance (the caller may stop); evidence: a one-line summary.
    """

    kind: str
    frequencies: np.ndarray
    n_frequencies: int
    lyapunov: float | None
    lyapunov_error: float | None
    recurrence: Recurrence | None
    decay_rate: float
    broadband: float
    confident: bool
    evidence: str
    lines: Lines | None = None
    bases: Bases | None = None
    envelope: Envelope | None = None
    details: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Flat scalars for storage (frequencies joined as the first two bases, NaN padded)."""
        f = list(self.frequencies[:2]) + [math.nan] * (2 - min(2, self.frequencies.size))
        rec = self.recurrence
        return {
            "motion": self.kind,
            "motion_confident": bool(self.confident),
            "motion_f1": float(f[0]),
            "motion_f2": float(f[1]),
            "motion_n_frequencies": int(self.n_frequencies),
            "motion_lyapunov": math.nan if self.lyapunov is None else float(self.lyapunov),
            "motion_lyapunov_error": (
                math.nan if self.lyapunov_error is None else float(self.lyapunov_error)
            ),
            "motion_divergence": math.nan if rec is None else float(rec.divergence),
            "motion_repeat_error": math.nan if rec is None else float(rec.repeat_error),
            "motion_decay_rate": float(self.decay_rate),
            "motion_broadband": float(self.broadband),
            "motion_evidence": self.evidence,
        }


@dataclass
class _Evidence:
    """What `classify` has measured so far, in the order of its rules, and the `Motion` it
    makes of it (every Motion carries all the evidence gathered before its rule matched)."""

    lyap: float | None
    lyap_err: float | None
    lines: Lines | None
    notes: list[str] = field(default_factory=list)
    rec: Recurrence | None = None
    env: Envelope | None = None
    bases: Bases | None = None
    decay_rate: float = math.nan
    broadband: float = math.nan
    f_dom: float = math.nan
    periods: float = math.nan
    floor: float = math.nan
    n_f: int = 0
    base_f: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def motion(self, kind, confident, **kw) -> Motion:
        """The Motion of `kind` with all the evidence so far."""
        kw.setdefault("frequencies", np.zeros(0))
        kw.setdefault("n_frequencies", 0)
        return Motion(
            kind=kind,
            lyapunov=self.lyap,
            lyapunov_error=self.lyap_err,
            recurrence=self.rec,
            decay_rate=self.decay_rate,
            broadband=self.broadband,
            confident=bool(confident),
            evidence="; ".join(self.notes),
            lines=self.lines,
            bases=self.bases,
            envelope=self.env,
            details={"f_dom": self.f_dom, "periods": self.periods, "lyapunov_floor": self.floor},
            **kw,
        )


def _lyapunov_pair(lyapunov) -> tuple[float | None, float | None]:
    """(exponent, 95 % half-width) of a `Lyapunov`, a pair, or (None, None)."""
    if isinstance(lyapunov, Lyapunov):
        return lyapunov.exponent, lyapunov.error
    if lyapunov is not None:
        return float(lyapunov[0]), float(lyapunov[1])
    return None, None


def _static_amplitude(have_series, x, sv, section_minima) -> float:
    """Half the peak-to-peak amplitude of rule 1: over the last quarter of x, or of the last
    section maxima and minima; inf if neither is known."""
    if have_series:
        tail = x[-max(x.size // 4, 2) :]
        return 0.5 * float(tail.max() - tail.min())
    if sv.size and section_minima is not None:
        return 0.5 * float(np.max(sv[-4:] - np.asarray(section_minima, float)[-4:]))
    return math.inf


def _spectral_evidence(ev: _Evidence, have_series, t, x, st) -> None:
    """The lines and their bases, the broadband power, the dominant frequency (from the
    section's return times without a spectrum) and the window's length in its periods."""
    if have_series and ev.lines is None:
        ev.lines = frequencies(t, x)
    lines = ev.lines
    if lines is not None and lines.n:
        bases = ev.bases = independent_frequencies(lines)
        ev.broadband = min(lines.broadband + bases.unexplained_power, 1.0)
        ev.f_dom = float(lines.frequencies[0])
        n_f = ev.n_f = bases.n
        ev.notes.append(
            f"{n_f} base frequenc{'y' if n_f == 1 else 'ies'} "
            + ", ".join(f"{v:.6g}" for v in bases.frequencies)
            + f" from {lines.n} lines, broadband {ev.broadband:.2e}"
        )
    else:
        ev.n_f = 0
        ev.f_dom = 1.0 / float(np.mean(np.diff(st))) if st is not None and st.size > 1 else math.nan
    ev.base_f = ev.bases.frequencies if ev.bases is not None else np.zeros(0)
    if lines is not None and lines.n:
        ev.periods = lines.duration * ev.f_dom
    elif st is not None and st.size > 1:
        ev.periods = float(st.size - 1)


def _section_evidence(ev: _Evidence, sv, st, tol: Tolerances) -> None:
    """The recurrence of the section points and the envelope (decay rate) of the maxima."""
    if sv.size >= 4:
        rec = ev.rec = poincare_recurrence(sv, st, tol=tol.periodic_tol)
        if rec.multiplicity:
            ev.notes.append(f"section repeats, m = {rec.multiplicity} ({rec.repeat_error:.1e})")
        else:
            ev.notes.append(
                f"section: repeat {rec.repeat_error:.1e}, prediction {rec.prediction_error:.2g},"
                f" divergence {rec.divergence:.3g} +- {rec.divergence_error:.2g} / iterate"
            )
    if st is not None and sv.size >= 5:
        ev.env = envelope_trend(st, sv, tol=tol.periodic_tol)
        ev.decay_rate = ev.env.rate


def _transient(ev: _Evidence, tol: Tolerances) -> Motion | None:
    """Rule 2: the maxima drift, unless the decay is over (within periodic_tol of its limit
    and the section repeats)."""
    env, rec = ev.env, ev.rec
    settled = (
        env is not None
        and env.rate > 0
        and env.distance <= tol.periodic_tol
        and rec is not None
        and rec.multiplicity > 0
    )
    if (
        env is not None
        and env.significance > tol.transient_significance
        and env.drift > tol.transient_drift
        and not settled
    ):
        ev.notes.append(
            f"maxima drift {env.drift:.2e} = {env.significance:.3g} x scatter, rate "
            f"{env.rate:.5g} +- {env.rate_error:.2g}"
        )
        conf = env.rate_error <= tol.rate_precision * abs(env.rate)
        return ev.motion("transient", conf, frequencies=ev.base_f, n_frequencies=ev.n_f)
    return None


def _lyapunov_tests(ev: _Evidence, tol: Tolerances) -> tuple[bool | None, bool | None]:
    """(exponent positive, exponent consistent with 0) against the floor of lyapunov_floor
    e-foldings per dominant period; (None, None) without an exponent."""
    ev.floor = tol.lyapunov_floor * ev.f_dom if np.isfinite(ev.f_dom) else 0.0
    if ev.lyap is None:
        return None, None
    lyap, lyap_err = ev.lyap, ev.lyap_err
    lyap_pos = lyap > max(tol.lyapunov_k * lyap_err, ev.floor)
    lyap_zero = lyap - lyap_err <= ev.floor
    ev.notes.append(f"lyapunov {lyap:.4g} +- {lyap_err:.2g} (floor {ev.floor:.2g})")
    return lyap_pos, lyap_zero


def _periodic(ev: _Evidence, st, tol: Tolerances) -> Motion:
    """Rule 3, for a repeating section: the period from m returns, confident if the spectrum
    agrees (its lines are harmonics of that period)."""
    m = ev.rec.multiplicity
    lines = ev.lines
    if st is not None and st.size > 2 * m:
        tail = st[-(st.size // 2) :]
        f0 = 1.0 / float(np.mean(tail[m:] - tail[:-m]))  # t_{k+m} - t_k: one period
    elif ev.n_f >= 1:
        f0 = float(ev.base_f[0])
    else:
        f0 = math.nan
    agree = lines is None
    if lines is not None and lines.n and np.isfinite(f0):
        tol_f = np.maximum(ev.bases.tolerance, 1e-3 * lines.resolution)
        h = np.round(lines.frequencies / f0)
        harmonic = np.abs(lines.frequencies - h * f0) <= tol_f * (1.0 + h)
        off = float(lines.power[~harmonic].sum())
        agree = off <= tol.broadband_torus
        ev.notes.append(f"period {1.0 / f0:.8g}: power off its harmonics {off:.1e}")
    return ev.motion("periodic", agree, frequencies=np.array([f0]), n_frequencies=1)


def _section_shape(rec: Recurrence | None, tol: Tolerances) -> tuple[bool, bool]:
    """(the section points lie on an isometric curve, neighbours on it diverge)."""
    on_curve = (
        rec is not None
        and rec.multiplicity == 0
        and rec.prediction_error <= tol.prediction_torus
        and rec.divergence <= max(tol.divergence_torus, 2.0 * rec.divergence_error)
    )
    diverging = (
        rec is not None
        and rec.divergence > tol.divergence_chaos
        and rec.divergence > 3.0 * rec.divergence_error
    )
    return on_curve, diverging


def _chaotic(ev: _Evidence, tol: Tolerances, lyap_pos, diverging) -> Motion | None:
    """Rule 4: broadband power with a positive exponent (or, without one, a diverging
    section), or weak chaos near a torus."""
    bb_known = np.isfinite(ev.broadband)
    if bb_known and ev.broadband > tol.broadband_chaos:
        if lyap_pos or (ev.lyap is None and diverging):
            return ev.motion("chaotic", bool(lyap_pos), frequencies=ev.base_f, n_frequencies=ev.n_f)
    # weak chaos near a torus: little broadband power, but a positive exponent and a section
    # whose neighbours separate are the definition itself
    if bb_known and ev.broadband > tol.broadband_torus and lyap_pos and diverging:
        return ev.motion("chaotic", True, frequencies=ev.base_f, n_frequencies=ev.n_f)
    return None


def _torus_confident(ev: _Evidence, tol: Tolerances) -> bool:
    """Rule 5's confidence: enough section points and periods, and well separated bases."""
    return (
        ev.rec.n_points >= tol.min_points
        and ev.periods >= tol.min_periods
        and bool(np.all(ev.bases.margin >= tol.min_margin))
    )


def _least_contradicted(
    ev: _Evidence, tol: Tolerances, torus_tests, sec_points, lyap_pos, diverging
) -> Motion:
    """Rule 6: no kind passed all of its tests: the one that passes the largest share of
    them, not confident."""
    bb_known = np.isfinite(ev.broadband)
    chaos_tests = [bb_known and ev.broadband > tol.broadband_chaos, bool(lyap_pos) or diverging]
    periodic_tests = [sec_points, ev.n_f == 1]
    score = {
        "quasi_periodic": sum(torus_tests) / len(torus_tests),
        "chaotic": sum(chaos_tests) / len(chaos_tests),
        "periodic": sum(periodic_tests) / len(periodic_tests),
    }
    kind = max(score, key=score.get)
    ev.notes.append("inconclusive: " + ", ".join(f"{k} {v:.2f}" for k, v in score.items()))
    return ev.motion(kind, False, frequencies=ev.base_f, n_frequencies=ev.n_f)


def classify(
    t: np.ndarray | None = None,
    x: np.ndarray | None = None,
    *,
    section_times: np.ndarray | None = None,
    section_values: np.ndarray | None = None,
    section_minima: np.ndarray | None = None,
    lyapunov: Lyapunov | tuple[float, float] | None = None,
    tolerances: Tolerances | None = None,
    lines: Lines | None = None,
) -> Motion:
    """Classify a motion from its series x(t) (uniform samples, for the spectrum), its
    Poincare section (the maxima; found on x if not given) and optionally its largest
    Lyapunov exponent (a `Lyapunov` or (exponent, 95 % half-width)).

    Decision rule (thresholds in `Tolerances`), first match wins:

    1. static: half peak-to-peak amplitude (over the last quarter of x, or of the section
       maxima and minima) <= static_amplitude. Always confident.
    2. transient: the maxima drift (envelope fit) by > transient_significance times their
       scatter and > transient_drift of max |x|. Confident when the rate is known to
       rate_precision. decay_rate is its rate; the envelope's time_to_settle says how much
       longer the settling rule would need. A decay already within periodic_tol of its limit
       by the window's end, with repeating section points, is over: the rules go on.
    3. periodic: the section points repeat with some multiplicity m <= 32 to periodic_tol
       (frequency: 1 / the mean time of m returns). Confident when the spectrum (if given)
       agrees: the lines off the harmonics of that frequency carry <= broadband_torus of the
       power (a cycle locked on a torus at p/q, q > 4, has lines the spectrum alone would
       count as two frequencies; its section repeats after q points).
    4. chaotic: broadband > broadband_chaos and either lyapunov > max(lyapunov_k * error,
       lyapunov_floor * f_dom) or (without a Lyapunov exponent) the section's neighbour
       divergence > divergence_chaos (and > 3 standard errors). Confident only with a
       Lyapunov exponent that passes (the divergence of a few hundred section points is a
       cruder estimate). Weak chaos near a torus, with broadband only above broadband_torus,
       is chaotic and confident when the exponent passes and the section diverges too.
    5. quasi_periodic: >= 2 independent base frequencies, broadband <= broadband_torus, the
       section points on a curve (no repeat, prediction error <= prediction_torus,
       divergence <= max(divergence_torus, 2 standard errors)) and, if given, lyapunov -
       error <= lyapunov_floor * f_dom (consistent with 0). Confident with >= min_points
       section points, >= min_periods periods of the dominant line and every base >=
       min_margin tolerances from a combination of the others. The exponent is not needed:
       the discrete spectrum of incommensurate lines and the isometric section are the torus
       (chaos would show broadband power and divergence); given, it can only veto. (Its
       error bar on a torus shrinks slowly, ~1/T with the slow beats of the torus in the log
       growth: to 1e-2 f_dom took 100-300 periods in the tests.)
    6. otherwise the kind that fails fewest of its tests, not confident.

    Limits: a torus needs the series (its frequencies come from the spectrum; from the
    section alone it is at best an unconfident guess); a modulation slower than the window
    (f_mod T < 1) drifts the maxima like a transient; a cycle locked at p/q with q > 32 looks
    like a torus. Longer windows resolve both. `details` holds f_dom, the window in periods
    of f_dom and the Lyapunov floor.
    """
    tol = tolerances or Tolerances()
    have_series = t is not None and x is not None
    if have_series:
        t = np.asarray(t, float)
        x = np.asarray(x, float)
    if section_values is None and have_series:
        section_times, section_values, section_minima = section_maxima(t, x, primary=True)
    sv = np.zeros(0) if section_values is None else np.asarray(section_values, float)
    st = None if section_times is None else np.asarray(section_times, float)
    lyap, lyap_err = _lyapunov_pair(lyapunov)
    ev = _Evidence(lyap, lyap_err, lines)

    amp = _static_amplitude(have_series, x, sv, section_minima)
    if amp <= tol.static_amplitude:
        ev.notes.append(f"amplitude {amp:.2e} <= {tol.static_amplitude:g}")
        return ev.motion("static", True)
    _spectral_evidence(ev, have_series, t, x, st)
    _section_evidence(ev, sv, st, tol)
    transient = _transient(ev, tol)
    if transient is not None:
        return transient
    lyap_pos, lyap_zero = _lyapunov_tests(ev, tol)
    sec_points = ev.rec is not None and ev.rec.multiplicity > 0
    if sec_points:
        return _periodic(ev, st, tol)
    on_curve, diverging = _section_shape(ev.rec, tol)
    chaotic = _chaotic(ev, tol, lyap_pos, diverging)
    if chaotic is not None:
        return chaotic
    torus_tests = [
        ev.n_f >= 2,
        np.isfinite(ev.broadband) and ev.broadband <= tol.broadband_torus,
        on_curve,
        lyap is None or bool(lyap_zero),
    ]
    if all(torus_tests):
        conf = _torus_confident(ev, tol)
        return ev.motion("quasi_periodic", conf, frequencies=ev.base_f, n_frequencies=ev.n_f)
    return _least_contradicted(ev, tol, torus_tests, sec_points, lyap_pos, diverging)
