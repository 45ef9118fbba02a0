"""Linear stability of the hanging state theta = 0 (paper Sec. 3.2, Eqs. 23-27).

With p = delta exp(Omega tau), Eq. (24) becomes the quadratic eigenvalue problem (27),
solved here through its companion linearization. The critical flow velocity U_cr is the lowest
U at which an eigenvalue enters Re(Omega) > 0: flutter when it does so as a complex pair
(Im(Omega) is then the flutter frequency), divergence when it does so through Omega = 0.
U_cr(beta) may jump (the S-shaped curves of Gregory and Paidoussis), so U is scanned on a fine
grid, local maxima of the growth rate that come close to zero between samples are resolved,
and the first crossing is refined by Brent's method.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from . import schema
from .crossings import (
    DIVERGENCE,
    FLUTTER,
    NOISE,
    every_crossing,
    peak_may_reach_zero,
    scan_grid,
)
from .errors import ParameterError
from .galerkin import LinearMatrices, PipeModel
from .params import Field, Numerics, Pattern, Pipe, as_dict
from .scipy_core import brentq, linear_sum_assignment

STABLE = "stable"


class _Companion:
    """First-order form of Eq. (24): A(U) = [[0, I], [-Mbar^-1 K(U), -Mbar^-1 (U G1 + D)]]."""

    def __init__(self, lin: LinearMatrices, P: float):
        n = lin.Mbar.shape[0]
        Minv = np.linalg.inv(lin.Mbar)
        self.n = n
        self.K0 = Minv @ (lin.K + lin.K_gamma + P * lin.K_m1)
        self.KU = Minv @ lin.K_U1
        self.D0 = Minv @ lin.D
        self.G1 = Minv @ lin.G1

    def __call__(self, U) -> np.ndarray:
        U = np.atleast_1d(np.asarray(U, dtype=float))
        n = self.n
        A = np.zeros((U.size, 2 * n, 2 * n))
        A[:, :n, n:] = np.eye(n)
        A[:, n:, :n] = -(self.K0[None] + (U * U)[:, None, None] * self.KU[None])
        A[:, n:, n:] = -(self.D0[None] + U[:, None, None] * self.G1[None])
        return A


def _growth(omega: np.ndarray) -> np.ndarray:
    """Largest Re(Omega) less its round-off allowance, per row."""
    return np.max(omega.real - NOISE * (1.0 + np.abs(omega)), axis=-1)


@dataclass
class StabilityResult:
    """Outcome of a U_cr search: kind is 'flutter', 'divergence' or 'stable' (up to U_max)."""

    U_cr: float
    frequency: float
    kind: str
    mode: int
    growth_slope: float
    U_max: float
    inputs: dict = field(default_factory=dict)
    truncation: float = float("nan")
    truncation_modes: int = 0  # the finer N the truncation estimate compared with
    converged: bool = False  # raised N to a target: truncation is the estimated tail
    crossings: list = field(default_factory=list)  # every loss and regain (crossings.Crossing)

    def to_dict(self) -> dict:
        out = asdict(self)
        out.update(out.pop("inputs"))
        return {
            k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()
        }

    def summary(self) -> str:
        if self.kind == STABLE:
            text = f"stable up to U_max = {self.U_max:g} (no eigenvalue with Re(Omega) > 0)"
        elif self.kind == DIVERGENCE:
            where = "already at U = 0" if self.U_cr == 0 else f"at U_cr = {self.U_cr:.6f}"
            text = f"divergence (a real eigenvalue through zero) {where}"
        else:
            text = (
                f"flutter at U_cr = {self.U_cr:.6f}, frequency Im(Omega) = {self.frequency:.6f}, "
                f"branch of mode {self.mode}"
            )
        if self.converged:
            n = self.inputs.get("modes", 0)
            basis = self.inputs.get("basis")
            runs = f"N = {n - 4}, {n - 2}, {n}"
            if self.kind == STABLE:
                text += f"\nconverged on the {basis} basis at N = {n}: stable at {runs}"
            else:
                rel = (f", {self.truncation / self.U_cr:.1e} relative" if self.U_cr > 0 and
                       np.isfinite(self.truncation) else "")  # fmt: skip
                text += (f"\nconverged on the {basis} basis at N = {n}: estimated error of U_cr "
                         f"{self.truncation:.2e}{rel} (from {runs})")  # fmt: skip
        elif not np.isnan(self.truncation):
            n = self.inputs.get("modes", "N")
            n2 = self.truncation_modes
            text += f"\nmodal truncation |U_cr({n2}) - U_cr({n})| = {self.truncation:.2e}"
        elif self.truncation_modes == -1:
            text += f"\nmodal truncation: not estimated (N = {schema.MAX_MODES} is the largest)"
        if len(self.crossings) > 1:
            text += f"\nevery crossing up to U_max = {self.U_max:g}:"
            text += "".join(f"\n  {c}" for c in self.crossings)
        elif self.crossings:
            text += f"\nno other crossing up to U_max = {self.U_max:g}"
        n = self.inputs.get("modes")
        if self.converged and np.isinf(self.truncation):
            text += f"\nNOT CONVERGED: the target was not met up to N = {n}"
        elif self.converged and self.U_cr > 0:
            words = schema.not_converged(self.truncation / self.U_cr, n,
                                         "the target asked for allows it")  # fmt: skip
            text += f"\n{words}" if words and self.kind != STABLE else ""
        elif np.isinf(self.truncation):
            text += f"\n{schema.not_converged(np.inf, n)}"
        elif self.kind != STABLE and self.U_cr > 0 and not np.isnan(self.truncation):
            words = schema.not_converged(self.truncation / self.U_cr, n)
            text += f"\n{words}" if words else ""
        return text


class _UcrSearch:
    """The U_cr search of LinearStability (scan, bracketing, Brent refinement,
    classification), apart from the eigenproblem it reads through eigenvalues() and
    growth_rate()."""

    def scan(self, U_max, dU) -> tuple[np.ndarray, np.ndarray]:
        """The scan's U samples and the eigenvalues there, in the search's blocks of 64."""
        U = scan_grid(U_max, dU)
        om = np.concatenate([self.eigenvalues(U[i : i + 64]) for i in range(0, U.size, 64)])
        return U, om

    def _critical(self, U_max, dU, xtol, om=None, rows=None) -> StabilityResult:
        """Scan U in blocks of 64 up to the first bracket of a crossing (om: the scan's
        eigenvalues, if computed already), refine it by brentq and classify it; rows (a
        list): gets the blocks of eigenvalues computed."""
        U = scan_grid(U_max, dU)
        rows = [] if rows is None else rows
        g = np.empty(0)
        lo = hi = None
        for start in range(0, U.size, 64):
            part = U[start : start + 64]
            block = self.eigenvalues(part) if om is None else om[start : start + part.size]
            rows.append(block)
            g = np.concatenate([g, _growth(block)])
            if g[0] > 0.0:
                return self._classify(0.0, 0.0, U_max, None)
            up = np.nonzero(g > 0.0)[0]
            last = up[0] if up.size else g.size - 1
            window = self._narrow_window(U, g, start, last)
            if window is not None:
                lo, hi = window
            elif up.size:
                lo, hi = U[up[0] - 1], U[up[0]]
            if lo is not None:
                break
        if lo is None:
            return self._classify(None, None, U_max, None)
        Uc = brentq(self.growth_rate, lo, hi, xtol=xtol, rtol=1e-15)
        path = np.concatenate(rows)[: int(np.searchsorted(U, Uc))]
        return self._classify(Uc, hi, U_max, path)

    def _narrow_window(self, U, g, start, last):
        """(lo, hi) around the first sampled local maximum of g before `last` whose peak
        reaches Re(Omega) > 0 between the samples (by bounded maximization), or None: an
        unstable window narrower than dU is not stepped over."""
        first = max(1, start - 1)
        if last <= first:
            return None
        ks = first + np.nonzero(peak_may_reach_zero(g[first - 1 : last - 1], g[first:last],
                                                    g[first + 1 : last + 1]))[0]  # fmt: skip
        for k in ks:
            from scipy.optimize import minimize_scalar  # rare: a narrow window

            res = minimize_scalar(
                lambda u: -self.growth_rate(u),
                bounds=(U[k - 1], U[k + 1]),
                method="bounded",
                options={"xatol": 1e-10},
            )
            if -res.fun > 0.0:
                return U[k - 1], res.x
        return None

    def _classify(self, Uc, U_hi, U_max, path) -> StabilityResult:
        """The result at the crossing Uc (None: stable): flutter or divergence by the
        critical eigenvalue just past it, its growth slope and, for flutter, its mode."""
        if Uc is None:
            return StabilityResult(np.nan, np.nan, STABLE, 0, np.nan, U_max, self.inputs)
        U_probe = min(U_hi, Uc + 1e-6) if U_hi > Uc else Uc
        om = self.eigenvalues(U_probe)[0]
        k = int(np.argmax(om.real))
        crit = om[k]
        h = 1e-5
        u0, u1 = max(Uc - h, 0.0), Uc + h
        slope = (self.growth_rate(u1) - self.growth_rate(u0)) / (u1 - u0)
        if abs(crit.imag) <= 1e-6 * (1.0 + abs(crit)) or abs(crit) < 1e-6:
            return StabilityResult(Uc, 0.0, DIVERGENCE, 0, slope, U_max, self.inputs)
        mode = _branch_of(path, om, crit) if path is not None and len(path) else 0
        return StabilityResult(Uc, abs(crit.imag), FLUTTER, mode, slope, U_max, self.inputs)


class _TruncationLadder:
    """What the modal truncation does to U_cr: the search again at 2N (truncation_estimate)
    or at N raised by 2 until a target (converged), each on a new LinearStability."""

    def converged(
        self,
        target: float,
        U_max: float = schema.U_MAX,
        dU: float = schema.DU,
        xtol: float = schema.XTOL,
        crossings: bool = True,
        first_modes: int | None = None,
        crossing_xtol: float | None = None,
    ) -> StabilityResult:
        """U_cr to a relative target: N raised by 2 from this N (or from first_modes, where
        a neighbour's ladder says where to start), on the Legendre basis
        (convergence.target_numerics), until the tail estimated from the last two changes
        (convergence.tail_estimate) is below target |U_cr|; result.truncation is that
        estimate (absolute) and result.inputs the basis and N of the result. crossings: also
        every crossing at that N (result.crossings, refined to crossing_xtol, default xtol;
        the scan's blocks below U_cr reused), False: U_cr alone."""
        from .convergence import U_NOISE, tail_estimate, target_numerics

        num = target_numerics(self.model.numerics)
        if first_modes is not None and first_modes > num.modes:
            num = replace(num, modes=int(first_modes), quadrature=None)
        seq: list[StabilityResult] = []
        changes: list[float] = []
        while True:
            ls = LinearStability(self.model.pipe, self.model.field, self.model.pattern, num)
            rows: list = []
            r = ls._critical(U_max, dU, xtol, rows=rows)
            if seq:
                same = r.kind == seq[-1].kind
                changes.append(abs(r.U_cr - seq[-1].U_cr) if same and r.kind != STABLE
                               else (0.0 if same else float("inf")))  # fmt: skip
            seq.append(r)
            if len(changes) >= 2:
                tail = tail_estimate(changes[-2], changes[-1], num.modes - 2, num.modes,
                                     U_NOISE * abs(r.U_cr))  # fmt: skip
                if r.kind == STABLE or tail <= target * abs(r.U_cr):
                    break
            if num.modes + 2 > schema.MAX_MODES:
                tail = float("inf")
                break
            num = replace(num, modes=num.modes + 2, quadrature=None)
        r.truncation = tail
        r.truncation_modes = num.modes
        r.converged = True
        if crossings:
            U = scan_grid(U_max, dU)
            done = sum(b.shape[0] for b in rows)
            rest = [ls.eigenvalues(U[i : i + 64]) for i in range(done, U.size, 64)]
            om = np.concatenate(rows + rest)
            r.crossings = every_crossing(ls, U, om, crossing_xtol or xtol)
        return r

    def truncation_estimate(
        self, result, U_max=schema.U_MAX, dU=schema.DU, xtol=schema.XTOL
    ) -> float:
        """|U_cr(2N) - U_cr(N)| with the same basis: the change that doubling the modes makes
        (0 if both are stable up to U_max; inf if doubling changes the kind of instability)."""
        n2 = min(2 * self.model.modes, schema.MAX_MODES)
        if n2 <= self.model.modes:
            return float("nan")
        num = replace(self.model.numerics, modes=n2, quadrature=None)
        fine = LinearStability(self.model.pipe, self.model.field, self.model.pattern, num)
        other = fine._critical(U_max, dU, xtol)
        if result.kind == other.kind == STABLE:
            return 0.0
        if result.kind != other.kind:
            return float("inf")
        return float(abs(other.U_cr - result.U_cr))


class LinearStability(_UcrSearch, _TruncationLadder):
    """Eigenvalues of Eq. (27) against U for one pipe, field and pattern: the eigenproblem
    here, the U_cr search in _UcrSearch, the truncation estimates in _TruncationLadder."""

    def __init__(self, pipe: Pipe, field: Field, pattern: Pattern, numerics: Numerics):
        if field.angle != 0.0:
            raise ParameterError(
                "angle", field.angle, "0: linear stability about theta = 0 needs a parallel field"
            )
        self.model = PipeModel(pipe, field, pattern, numerics)
        self.lin = self.model.linear
        self.P = field.P
        self._companion = _Companion(self.lin, field.P)
        self.inputs = as_dict(pipe, field, pattern) | {
            "modes": numerics.modes,
            "roots": numerics.roots,
            "basis": numerics.basis,
        }

    def eigenvalues(self, U) -> np.ndarray:
        """Omega for each U (shape (len(U), 2N)), sorted by Im(Omega) within each row."""
        om = np.linalg.eigvals(self._companion(U))
        return np.take_along_axis(om, np.argsort(om.imag, axis=-1), axis=-1)

    def growth_rate(self, U: float) -> float:
        return float(_growth(self.eigenvalues(U))[0])

    def critical_flow_velocity(
        self,
        U_max: float = schema.U_MAX,
        dU: float = schema.DU,
        xtol: float = schema.XTOL,
        truncation: bool = False,
    ) -> StabilityResult:
        """The lowest U in [0, U_max] with Re(Omega) > 0, refined to xtol; with truncation,
        also its modal-truncation estimate |U_cr(2N) - U_cr(N)| (result.truncation).

        U is scanned in blocks (stopping at the first block with a crossing); a local maximum
        of the growth rate whose parabolic peak may reach zero between samples is resolved
        by bounded maximization, so that a narrow unstable window is not stepped over.
        """
        U, om = self.scan(U_max, dU)
        result = self._critical(U_max, dU, xtol, om)
        result.crossings = every_crossing(self, U, om, xtol)
        if truncation:
            result.truncation = self.truncation_estimate(result, U_max, dU, xtol)
            n2 = min(2 * self.model.modes, schema.MAX_MODES)
            result.truncation_modes = n2 if n2 > self.model.modes else -1
        return result

    def loci(self, U) -> np.ndarray:
        """Upper-half-plane eigenvalues followed continuously over U (Argand diagram), shape
        (len(U), N), column j the branch of mode j + 1 at the first U.

        The eigenvalues are real or conjugate pairs; each branch is matched, by optimal
        assignment to the branches at the previous U, among those with Im(Omega) >= 0 only
        (the real ones included: there are at least N). Matched among all 2N, a branch that
        reaches the real axis (a pair turned overdamped) could pass on into the lower half
        plane (mode 1 of the default pipe at U = 12: -36.46 - 9.59i)."""
        U = np.asarray(U, dtype=float)
        om = self.eigenvalues(U)
        n = om.shape[1] // 2
        out = np.empty((U.size, n), dtype=complex)
        out[0] = om[0, -n:]
        for i in range(1, U.size):
            row = om[i]
            upper = row[row.imag >= -1e-9 * (1.0 + np.abs(row))]
            upper = upper.real + 1j * np.abs(upper.imag)
            dist = np.abs(upper[:, None] - out[i - 1][None, :])
            r, c = linear_sum_assignment(dist)
            out[i, c] = upper[r]
        return out


def _branch_of(path: np.ndarray, final: np.ndarray, crit: complex) -> int:
    """Which mode the critical eigenvalue belongs to: modes are numbered by |Omega| at U = 0
    (a conjugate pair shares a number), and each eigenvalue is followed along the scan by
    optimal matching between neighbouring U."""
    order = np.argsort(np.abs(path[0]), kind="stable")
    labels = np.empty(path.shape[1], dtype=int)
    labels[order] = np.arange(path.shape[1]) // 2 + 1
    cur = path[0]
    for row in [*path[1:], final]:
        r, c = linear_sum_assignment(np.abs(row[:, None] - cur[None, :]))
        nxt = np.empty_like(cur)
        nxt[c] = row[r]
        cur = nxt
    return int(labels[np.argmin(np.abs(cur - crit))])


def critical_flow_velocity(
    pipe: Pipe | None = None,
    field: Field | None = None,
    pattern: Pattern | None = None,
    numerics: Numerics | None = None,
    U_max: float = schema.U_MAX,
    dU: float = schema.DU,
    truncation: bool = False,
) -> StabilityResult:
    """U_cr, flutter frequency and kind for one case (paper defaults where not given)."""
    ls = LinearStability(
        pipe or Pipe(), field or Field(), pattern or Pattern(), numerics or Numerics()
    )
    return ls.critical_flow_velocity(U_max=U_max, dU=dU, truncation=truncation)
