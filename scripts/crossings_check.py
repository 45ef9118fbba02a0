"""Every crossing (hmspipe.crossings) against a scan ten times finer of the largest growth
rate, over 600 parameter sets: beta 0.05 to 0.8, P from -20 to 100, uniform, 1 - s^2 and
1 - s^5, N = 4 and 8, with and without gravity and damping.

    .venv/bin/python scripts/crossings_check.py

A set agrees when both find the same losses and regains, in the same order, each within one
step (0.005) of the fine scan; prints the sets that do not and their count.
"""

from __future__ import annotations

import itertools

import numpy as np

from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability, _growth


def main() -> int:
    bad = total = 0
    grid = itertools.product((0.05, 0.142, 0.3, 0.5, 0.8), (-20.0, -8.0, 0.0, 40.0, 100.0),
                             (None, 2.0, 5.0), (4, 8), (18.9, 0.0), (0.0018, 0.0))  # fmt: skip
    for beta, P, n, N, gamma, alpha in grid:
        ls = LinearStability(Pipe(beta=beta, gamma=gamma, alpha=alpha), Field(P=P), Pattern(n),
                             Numerics(modes=N))  # fmt: skip
        got = [(c.direction, c.U) for c in ls.critical_flow_velocity().crossings]
        U = np.linspace(0.0, 30.0, 6001)
        unstable = _growth(ls.eigenvalues(U)) > 0.0
        ref = [("loss", 0.0)] if unstable[0] else []
        ref += [("loss" if unstable[k + 1] else "regain", U[k])
                for k in np.nonzero(unstable[1:] != unstable[:-1])[0]]  # fmt: skip
        total += 1
        if len(ref) != len(got) or any(a[0] != b[0] or abs(a[1] - b[1]) > 0.006
                                       for a, b in zip(ref, got, strict=False)):  # fmt: skip
            bad += 1
            print(f"beta {beta} P {P} n {n} N {N} gamma {gamma} alpha {alpha}: fine scan "
                  f"{ref}, crossings {got}")  # fmt: skip
    print(f"{bad} of {total} parameter sets disagree")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
