"""The linear stability of the hanging state on a grid of (q, U), for a figure's shading."""

from __future__ import annotations

import numpy as np

from .base import DIVERGING, FLUTTERING, STABLE
from .pencil import Pencil

REGION_Q, REGION_U = 61, 81  # the grid of stability_regions


def stability_regions(pencil: Pencil, q_range, U_range, nq: int = REGION_Q,
                      nU: int = REGION_U) -> tuple:  # fmt: skip
    """(q, U, code): the linear stability of the hanging state on an nq x nU grid, code
    STABLE, FLUTTERING (the eigenvalue of largest growth, beyond round-off, is complex) or
    DIVERGING (it is real). A picture of the regions between the curves for the figure's
    shading; the curves themselves are continued, not read off this grid."""
    from ..crossings import NOISE
    from ..stability import LinearStability

    q = np.linspace(min(q_range), max(q_range), nq)
    U = np.linspace(min(U_range), max(U_range), nU)
    code = np.zeros((nq, nU), dtype=np.int8)
    for i, qi in enumerate(q):
        ev = LinearStability(*pencil.objects(float(qi)), pencil.numerics).eigenvalues(U)
        g = ev.real - NOISE * (1.0 + np.abs(ev))
        k = np.argmax(g, axis=-1)
        top = np.take_along_axis(ev, k[:, None], axis=-1)[:, 0]
        unstable = np.take_along_axis(g, k[:, None], axis=-1)[:, 0] > 0.0
        code[i] = np.where(~unstable, STABLE, np.where(np.abs(top.imag) > NOISE * (
            1.0 + np.abs(top)), FLUTTERING, DIVERGING))  # fmt: skip
    return q, U, code
