"""Independent numpy/scipy reference for the nonlinear steady states of hmspipe.

The hanging, graded, hard-magnetic pipe of docs/MODEL.md, written the plain way:
Galerkin coefficients p_j of theta(s, tau) = sum_j phi_j(s) p_j(tau) on the cantilever basis
(Eq. 19, exact roots of 1 + cos l cosh l = 0), the equations of motion

    M(p) p'' + q(p, p') + g(p, p') + D p' + K p + f(p) = 0

in vectorized numpy, and scipy.integrate.solve_ivp (RK45) for time. Nothing from hmspipe is
used except hmspipe.params (parameter dataclasses and the material laws J, Gam, mu, T, lam),
so this script is a check on hmspipe's basis, quadrature, kernel, integrator and settling.

Quadrature: Gauss-Legendre nodes on `panels` equal panels of [0, 1] (Q points in all). The
cumulative integrals int_0^s f are spectral: on each panel the samples are mapped to Legendre
coefficients (a solve with the Legendre-Vandermonde matrix), integrated exactly in coefficient
space (numpy.polynomial.legendre.legint) and evaluated back at the nodes.

Settling (as in the brief): events on d theta(1)/dtau = sum_j phi_j(1) p_j' crossing zero
from above (maxima of the tip rotation) and from below (minima). A cycle is the stretch between
two successive maxima; the motion is settled when, after at least 6 cycles, the relative change
of the maximum, the minimum and the period stays below tol for two successive cycles. One
period is then resolved from the state at the last maximum at 256 equally spaced phases, and
the extrema of the tip rotation, eta = int sin theta, zeta = int cos theta - 1 and
sigma = J theta_s + alpha theta_st are taken by Fourier interpolation (x16).

Self-checks (run with --checks): energy conservation at U = 0, alpha = 0 from a 60 degree
first-mode start, and the complex-step Jacobian of the right-hand side at rest against the
linear matrices of docs/MODEL.md (Sec. 4.1) built from the closed-form Phi_i = int_0^s phi_i.

    python scripts/reference_numpy.py            # U = 12, P = 0 comparison with hmspipe
    python scripts/reference_numpy.py --checks   # the two self-checks as well
    python scripts/reference_numpy.py --magnetic # U = 14, P = 40, lam = 1 - s^5 as well
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numpy.polynomial import legendre
from scipy.integrate import solve_ivp

from hmspipe.params import Field, Pattern, Pipe, material

# ----------------------------------------------------------------------------------------
# basis


def cantilever_roots(count: int) -> np.ndarray:
    """Roots of 1 + cos l cosh l = 0, i.e. cos l + 1 / cosh l = 0, by Newton from (n - 1/2) pi."""
    roots = np.empty(count)
    for n in range(1, count + 1):
        l = (n - 0.5) * np.pi + (0.3 if n == 1 else 0.0)
        for _ in range(100):
            f = np.cos(l) + 1.0 / np.cosh(l)
            df = -np.sin(l) - np.tanh(l) / np.cosh(l)
            dl = f / df
            l -= dl
            if abs(dl) < 1e-15 * l:
                break
        roots[n - 1] = l
    return roots


def basis(l: np.ndarray, s: np.ndarray):
    """phi, phi', Phi = int_0^s phi for roots l (N,) at points s (Q,); each (N, Q).

    phi = sin(ls) + v cos(ls) + [sinh(ls) - v cosh(ls)] with the bracket written as
    ((1 - v) e^{ls} - (1 + v) e^{-ls}) / 2 and (1 - v) e^{ls} = r e^{l (s - 1)}, where
    r = (1 - v) e^l = (sin l - cos l - e^{-l}) / (e^{-l} sin l + (1 - e^{-2l}) / 2): every
    term is O(1) however large l is.
    """
    l = np.asarray(l, dtype=float)[:, None]
    s = np.asarray(s, dtype=float)[None, :]
    em = np.exp(-l)
    v = (np.cos(l) + np.cosh(l)) / (np.sin(l) + np.sinh(l))
    r = (np.sin(l) - np.cos(l) - em) / (em * np.sin(l) + 0.5 * (1.0 - em * em))
    grow = 0.5 * r * np.exp(l * (s - 1.0))  # (1 - v) e^{ls} / 2
    decay = 0.5 * (1.0 + v) * np.exp(-l * s)  # (1 + v) e^{-ls} / 2
    sn, cs = np.sin(l * s), np.cos(l * s)
    phi = sn + v * cs + grow - decay
    dphi = l * (cs - v * sn + grow + decay)
    Phi = (grow + decay - cs + v * sn) / l  # cosh - v sinh = grow + decay
    return phi, dphi, Phi


# ----------------------------------------------------------------------------------------
# quadrature


class Grid:
    """Composite Gauss-Legendre grid with a spectral cumulative-integration operator."""

    def __init__(self, Q: int, panels: int = 1):
        if Q % panels:
            raise ValueError("Q must be a multiple of panels")
        m = Q // panels
        x, wx = legendre.leggauss(m)
        V = legendre.legvander(x, m - 1)  # V[k, j] = P_j(x_k)
        Vint = legendre.legvander(x, m)  # degree m after integration
        integ = np.column_stack(
            [legendre.legint(np.eye(m)[j], lbnd=-1.0) for j in range(m)]
        )  # (m + 1, m): Legendre coefficients of int_{-1}^x P_j
        Lref = Vint @ integ @ np.linalg.inv(V)  # samples -> int_{-1}^{x_k}
        edges = np.linspace(0.0, 1.0, panels + 1)
        h = np.diff(edges)
        self.s = (edges[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)).ravel()
        self.w = (0.5 * h[:, None] * wx[None, :]).ravel()
        # block lower-triangular operator on the whole grid: L @ f = int_0^{s_k} f
        L = np.zeros((Q, Q))
        for p in range(panels):
            rows = slice(p * m, (p + 1) * m)
            L[rows, rows] = 0.5 * h[p] * Lref
            for q in range(p):
                L[rows, q * m : (q + 1) * m] = 0.5 * h[q] * wx[None, :]
        self.L = L
        self.LT = np.ascontiguousarray(L.T)

    def cumint(self, f: np.ndarray) -> np.ndarray:
        """int_0^{s_k} f along the last axis."""
        return f @ self.LT


# ----------------------------------------------------------------------------------------
# the model


class Model:
    """Galerkin model of docs/MODEL.md (Sec. 3) on a grid; rhs(t, y) for solve_ivp (real or
    complex y)."""

    def __init__(
        self, pipe: Pipe, field: Field, pattern: Pattern, U: float, modes=4, Q=32, panels=1
    ):
        self.pipe, self.field, self.pattern, self.U = pipe, field, pattern, float(U)
        self.N = modes
        self.grid = g = Grid(Q, panels)
        self.l = cantilever_roots(modes)
        self.phi, self.dphi, self.Phi = basis(self.l, g.s)
        self.phi1 = basis(self.l, np.array([1.0]))[0][:, 0]
        mat = material(pipe, pattern, g.s)
        self.J, self.mu, self.T, self.lam = mat.J, mat.mu, mat.T, mat.lam
        self.wmu = g.w * self.mu
        self.phiw = self.phi * g.w
        self.K = (self.dphi * (g.w * self.J)) @ self.dphi.T
        self.D = pipe.alpha * (self.dphi * g.w) @ self.dphi.T
        self.cor = 2.0 * self.U * math.sqrt(pipe.beta)
        self.nfev = 0
        # stress points: s = 0, the Gauss nodes, s = 1
        self.s_sig = np.concatenate([[0.0], g.s, [1.0]])
        self.dphi_sig = basis(self.l, self.s_sig)[1]
        self.J_sig = material(pipe, pattern, self.s_sig).J

    def parts(self, y):
        """M(p) and the remaining terms r = q + g + D p' + K p + f."""
        N, g = self.N, self.grid
        p, pd = y[:N], y[N:]
        th = p @ self.phi
        tht = pd @ self.phi
        th1 = p @ self.phi1
        co, si = np.cos(th), np.sin(th)
        C = g.cumint(self.phi * co)
        S = g.cumint(self.phi * si)
        ab = g.cumint(np.stack([tht * tht * co, tht * tht * si]))
        a, b = ab[0], ab[1]
        M = (C * self.wmu) @ C.T + (S * self.wmu) @ S.T
        q = (S * self.wmu) @ a - (C * self.wmu) @ b
        gyr = self.cor * ((C * co + S * si) @ (g.w * tht))
        P, ang, gam = self.field.P, self.field.angle, self.pipe.gamma
        dens = gam * self.T * si + self.U**2 * np.sin(th1 - th) + P * self.lam * np.sin(th - ang)
        f = self.phiw @ dens
        return M, q + gyr + self.D @ pd + self.K @ p + f

    def rhs(self, t, y):
        self.nfev += 1
        M, r = self.parts(y)
        return np.concatenate([y[self.N :], np.linalg.solve(M, -r)])

    def energy(self, y) -> float:
        """E of docs/MODEL.md, Sec. 6.3 (conserved for U = 0, alpha = 0, field parallel to the
        axis)."""
        N = self.N
        p, pd = y[:N], y[N:]
        M, _ = self.parts(y)
        th = p @ self.phi
        pot = self.grid.w @ (
            (self.pipe.gamma * self.T + self.field.P * self.lam) * (1.0 - np.cos(th))
        )
        return float(0.5 * pd @ M @ pd + 0.5 * p @ self.K @ p + pot)

    def linear_matrices(self):
        """Mbar, Gbar + D, K + K_gamma + K_U + K_m of docs/MODEL.md, Sec. 4.1."""
        w, phi, Phi = self.grid.w, self.phi, self.Phi

        def gram(a, b, weight):
            return (a * (w * weight)) @ b.T

        one = np.ones_like(w)
        Mbar = gram(Phi, Phi, self.mu)
        Gbar = 2.0 * self.U * math.sqrt(self.pipe.beta) * gram(Phi, phi, one)  # [i,j]: Phi_i phi_j
        Kg = self.pipe.gamma * gram(phi, phi, self.T)
        KU = self.U**2 * (np.outer(phi @ w, self.phi1) - gram(phi, phi, one))
        Km = self.field.P * math.cos(self.field.angle) * gram(phi, phi, self.lam)
        return Mbar, Gbar + self.D, self.K + Kg + KU + Km

    # observables on samples Y (rows are states)
    def figures(self, Y):
        N = self.N
        th = Y[:, :N] @ self.phi
        tip = Y[:, :N] @ self.phi1
        eta = np.sin(th) @ self.grid.w
        zeta = np.cos(th) @ self.grid.w - 1.0
        sig = self.J_sig * (Y[:, :N] @ self.dphi_sig) + self.pipe.alpha * (Y[:, N:] @ self.dphi_sig)
        return tip, eta, zeta, sig


# ----------------------------------------------------------------------------------------
# steady state


def _fourier_extrema(x, factor=16):
    """max, min along axis 0 of periodic samples, by zero-padded FFT interpolation."""
    n = x.shape[0]
    fine = np.fft.irfft(np.fft.rfft(x, axis=0), n=factor * n, axis=0) * factor
    return fine.max(axis=0), fine.min(axis=0)


def reference_steady_state(
    pipe,
    field,
    pattern,
    U,
    modes=4,
    rtol=1e-8,
    atol=1e-10,
    Q=32,
    *,
    panels=1,
    tol=1e-6,
    min_cycles=6,
    chunk=1.0,
    chunk_cycles=3,
    t_max=2000.0,
    n_phase=256,
    start_deg=1.0,
):
    """Limit cycle from a 1 degree first-mode start; figures of one resolved period.

    Returns a dict with period, theta_tip_max_deg, theta_tip_min_deg, eta_tip_max/min,
    zeta_tip_max/min, sigma_max/min, wall_s, nfev, and as diagnostics status, t_sec (time of
    the section point), cycles, change (last two cycle changes), closure (relative mismatch of
    the state after one period) and sigma_max_fine, sigma_min_fine, s_sigma_max (the stress
    extrema over 2001 equally spaced s instead of the Gauss nodes).

    The motion is integrated in windows of `chunk` (tau) until two maxima are known, then of
    `chunk_cycles` periods, so that at most that much is integrated past the settling point.
    """
    t0 = time.perf_counter()
    m = Model(pipe, field, pattern, U, modes, Q, panels)
    N = modes
    c = m.phi1

    def ev_max(t, y):
        return c @ y[N:]

    ev_max.direction = -1.0

    def ev_min(t, y):
        return c @ y[N:]

    ev_min.direction = 1.0

    y = np.zeros(2 * N)
    y[0] = np.deg2rad(start_deg) / c[0]
    t = 0.0
    maxima = []  # (time, value, min since previous maximum, state)
    run_min = c @ y[:N]
    status = "not_settled"
    change = (math.nan, math.nan)
    while t < t_max and status == "not_settled":
        if len(maxima) >= 2:
            chunk = chunk_cycles * (maxima[-1][0] - maxima[-2][0])
        t1 = min(t + chunk, t_max)
        sol = solve_ivp(
            m.rhs,
            (t, t1),
            y,
            method="RK45",
            rtol=rtol,
            atol=atol,
            dense_output=True,
            events=(ev_max, ev_min),
        )
        if sol.status < 0:
            raise RuntimeError(sol.message)
        tm, ym = sol.t_events[0], sol.y_events[0]
        tn, yn = sol.t_events[1], sol.y_events[1]
        # merge the events of this chunk in time order
        evs = sorted(
            [(tt, 0, yy) for tt, yy in zip(tm, ym, strict=True)]
            + [(tt, 1, yy) for tt, yy in zip(tn, yn, strict=True)],
            key=lambda e: e[0],
        )
        for tt, kind, yy in evs:
            val = c @ yy[:N]
            if kind == 1:
                run_min = min(run_min, val)
                continue
            maxima.append((tt, val, run_min, yy.copy()))
            run_min = val
            k = len(maxima)
            if k <= max(min_cycles, 3):  # k maxima bound k - 1 complete cycles
                continue
            ch = [_cycle_change(maxima, k - 1), _cycle_change(maxima, k - 2)]
            if ch[0] < tol and ch[1] < tol:
                status = "periodic"
                change = tuple(ch)
                break
            if 0.5 * (maxima[-1][1] - maxima[-1][2]) < 1e-6 and all(
                maxima[-i][1] - maxima[-i][2] < maxima[-i - 1][1] - maxima[-i - 1][2]
                for i in range(1, 4)
            ):
                status = "decayed"
                break
        y, t = sol.y[:, -1], sol.t[-1]
    out = dict(status=status, cycles=len(maxima), change=change)
    if status != "periodic":
        out.update(wall_s=time.perf_counter() - t0, nfev=m.nfev)
        return out
    t_sec, _, _, y_sec = maxima[-1]
    T = maxima[-1][0] - maxima[-2][0]
    te = T * np.arange(n_phase + 1) / n_phase
    sol = solve_ivp(
        m.rhs, (0.0, T), y_sec, method="RK45", rtol=rtol, atol=atol, t_eval=te, dense_output=True
    )
    Y = sol.y.T
    scale = np.abs(Y).max(axis=0)
    closure = float(np.max(np.abs(Y[-1] - Y[0]) / scale))
    tip, eta, zeta, sig = m.figures(Y[:-1])
    (thx, thn), (ex, en), (zx, zn) = (_fourier_extrema(v) for v in (tip, eta, zeta))
    sx, sn = _fourier_extrema(sig)
    s_fine = np.linspace(0.0, 1.0, 2001)
    dphi_fine = basis(m.l, s_fine)[1]
    sig_fine = material(pipe, pattern, s_fine).J * (Y[:-1, :N] @ dphi_fine) + pipe.alpha * (
        Y[:-1, N:] @ dphi_fine
    )
    fx, fn = _fourier_extrema(sig_fine)
    out.update(
        period=float(T),
        theta_tip_max_deg=float(np.rad2deg(thx)),
        theta_tip_min_deg=float(np.rad2deg(thn)),
        eta_tip_max=float(ex),
        eta_tip_min=float(en),
        zeta_tip_max=float(zx),
        zeta_tip_min=float(zn),
        sigma_max=float(sx.max()),
        sigma_min=float(sn.min()),
        sigma_max_fine=float(fx.max()),
        sigma_min_fine=float(fn.min()),
        s_sigma_max=float(s_fine[np.argmax(fx)]),
        t_sec=float(t_sec),
        closure=closure,
        wall_s=time.perf_counter() - t0,
        nfev=m.nfev,
    )
    return out


def _cycle_change(maxima, k):
    """Relative change of (max, min, period) of the cycle ending at maximum k."""
    (t2, x2, n2, _), (t1, x1, n1, _), (t0, _, _, _) = maxima[k], maxima[k - 1], maxima[k - 2]
    amp = max(abs(x2), abs(n2), 1e-300)
    da = max(abs(x2 - x1), abs(n2 - n1)) / amp
    return max(da, abs((t2 - t1) - (t1 - t0)) / (t2 - t1))


# ----------------------------------------------------------------------------------------
# self-checks


def check_energy(P=0.0, n=None, Q=32, tau=20.0, rtol=1e-10):
    """U = 0, alpha = 0, 60 degree first-mode start: max |E(t) - E(0)| / E(0) over tau."""
    pipe = Pipe(alpha=0.0)
    m = Model(pipe, Field(P=P), Pattern(n), 0.0, 4, Q)
    y0 = np.zeros(8)
    y0[0] = np.deg2rad(60.0) / m.phi1[0]
    sol = solve_ivp(
        m.rhs,
        (0.0, tau),
        y0,
        method="RK45",
        rtol=rtol,
        atol=rtol * 1e-2,
        t_eval=np.linspace(0.0, tau, 401),
    )
    E = np.array([m.energy(yy) for yy in sol.y.T])
    return float(np.max(np.abs(E - E[0])) / E[0]), float(E[0])


def check_jacobian(U=12.0, P=40.0, n=5.0, Q=32):
    """Complex-step Jacobian of the rhs at rest against the linear matrices (max rel. error)."""
    m = Model(Pipe(), Field(P=P), Pattern(n), U, 4, Q)
    N = m.N
    h = 1e-30
    Jac = np.empty((2 * N, 2 * N))
    for k in range(2 * N):
        y = np.zeros(2 * N, dtype=complex)
        y[k] = 1j * h
        Jac[:, k] = m.rhs(0.0, y).imag / h
    Mbar, Cl, Kl = m.linear_matrices()
    lin = np.block(
        [
            [np.zeros((N, N)), np.eye(N)],
            [-np.linalg.solve(Mbar, Kl), -np.linalg.solve(Mbar, Cl)],
        ]
    )
    M0, _ = m.parts(np.zeros(2 * N))
    return (
        float(np.max(np.abs(Jac - lin)) / np.max(np.abs(lin))),
        float(np.max(np.abs(M0 - Mbar)) / np.max(np.abs(Mbar))),
    )


# ----------------------------------------------------------------------------------------

KEYS = (
    "period",
    "theta_tip_max_deg",
    "theta_tip_min_deg",
    "eta_tip_max",
    "eta_tip_min",
    "zeta_tip_max",
    "zeta_tip_min",
    "sigma_max",
    "sigma_min",
)


def compare(U, P, n, modes=4, rtol=1e-8, atol=1e-10, Q=32):
    """Table of hmspipe.steady.simulate against reference_steady_state for one case."""
    from hmspipe.params import Numerics
    from hmspipe.steady import simulate

    pipe, field, pattern = Pipe(), Field(P=P), Pattern(n)
    num = Numerics(modes=modes, rtol=rtol, atol=atol)
    simulate(pipe, field, pattern, num, U=U)  # numba compile / cache load
    h = simulate(pipe, field, pattern, num, U=U).summary()
    r = reference_steady_state(pipe, field, pattern, U, modes, rtol, atol, Q)
    print(
        f"U = {U:g}, P = {P:g}, pattern = {pattern.label}, modes = {modes}, "
        f"rtol = {rtol:g}, atol = {atol:g}"
    )
    print(f"hmspipe status {h['status']!r}, reference status {r['status']!r}")
    print(f"{'figure':<20}{'hmspipe':>20}{'reference':>20}{'rel. diff':>12}")
    for k in KEYS:
        a, b = h.get(k), r.get(k)
        if a is None or b is None:
            print(f"{k:<20}{a!s:>20}{b!s:>20}")
            continue
        d = abs(a - b) / max(abs(a), abs(b), 1e-300)
        print(f"{k:<20}{a:>20.10g}{b:>20.10g}{d:>12.2e}")
    for k in ("sigma_max_fine", "sigma_min_fine"):
        if k in r:
            d = abs(h[k[:9]] - r[k]) / abs(r[k])
            print(f"{k:<20}{'(2001 s points)':>20}{r[k]:>20.10g}{d:>12.2e}")
    print(f"{'wall_s':<20}{h['wall_s']:>20.3f}{r['wall_s']:>20.3f}")
    print(f"{'evaluations':<20}{h['evaluations']:>20d}{r['nfev']:>20d}")
    return h, r


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checks", action="store_true", help="run the self-checks too")
    ap.add_argument("--magnetic", action="store_true", help="also U = 14, P = 40, n = 5")
    a = ap.parse_args()
    if a.checks:
        for P, n in ((0.0, None), (40.0, 5.0)):
            dE, E0 = check_energy(P, n)
            print(
                f"P = {P:g}, n = {n}: energy drift (U = 0, alpha = 0, 60 deg, tau = 20, "
                f"rtol 1e-10) {dE:.2e} of E0 = {E0:.6g}"
            )
        for U, P, n in ((12.0, 0.0, None), (14.0, 40.0, 5.0)):
            jerr, merr = check_jacobian(U, P, n)
            print(
                f"U = {U:g}, P = {P:g}, n = {n}: Jacobian at rest vs linear matrices "
                f"{jerr:.2e}, M(0) vs Mbar {merr:.2e}"
            )
    compare(12.0, 0.0, None)
    if a.magnetic:
        compare(14.0, 40.0, 5.0)


if __name__ == "__main__":
    main()
