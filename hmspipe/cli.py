"""The `hmspipe` command: a thin click layer over the library (no physics here).

Every command builds a scene (hmspipe.config) whose defaults come from hmspipe.schema and
whose values the flags override, and runs it through the one case pipeline
(hmspipe.runner): `simulate` is a scene of one case, `stability` a scene without U, `sweep`
a scene from a YAML file. Errors the library raises on purpose (HmspipeError) become
one-line messages and exit codes in one place, `main()`; anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

from . import signals

signals.install()  # first: a signal during the imports below ends with its code and a line

import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402

import click  # noqa: E402

from . import schema, texts  # noqa: E402
from .config import ConfigError, axis_values, interval, scene_from_flags  # noqa: E402
from .errors import HmspipeError, ParameterError  # noqa: E402
from .flags import (  # noqa: E402
    FORCE,
    MAX_WORKERS,
    PAPER,
    PIPE_KEYS,
    SIMULATE_KEYS,
    Answer,
    Meter,
    check_output,
    deliver,
    given_values,
    max_cases_option,
    not_the_scene,
    schema_options,
    search_limits,
    split_flags,
    strict_json,
    with_preset,
)
from .plot import KINDS  # noqa: E402


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(None, "-V", "--version", package_name="hmspipe")
def cli():
    """Flow-induced instability of hanging hard-magnetic soft pipes conveying fluid.

    Shell completion: eval "$(_HMSPIPE_COMPLETE=bash_source hmspipe)" in ~/.bashrc
    (zsh_source, fish_source for those shells)."""


@cli.command()
@schema_options(PIPE_KEYS, ranged=True)
@schema_options(("numerics.target",), ranged=False)
@click.option("--U-max", "U_max", default=None, help=f"{schema.SEARCH[0].help}  "
              f"[default: {schema.SEARCH[0].default}]")  # fmt: skip
@click.option("--dU", "dU", default=None, help=f"{schema.SEARCH[1].help}  "
              f"[default: {schema.SEARCH[1].default}]")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
@click.option("--argand", is_flag=True, help="eigenvalue loci against U instead of U_cr")
@click.option("--U-range", "U_range", default=None, help="U values for --argand, start:stop:count")
@click.option(
    "--truncation/--no-truncation",
    default=None,
    help="modal-truncation estimate |U_cr(2N) - U_cr(N)| (default: on for one case)",
)
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="write an HDF5 store")
@FORCE
@PAPER
@max_cases_option("a map")
def stability(U_max, dU, as_json, argand, U_range, truncation, output, force, paper, max_cases,
              **kwargs):  # fmt: skip
    """Linear stability about the hanging state: U_cr, flutter frequency, branch (Eqs. 23-27).

    Any of --beta --gamma --alpha --phi0 --P --n --modes may be a range start:stop:count or a
    list a,b,c; then a map over all such axes is computed (-o writes it).
    """
    from . import runner

    sections, sweep = split_flags(
        given_values(kwargs, PIPE_KEYS + ("numerics.target",)), one_value=False
    )
    with_preset(sections, paper)
    u_max, du = search_limits(U_max, dU)
    single = not sweep
    sections["numerics.truncation"] = single if truncation is None else truncation
    scene = scene_from_flags(sections, sweep, ["linear_ucr"], max_cases=max_cases)
    scene.config["linear"] = {"U_max": u_max, "dU": du}
    if output:
        check_output(output, force)
    if argand:
        if not single:
            raise click.UsageError("--argand takes a single case (no ranges)")
        deliver(_argand(scene, U_range, u_max, output), output, as_json)
        return
    if single:
        (case,) = runner.cases(scene)
        result = runner.linear_result(scene.config, case.values)

        def table():
            from .store import Table

            t = Table(scene)
            t.add(runner.linear_record(case.flat, result))
            return t.dataset()

        inp = result.inputs if result is not None else {}
        head = texts.describe(scene.config, modes=inp.get("modes"), basis=inp.get("basis"))
        deliver(Answer(table, lambda: json.dumps(result.to_dict()),
                       lambda: f"{head}\n{result.summary()}"), output, as_json)  # fmt: skip
        return
    from .store import Table

    table = Table(scene)
    runner.run(scene, table, quiet=True)
    ds = table.dataset()
    deliver(Answer(lambda: ds, lambda: strict_json(ds.to_dict(data="list")),
                   lambda: texts.map_text(ds)), output, as_json)  # fmt: skip


LOCI_POINTS = 100_000  # U values of an Argand diagram


def _argand(scene, U_range, u_max, output) -> Answer:
    from .config import case_objects
    from .runner import eigenvalue_loci

    try:
        Us = axis_values(U_range or f"0:{u_max}:301", "U", max_count=LOCI_POINTS)
    except ValueError as exc:
        raise ConfigError(f"--U-range: {exc}") from None
    pipe, field, pattern, numerics, _ = case_objects(scene.config, {})
    ds = eigenvalue_loci(Us, pipe, field, pattern, numerics)
    table = not output or sys.stdout.isatty()  # a written store is not also printed to a file
    return Answer(lambda: ds, lambda: strict_json(ds.to_dict(data="list")),
                  lambda: texts.loci_text(ds) if table else None)  # fmt: skip


@cli.command()
@schema_options(PIPE_KEYS + ("U",) + SIMULATE_KEYS, ranged=False)
@click.option("--json", "as_json", is_flag=True, help="print the figures as one JSON object")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    help="write traces, shapes, stress field and envelope to an HDF5 store",
)
@FORCE
@PAPER
@click.option("--quiet", is_flag=True, help="no progress output")
def simulate(as_json, output, force, paper, quiet, **kwargs):
    """One case: integrate to the steady state and print its figures (Sec. 5)."""
    from . import runner

    given = given_values(kwargs, PIPE_KEYS + ("U",) + SIMULATE_KEYS)
    if "U" not in given:
        raise click.UsageError("Missing option '--U'.")
    sections, sweep = split_flags(given, one_value=True)
    with_preset(sections, paper)
    outputs = schema.SERIES_GROUPS if output else ()
    scene = scene_from_flags(sections, sweep, outputs)
    if output:
        check_output(output, force)
    (case,) = runner.cases(scene)
    meter = Meter(quiet)
    res = runner.steady_result(
        scene.config, case.values, outputs, initial=runner.initial_state(scene.config),
        progress=lambda r: meter(f"N = {r.modes} ({r.basis_used}): {r.status}"),
    )  # fmt: skip
    meter.close()

    def dataset():
        from .store import case_dataset, case_inputs

        inputs = case_inputs(scene.config, case.values) | {"modes": res.modes,
                                                            "basis": res.basis_used}  # fmt: skip
        return case_dataset(res, inputs)

    head = texts.describe(scene.config, modes=res.modes, basis=res.basis_used)
    text = f"{head}, U {case.values['U']:g}\n" + texts.describe_steady(
        res, scene.config["numerics"]["target"]
    )
    deliver(Answer(dataset, lambda: json.dumps(res.summary()), lambda: text,
                   code=3 if res.status == "failed" else 0), output, as_json)  # fmt: skip


@cli.command("continue")
@schema_options(PIPE_KEYS + ("numerics.target", "numerics.truncation"), ranged=False)
@click.option("--U", "U_range", required=True, help="the U range to continue over, a:b")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="write a branches store")
@FORCE
@PAPER
@click.option(
    "--workers",
    type=click.IntRange(1, MAX_WORKERS),
    default=None,
    help="processes for the checks at the other N of the estimate (default: the core count, "
    "at most 3)",
)
@click.option("--quiet", is_flag=True, help="no progress output")
def continue_(U_range, as_json, output, force, paper, workers, quiet, **kwargs):
    """Branches of cycles and equilibria over U by continuation: the Hopf point and its
    criticality, cycles by shooting with their Floquet multipliers, folds, period doublings
    and torus bifurcations located along them, each with its truncation error (the whole
    run at one N, checked at two others; --no-truncation: the run at a fixed --modes
    alone)."""
    from . import runner

    lo, hi = interval(U_range)
    keys = PIPE_KEYS + ("numerics.target", "numerics.truncation")
    sections, _ = split_flags(given_values(kwargs, keys), one_value=True)
    scene = scene_from_flags(with_preset(sections, paper), {"U": [lo, hi]}, ())
    if output:
        check_output(output, force)
    meter = Meter(quiet)
    count = {"points": 0}

    def seen(p):
        count["points"] += 1
        meter(f"N = {p.get('modes', '?')}: U = {p['U']:.5f}, branch {p.get('branch', 0)}, "
              f"{count['points']} points")  # fmt: skip

    if workers is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        workers = min(3, cores)
    ladder = scene.config["numerics"]["target"] is not None or scene.config["numerics"][
        "truncation"]  # fmt: skip
    pool = runner.Pool(workers, steady=False) if ladder and workers > 1 else None
    try:
        br = runner.continuation_result(scene.config, {}, (lo, hi), progress=seen,
                                        map_runs=pool.results if pool else None)  # fmt: skip
    finally:
        if pool is not None:
            pool.close()
    meter.close()

    def dataset():
        from .store import branches_dataset, case_inputs

        inputs = case_inputs(scene.config, {"U": lo}) | {"U_range": [lo, hi]}
        return branches_dataset({(): br}, {}, inputs, runner.n_multipliers(scene))

    def as_dict():
        from .store import branches_json

        return strict_json(branches_json(br))

    head = texts.describe(scene.config, modes=br.modes, basis=br.basis)
    text = f"{head}, U {lo:g} to {hi:g}\n{texts.describe_branches(br)}"
    deliver(Answer(dataset, as_dict, lambda: text), output, as_json)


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
    type=click.IntRange(1, MAX_WORKERS),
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
@PAPER
@click.option("--quiet", is_flag=True, help="no progress output")
@max_cases_option("a scene")
def sweep(scene, output, workers, scheduler, resume, force, overrides, paper, quiet,
          max_cases):  # fmt: skip
    """Run a YAML scene's cases over a process pool into one HDF5 store."""
    from pathlib import Path

    from .config import load_scene
    from .runner import ExecutorLost, run_sweep

    sc = load_scene(scene, list(overrides) + (["numerics.preset=paper"] if paper else []),
                    max_cases)  # fmt: skip
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    store = Path(output) if output else Path(Path(scene).stem + ".h5")
    not_the_scene(store, Path(scene))
    try:
        summary = run_sweep(sc, store, workers=workers, scheduler=scheduler, resume=resume,
                            force=force, quiet=quiet, max_cases=max_cases)  # fmt: skip
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the finished cases are kept
        summary = exc.args[0] if exc.args and isinstance(exc.args[0], dict) else None
        if summary:
            click.echo(texts.sweep_summary(summary), err=True)
        code = signals.exit_code(exc)
        click.echo(signals.message(code), err=True)
        raise SystemExit(code) from None
    except ExecutorLost as exc:
        if exc.summary:
            click.echo(texts.sweep_summary(exc.summary), err=True)
        raise
    click.echo(texts.sweep_summary(summary))
    if summary["counts"].get("failed") or summary.get("lost"):
        raise SystemExit(3)


@cli.command("boundary")
@schema_options(PIPE_KEYS + ("numerics.target",), ranged=False)
@click.option("--q", "q_name", type=click.Choice(schema.BOUNDARY_PARAMETERS), required=True,
              help="the second parameter, besides U")  # fmt: skip
@click.option("--range", "q_range", required=True, help="its range, a:b")
@click.option("--at", "q_at", default=None, help="q values whose every crossing is listed, a,b,c")
@click.option("--U-max", "U_max", default=None, help=f"{schema.SEARCH[0].help}  "
              f"[default: {schema.SEARCH[0].default}]")  # fmt: skip
@click.option(
    "--lyapunov/--no-lyapunov",
    default=True,
    help="the first Lyapunov coefficient along the Hopf curves (soft or hard onset)",
)
@click.option(
    "--cycle-folds/--no-cycle-folds",
    default=True,
    help="from each generalized Hopf point the curve of folds of cycles (the edge of hard "
    "flutter) and the second Lyapunov coefficient (needs --lyapunov)",
)
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="write a boundaries store")
@FORCE
@PAPER
def boundary(q_name, q_range, q_at, U_max, lyapunov, cycle_folds, as_json, output, force, paper,
             **kwargs):  # fmt: skip
    """The boundaries of the stable hanging state in (U, q) by continuation: Hopf (flutter)
    and fold (divergence) curves, their folds in q, every crossing at --at, Hopf-Hopf,
    zero-Hopf, Bogdanov-Takens and generalized Hopf points (where the onset turns hard), and
    from these the folds of cycles (the edge of the band of hard flutter)."""
    from .boundary import converged_boundaries
    from .config import case_objects, range_parts

    sections, _ = split_flags(
        given_values(kwargs, PIPE_KEYS + ("numerics.target",)), one_value=True
    )
    scene = scene_from_flags(with_preset(sections, paper), {}, ["linear_ucr"])
    param = schema.axis_param(q_name)
    try:
        lo, hi = (param.check(v, q_name) for v in range_parts(q_range, counted=False)[:2])
    except (ParameterError, ValueError) as exc:
        text = exc.text() if isinstance(exc, ParameterError) else str(exc)
        raise ConfigError(f"--range: {text}") from None
    if not lo < hi or lo == math.inf or hi == math.inf:
        raise ConfigError(f"--range: {q_range!r}: give the range as a:b with a < b")
    at = []
    for v in q_at.split(",") if q_at else []:
        try:
            at.append(float(param.check(v.strip(), q_name)))
        except ParameterError as exc:
            raise ConfigError(f"--at: {exc.text()}") from None
    u_max, _ = search_limits(U_max, None)
    if output:
        check_output(output, force)
    pipe, field_, pattern, numerics, _ = case_objects(scene.config, {})
    b = converged_boundaries(pipe, field_, pattern, numerics, q_name, (lo, hi),
                             target=scene.config["numerics"]["target"], U_range=(0.0, u_max),
                             q_at=at, lyapunov=lyapunov, regions=output is not None,
                             cycle_folds=cycle_folds)  # fmt: skip
    head = texts.describe(
        scene.config, modes=b.inputs["modes"], basis=b.inputs["basis"], varying=q_name
    )

    def dataset():
        from .store import boundaries_dataset

        return boundaries_dataset(b)

    from .store import boundaries_json

    text = f"{head}\n{texts.describe_boundaries(b, at)}"
    deliver(Answer(dataset, lambda: strict_json(boundaries_json(b)), lambda: text), output,
            as_json)  # fmt: skip


DESIGN_KEYS = ("pipe.beta", "pipe.gamma", "pipe.alpha", "pipe.phi0", "field.P", "numerics.modes",
               "numerics.basis", "numerics.target")  # fmt: skip


def _options(rows):
    """click options from (flags, dest, keywords) rows, in order (flags: space-separated)."""

    def wrap(f):
        for flags, dest, kw in reversed(rows):
            f = click.option(*flags.split(), dest, **kw)(f)
        return f

    return wrap


UNIT = click.FloatRange(0.0, 1.0)
DESIGN_FLAGS = [
    ("--coefficients", "coefficients", dict(default="8", show_default=True, help=
        "Bernstein coefficients of lam(s), 2 to 16; several (8,12,16) for a study of the "
        "optimum against their number")),
    ("--objective", "objective", dict(type=click.Choice(("U_cr", *schema.DESIGN_FIGURES)),
        default="U_cr", show_default=True,
        help="maximize U_cr, or minimize a figure of the limit cycle at --at")),
    ("--at", "at_U", dict(type=float, help=
        "the flow U (above onset) of the cycle figures' objective and bounds")),
    ("--ucr-min", "ucr_min", dict(help=
        "at least this U_cr (a number, or 'uniform': the uniform pipe's)")),
    ("--stress-max", "stress_max", dict(type=float, help=
        "at most this stress maximum sigma_max of the cycle at --at")),
    ("--amplitude-max", "amplitude_max", dict(type=float, help=
        "at most this tip rotation (deg) of the cycle at --at")),
    ("--mean-max", "mean_max", dict(type=click.FloatRange(0.0, 1.0, min_open=True), help=
        "at most this mean of lam (the magnet material used; with --phi0-range, the mean "
        "particle fraction relative to the scene's phi0)")),
    ("--lam-min", "lam_min", dict(type=UNIT, default=0.0, show_default=True, help=
        "every Bernstein coefficient, hence lam, at least this")),
    ("--lam-max", "lam_max", dict(type=UNIT, default=1.0, show_default=True, help=
        "every Bernstein coefficient, hence lam, at most this")),
    ("--phi0-range", "phi0_range", dict(help=
        "LOW:HIGH: phi0 a design variable too, in this range (at fixed groups beta, gamma, "
        "alpha, P: it sets the grading's contrast)")),
    ("--P-range", "P_range", dict(help=
        "LOW:HIGH: the field P a design variable too, in this range")),
    ("--starts", "starts", dict(type=click.IntRange(1, 4), default=3, show_default=True, help=
        "optimizer starts: uniform, the best 1 - s^n, lam = 1/2, a ramp")),
    ("--U-max", "U_max", dict(help=
        f"{schema.SEARCH[0].help}  [default: {schema.SEARCH[0].default}]")),
    ("--loci/--no-loci", "loci", dict(default=True, show_default=True, help=
        "store the eigenvalue loci of the optimum, uniform and the best 1 - s^n")),
    ("--post-flutter", "post_flutter", dict(help=
        "flows a:b:n or a,b,c at which -o also stores the converged steady states of the "
        "optimum, uniform, 1 - s^5 and the best 1 - s^n (the paper's Fig. 6 line)")),
    ("--json", "as_json", dict(is_flag=True, help="print one JSON object")),
    ("-o --output", "output", dict(type=click.Path(dir_okay=False), help="write a design store")),
]  # fmt: skip


@cli.command("design")
@schema_options(DESIGN_KEYS, ranged=False)
@_options(DESIGN_FLAGS)
@FORCE
@PAPER
def design(as_json, output, force, paper, U_max, **kwargs):
    """The magnetization pattern lam(s) with the largest U_cr, or the least stress or tip
    rotation of the cycle at a flow above onset: SLSQP over Bernstein polynomials with exact
    gradients, from several starts, under the bounds given, converged to the target (N raised
    until the optimum's objective meets it), with its KKT certificate, the baselines (uniform,
    the best 1 - s^n) and every crossing of the optimal pipe."""
    from .design import described, public
    from .runner.design import design_from_flags

    sections, _ = split_flags(given_values(kwargs, DESIGN_KEYS), one_value=True)
    scene = scene_from_flags(with_preset(sections, paper), {}, ["linear_ucr"])
    u_max, _ = search_limits(U_max, None)
    if output:
        check_output(output, force)
    flags = {d: kwargs[d] for _, d, _ in DESIGN_FLAGS if d in kwargs}
    flags["loci"] = flags["loci"] and output is not None
    flags["post_flutter"] = flags["post_flutter"] if output is not None else None
    st = design_from_flags(scene.config, u_max, **flags)

    def text():
        lines = [texts.describe_pipe(scene.config)]
        for doc in st.docs:
            lines += [f"N = {doc['modes']} ({doc['basis']})"] + described(doc)
        return "\n".join(lines)

    docs = [public(d) for d in st.docs]
    deliver(Answer(st.dataset, lambda: strict_json(docs[0] if len(docs) == 1 else
                                                    {"designs": docs}), text),
            output, as_json)  # fmt: skip


@cli.command("info")
@click.argument("store", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
def info(store, as_json):
    """What a store holds: its kind, scene, cases done and their statuses, an unfinished
    sweep's journal, provenance; every checksum is verified on the way."""
    from .store.info import describe, text

    found = describe(store)
    click.echo(strict_json(found) if as_json else text(found))


@cli.command("plot")
@click.argument("store", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="figure file, .png .pdf or .svg [default: STORE with suffix .png]; with several "
    "kinds, one file per kind: OUTPUT's stem + _KIND + suffix",
)
@click.option(
    "--kind",
    type=click.Choice(KINDS),
    default=None,
    help="one kind of figure [default: every kind the store holds]",
)
@click.option(
    "--select",
    "select_spec",
    default=None,
    help="cases to draw, e.g. U=14,P=40,n=5 (n=uniform; repeat a key for more values)",
)
@click.option(
    "--overlay",
    type=click.Path(dir_okay=False),
    default=None,
    help="a branches store (hmspipe continue -o) drawn over the bifurcation diagram: its "
    "branches solid where stable, dashed where unstable, its bifurcations marked, each "
    "line over the sweep's line of the same P, n; only that kind is drawn",
)
def plot(store, output, kind, select_spec, overlay):
    """The paper's figures from a store: bifurcation diagrams (Figs. 2, 6), stability
    maps (Figs. 4, 5), Argand diagrams, and one period of steady oscillation (Figs.
    7-11); from a branches store (hmspipe continue -o) the continued branches and their
    Floquet multipliers. One-period figures draw at most 8 cases: with more, two U values
    are kept unless --select says otherwise."""
    from pathlib import Path

    from .plot import OverlayError, PlotError, SelectError, output_format, plot_store

    out = Path(output) if output else Path(store).with_suffix(".png")
    try:
        output_format(out)
    except PlotError as exc:
        raise click.BadParameter(str(exc), param_hint="'-o' / '--output'") from None
    try:
        paths = plot_store(store, out, kind=kind, select=select_spec, overlay=overlay)
    except SelectError as exc:
        raise click.BadParameter(str(exc), param_hint="'--select'") from None
    except OverlayError as exc:
        raise click.BadParameter(str(exc), param_hint="'--overlay'") from None
    for p in paths:
        click.echo(f"wrote {p}")


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI, turning intended errors into one line and an exit code; a
    signal, whenever it comes, into its exit code (130, 143) and one line."""
    signals.install()
    code = _run(argv)
    signals.finish_on_signal()
    hdf = sys.modules.get("hmspipe.store.hdf")  # not imported now: nothing can be broken
    if hdf is not None and hdf.BROKEN["file"] is not None and "pytest" not in sys.modules:
        # after an in-place write failed (a full disk), HDF5 still holds the file's unwritten
        # metadata and would crash writing it as the interpreter exits; all is kept already
        _leave(code)
    if argv is None and code in signals.EXIT.values():
        # run as `python -m`, CPython ends the process by SIGINT (status -2) whatever the
        # program returns once a KeyboardInterrupt has left a string run by exec() (numba's
        # and the dataclasses' generated code), handled or not: the code is the one it says
        _leave(code)
    return code


def _leave(code: int) -> None:
    """End the process now, with `code`: every result is written and closed already."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _run(argv) -> int:
    if signals.pending() is not None:  # during the imports: nothing has started
        code = signals.exit_code()
        click.echo(signals.message(code), err=True)
        return code
    signals.raising(True)
    try:
        code = _command(argv)
    except KeyboardInterrupt as exc:
        code = signals.exit_code(exc)
        click.echo(signals.message(code), err=True)
    except BrokenPipeError:  # the reader went away (| head): what it read was enough
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        code = 141
    finally:
        signals.raising(False)
    if signals.pending() is not None and code not in (130, 143):  # raised where it was dropped
        code = signals.exit_code()
        click.echo(signals.message(code), err=True)
    return code


def _command(argv) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if os.environ.get("_HMSPIPE_COMPLETE"):  # shell completion is click's main's
            cli.main(args=args, prog_name="hmspipe", standalone_mode=False)
            return 0
        # not click's main: it turns a KeyboardInterrupt (a signal) into Abort
        with cli.make_context("hmspipe", args) as ctx:
            cli.invoke(ctx)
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
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
