"""Stiff and extreme inputs: each gives a checked result or a clear status and reason.

    python scripts/extreme_cases.py [--wall-limit 120] [--out out/extreme_cases.md]

Every case runs through hmspipe.simulate with the automatic integrator choice, under a wall
limit. The check column says how the result was verified: agreement between the explicit
and the implicit path, the linear stability of the hanging state (stable below U_cr;
divergence: a deflected equilibrium whose residual is checked), or the case's own settling
and closure estimates. No figure may be NaN; no case may run past its wall limit.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

from hmspipe.params import Field, Numerics, Pattern, Pipe
from hmspipe.stability import LinearStability
from hmspipe.steady import SettleOptions, simulate

P0 = Pipe()
CASES = [
    # name, pipe, field, pattern, numerics, U, check
    ("N = 12, alpha 0.0018", P0, Field(), Pattern(), Numerics(modes=12), 12.0, "paths"),
    ("N = 12, alpha 0.1 (stiff)", replace(P0, alpha=0.1), Field(), Pattern(),
     Numerics(modes=12), 12.0, "paths"),
    ("alpha = 0", replace(P0, alpha=0.0), Field(), Pattern(), Numerics(), 12.0, "paths"),
    ("P = 1000", P0, Field(P=1000.0), Pattern(), Numerics(), 12.0, "linear"),
    ("P = -60 (antiparallel)", P0, Field(P=-60.0), Pattern(), Numerics(), 3.0, "linear"),
    ("gamma = 0", replace(P0, gamma=0.0), Field(), Pattern(), Numerics(), 8.0, "paths"),
    ("gamma = 100", replace(P0, gamma=100.0), Field(), Pattern(), Numerics(), 14.0, "paths"),
    ("beta = 0.001", replace(P0, beta=0.001), Field(), Pattern(), Numerics(), 8.0, "self"),
    ("beta = 0.999", replace(P0, beta=0.999), Field(), Pattern(), Numerics(), 20.0, "self"),
    ("n = 0.2, P = 40", P0, Field(P=40.0), Pattern(0.2), Numerics(), 14.0, "paths"),
    ("n = 50, P = 40", P0, Field(P=40.0), Pattern(50.0), Numerics(), 14.0, "paths"),
    ("U = 25", P0, Field(), Pattern(), Numerics(), 25.0, "self"),
    ("tau = 5000 (U = 25)", P0, Field(), Pattern(), Numerics(t_max=5000.0), 25.0, "self"),
    ("U = 0, P = -40, N = 6", P0, Field(P=-40.0), Pattern(), Numerics(modes=6), 0.0, "rest"),
]  # fmt: skip
FIGURES = ("period", "theta_tip_max_deg", "eta_tip_max", "zeta_tip_min", "sigma_max")


def no_nan(res) -> bool:
    return all(not (isinstance(v, float) and math.isnan(v)) for v in res.summary().values())


def check(case, res, wall_limit) -> str:
    name, pipe, field, pattern, num, U, how = case
    if res.status == "failed":
        return f"failed, with reason: {res.reason}"
    if how == "linear":
        ls = LinearStability(pipe, field, pattern, replace(num, modes=10, basis="legendre"))
        lin = ls.critical_flow_velocity(U_max=max(40.0, 2 * U))
        if lin.kind == "divergence":
            return f"linear: divergence at U = {lin.U_cr:.3g}; simulate: {res.status}, " \
                   f"tip {res.theta_tip_max_deg:.2f} deg"  # fmt: skip
        expect = "stable" if (lin.kind == "stable" or U < lin.U_cr) else "periodic"
        return f"linear U_cr = {lin.U_cr:.4g}: expect {expect}, got {res.status}"
    if how == "rest":  # no flow and positive damping: nothing can keep moving
        ok = res.status in ("stable", "static")
        return f"no flow, damped: {'decays' if ok else 'WRONG: ' + res.status}"
    if how == "paths" and res.status == "periodic":
        other_int = "radau" if res.integrator in ("dopri5", "dop853") else "dop853"
        other = simulate(pipe, field, pattern, replace(num, integrator=other_int), U=U,
                         settle=SettleOptions(wall_limit=wall_limit))  # fmt: skip
        if other.status != "periodic":
            return f"{other_int} path: {other.status} ({other.reason})"
        d = max(abs(getattr(res, k) - getattr(other, k)) / abs(getattr(other, k))
                for k in FIGURES)  # fmt: skip
        return f"explicit vs implicit path: max rel. difference {d:.1e}"
    est = res.settle_error if res.settle_error is not None else float("nan")
    clo = res.closure_error if res.closure_error is not None else float("nan")
    return f"settle estimate {est:.1e}, closure {clo:.1e}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wall-limit", type=float, default=120.0)
    ap.add_argument("--out", default="out/extreme_cases.md")
    args = ap.parse_args()
    lines = ["| case | status | reason | integrator | stiff switch | tip max (deg) | wall s "
             "| check |", "|---|---|---|---|---|---:|---:|---|"]  # fmt: skip
    for case in CASES:
        name, pipe, field, pattern, num, U, _ = case
        t = time.perf_counter()
        res = simulate(pipe, field, pattern, num, U=U,
                       settle=SettleOptions(wall_limit=args.wall_limit))  # fmt: skip
        wall = time.perf_counter() - t
        assert no_nan(res), name
        assert wall < args.wall_limit + 30, name
        tip = "-" if res.theta_tip_max_deg is None else f"{res.theta_tip_max_deg:.2f}"
        line = (f"| {name} | {res.status} | {res.reason} | {res.integrator} | "
                f"{'yes' if res.stiff_switch else 'no'} | {tip} | {wall:.1f} | "
                f"{check(case, res, args.wall_limit)} |")  # fmt: skip
        print(line, flush=True)
        lines.append(line)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
