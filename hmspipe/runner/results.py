"""One case, from a scene's configuration to a result and a record (the worker's side).

A finished case is a record, `{"flat": index, "summary": scalars, "series": arrays}`, which
a sink keeps (hmspipe.store writes them). Nothing here knows of files or executors.
"""

from __future__ import annotations

import itertools

import numpy as np

from .. import schema
from ..config import Scene, case_objects, linear_search
from .cases import Case


def steady_record(flat: int, res, groups) -> dict:
    """A steady state as a record: its scalars (schema order) and the series asked for."""
    series = {}
    for o in schema.series_of(groups):
        if o.name in res.series:
            series[o.name] = np.asarray(res.series[o.name], dtype=float)
    return {"flat": flat, "summary": res.summary(strict=False), "series": series}


def linear_result(config: dict, values: dict, U_max: float | None = None, truncation=None):
    """U_cr of one case (stability.StabilityResult), or None for an inclined field (the
    hanging state is then not an equilibrium)."""
    from ..stability import LinearStability

    pipe, field, pattern, numerics, _ = case_objects(config, values)
    if field.angle != 0.0:
        return None
    u_max, dU = linear_search(config)
    ls = LinearStability(pipe, field, pattern, numerics)
    if config["numerics"]["target"] is not None:
        return ls.converged(config["numerics"]["target"], U_max=U_max or u_max, dU=dU)
    if truncation is None:
        truncation = config["numerics"]["truncation"]
    return ls.critical_flow_velocity(U_max=U_max or u_max, dU=dU, truncation=truncation)


def linear_record(flat: int, r) -> dict:
    """A U_cr search (stability.StabilityResult, None for an inclined field) as a record: its
    scalars, and its first MAX_CROSSINGS crossings as series over `crossing` (NaN after)."""
    if r is None:
        return {"flat": flat, "summary": {"kind": "n/a (inclined field)"}, "series": {}}
    summary = {o.name: getattr(r, _LINEAR_FIELD.get(o.name, o.name)) for o in
               schema.linear_outputs() if o.name != "crossings"}  # fmt: skip
    summary["crossings"] = len(r.crossings)
    shown = r.crossings[: schema.MAX_CROSSINGS]
    columns = {
        "crossing_U": [c.U for c in shown],
        "crossing_sign": [1.0 if c.direction == "loss" else -1.0 for c in shown],
        "crossing_frequency": [c.frequency for c in shown],
    }
    series = {}
    for name, values in columns.items():
        arr = np.full(schema.MAX_CROSSINGS, np.nan)
        arr[: len(values)] = values
        series[name] = arr
    return {"flat": flat, "summary": summary, "series": series}


_LINEAR_FIELD = {"U_cr_truncation": "truncation"}


def initial_state(config: dict) -> np.ndarray | None:
    init = config["initial"]["state"]
    return np.asarray(init, dtype=float) if init is not None else None


def steady_result(config: dict, values: dict, groups=(), initial=None, progress=None,
                  first_modes: int | None = None):  # fmt: skip
    """The steady state of one case (steady.SteadyState) from `initial` (the scene's
    initial.state, a warm start along U, or None for the first-mode start); first_modes: the
    N a target's ladder starts at (its neighbour's, for a warm start), else the scene's."""
    from dataclasses import replace

    from ..steady import simulate

    pipe, field, pattern, numerics, settle = case_objects(config, values)
    if first_modes is not None:
        numerics = replace(numerics, modes=first_modes, quadrature=None)
    wanted = tuple(g for g in groups if g in schema.SERIES_GROUPS)
    return simulate(pipe, field, pattern, numerics, U=values["U"], initial=initial,
                    outputs=wanted, settle=settle, truncation=config["numerics"]["truncation"],
                    target=config["numerics"]["target"], progress=progress)  # fmt: skip


def continuation_result(config: dict, values: dict, U_range: tuple[float, float],
                        progress=None, map_runs=None):  # fmt: skip
    """The branches of one pipe over U_range by continuation (orbits.Branches), with the
    truncation error of every bifurcation and cycle (orbits.continue_converged): at the
    scene's target, or at its fixed N checked against N + 2 and N + 4 unless
    numerics.truncation is off; map_runs: where the checks at the estimate's other N are
    made side by side (runner.Pool.results), else one after the other here."""
    from ..orbits import continue_converged

    pipe, field, pattern, numerics, _ = case_objects(config, values)
    num = config["numerics"]
    return continue_converged(pipe, field, pattern, numerics, U_range=U_range,
                              target=num["target"], truncation=num["truncation"],
                              progress=progress, map_runs=map_runs)  # fmt: skip


def n_multipliers(scene: Scene) -> int:
    """Floquet multipliers per point of a branch: 2N for the largest N of the scene (the
    store takes the largest spectrum the lines have, which a target's N decides)."""
    return 2 * max(int(m) for m in scene.axes.get("modes", [scene.config["numerics"]["modes"]]))


def run_task(config: dict, task: list[Case], groups: tuple, stability_only: bool) -> list[dict]:
    """Worker entry: run one task (a case, or a line along U with warm starts)."""
    if stability_only:
        return [linear_record(c.flat, linear_result(config, c.values)) for c in task]
    warm = config["continuation"]["direction"] != "none"
    target = config["numerics"]["target"]
    state, first = initial_state(config), None
    records = []
    for case in task:
        res = steady_result(config, case.values, groups, initial=state, first_modes=first)
        records.append(steady_record(case.flat, res, groups))
        if not warm:
            continue
        if target is None:
            if res.modes == case_objects(config, case.values)[3].modes:
                state = res.warm_start(config["settle"]["perturbation_deg"])
        else:
            state, first = neighbour_start(res, config)
    return records


LADDER_BACK = 4  # a neighbour-started ladder begins this many modes below its neighbour's N


def neighbour_start(res, config: dict):
    """Where the next case of a line along U starts a target's ladder: LADDER_BACK modes
    below this case's N (so that its estimate again has three runs, the first of them at or
    below this N) from this case's state truncated to those modes (the Legendre modes are
    nested: the truncation is the projection of the state); (None, None), the first-mode
    start from the scene's N, where this case is no cycle (from rest the growth near the
    onset is slow at any N, and the cold ladder's low rungs are the cheap ones) or did not
    meet its target (a case that climbed to N = 40 would start the next one at 36: in a sweep of
    configs/fig6_converged.yaml one such case near the onset took the rest of its line
    there)."""
    y = res.warm_start(config["settle"]["perturbation_deg"])
    target = config["numerics"]["target"]
    met = res.error_estimate is not None and res.error_estimate <= target
    if y is None or res.status != "periodic" or res.basis_used != "legendre" or not met:
        return None, None  # a neighbour that missed its target would pass its N on
    n = max(config["numerics"]["modes"], res.modes - LADDER_BACK)
    half = len(y) // 2
    return np.concatenate([y[:n], y[half : half + n]]), n


def line_stability(scene: Scene, pool) -> dict:
    """The linear U_cr of each line along U (output linear_ucr): name -> (dims, array); the
    lines computed over the pool (runner.pool.Pool)."""
    names = [k for k in scene.axes if k != "U"]
    shape = tuple(len(scene.axes[k]) for k in names)
    outs = schema.linear_outputs()
    arrays = {o.name: np.full(shape, "" if o.dtype == "s" else np.nan, dtype=object if
              o.dtype == "s" else float) for o in outs}  # fmt: skip
    U_max = max(schema.U_MAX, 1.5 * max(scene.axes["U"]))
    at = list(itertools.product(*(range(n) for n in shape)))
    jobs = [(scene.config, {k: scene.axes[k][i] for k, i in zip(names, idx, strict=True)},
             U_max, True) for idx in at]  # fmt: skip
    for idx, result in zip(at, pool.results(linear_result, jobs), strict=True):
        for k, v in linear_record(0, result)["summary"].items():
            arrays[k][idx] = v
    keep = ("U_cr", "frequency", "kind", "U_cr_truncation")
    return {k: (names, a.astype(str) if a.dtype == object else a) for k, a in arrays.items()
            if k in keep}  # fmt: skip
