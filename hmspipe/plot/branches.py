"""The continued branches of a `branches` store (hmspipe continue -o, docs/STORE.md): kinds
``branches`` (the bifurcation diagram of the branches) and ``multipliers`` (their Floquet
multipliers), and the overlay of the branches on a sweep's bifurcation diagram.

``branches``: a panel per max/min pair of the bifurcation kind (module bifurcation, the same
panels and labels) against U_point, a line (max and min) per branch and per line of the
store's scene axes (P, n, ...): a colour per cycle branch, the equilibria (the hanging state)
grey; solid where a point is stable, dashed where unstable (the change between two points at
a bifurcation located there, else half-way); the bifurcations marked on their branch, a
marker per kind (BIFURCATION_MARKS), the Hopf point with its criticality in the legend
(filled: supercritical, open: subcritical).

``multipliers``: (a) the moduli of the non-trivial Floquet multipliers of the cycles against
U_point (log scale; the largest drawn solid or dashed as the point is stable or not, the
others thin), the unit modulus a line, the bifurcations marked on it; (b) the multipliers in
the complex plane with the unit circle, coloured by U (dots stable, crosses unstable), the
critical multipliers of the bifurcation points marked.

The overlay (``figure(sweep, "bifurcation", overlay=branches)``): every line of the branches
store that matches a line of the sweep (by the values of the sweep's line axes, the store's
scene axes, P and n, from coordinates or the `inputs` attribute) drawn over it in its
colour, wide and light, solid (stable) or dashed (unstable), its bifurcations marked; an
unmatched line is drawn only when both stores hold one line each (its legend names what
differs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import StoreError
from ..orbits.base import HOPF
from ..orbits.kinds import KINDS
from .cases import (
    as_number,
    combos,
    fixed_params,
    inputs_of,
    label_of,
    labels_of,
    params_of,
    same_value,
)
from .errors import OverlayError
from .frame import add_legend, legend_row_count, new_frame, proxy
from .quantities import axis_label
from .style import LABELS, MARK_GREY, OKABE_ITO

# the bifurcations of a branch: legend text and marker, by bifurcation_kind, from the one
# table of kinds; the legend lists the Hopf point (the onset) first
BIFURCATION_MARKS = {k.name: (k.label, k.mark) for k in sorted(KINDS, key=lambda k: k.name != HOPF)}
MARK_SIZE = 5.5
MARK_EDGE = "k"
STABILITY_KEY = "k"  # the legend's solid / dashed (the equilibria are grey)
SOLID, DASHED = "-", "--"
CYCLE_KINDS = ("cycle", "hopf")  # the points of a cycle branch (its Hopf point first)
EQUILIBRIUM = "equilibrium"
HANGING_TOL = 1e-9  # |theta| below this on every point: the equilibria are the hanging state
VANISHING = "vanishing"  # orbits.truncation's status of a bifurcation the finer runs lack
VANISHING_EDGE = "#b2182b"  # its open marker's edge

# the overlay: wide and light under the sweep's markers
OVERLAY_WIDTH, OVERLAY_ALPHA, OVERLAY_Z = 2.2, 0.45, 1.5
MATCH_KEYS = ("P", "n")  # always compared when both stores name them
COMPLEX_LIMIT = 1.15  # the complex plane spans at least this radius
MULTIPLIER_HEIGHT, MULTIPLIER_RATIOS = 2.6, (1.45, 1.0)  # the moduli wide, the plane square


@dataclass
class Branch:
    """One branch of a line, its points in order along it."""

    id: int
    kind: str  # 'cycle' or 'equilibrium'
    U: np.ndarray
    point_kind: np.ndarray  # per point: cycle, equilibrium, hopf
    stable: np.ndarray  # bool per point
    values: dict  # figure name -> per point
    multipliers: np.ndarray  # (points, multipliers), complex, NaN-padded


@dataclass
class Event:
    """A bifurcation of a line (the Hopf point too): kind, U, branch (-1: unknown), and the
    Hopf point's criticality ('' otherwise)."""

    kind: str
    U: float
    branch: int
    criticality: str = ""
    vanishing: bool = False  # the finer runs of its truncation estimate do not have it

    @property
    def key(self) -> str:
        """The legend entry: its kind, and the Hopf point's criticality or vanishing."""
        if self.kind == "hopf":
            return f"hopf:{self.criticality}"
        return f"{self.kind}:{VANISHING}" if self.vanishing else self.kind


@dataclass
class Line:
    """One line of a branches store (a combination of its scene axes)."""

    params: dict
    branches: list
    events: list = field(default_factory=list)


# ----------------------------------------------------------------------------- reading


def _panels(ds):
    """(label, (max, min)) of the bifurcation kind's panels that ds holds over its points."""
    from .quantities import BIFURCATION_PANELS

    out = []
    for name, vmax, vmin in BIFURCATION_PANELS:
        if any(_on_points(ds, v) for v in (vmax, vmin)):
            label = LABELS[name] if name in LABELS else axis_label(ds, vmax, strip="maximum ")
            out.append((label, (vmax, vmin)))
    return out


def _on_points(ds, var: str) -> bool:
    if var not in ds or "point" not in ds[var].dims:
        return False
    try:
        return bool(np.isfinite(np.asarray(ds[var].values, dtype=float)).any())
    except (TypeError, ValueError):
        return False


def has_branches(ds) -> bool:
    """Whether ds holds continued branches (U_point and a figure over the points)."""
    return _on_points(ds, "U_point") and bool(_panels(ds))


def has_multipliers(ds) -> bool:
    """Whether ds holds the Floquet multipliers of a continued cycle."""
    if not (_on_points(ds, "U_point") and "multiplier_real" in ds and "branch_kind" in ds):
        return False
    kinds = np.isin(np.asarray(ds["branch_kind"].values).astype(str), CYCLE_KINDS)
    re = np.asarray(ds["multiplier_real"].transpose(..., "point", "multiplier").values, float)
    return bool((np.isfinite(re).any(axis=-1) & kinds).any())


def _scene_dims(ds) -> list[str]:
    return [d for d in ds["U_point"].dims if d != "point"]


def _lines(ds, names) -> list[Line]:
    """The lines of a branches store (names: the figures to read), those with points."""
    sdims = _scene_dims(ds)
    out = []
    for idx in combos(ds, sdims):
        sub = ds.isel(idx) if idx else ds
        U = np.asarray(sub["U_point"].values, dtype=float)
        ok = np.isfinite(U)
        if not ok.any():
            continue
        ids = _column(sub, "branch", U.size, 0.0)
        kinds = _text(sub, "branch_kind", U.size)
        stable = _column(sub, "stable", U.size, 0.0) == 1.0
        vals = {v: _column(sub, v, U.size, math.nan) for v in names}
        if "multiplier_real" in sub:
            re = sub["multiplier_real"].transpose("point", "multiplier").values
            im = sub["multiplier_imag"].transpose("point", "multiplier").values
            mult = np.asarray(re, float) + 1j * np.asarray(im, float)
        else:
            mult = np.full((U.size, 0), np.nan + 0j)
        branches = []
        order = list(dict.fromkeys(int(b) if math.isfinite(b) else 0 for b in ids[ok]))
        for b in order:
            m = ok & (np.nan_to_num(ids, nan=0.0).astype(int) == b)
            pk = kinds[m]
            kind = EQUILIBRIUM if (pk == EQUILIBRIUM).all() else "cycle"
            branches.append(Branch(b, kind, U[m], pk, stable[m], {v: y[m] for v, y in
                                   vals.items()}, mult[m]))  # fmt: skip
        out.append(Line(params_of(ds, idx), branches, _events(sub)))
    return out


def _column(sub, name: str, n: int, fill: float) -> np.ndarray:
    if name not in sub or sub[name].dims != ("point",):
        return np.full(n, fill)
    return np.asarray(sub[name].values, dtype=float)


def _text(sub, name: str, n: int) -> np.ndarray:
    if name not in sub or sub[name].dims != ("point",):
        return np.full(n, "cycle", dtype=object)
    return np.asarray(sub[name].values).astype(str)


def _events(sub) -> list[Event]:
    """The Hopf point (from hopf_U) and the located bifurcations of one line, a Hopf point
    listed among the bifurcations too drawn once."""
    out = []
    hopf_U = as_number(sub["hopf_U"].values.item()) if "hopf_U" in sub else math.nan
    crit = str(sub["hopf_criticality"].values.item()) if "hopf_criticality" in sub else ""
    if math.isfinite(hopf_U):
        out.append(Event("hopf", hopf_U, -1, crit))
    if "bifurcation_kind" in sub and "bifurcation_U" in sub:
        kinds = np.asarray(sub["bifurcation_kind"].values).astype(str).reshape(-1)
        Us = np.asarray(sub["bifurcation_U"].values, dtype=float).reshape(-1)
        if "bifurcation_branch" in sub:
            bs = np.asarray(sub["bifurcation_branch"].values, dtype=float).reshape(-1)
        else:
            bs = np.full(Us.size, np.nan)
        gone = (np.asarray(sub["bifurcation_status"].values).astype(str).reshape(-1) ==
                VANISHING if "bifurcation_status" in sub else np.zeros(Us.size, bool))  # fmt: skip
        for k, u, b, g in zip(kinds, Us, bs, gone, strict=True):
            if not k or not math.isfinite(u):
                continue
            if k == "hopf" and math.isfinite(hopf_U) and _close(u, hopf_U):
                continue
            out.append(Event(k, float(u), int(b) if math.isfinite(b) else -1, vanishing=bool(g)))
    return out


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 + 1e-6 * abs(b)


# ----------------------------------------------------------------------------- geometry


def _locate(br: Branch, u: float):
    """(i, j, t): U = u on the branch, t of the way from its point i to j: the point at u
    where there is one, else the first segment across u; None off the branch."""
    hit = np.flatnonzero(np.abs(br.U - u) <= 1e-9 + 1e-6 * abs(u))
    if hit.size:
        return int(hit[0]), int(hit[0]), 0.0
    for i in range(br.U.size - 1):
        a, b = br.U[i], br.U[i + 1]
        if a != b and min(a, b) <= u <= max(a, b):
            return i, i + 1, (u - a) / (b - a)
    return None


def _where(line: Line, ev: Event):
    """(branch, (i, j, t)) of a bifurcation: on its branch, the Hopf point on the cycle
    branch it opens (else the equilibria), any branch failing that; None off them all."""
    if ev.kind == "hopf":
        first = [b for b in line.branches if "hopf" in set(b.point_kind)]
        first += [b for b in line.branches if b.kind == EQUILIBRIUM]
    else:
        first = [b for b in line.branches if b.id == ev.branch]
    for br in first + [b for b in line.branches if b not in first]:
        at = _locate(br, ev.U)
        if at is not None:
            return br, at
    return None


def _at(y: np.ndarray, at) -> float:
    i, j, t = at
    return float(y[i]) if i == j else float((1.0 - t) * y[i] + t * y[j])


def _runs(br: Branch, cuts) -> list[tuple[bool, np.ndarray]]:
    """The stretches of a branch drawn alike: (stable, positions along it), a position i + t
    being t of the way from point i to point i + 1; the stability changes between two
    points at a bifurcation located between them (cuts: the U of those), else half-way."""
    n = br.U.size
    if n == 1:
        return [(bool(br.stable[0]), np.array([0.0]))]
    pieces = []
    for i in range(n - 1):
        a, b = bool(br.stable[i]), bool(br.stable[i + 1])
        if a == b:
            pieces.append((a, float(i), float(i + 1)))
            continue
        u0, u1 = br.U[i], br.U[i + 1]
        t = 0.5
        inside = [c for c in cuts if u0 != u1 and min(u0, u1) <= c <= max(u0, u1)]
        if inside:
            t = min(((c - u0) / (u1 - u0) for c in inside), key=lambda x: abs(x - 0.5))
        if t > 0.0:
            pieces.append((a, float(i), i + t))
        if t < 1.0:
            pieces.append((b, i + t, float(i + 1)))
    runs: list[list] = []
    for st, s0, s1 in pieces:
        if runs and runs[-1][0] == st and runs[-1][2] == s0:
            runs[-1][2] = s1
        else:
            runs.append([st, s0, s1])
    out = []
    for st, s0, s1 in runs:
        inner = np.arange(math.floor(s0) + 1, math.ceil(s1), dtype=float)
        out.append((st, np.concatenate([[s0], inner, [s1]])))
    return out


def _along(y: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Values at positions s along a branch (linear between its points, NaN kept)."""
    i = np.minimum(np.floor(s).astype(int), y.size - 1)
    j = np.minimum(i + 1, y.size - 1)
    t = s - i
    return np.where(t == 0.0, y[i], (1.0 - t) * y[i] + t * y[j])


def _polylines(br: Branch, y: np.ndarray, cuts) -> dict[bool, tuple]:
    """{stable: (x, y)} of one branch's variable y, the runs of each joined by NaN breaks."""
    out: dict[bool, tuple[list, list]] = {}
    for st, s in _runs(br, cuts):
        xs, ys = out.setdefault(st, ([], []))
        if xs:
            xs.append([np.nan])
            ys.append([np.nan])
        xs.append(_along(br.U, s))
        ys.append(_along(y, s))
    return {st: (np.concatenate(xs), np.concatenate(ys)) for st, (xs, ys) in out.items()}


# ----------------------------------------------------------------------------- drawing


def _hanging(lines: list[Line]) -> bool:
    ys = [b.values.get("theta_tip_max_deg") for ln in lines for b in ln.branches
          if b.kind == EQUILIBRIUM]  # fmt: skip
    ys = [y for y in ys if y is not None and np.isfinite(y).any()]
    return bool(ys) and all(np.nanmax(np.abs(y)) < HANGING_TOL for y in ys)


def _branch_styles(lines: list[Line], labels: list[str]):
    """{(line index, branch id): colour} and the legend's (label, colour) per cycle branch:
    a colour per cycle branch in store order, the equilibria grey."""
    colours, entries, i = {}, [], 0
    for k, (ln, lab) in enumerate(zip(lines, labels, strict=True)):
        cycles = [b for b in ln.branches if b.kind != EQUILIBRIUM]
        for b in ln.branches:
            if b.kind == EQUILIBRIUM:
                colours[(k, b.id)] = MARK_GREY
                continue
            colours[(k, b.id)] = OKABE_ITO[i % len(OKABE_ITO)]
            i += 1
            text = lab
            if len(cycles) > 1:
                text = f"{lab}, branch {b.id}" if lab else f"branch {b.id}"
            entries.append((text or "cycles", colours[(k, b.id)]))
    return colours, entries


def _draw_branches(ax, lines, colours, names, gids, prefix="", **kw) -> set:
    """The branches of every line, for each of names (gid prefix + gids + ':stable' or
    ':unstable'): solid where stable, dashed where unstable. Returns the stabilities drawn."""
    drawn = set()
    for k, ln in enumerate(lines):
        cuts = [ev.U for ev in ln.events]
        for br in ln.branches:
            colour = colours[(k, br.id)]
            for v, gid in zip(names, gids, strict=True):
                y = br.values.get(v)
                if y is None or not np.isfinite(y).any():
                    continue
                for st, (x, yy) in sorted(_polylines(br, y, cuts).items(), reverse=True):
                    if not np.isfinite(yy).any():
                        continue
                    drawn.add(st)
                    ax.plot(x, yy, color=colour, ls=SOLID if st else DASHED,
                            marker="." if x.size == 1 else None,
                            gid=f"{prefix}{gid}:{'stable' if st else 'unstable'}",
                            **kw)  # fmt: skip
    return drawn


def _mark_kw(ev: Event, colour) -> dict:
    _, marker = BIFURCATION_MARKS.get(ev.kind, (ev.kind, "o"))
    open_ = (ev.kind == "hopf" and ev.criticality == "subcritical") or ev.vanishing
    return dict(
        color=colour,
        ls="none",
        marker=marker,
        ms=MARK_SIZE,
        mec=VANISHING_EDGE if ev.vanishing else MARK_EDGE,
        mew=0.6,
        mfc="none" if open_ else colour,
        zorder=4,
        gid=f"bifurcation:{ev.kind}",
    )


def _draw_events(ax, lines, colours, names, fallback=None) -> None:
    """The bifurcations of every line on their branch, at each of names' values there (a
    bifurcation off every branch at the foot of the panel); fallback: the colour of a line
    whose branch colour is unknown."""
    for k, ln in enumerate(lines):
        for ev in ln.events:
            found = _where(ln, ev)
            colour = colours.get((k, found[0].id), MARK_GREY) if found else MARK_GREY
            kw = _mark_kw(ev, colour)
            ys = []
            if found is not None:
                br, at = found
                ys = [_at(br.values[v], at) for v in names if v in br.values]
                ys = [y for y in ys if math.isfinite(y)]
            if ys:
                ax.plot([ev.U] * len(ys), ys, **kw)
            else:
                ax.plot([ev.U], [0.03], transform=ax.get_xaxis_transform(), **kw)


def _event_keys(lines) -> list[str]:
    """The legend entries of the bifurcations present, BIFURCATION_MARKS order (the Hopf
    point by criticality: supercritical, subcritical, unknown)."""
    keys = {ev.key for ln in lines for ev in ln.events}
    order = []
    for kind in BIFURCATION_MARKS:
        if kind == "hopf":
            order += [k for k in ("hopf:supercritical", "hopf:subcritical") if k in keys]
            order += sorted(k for k in keys if k.startswith("hopf:") and k not in order)
        else:
            order += [k for k in (kind, f"{kind}:{VANISHING}") if k in keys]
    return order + sorted(k for k in keys if k not in order)


def _event_handle(key: str):
    kind, _, crit = key.partition(":")
    text, marker = BIFURCATION_MARKS.get(kind, (kind.replace("_", " "), "o"))
    gone = crit == VANISHING
    if gone:
        text = f"{text}, vanishing at finer N (an artefact of N)"
    elif crit:
        text = f"{text} ({crit})"
    face = "none" if crit in ("subcritical", VANISHING) else MARK_GREY
    return proxy(text, color=MARK_GREY, ls="none", marker=marker, ms=MARK_SIZE,
                  mec=VANISHING_EDGE if gone else MARK_EDGE, mew=0.6, mfc=face)  # fmt: skip


def _stability_handles(drawn: set, prefix: str = "", marks=(), **kw) -> list:
    """'stable' (solid) and 'unstable' (dashed) where an unstable part is drawn; marks:
    their markers (the complex plane's)."""
    out = []
    if False not in drawn:  # all stable: nothing to tell apart
        return out
    for st, text, ls in ((True, "stable", SOLID), (False, "unstable", DASHED)):
        mk = {"marker": marks[0 if st else 1], "ms": 3.0} if marks else {}
        out.append(proxy(f"{prefix}{text}", color=STABILITY_KEY, ls=ls, **mk, **kw))
    return out


def _read(ds, names, kind: str) -> list[Line]:
    lines = _lines(ds, names)
    if not lines:
        raise StoreError(f"no {kind} plot: the store holds no continued point")
    return lines


def branches(ds):
    """A panel per max/min pair held, a line per branch and line of the scene axes."""
    panels = _panels(ds)
    names = [v for _, vs in panels for v in vs]
    lines = _read(ds, names, "branches")
    labels = labels_of([ln.params for ln in lines], fixed_params(ds))
    colours, entries = _branch_styles(lines, labels)
    handles = [proxy(lab, color=c, ls=SOLID) for lab, c in entries]
    if any(b.kind == EQUILIBRIUM for ln in lines for b in ln.branches):
        text = "hanging state" if _hanging(lines) else "equilibria"
        handles.append(proxy(text, color=MARK_GREY, ls=SOLID))
    drawn = {bool(s) for ln in lines for b in ln.branches for s in b.stable}
    handles += _stability_handles(drawn)
    handles += [_event_handle(k) for k in _event_keys(lines)]
    fig, axes = new_frame(len(panels), legend_rows=legend_row_count(len(handles)))
    for ax, (label, vs) in zip(axes, panels, strict=True):
        _draw_branches(ax, lines, colours, vs, ("branch", "branch_min"))
        _draw_events(ax, lines, colours, vs)
        ax.set_xlabel(LABELS["U"])
        ax.set_ylabel(label)
    add_legend(fig, handles)
    return fig


def _critical(br: Branch, ev: Event) -> np.ndarray:
    """The multipliers of a bifurcation point nearest the unit circle (a complex pair both):
    of the point of its branch nearest its U."""
    if not br.multipliers.size:
        return np.empty(0, complex)
    m = br.multipliers[int(np.argmin(np.abs(br.U - ev.U)))]
    m = m[np.isfinite(m)]
    if not m.size:
        return m
    d = np.abs(np.abs(m) - 1.0)
    near = m[np.abs(d - d.min()) <= 1e-6 + 1e-3 * d.min()]
    return near if ev.kind != "hopf" else near[:1]


def multipliers(ds):
    """(a) the moduli of the cycles' non-trivial multipliers against U, (b) the multipliers
    in the complex plane, coloured by U."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    lines = _read(ds, [], "multipliers")
    for ln in lines:  # the cycles only: an equilibrium's spectrum is its eigenvalues
        ln.branches = [b for b in ln.branches if b.kind != EQUILIBRIUM and b.multipliers.size
                       and np.isfinite(b.multipliers).any()]  # fmt: skip
    lines = [ln for ln in lines if ln.branches]
    if not lines:
        raise StoreError("no multipliers plot: the store holds no continued cycle")
    labels = labels_of([ln.params for ln in lines], fixed_params(ds))
    colours, entries = _branch_styles(lines, labels)
    for ln in lines:  # the bifurcations of the cycles (and the Hopf point that opens them)
        ids = {b.id for b in ln.branches}
        ln.events = [ev for ev in ln.events if ev.kind == "hopf" or ev.branch in ids]
    handles = [proxy(lab, color=c, ls=SOLID) for lab, c in entries]
    drawn = {bool(s) for ln in lines for b in ln.branches for s in b.stable}
    handles += _stability_handles(drawn, marks=("o", "x"))
    handles += [_event_handle(k) for k in _event_keys(lines)]
    fig, (ax, cx) = new_frame(2, row_height=MULTIPLIER_HEIGHT, width_ratios=MULTIPLIER_RATIOS,
                           legend_rows=legend_row_count(len(handles)))  # fmt: skip

    U_all = np.concatenate([b.U for ln in lines for b in ln.branches])
    norm = Normalize(float(U_all.min()), float(U_all.max()))
    cmap = colormaps["viridis"]
    radius = COMPLEX_LIMIT
    for k, ln in enumerate(lines):
        cuts = [ev.U for ev in ln.events]
        for br in ln.branches:
            colour = colours[(k, br.id)]
            mod = np.abs(br.multipliers)
            for j in range(mod.shape[1]):
                y = mod[:, j]
                if not np.isfinite(y).any():
                    continue
                if j == 0:  # the largest: solid (stable) or dashed
                    for st, (x, yy) in sorted(_polylines(br, y, cuts).items(), reverse=True):
                        ax.plot(x, yy, color=colour, ls=SOLID if st else DASHED,
                                gid=f"modulus:{'stable' if st else 'unstable'}")  # fmt: skip
                else:
                    ax.plot(br.U, y, color=colour, lw=0.5, alpha=0.6, gid="moduli")
            ok = np.isfinite(br.multipliers)
            Us = np.broadcast_to(br.U[:, None], ok.shape)
            st = np.broadcast_to(br.stable[:, None], ok.shape)
            for want, marker, gid in ((True, "o", "multipliers"),
                                      (False, "x", "multipliers_unstable")):  # fmt: skip
                sel = ok & (st == want)
                if not sel.any():
                    continue
                m = br.multipliers[sel]
                radius = max(radius, 1.05 * float(np.abs(m).max()))
                sc = cx.scatter(m.real, m.imag, c=Us[sel], cmap=cmap, norm=norm, s=6,
                                marker=marker, linewidths=0.6 if not want else 0.0,
                                zorder=2)  # fmt: skip
                sc.set_gid(gid)
        for ev in ln.events:
            found = _where(ln, ev)
            colour = colours.get((k, found[0].id), MARK_GREY) if found else MARK_GREY
            kw = _mark_kw(ev, colour)
            ax.plot([ev.U], [1.0], **kw)
            if found is not None:
                m = _critical(found[0], ev)
                if m.size:
                    cx.plot(m.real, m.imag, **kw)
    ax.axhline(1.0, color=MARK_GREY, lw=0.8, ls=":", gid="unit", zorder=1)
    ax.set_yscale("log")
    ax.set_xlabel(LABELS["U"])
    ax.set_ylabel(r"$|\mu|$")
    t = np.linspace(0.0, 2.0 * np.pi, 361)
    cx.plot(np.cos(t), np.sin(t), color=MARK_GREY, lw=0.8, gid="unit_circle", zorder=1)
    cx.set_xlim(-radius, radius)
    cx.set_ylim(-radius, radius)
    cx.set_aspect("equal", adjustable="box")
    cx.set_xlabel(r"Re($\mu$)")
    cx.set_ylabel(r"Im($\mu$)")
    from matplotlib.cm import ScalarMappable

    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=cx, shrink=0.9)
    cb.set_label(LABELS["U"])
    add_legend(fig, handles)
    return fig


# ----------------------------------------------------------------------------- overlay


def as_overlay(overlay):
    """The Dataset of an overlay given as a Dataset or a store path; OverlayError when it
    holds no continued branches."""
    if isinstance(overlay, str | bytes) or hasattr(overlay, "__fspath__"):
        from ..store import open_store

        path = overlay
        overlay = open_store(path)
        held = overlay.attrs.get("hmspipe_kind")
        if held != "branches":
            raise OverlayError(f"{path}: holds a {held!r}, not the branches of hmspipe continue")
    if not has_branches(overlay):
        held = overlay.attrs.get("hmspipe_kind", "unknown")
        raise OverlayError(f"the overlay ({held!r} store) holds no continued branches")
    return overlay


def _same(a, b) -> bool:
    return same_value(a, b, rel=1e-6)


def _described(params: dict, inputs: dict, keys) -> dict:
    """The values of keys for a line: its coordinates, else its store's inputs."""
    return {k: params[k] if k in params else inputs[k] for k in keys
            if k in params or k in inputs}  # fmt: skip


@dataclass
class Overlay:
    """The overlay of a branches store on a bifurcation diagram: its legend handles and
    what each panel draws (`draw(ax, names)`)."""

    lines: list
    colours: dict
    handles: list

    def draw(self, ax, names) -> None:
        gids = ("overlay", "overlay_min")[: len(names)]
        kw = dict(lw=OVERLAY_WIDTH, alpha=OVERLAY_ALPHA, zorder=OVERLAY_Z)
        _draw_branches(ax, self.lines, self.colours, names, gids, **kw)
        _draw_events(ax, self.lines, self.colours, names)


def overlay_plan(overlay, ds, series, styles, names) -> Overlay:
    """What the overlay draws on the bifurcation diagram of ds (its lines: series, in the
    colours of styles): the overlay's lines matched to those of ds, in their colours."""
    lines = _lines(overlay, names)
    if not lines:
        raise OverlayError("the overlay holds no continued point")
    keys = [d for d in dict.fromkeys(k for p, *_ in series for k in p) if d != "direction"]
    keys += [k for k in _scene_dims(overlay) if k not in keys]
    keys += [k for k in MATCH_KEYS if k not in keys]
    s_in, o_in = inputs_of(ds), inputs_of(overlay)
    sweep = [_described(p, s_in, keys) for p, *_ in series]
    matched = []  # (overlay line, colour, what differs)
    for ln in lines:
        mine = _described(ln.params, o_in, keys)
        for desc, (colour, *_) in zip(sweep, styles, strict=True):
            common = [k for k in keys if k in desc and k in mine]
            if all(_same(mine[k], desc[k]) for k in common):
                matched.append((ln, colour, {}))
                break
    if not matched and len(lines) == 1 and len({c for c, *_ in styles}) == 1:
        ln = lines[0]
        mine, desc = _described(ln.params, o_in, keys), sweep[0]
        differs = {k: mine[k] for k in keys if k in mine and k in desc
                   and not _same(mine[k], desc[k])}  # fmt: skip
        matched.append((ln, styles[0][0], differs))
    if not matched:
        have = "; ".join(label_of(d, list(d)) for d in sweep[:4]) or "one line"
        held = "; ".join(label_of(m, list(m)) for m in
                         (_described(ln.params, o_in, keys) for ln in lines[:4]))  # fmt: skip
        raise OverlayError(f"no line of the overlay ({held}) matches a line of the sweep "
                           f"({have})")  # fmt: skip
    drawn_lines, colours = [], {}
    for k, (ln, colour, _) in enumerate(matched):
        drawn_lines.append(ln)
        for b in ln.branches:
            colours[(k, b.id)] = MARK_GREY if b.kind == EQUILIBRIUM else colour
    differs = [d for *_, d in matched if d]
    name = "continuation"
    if differs:
        name += " (" + ", ".join(label_of({k: v}, [k]) for k, v in differs[0].items()) + ")"
    st = {bool(s) for ln in drawn_lines for b in ln.branches for s in b.stable}
    handles = _stability_handles(st, f"{name}, ", lw=OVERLAY_WIDTH, alpha=OVERLAY_ALPHA)
    handles += [_event_handle(k) for k in _event_keys(drawn_lines)]
    return Overlay(drawn_lines, colours, handles)
