"""What the figures draw, named as hmspipe.schema declares it: the figures of a steady state
(its scalar outputs marked figure=True), their max/min pairs, the tip series over one
period, and an axis label from a variable's long_name and units.

Read from the schema when called (not copied at import), so that an output declared there
is drawn without a change here.
"""

from __future__ import annotations

import textwrap

from .. import schema

# the paper's symbol of a quantity (a style.LABELS key), by the name of its series over one
# period; its extrema are that name with 'max' / 'min' put in (theta_tip_max_deg)
SYMBOLS = {"theta_tip_deg": "theta", "eta_tip": "eta", "zeta_tip": "zeta", "sigma": "sigma"}
DIMENSIONLESS = ("", "1")  # units not written on an axis


def figure_outputs() -> tuple[schema.Output, ...]:
    """The figures of a steady state: its scalar outputs marked figure=True, schema order."""
    return tuple(o for o in schema.steady_scalars() if o.figure)


def extremum_pairs() -> tuple[tuple[str, str, str], ...]:
    """(quantity, max, min) of every figure with a 'max' part whose 'min' is a figure too,
    schema order: ('theta_tip_deg', 'theta_tip_max_deg', 'theta_tip_min_deg'), ..."""
    names = {o.name for o in figure_outputs()}
    out = []
    for o in figure_outputs():
        parts = o.name.split("_")
        if "max" not in parts:
            continue
        i = parts.index("max")
        vmin = "_".join(parts[:i] + ["min"] + parts[i + 1 :])
        if vmin in names:
            out.append(("_".join(parts[:i] + parts[i + 1 :]), o.name, vmin))
    return tuple(out)


def tip_series() -> tuple[str, ...]:
    """The series over phase alone that the scene output 'traces' asks for, schema order."""
    return tuple(o.name for o in schema.series_of(("traces",)) if o.dims == ("phase",))


def symbol(quantity: str) -> str:
    """The style.LABELS key of a quantity, or the quantity itself when it has none."""
    return SYMBOLS.get(quantity, quantity)


def attrs(ds, name: str) -> tuple[str, str]:
    """(long_name, units) of a variable: its attributes in ds, else the schema's, else the
    name itself (dimensionless)."""
    held = dict(ds[name].attrs) if name in ds.variables else {}
    declared = schema.attrs_of(name) or {}
    long_name = held.get("long_name") or declared.get("long_name") or name
    units = held.get("units", declared.get("units", ""))
    return str(long_name), str(units)


def axis_label(ds, name: str, width: int | None = 30, strip: str = "") -> str:
    """'long name (units)' of a variable (no units when dimensionless), wrapped to lines of
    width characters; strip: a leading word to leave out (e.g. 'maximum ')."""
    long_name, units = attrs(ds, name)
    if strip and long_name.startswith(strip):
        long_name = long_name[len(strip) :]
    text = long_name + ("" if units in DIMENSIONLESS else f" ({units})")
    return "\n".join(textwrap.wrap(text, width)) if width else text


# panels of the bifurcation diagrams: label key (style.LABELS, else the quantity), the
# variables of the max and the min over one period; from the schema's figures
BIFURCATION_PANELS = tuple((symbol(q), vmax, vmin) for q, vmax, vmin in extremum_pairs())
