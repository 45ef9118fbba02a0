"""Small dense LU factorizations with partial pivoting, in numba and without allocation:
real, and complex on split real and imaginary arrays (as RADAU5's DEC/SOL and DECC/SOLC),
since scipy's lu_factor is not available in numba. Radau IIA (radau5) solves its real and
complex Newton systems with them, and the implicit monodromy (orbit_kernels) its stage
equations."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def lu_real(a, ip):
    """LU of the square a in place (unit lower L below the diagonal), row pivots in ip (as
    floats); False if a pivot is exactly zero."""
    n = a.shape[0]
    for k in range(n):
        p = k
        amax = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > amax:
                amax = abs(a[i, k])
                p = i
        ip[k] = p
        if amax == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
        for i in range(k + 1, n):
            lik = a[i, k]
            if lik != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= lik * a[k, j]
    return True


@njit(cache=True)
def solve_real(a, ip, b):
    """b <- a^-1 b from lu_real."""
    n = a.shape[0]
    for k in range(n):
        p = int(ip[k])
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= a[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * b[j]
        b[i] = acc / a[i, i]


@njit(cache=True)
def solve_real_columns(a, ip, X):
    """X <- a^-1 X for every column of X at once, from lu_real: a row operation runs along
    the columns (contiguous) and vectorizes, where solve_real would go column by column."""
    n, m = a.shape[0], X.shape[1]
    for k in range(n):
        p = int(ip[k])
        if p != k:
            for c in range(m):
                tmp = X[k, c]
                X[k, c] = X[p, c]
                X[p, c] = tmp
    for i in range(n):
        for j in range(i):
            lij = a[i, j]
            if lij != 0.0:
                for c in range(m):
                    X[i, c] -= lij * X[j, c]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            uij = a[i, j]
            if uij != 0.0:
                for c in range(m):
                    X[i, c] -= uij * X[j, c]
        inv = 1.0 / a[i, i]
        for c in range(m):
            X[i, c] *= inv


@njit(cache=True)
def lu_complex(ar, ai, ip):
    """LU of the complex matrix ar + i ai in place (pivot by |re| + |im|, as DECC)."""
    n = ar.shape[0]
    for k in range(n):
        p = k
        amax = abs(ar[k, k]) + abs(ai[k, k])
        for i in range(k + 1, n):
            v = abs(ar[i, k]) + abs(ai[i, k])
            if v > amax:
                amax = v
                p = i
        ip[k] = p
        if amax == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = ar[k, j]
                ar[k, j] = ar[p, j]
                ar[p, j] = tmp
                tmp = ai[k, j]
                ai[k, j] = ai[p, j]
                ai[p, j] = tmp
        # 1 / (pr + i pi)
        pr, pi = ar[k, k], ai[k, k]
        den = pr * pr + pi * pi
        qr, qi = pr / den, -pi / den
        for i in range(k + 1, n):
            xr, xi = ar[i, k], ai[i, k]
            ar[i, k] = xr * qr - xi * qi
            ai[i, k] = xr * qi + xi * qr
        for i in range(k + 1, n):
            lr, li = ar[i, k], ai[i, k]
            if lr != 0.0 or li != 0.0:
                for j in range(k + 1, n):
                    ur, ui = ar[k, j], ai[k, j]
                    ar[i, j] -= lr * ur - li * ui
                    ai[i, j] -= lr * ui + li * ur
    return True


@njit(cache=True)
def solve_complex(ar, ai, ip, br, bi):
    """br + i bi <- (ar + i ai)^-1 (br + i bi) from lu_complex."""
    n = ar.shape[0]
    for k in range(n):
        p = int(ip[k])
        if p != k:
            tmp = br[k]
            br[k] = br[p]
            br[p] = tmp
            tmp = bi[k]
            bi[k] = bi[p]
            bi[p] = tmp
    for i in range(n):
        sr, si = br[i], bi[i]
        for j in range(i):
            lr, li = ar[i, j], ai[i, j]
            sr -= lr * br[j] - li * bi[j]
            si -= lr * bi[j] + li * br[j]
        br[i], bi[i] = sr, si
    for i in range(n - 1, -1, -1):
        sr, si = br[i], bi[i]
        for j in range(i + 1, n):
            ur, ui = ar[i, j], ai[i, j]
            sr -= ur * br[j] - ui * bi[j]
            si -= ur * bi[j] + ui * br[j]
        dr, di = ar[i, i], ai[i, i]
        den = dr * dr + di * di
        br[i] = (sr * dr + si * di) / den
        bi[i] = (si * dr - sr * di) / den
