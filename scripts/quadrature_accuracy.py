"""Accuracy of M(p) and f(p) on the default grid, against a grid 8 times finer.

    python scripts/quadrature_accuracy.py

For both bases, N = 2..16 and post-flutter-like shapes with 30 to 120 deg of tip rotation
(uniform and graded n = 5 magnetization, P = 40, U = 12), prints the worst relative error of
the mass matrix and the force vector for single-panel grids of Q points and for the default
rule of each basis (galerkin.default_quadrature: about 3N + 12 points for the cantilever
functions, 3N / 2 + 16 for Legendre's). The table is what the default rules were chosen from.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from hmspipe.galerkin import PipeModel, default_quadrature
from hmspipe.params import Field, Numerics, Pattern, Pipe

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from test_dynamics import shape_with_tip_rotation  # noqa: E402

POINTS = (16, 20, 24, 28, 32, 40, 48, 56, 64)


def worst_error(basis: str, modes: int, points: int | None) -> float:
    worst = 0.0
    for pattern in (Pattern(None), Pattern(5.0)):
        num = Numerics(modes=modes, basis=basis, quadrature=points)
        m = PipeModel(Pipe(), Field(P=40.0), pattern, num)
        fine = PipeModel(Pipe(), Field(P=40.0), pattern, Numerics(
            modes=modes, basis=basis, quadrature=8 * m.grid.size))  # fmt: skip
        for deg in (30.0, 60.0, 90.0, 120.0):
            p = shape_with_tip_rotation(m, deg)
            M, Mf = m.mass_matrix(p), fine.mass_matrix(p)
            f, ff = m.force(p, 12.0), fine.force(p, 12.0)
            worst = max(worst, np.abs(M - Mf).max() / np.abs(Mf).max(),
                        np.abs(f - ff).max() / np.abs(ff).max())  # fmt: skip
    return worst


def main() -> None:
    print("| basis | N | " + " | ".join(f"Q = {q}" for q in POINTS) + " | default Q | error |")
    print("|---|---:|" + "---:|" * (len(POINTS) + 2))
    for basis in ("cantilever", "legendre"):
        for modes in (2, 4, 6, 8, 10, 12, 16):
            cells = [f"{worst_error(basis, modes, q):.0e}" for q in POINTS]
            q0 = default_quadrature(modes, basis)
            print(f"| {basis} | {modes} | " + " | ".join(cells)
                  + f" | {q0} | {worst_error(basis, modes, None):.0e} |")  # fmt: skip


if __name__ == "__main__":
    main()
