"""The library's maps and loci as Datasets (`hmspipe.stability_map`, `eigenvalue_loci`),
through the same pipeline and layouts as the commands."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .. import runner, schema
from ..config import case_objects
from ..params import Field, Numerics, Pattern, Pipe, as_dict
from .files import labelled
from .scenes import Table


def _axes_scene(axes: dict, pipe, field, pattern, numerics, truncation: bool, U_max, dU):
    """A scene without U over `axes` around the given objects (the library's entry to the
    pipeline; `hmspipe stability` builds the same from its flags)."""
    from ..config import scene_from_flags

    sections = {f"pipe.{k}": v for k, v in as_dict(pipe).items()}
    sections |= {"field.P": field.P, "field.angle_deg": math.degrees(field.angle)}
    sections |= {"pattern.n": schema.UNIFORM if pattern.n is None else pattern.n}
    sections |= {f"numerics.{k}": v for k, v in as_dict(numerics).items()}
    sections["numerics.truncation"] = bool(truncation)
    sweep = {k: [schema.UNIFORM if v == math.inf else float(v) for v in vals]
             for k, vals in axes.items()}  # fmt: skip
    scene = scene_from_flags(sections, sweep, ["linear_ucr"])
    scene.config["linear"] = {"U_max": U_max, "dU": dU}
    return scene


def stability_map(
    axes: dict,
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
    U_max: float = 30.0,
    dU: float = 0.05,
    truncation: bool = False,
) -> xr.Dataset:
    """U_cr, frequency, kind and branch over the outer product of `axes` (Figs. 4 and 5), as
    a `stability_map` Dataset; n = inf stands for uniform magnetization."""
    unknown = [k for k in axes if k == "U" or k not in schema.AXES]
    if unknown:
        raise ValueError(f"cannot map over {unknown}; axes are {', '.join(schema.AXES[1:])}")
    scene = _axes_scene(axes, pipe or Pipe(), field or Field(), pattern or Pattern(),
                        numerics or Numerics(), truncation, U_max, dU)  # fmt: skip
    table = Table(scene)
    runner.run(scene, table, quiet=True)
    return table.dataset()


def eigenvalue_loci(
    U,
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
) -> xr.Dataset:
    """Eigenvalue branches Omega(U) of the upper half plane (Argand diagram, mode = 1..N)."""
    from ..stability import LinearStability

    pipe, field = pipe or Pipe(), field or Field()
    pattern, numerics = pattern or Pattern(), numerics or Numerics()
    U = np.asarray(U, dtype=float)
    om = LinearStability(pipe, field, pattern, numerics).loci(U)
    ds = xr.Dataset(
        {"Omega_real": (("U", "mode"), om.real), "Omega_imag": (("U", "mode"), om.imag)},
        coords={"U": U, "mode": np.arange(1, om.shape[1] + 1)},
    )
    inputs = as_dict(pipe, field, pattern) | {"modes": numerics.modes, "roots": numerics.roots}
    return labelled(ds, kind="eigenvalue_loci", inputs=inputs)


def case_inputs(config: dict, values: dict) -> dict:
    """The inputs attribute of a one-case store: the parameters as run."""
    pipe, field, pattern, numerics, _ = case_objects(config, values)
    return as_dict(pipe, field, pattern, numerics) | {"U": values["U"]}
