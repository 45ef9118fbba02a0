"""The figures of a state of the pipe, from samples of it: one observation for a periodic
cycle, an equilibrium and a motion that does not settle, used by hmspipe.steady and
hmspipe.orbits alike (paper Sec. 5).

The figures are the outputs of hmspipe.schema marked `figure` (their units and names are
there); FIGURES below says, for each but the period, which quantity of the state it is and
which statistic over the samples: the tip rotation theta(1) (in degrees), eta = y(1) and
zeta = x(1) - 1 (Eq. 4), and the stress sigma = J theta_s + alpha theta_st (Eq. 28) over
the pipe. How a statistic is taken depends on what the samples are:

- a cycle (one period at equally spaced phases, the closing sample excluded): max and min
  by Fourier interpolation of the periodic samples, the mean and the root mean square as
  sums over the samples (exact for a band-limited cycle, by Parseval); sigma's extrema
  refined the same way over the phase and by a parabola along s;
- an equilibrium (one state): the value itself;
- a motion (samples over a stretch of time): the plain max, min, mean and root mean square.

To add a figure: its line in schema.OUTPUTS and its line in FIGURES (and, for a new
statistic, its line in each of STATISTICS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .galerkin import PipeModel

CYCLE, EQUILIBRIUM, MOTION = "cycle", "equilibrium", "motion"


@dataclass(frozen=True)
class Figure:
    """A figure: a statistic of a quantity of the state (in degrees where `degrees`)."""

    quantity: str  # theta_tip (rad), eta_tip, zeta_tip, sigma
    statistic: str  # max, min, mean, rms
    degrees: bool = False


FIGURES: dict[str, Figure] = {
    "theta_tip_max_deg": Figure("theta_tip", "max", degrees=True),
    "theta_tip_min_deg": Figure("theta_tip", "min", degrees=True),
    "theta_tip_mean_deg": Figure("theta_tip", "mean", degrees=True),
    "theta_tip_rms_deg": Figure("theta_tip", "rms", degrees=True),
    "eta_tip_max": Figure("eta_tip", "max"),
    "eta_tip_min": Figure("eta_tip", "min"),
    "zeta_tip_max": Figure("zeta_tip", "max"),
    "zeta_tip_min": Figure("zeta_tip", "min"),
    "sigma_max": Figure("sigma", "max"),
    "sigma_min": Figure("sigma", "min"),
}
TIP = ("theta_tip", "eta_tip", "zeta_tip")


class Observer:
    """The quantities of the pipe from sampled states y = [p, p'] (rows).

    Tip values use the Gauss rule of the model's grid; the stress and the shapes are taken
    on `points` equally spaced s in [0, 1] (the stress maximum lies inside the pipe, so the
    quadrature nodes alone would under-resolve it).
    """

    def __init__(self, model: PipeModel, points: int = 201):
        from .params import material

        self.model = model
        self.s = np.linspace(0.0, 1.0, points)
        vals = model.basis(self.s)
        self.J = material(model.pipe, model.pattern, self.s).J
        self.dphi = vals.dphi
        self.phi_tip = model.tip.phi[:, 0]
        self.n = model.modes
        self._cumul = None

    @classmethod
    def of(cls, model: PipeModel) -> Observer:
        """The observer of a model, made once."""
        obs = model.__dict__.get("_observer")
        if obs is None:
            obs = model.__dict__["_observer"] = cls(model)
        return obs

    def tip(self, Y):
        n, m = self.n, self.model
        th = Y[:, :n] @ m.values.phi
        theta_tip = Y[:, :n] @ self.phi_tip
        eta = np.sin(th) @ m.grid.w
        zeta = np.cos(th) @ m.grid.w - 1.0
        return theta_tip, eta, zeta

    def stress(self, Y):
        """sigma(s, phase) = J theta_s + alpha theta_st (Eq. 28) on self.s."""
        n = self.n
        return self.J[None, :] * (Y[:, :n] @ self.dphi) + self.model.pipe.alpha * (
            Y[:, n:] @ self.dphi
        )

    def shapes(self, Y):
        """Centreline X(s) = int_0^s cos theta, Y(s) = int_0^s sin theta on self.s (Eq. 4)."""
        if self._cumul is None:
            self._cumul = self.model.grid.transfer_matrices(self.s)[1]
        th = Y[:, : self.n] @ self.model.values.phi
        return np.cos(th) @ self._cumul.T, np.sin(th) @ self._cumul.T


def periodic_extrema(x: np.ndarray, axis: int = -1, factor: int = 16):
    """max and min of periodic samples along axis, by Fourier interpolation."""
    n = x.shape[axis]
    X = np.fft.rfft(x, axis=axis)
    fine = np.fft.irfft(X, n=n * factor, axis=axis) * factor
    return fine.max(axis=axis), fine.min(axis=axis)


def stress_extrema(sig, full: bool):
    """Max and min over the phase at each s (Fourier-refined), as envelopes along s. Unless
    the full envelope is asked for, only the columns around the discrete extrema are refined
    (the others keep their sampled values, which bound them from below)."""
    if full:
        return periodic_extrema(sig, axis=0)
    smax, smin = sig.max(axis=0), sig.min(axis=0)
    for k, pick in ((int(np.argmax(smax)), 0), (int(np.argmin(smin)), 1)):
        cols = slice(max(k - 1, 0), min(k + 2, sig.shape[1]))
        hi, lo = periodic_extrema(sig[:, cols], axis=0)
        if pick == 0:
            smax[cols] = hi
        else:
            smin[cols] = lo
    return smax, smin


def refined_peak(s, v):
    """Largest value of v(s) on a uniform grid, refined by the parabola through its neighbours."""
    k = int(np.argmax(v))
    if 0 < k < v.size - 1:
        a, b, c = v[k - 1], v[k], v[k + 1]
        den = a - 2 * b + c
        if den < 0:
            return float(b - 0.125 * (a - c) ** 2 / den)
    return float(v[k])


# the statistics of each kind of samples: (tip quantities, sigma, observer, outputs) ->
# {(quantity, statistic): value} and the envelope of sigma along s
def _cycle(tip, sig, obs, outputs):
    out = {}
    for q, v in tip.items():
        out[q, "max"], out[q, "min"] = periodic_extrema(v)
        out[q, "mean"], out[q, "rms"] = v.mean(), np.sqrt(np.mean(v * v))
    smax, smin = stress_extrema(sig, full="envelope" in outputs)
    out["sigma", "max"] = refined_peak(obs.s, smax)
    out["sigma", "min"] = -refined_peak(obs.s, -smin)
    return out, (smax, smin)


def _equilibrium(tip, sig, obs, outputs):
    out = {(q, stat): v[0] for q, v in tip.items() for stat in ("max", "min", "mean")}
    out |= {(q, "rms"): abs(v[0]) for q, v in tip.items()}
    out["sigma", "max"], out["sigma", "min"] = sig[0].max(), sig[0].min()
    return out, (sig[0], sig[0])


def _motion(tip, sig, obs, outputs):
    out = {}
    for q, v in tip.items():
        out[q, "max"], out[q, "min"], out[q, "mean"] = v.max(), v.min(), v.mean()
        out[q, "rms"] = np.sqrt(np.mean(v * v))
    out["sigma", "max"], out["sigma", "min"] = sig.max(), sig.min()
    return out, (sig.max(axis=0), sig.min(axis=0))


STATISTICS = {CYCLE: _cycle, EQUILIBRIUM: _equilibrium, MOTION: _motion}


@dataclass
class Observation:
    """The figures of a state (name -> float; no period) and the series asked for."""

    figures: dict
    series: dict

    @property
    def finite(self) -> bool:
        """The tip figures are finite numbers (a cycle resolved from a bad period is not)."""
        return all(np.isfinite(v) for k, v in self.figures.items()
                   if FIGURES[k].quantity in TIP)  # fmt: skip


def observe(obs: Observer, Y: np.ndarray, kind: str, outputs=(), theta_seen=None) -> Observation:
    """The figures of sampled states Y (rows) of one kind (CYCLE: one period, the closing
    sample excluded; EQUILIBRIUM: one state; MOTION: a stretch of time), and the series of
    the output groups asked for. theta_seen: earlier samples of the tip rotation (rad) that
    a motion's statistics of theta include (the watch's window)."""
    th, eta, zeta = obs.tip(Y)
    sig = obs.stress(Y)
    tip = {"theta_tip": th, "eta_tip": eta, "zeta_tip": zeta}
    if theta_seen is not None:
        tip["theta_tip"] = np.concatenate([theta_seen, th])
    stats, (smax, smin) = STATISTICS[kind](tip, sig, obs, outputs)
    figures = {}
    for name, fig in FIGURES.items():
        v = stats[fig.quantity, fig.statistic]
        figures[name] = float(np.rad2deg(v)) if fig.degrees else float(v)
    series = {}
    if "envelope" in outputs:
        series["sigma_env_max"], series["sigma_env_min"] = smax, smin
    if kind == CYCLE:
        if "traces" in outputs or "trajectory" in outputs:
            series |= {"theta_tip_deg": np.rad2deg(th), "eta_tip": eta, "zeta_tip": zeta}
        if "shapes" in outputs:
            series["shape_x"], series["shape_y"] = obs.shapes(Y)
        if "stress_field" in outputs:
            series["sigma"] = sig
    return Observation(figures, series)
