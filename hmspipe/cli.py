"""The `hmspipe` command: a thin click layer over the library (no physics here).

Errors the library raises on purpose (HmspipeError) become one-line messages and exit codes
in one place, `main()`; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import json
import math
import os
import sys

import click
import numpy as np

from .errors import HmspipeError, ParameterError

PIPE_FLAGS = ("beta", "gamma", "alpha", "phi0", "P", "n", "modes")


def parse_axis(text: str, name: str, integer: bool = False) -> list[float]:
    """'0.142' -> [0.142]; 'a:b:count' -> count values from a to b inclusive; 'a,b,c' -> list.

    For n, 'uniform' (or 'inf') stands for uniform magnetization (n = inf).
    """
    text = str(text).strip()

    def number(tok: str) -> float:
        tok = tok.strip()
        if name == "n" and tok.lower() in ("uniform", "inf"):
            return math.inf
        try:
            v = float(tok)
        except ValueError:
            raise click.BadParameter(f"{tok!r} is not a number", param_hint=f"--{name}") from None
        if math.isnan(v):
            raise click.BadParameter("NaN is not allowed", param_hint=f"--{name}")
        if integer and not v.is_integer():
            raise click.BadParameter(f"{tok!r} is not an integer", param_hint=f"--{name}")
        return v

    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise click.BadParameter(
                f"{text!r}: a range is start:stop:count", param_hint=f"--{name}"
            )
        a, b = number(parts[0]), number(parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            count = 0
        if count < 1 or str(count) != parts[2].strip():
            raise click.BadParameter(
                f"{text!r}: count must be a whole number >= 1", param_hint=f"--{name}"
            )
        if not (math.isfinite(a) and math.isfinite(b)):
            raise click.BadParameter(f"{text!r}: range ends must be finite", param_hint=f"--{name}")
        values = list(np.linspace(a, b, count))
    else:
        values = [number(t) for t in text.split(",") if t.strip()]
    if not values:
        raise click.BadParameter("no value given", param_hint=f"--{name}")
    if integer:
        values = [int(v) for v in values]
    return values


def _pipe_options(f):
    opts = [
        click.option("--beta", default="0.142", show_default=True, help="fluid mass ratio (0, 1)"),
        click.option("--gamma", default="18.9", show_default=True, help="gravity parameter >= 0"),
        click.option(
            "--alpha", default="0.0018", show_default=True, help="Kelvin-Voigt damping >= 0"
        ),
        click.option(
            "--phi0", default="0.2", show_default=True, help="volume fraction at the clamp"
        ),
        click.option("--P", "P", default="0", show_default=True, help="magnetic parameter"),
        click.option(
            "--n", default="uniform", show_default=True, help="pattern 1 - s^n, or 'uniform'"
        ),
        click.option("--modes", default="4", show_default=True, help="Galerkin modes N"),
        click.option(
            "--roots",
            type=click.Choice(["exact", "paper"]),
            default="exact",
            show_default=True,
            help="cantilever roots: exact, or rounded as in Eq. (20)",
        ),
        click.option(
            "--basis",
            type=click.Choice(["cantilever", "legendre"]),
            default="cantilever",
            show_default=True,
            help="trial functions: the paper's Eq. (19), or Legendre (converges for every case)",
        ),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def _build(values: dict, roots: str):
    """Parameter objects for one case; a ParameterError names the flag."""
    from .params import Field, Numerics, Pattern, Pipe

    try:
        pipe = Pipe(
            beta=values["beta"], gamma=values["gamma"], alpha=values["alpha"], phi0=values["phi0"]
        )
        field = Field(P=values["P"])
        pattern = Pattern(values["n"])
        numerics = Numerics(
            modes=int(values["modes"]), roots=roots, basis=values.get("basis", "cantilever")
        )
        pattern.check_against(pipe)
    except ParameterError as exc:
        raise click.BadParameter(
            f"{exc.value!r}: allowed {exc.allowed}", param_hint=f"--{exc.name}"
        ) from None
    return pipe, field, pattern, numerics


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="hmspipe")
def cli():
    """Flow-induced instability of hanging hard-magnetic soft pipes conveying fluid."""


@cli.command()
@_pipe_options
@click.option("--U-max", "U_max", type=float, default=30.0, show_default=True, help="scan limit")
@click.option("--dU", "dU", type=float, default=0.05, show_default=True, help="scan step in U")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
@click.option("--argand", is_flag=True, help="eigenvalue loci against U instead of U_cr")
@click.option("--U-range", "U_range", default=None, help="U values for --argand, start:stop:count")
@click.option(
    "--truncation/--no-truncation",
    default=None,
    help="modal-truncation estimate |U_cr(2N) - U_cr(N)| (default: on for one case)",
)
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="write an HDF5 store")
def stability(
    beta, gamma, alpha, phi0, P, n, modes, roots, basis, U_max, dU, as_json, argand, U_range,
    truncation, output,
):  # fmt: skip
    """Linear stability about the hanging state: U_cr, flutter frequency, branch (Eqs. 23-27).

    Any of --beta --gamma --alpha --phi0 --P --n --modes may be a range start:stop:count or a
    list a,b,c; then a map over all such axes is computed (-o writes it).
    """
    from . import stability as st
    from .store import write_dataset

    if not (math.isfinite(U_max) and U_max > 0):
        raise click.BadParameter(f"{U_max}: must be > 0", param_hint="--U-max")
    if not (math.isfinite(dU) and 0 < dU <= U_max):
        raise click.BadParameter(f"{dU}: must be in (0, U-max]", param_hint="--dU")
    raw = {"beta": beta, "gamma": gamma, "alpha": alpha, "phi0": phi0, "P": P, "n": n}
    raw["modes"] = modes
    axes = {k: parse_axis(v, k, integer=(k == "modes")) for k, v in raw.items()}
    for k, vals in axes.items():  # validate every value before any work
        for v in vals:
            _build({kk: (v if kk == k else axes[kk][0]) for kk in axes} | {"basis": basis}, roots)
    ranged = {k: v for k, v in axes.items() if len(v) > 1}
    first = {k: v[0] for k, v in axes.items()} | {"basis": basis}
    pipe, field, pattern, numerics = _build(first, roots)

    if argand:
        if ranged:
            raise click.UsageError("--argand takes a single case (no ranges)")
        Us = parse_axis(U_range or f"0:{U_max}:301", "U-range")
        ds = st.eigenvalue_loci(Us, pipe, field, pattern, numerics)
        if output:
            write_dataset(ds, output)
        if as_json:
            click.echo(_strict_json(ds.to_dict(data="list")))
        elif not output or sys.stdout.isatty():
            _print_loci(ds)
        if output:
            click.echo(f"wrote {output}", err=as_json)
        return

    if not ranged:
        result = st.LinearStability(pipe, field, pattern, numerics).critical_flow_velocity(
            U_max=U_max, dU=dU, truncation=truncation is not False
        )
        if as_json:
            click.echo(json.dumps(result.to_dict()))
        else:
            click.echo(_describe(pipe, field, pattern, numerics))
            click.echo(result.summary())
        if output:
            ds = st.stability_map({}, pipe, field, pattern, numerics, U_max=U_max, dU=dU,
                                  truncation=truncation is not False)  # fmt: skip
            write_dataset(ds, output)
            click.echo(f"wrote {output}", err=as_json)
        return

    ds = st.stability_map(ranged, pipe, field, pattern, numerics, U_max=U_max, dU=dU,
                          truncation=bool(truncation))  # fmt: skip
    if output:
        write_dataset(ds, output)
    if as_json:
        click.echo(_strict_json(ds.to_dict(data="list")))
    else:
        _print_map(ds)
    if output:
        click.echo(f"wrote {output}", err=as_json)


@cli.command()
@_pipe_options
@click.option("--U", "U", required=True, help="flow velocity U >= 0")
@click.option(
    "--angle-deg",
    type=float,
    default=0.0,
    show_default=True,
    help="field inclination from the X-axis, degrees (Sec. 4)",
)
@click.option("--rtol", type=float, default=1e-8, show_default=True, help="relative tolerance")
@click.option("--atol", type=float, default=1e-10, show_default=True, help="absolute tolerance")
@click.option(
    "--t-max",
    "t_max",
    type=float,
    default=2000.0,
    show_default=True,
    help="longest dimensionless time to wait for settling",
)
@click.option("--quadrature", type=int, default=None, help="grid points along s (default from N)")
@click.option(
    "--integrator",
    type=click.Choice(["auto", "dopri5", "dop853", "radau"]),
    default="auto",
    show_default=True,
    help="auto: DOP853 (DOPRI5 above rtol 1e-7), Radau once stiffness is detected",
)
@click.option(
    "--wall-limit",
    type=float,
    default=300.0,
    show_default=True,
    help="seconds before the case is recorded as failed",
)
@click.option(
    "--truncation/--no-truncation",
    default=True,
    show_default=True,
    help="also run N + 2 modes: the modal truncation estimate of the figures",
)
@click.option(
    "--target",
    type=float,
    default=None,
    help="raise N by 2 until the truncation estimate is below this (relative)",
)
@click.option("--json", "as_json", is_flag=True, help="print the figures as one JSON object")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="write traces, shapes, stress field and envelope to an HDF5 store",
)
def simulate(beta, gamma, alpha, phi0, P, n, modes, roots, basis, U, angle_deg, rtol, atol, t_max,
             quadrature, integrator, wall_limit, truncation, target, as_json,
             output):  # fmt: skip
    """One case: integrate to the steady state and print its figures (Sec. 5)."""
    from dataclasses import replace

    from .errors import ParameterError
    from .params import Field, Numerics, as_dict
    from .steady import OUTPUTS, SettleOptions
    from .steady import simulate as run
    from .store import case_dataset, write_dataset

    raw = {"beta": beta, "gamma": gamma, "alpha": alpha, "phi0": phi0, "P": P, "n": n}
    raw["modes"] = modes
    values = {}
    for k, v in raw.items():
        vals = parse_axis(v, k, integer=(k == "modes"))
        if len(vals) != 1:
            raise click.BadParameter("one value only (use 'hmspipe sweep' for ranges)",
                                     param_hint=f"--{k}")  # fmt: skip
        values[k] = vals[0]
    (U_value,) = parse_axis(U, "U")
    if U_value < 0 or not math.isfinite(U_value):
        raise click.BadParameter(f"{U_value}: allowed U >= 0", param_hint="--U")
    pipe, field, pattern, numerics = _build(values | {"basis": basis}, roots)
    try:
        field = Field(P=field.P, angle=math.radians(angle_deg))
        numerics = Numerics(modes=numerics.modes, roots=roots, quadrature=quadrature, rtol=rtol,
                            atol=atol, t_max=t_max, integrator=integrator,
                            basis=basis)  # fmt: skip
        settle = replace(SettleOptions(), wall_limit=wall_limit)
        if not (math.isfinite(wall_limit) and wall_limit > 0):
            raise ParameterError("wall_limit", wall_limit, "wall_limit > 0 seconds")
    except ParameterError as exc:
        flag = {"angle": "angle-deg", "t_max": "t-max", "wall_limit": "wall-limit"}
        if exc.name == "angle":
            exc.value, exc.allowed = angle_deg, "-180 <= angle-deg <= 180 (degrees)"
        raise click.BadParameter(
            f"{exc.value!r}: allowed {exc.allowed}", param_hint=f"--{flag.get(exc.name, exc.name)}"
        ) from None
    if target is not None and not (math.isfinite(target) and 0 < target < 1):
        raise click.BadParameter(f"{target}: allowed 0 < target < 1", param_hint="--target")
    outputs = OUTPUTS if output else ()
    res = run(pipe, field, pattern, numerics, U=U_value, outputs=outputs, settle=settle,
              truncation=truncation, target=target)  # fmt: skip
    inputs = as_dict(pipe, field, pattern, numerics) | {"U": U_value}
    if output:
        write_dataset(case_dataset(res, inputs), output)
    if as_json:
        click.echo(json.dumps(res.summary()))
    else:
        click.echo(_describe(pipe, field, pattern, numerics) + f", U {U_value:g}")
        click.echo(_describe_steady(res))
    if output:
        click.echo(f"wrote {output}", err=as_json)
    if res.status == "failed":
        raise SystemExit(3)


@cli.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="the HDF5 store (default: the scene's name with .h5, here)",
)
@click.option(
    "--workers",
    type=int,
    default=None,
    help="processes of the local pool (default: the core count)",
)
@click.option("--scheduler", default=None, help="address of a Dask scheduler (extra [dask])")
@click.option("--resume", is_flag=True, help="compute only the cases the store lacks")
@click.option("--force", is_flag=True, help="overwrite a store of another scene")
@click.option(
    "--set",
    "overrides",
    multiple=True,
    metavar="SECTION.KEY=VALUE",
    help="override a scene value, e.g. --set numerics.rtol=1e-9",
)
@click.option("--quiet", is_flag=True, help="no progress output")
def sweep(scene, output, workers, scheduler, resume, force, overrides, quiet):  # fmt: skip
    """Run a YAML scene's cases over a process pool into one HDF5 store."""
    from pathlib import Path

    from .config import load_scene
    from .sweep import run_sweep

    sc = load_scene(scene, list(overrides))
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    if workers < 1:
        raise click.BadParameter(f"{workers}: allowed workers >= 1", param_hint="--workers")
    store = Path(output) if output else Path(Path(scene).stem + ".h5")
    try:
        summary = run_sweep(sc, store, workers=workers, scheduler=scheduler, resume=resume,
                            force=force, quiet=quiet)  # fmt: skip
    except KeyboardInterrupt as exc:
        summary = exc.args[0] if exc.args and isinstance(exc.args[0], dict) else None
        if summary:
            click.echo(_sweep_summary(summary), err=True)
        raise
    click.echo(_sweep_summary(summary))
    if summary["counts"].get("failed"):
        raise SystemExit(3)


def _sweep_summary(summary: dict) -> str:
    counts = ", ".join(f"{v} {k}" for k, v in sorted(summary["counts"].items())) or "none"
    state = "complete" if summary["complete"] else "incomplete (--resume to finish)"
    text = (
        f"{summary['cases']} cases ({summary['computed']} computed now): {counts}; "
        f"{summary['wall_s']:.1f} s; store {summary['store']} {state}"
    )
    if summary.get("truncation_max") is not None:
        text += "\nlargest modal truncation estimate of the figures (N vs N + 2): "
        text += f"{summary['truncation_max']:.2e}"
    if summary.get("ucr_truncation_max") is not None:
        text += (
            f"\nlargest truncation estimate of U_cr (N vs 2N): {summary['ucr_truncation_max']:.2e}"
        )
    return text


def _describe_steady(res) -> str:
    head = f"{res.status}" + (f" ({res.reason})" if res.reason else "")
    lines = [head]
    if res.status in ("periodic", "not_settled") and res.period is not None:
        lines.append(f"  period                 {res.period:.6f}")
    if res.theta_tip_max_deg is not None:
        lines += [
            f"  tip rotation (deg)     max {res.theta_tip_max_deg:+.5f}   "
            f"min {res.theta_tip_min_deg:+.5f}",
            f"  eta = y(1)             max {res.eta_tip_max:+.6f}   min {res.eta_tip_min:+.6f}",
            f"  zeta = x(1) - 1        max {res.zeta_tip_max:+.6f}   min {res.zeta_tip_min:+.6f}",
            f"  stress sigma           max {res.sigma_max:+.5f}   min {res.sigma_min:+.5f}",
        ]  # fmt: skip
    if res.truncation_error is not None:
        lines.append(
            f"  modal truncation       {res.truncation_error:.2e} (figures, N = {res.modes} "
            f"vs {res.modes + 2})"
        )
    err = res.settle_error if res.settle_error is not None else float("nan")
    lines.append(
        f"  {res.integrator}: {res.steps} steps ({res.rejected} rejected), tau = {res.t_end:.4g}, "
        f"settle error {err:.1e}, {res.wall_s:.3f} s"
    )
    return "\n".join(lines)


def _strict_json(obj) -> str:
    """JSON (RFC 8259) of nested data: NaN and +-inf become null (n = inf is 'uniform')."""

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    return json.dumps(clean(obj), default=str, allow_nan=False)


def _describe(pipe, field, pattern, numerics) -> str:
    return (
        f"beta {pipe.beta:g}, gamma {pipe.gamma:g}, alpha {pipe.alpha:g}, phi0 {pipe.phi0:g}, "
        f"P {field.P:g}, lam = {pattern.label}, N = {numerics.modes} "
        f"({numerics.basis}, {numerics.roots} roots)"
    )


def _print_map(ds) -> None:
    names = list(ds.U_cr.dims)
    click.echo("  ".join(f"{k:>10}" for k in names) + f"  {'U_cr':>11}  {'frequency':>10}  kind")
    flat = ds.to_dataframe().reset_index() if names else None
    for row in flat.itertuples(index=False):
        vals = "  ".join(f"{getattr(row, k):>10.5g}" for k in names)
        click.echo(f"{vals}  {row.U_cr:>11.6f}  {row.frequency:>10.4f}  {row.kind}")


def _print_loci(ds) -> None:
    U = ds.U.values
    pick = np.unique(np.linspace(0, U.size - 1, min(U.size, 11)).astype(int))
    modes = ds.mode.values[: min(4, ds.mode.size)]
    click.echo(f"{'U':>8}  " + "  ".join(f"{'Omega_' + str(m):>22}" for m in modes))
    for i in pick:
        cells = [
            f"{ds.Omega_real.values[i, m - 1]:+10.4f}{ds.Omega_imag.values[i, m - 1]:+10.4f}j"
            for m in modes
        ]
        click.echo(f"{U[i]:8.3f}  " + "  ".join(f"{c:>22}" for c in cells))


from . import plot as _plot  # noqa: E402  (the plot command lives beside its library)

_plot.add_command(cli)


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI, turning intended errors into one line and an exit code."""
    try:
        cli.main(args=argv, prog_name="hmspipe", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.Abort:
        click.echo("Aborted.", err=True)
        return 130
    except click.UsageError as exc:
        hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        click.echo(f"Error: {exc.format_message()}{hint}", err=True)
        return exc.exit_code
    except click.ClickException as exc:
        click.echo(f"Error: {exc.format_message()}", err=True)
        return exc.exit_code
    except HmspipeError as exc:
        click.echo(f"Error: {exc}", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("Interrupted.", err=True)
        return 130
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
