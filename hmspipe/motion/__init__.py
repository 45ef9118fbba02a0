"""What a motion that never settles is: periodic, static, quasi-periodic, chaotic or transient.

The settling rule of `integrate.sections` only recognises a limit cycle (max, min and period
repeating to a tolerance); a run that never meets it used to end `not_settled` at t_max, which
costs the whole budget and says nothing. This module tells the alternatives apart from what a
run produces anyway, cheaply enough to be called every few dozen cycles so that the caller
can stop as soon as the evidence is conclusive. It is pure numerics and knows nothing of
pipes; the tests exercise it on systems with known answers.

The evidence, each part a function returning numbers:

- `frequencies`: the spectral lines of a uniformly sampled scalar series to a small fraction
  of the Fourier resolution 1/T, by Laskar's numerical analysis of fundamental frequencies
  (NAFF; J. Laskar, Icarus 88 (1990) 266, and Physica D 67 (1993) 257): the series is
  weighted by the cosine window chi_p(tau) ~ (1 + cos(pi tau))^p, the frequency of the
  largest line is the maximum of |<x chi_p, exp(i w t)>| (located on the FFT and refined by
  safeguarded Newton iterations on the analytic derivatives), the line is fitted and
  subtracted, and so on; one Gauss-Seidel pass then re-refines every line with all the others
  removed. With p = 2 an isolated line is found to ~1/T^6 (Laskar 1993) and a neighbour at
  Delta bins biases it only as Delta^-5. Power left over after the lines is `broadband`.
- `independent_frequencies`: the rank of the lines over the integers: greedy, strongest first,
  a line is new unless m f = k . (bases) for small integers (m <= 4 allows subharmonics)
  within a tolerance propagated from the lines' precision. One base is periodic motion, two
  or more a torus; lines that are not combinations of at most `max_bases` bases are more
  broadband power.
- `largest_lyapunov` / `largest_lyapunov_tangent`: the largest Lyapunov exponent by the
  method of G. Benettin, L. Galgani, A. Giorgilli and J.-M. Strelcyn, Meccanica 15 (1980) 9
  (two nearby trajectories, or the tangent-linear flow, renormalised every dt; the exponent is
  the time average of the log growth), for any flow map the caller supplies. The error bar is
  a 95 % half-width from the variogram of the log growth (diffusive part plus the bounded
  coboundary part, which naive block means overcount; see `block_statistics`).
- `poincare_recurrence`: the geometry of the section points (the maxima). Points that repeat
  with period m are a cycle; points on a closed curve with ordered, isometric rotation are a
  torus (nearest neighbours in a delay embedding stay neighbours: their separation does not
  grow over the iterates); chaos separates neighbours exponentially. The growth rate per
  iterate is M. T. Rosenstein, J. J. Collins and C. J. De Luca, Physica D 65 (1993) 117,
  applied to the section map (for a smooth low-dimensional chaotic map such as Lorenz's
  z-maxima map the one-step prediction is good, so the divergence, not the one-step error,
  is what separates chaos from a torus).
- `envelope_trend`: a fit of the maxima to a + b exp(-r t) (or with an alternating sign, an
  approach through a flip multiplier): a drift that is large compared to the scatter around
  the fit is a transient, with its rate r.
- `classify`: the decision rule combining them into a `Motion` (see its docstring).

All frequencies are in cycles per unit time (the series' time unit), rates in 1 / time.
"""

from __future__ import annotations

from .bases import Bases, independent_frequencies
from .classify import KINDS, Motion, Tolerances, classify
from .lines import Lines, cosine_window, frequencies
from .lyapunov import Lyapunov, block_statistics, largest_lyapunov, largest_lyapunov_tangent
from .section import Envelope, Recurrence, envelope_trend, poincare_recurrence, section_maxima

__all__ = [
    "Bases",
    "Envelope",
    "KINDS",
    "Lines",
    "Lyapunov",
    "Motion",
    "Recurrence",
    "Tolerances",
    "block_statistics",
    "classify",
    "cosine_window",
    "envelope_trend",
    "frequencies",
    "independent_frequencies",
    "largest_lyapunov",
    "largest_lyapunov_tangent",
    "poincare_recurrence",
    "section_maxima",
]
