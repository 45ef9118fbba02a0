"""How the time tolerance of the orbit computations shows in the cycles next to a Hopf point:
each of the first cycles of a branch shot again at its own U at rtol = atol 1e-6 to 1e-11
(Newton's tol = min(1e-10, rtol / 100), stall_tol = 10 rtol), against the shot at 1e-11.

    .venv/bin/python scripts/orbit_tolerances.py [--modes 12] [--P 40]

Near a Hopf point the amplitude of a cycle at fixed U goes as sqrt(U - U_H), so an error
of the integration that acts like a shift dU of U (a few to ten rtol at the first cycle, as
measured here) makes a relative error of about dU / (2 (U - U_H)): small far from the onset,
not at the first cycle off it. This is why the orbit tolerances of a stiff space stay at
IMPLICIT_TOL (orbits.base.default_options) whatever target a ladder has: at the target's
1e-6 (simulate's for 1e-3) the whole run at N = 20 (P = 40, U 10 to 16) took 2.4 times less
time in one run, but at N = 12 its first cycles are 7 % (U - U_H = 3.5e-5) and 7e-4 (the
first checked one, 7e-4) off. The table prints the relative error of theta_tip_max against
the shot at 1e-11, the dU it implies, and the time of each shot relative to the one at
1e-8 (the default), in this run.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import cpu_model  # noqa: E402

from hmspipe import Field, Numerics, Pattern, Pipe, orbits  # noqa: E402
from hmspipe.orbits.base import OrbitError, OrbitOptions  # noqa: E402
from hmspipe.orbits.pipe import pipe_system  # noqa: E402
from hmspipe.orbits.shooting import shoot  # noqa: E402

RTOLS = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)


def options(rtol: float) -> OrbitOptions:
    return OrbitOptions(rtol=rtol, atol=rtol, tol=min(1e-10, rtol * 1e-2), stall_tol=10 * rtol)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modes", type=int, default=12)
    ap.add_argument("--P", type=float, default=40.0)
    ap.add_argument("--cycles", type=int, default=5, help="first cycles of the branch")
    opts = ap.parse_args()
    print(f"CPU: {cpu_model()}")
    field, num = Field(P=opts.P), Numerics(modes=opts.modes, basis="legendre")
    system = pipe_system(Pipe(), field, Pattern(), num)
    br = orbits.continue_branch(Pipe(), field, Pattern(), num, (0.0, 40.0),
                                continuation_options=orbits.ContinuationOptions(
                                    max_points=opts.cycles + 1, detect=False))  # fmt: skip
    U_H = br.hopf["U"]
    cycles = [p for p in br.points if p["kind"] == "cycle"][: opts.cycles]
    print(f"uniform pipe, P = {opts.P:g}, Legendre N = {opts.modes}: Hopf point U_H = {U_H:.10f}")
    print(f"{'U - U_H':>10} {'rtol':>7} {'theta max deg':>16} {'rel. error':>11} {'dU':>9} "
          f"{'time / 1e-8':>11}")  # fmt: skip
    for p in cycles:
        rows = {}
        for rtol in RTOLS:
            t = time.perf_counter()
            try:
                orbit = shoot(system, p["y0"], p["period"], p["U"], options=options(rtol))
                rows[rtol] = (orbit.figures["theta_tip_max_deg"], time.perf_counter() - t)
            except OrbitError:
                rows[rtol] = (float("nan"), time.perf_counter() - t)
        ref = rows[RTOLS[-1]][0]
        base = rows[1e-8][1]
        for rtol in RTOLS:
            th, dt = rows[rtol]
            err = abs(th - ref) / abs(ref)
            dU = 2.0 * (p["U"] - U_H) * err
            print(f"{p['U'] - U_H:10.3e} {rtol:7.0e} {th:16.10f} {err:11.2e} {dU:9.1e} "
                  f"{dt / base:11.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
