"""The pipe of hmspipe.galerkin as a System, its figures those of hmspipe.observe."""

from __future__ import annotations

import numpy as np

from .. import orbit_kernels
from ..basis import stiff_space
from ..observe import CYCLE, EQUILIBRIUM, Observer, observe
from .base import OrbitError
from .system import System


def pipe_system(pipe=None, field=None, pattern=None, numerics=None, linear: bool = True
                ) -> System:  # fmt: skip
    """The pipe of hmspipe.galerkin as a System: y = [p, p'] (half = N), U the flow velocity,
    the section the tip rotation theta_tip = phi(1) . p (the one hmspipe.steady uses), the
    figures those of hmspipe.steady (computed by its observer), and the arclength weights 1
    for p and 1 / omega for p', omega the flutter frequency of hmspipe.stability (the
    lowest natural frequency at rest where there is none). For a parallel field the linear
    U_cr (stability.py) is the starting guess of hopf(). In a stiff space (stiff_space) the
    flow and the variational equations are integrated by Radau IIA. linear False: no linear
    U_cr search (the caller knows its Hopf point; the weights from the frequency at rest)."""
    from ..galerkin import PipeModel
    from ..params import Field, Numerics, Pattern, Pipe

    pipe, field = pipe or Pipe(), field or Field()
    pattern, numerics = pattern or Pattern(), numerics or Numerics()
    model = PipeModel(pipe, field, pattern, numerics)
    n = model.modes
    c = np.concatenate([model.tip.phi[:, 0], np.zeros(n)])
    sysm = System(
        orbit_kernels.pipe_rhs,
        model.rhs_args,
        2 * n,
        section=c,
        half=n,
        observe=pipe_observe,
        name="pipe",
        kernels=orbit_kernels.PIPE,
    )
    sysm.model = model
    sysm.implicit = stiff_space(numerics)
    omega = None
    if field.angle == 0.0 and linear:
        from ..stability import LinearStability

        linear = LinearStability(pipe, field, pattern, numerics).critical_flow_velocity()
        onset = linear_onset(linear)
        if onset is not None:
            sysm.linear_hopf = lambda: onset
            omega = onset[1]
    if omega is None:  # the lowest natural frequency of the pipe at rest
        lin = model.linear
        K = lin.stiffness(0.0, field.P)
        lam = np.linalg.eigvals(np.linalg.solve(lin.Mbar, K))
        omega = float(np.sqrt(np.min(np.abs(lam))))
    sysm.weights = np.concatenate([np.ones(n), np.full(n, 1.0 / max(omega, 1e-3))])
    return sysm


def linear_onset(linear):
    """(U, frequency) of the hanging state's first flutter (a Hopf point of it) from a
    critical_flow_velocity result: its U_cr where that is flutter, else its first loss by
    flutter after a divergence the flow undoes (P = -10: divergent at U = 0, regained at
    2.075, flutter at 3.304, whose cycles a branch over U 6 to 12 must start from); None
    where the hanging state never flutters up to U_max."""
    from ..stability import FLUTTER

    if linear.kind == FLUTTER:
        return linear.U_cr, linear.frequency
    first = next((c for c in linear.crossings if c.kind == FLUTTER and c.direction == "loss"),
                 None)  # fmt: skip
    return None if first is None else (first.U, first.frequency)


def pipe_observe(system, Y, T, U) -> dict:
    """The figures of hmspipe.steady (hmspipe.observe) from samples of one period, or of an
    equilibrium (T None: its state, repeated)."""
    obs = Observer.of(system.model)
    if T is None:
        return observe(obs, Y[:1], EQUILIBRIUM).figures | {"period": None}
    seen = observe(obs, Y, CYCLE)
    if not seen.finite:
        raise OrbitError("non-finite figures")
    return seen.figures | {"period": T}
