"""Roots of small real polynomials in compiled code: the eigenvalues of the balanced
companion matrix by the Francis double-shift QR iteration.

The delay-stability check needs the roots of three polynomials of degree ~4–12
per candidate (``delay_kernels``). LAPACK through numba pays for workspace queries
and a complex copy (numba's real ``eigvals`` refuses complex results) at such
sizes; this is the same algorithm ``numpy.roots`` runs (balancing, then QR on the
upper Hessenberg companion matrix), without them.

References:
    B. N. Parlett, C. Reinsch, "Balancing a matrix for calculation of eigenvalues
    and eigenvectors", Numer. Math. 13 (1969) 293–304 (``_balance``).
    R. S. Martin, G. Peters, J. H. Wilkinson, "The QR algorithm for real Hessenberg
    matrices", Numer. Math. 14 (1970) 219–231 (EISPACK ``hqr``, ``_hessenberg_qr``;
    here as in Press et al., "Numerical Recipes", 2nd ed., §11.5–11.6).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_RADIX = 2.0
_MAX_ITERATIONS = 30  # per eigenvalue, as in EISPACK


@njit(cache=True)
def _balance(a):  # type: ignore[no-untyped-def]
    """Scale rows and columns by powers of two (a similarity) until their norms match."""
    n = a.shape[0]
    done = False
    while not done:
        done = True
        for i in range(n):
            c = 0.0
            r = 0.0
            for j in range(n):
                if j != i:
                    c += abs(a[j, i])
                    r += abs(a[i, j])
            if c == 0.0 or r == 0.0:
                continue
            g = r / _RADIX
            f = 1.0
            s = c + r
            while c < g:
                f *= _RADIX
                c *= _RADIX * _RADIX
            g = r * _RADIX
            while c > g:
                f /= _RADIX
                c /= _RADIX * _RADIX
            if (c + r) / f < 0.95 * s:
                done = False
                for j in range(n):
                    a[i, j] /= f
                for j in range(n):
                    a[j, i] *= f


@njit(cache=True)
def _hessenberg_qr(a, wr, wi):  # type: ignore[no-untyped-def]
    """Eigenvalues (wr + j·wi) of the upper Hessenberg matrix a (overwritten); False when
    an eigenvalue takes more than ``_MAX_ITERATIONS`` iterations."""
    n = a.shape[0]
    anorm = 0.0
    for i in range(n):
        for j in range(max(i - 1, 0), n):
            anorm += abs(a[i, j])
    nn = n - 1
    t = 0.0
    x = y = z = w = p = q = r = 0.0
    while nn >= 0:
        its = 0
        while True:
            # look for a single small subdiagonal element
            low = nn
            while low >= 1:
                s = abs(a[low - 1, low - 1]) + abs(a[low, low])
                if s == 0.0:
                    s = anorm
                if abs(a[low, low - 1]) + s == s:
                    a[low, low - 1] = 0.0
                    break
                low -= 1
            x = a[nn, nn]
            if low == nn:  # one root found
                wr[nn] = x + t
                wi[nn] = 0.0
                nn -= 1
                break
            y = a[nn - 1, nn - 1]
            w = a[nn, nn - 1] * a[nn - 1, nn]
            if low == nn - 1:  # two roots found
                p = 0.5 * (y - x)
                q = p * p + w
                z = math.sqrt(abs(q))
                x += t
                if q >= 0.0:  # a real pair
                    z = p + math.copysign(z, p)
                    wr[nn - 1] = wr[nn] = x + z
                    if z != 0.0:
                        wr[nn] = x - w / z
                    wi[nn - 1] = wi[nn] = 0.0
                else:  # a complex pair
                    wr[nn - 1] = wr[nn] = x + p
                    wi[nn - 1] = -z
                    wi[nn] = z
                nn -= 2
                break
            if its == _MAX_ITERATIONS:
                return False
            if its == 10 or its == 20:  # an exceptional shift
                t += x
                for i in range(nn + 1):
                    a[i, i] -= x
                s = abs(a[nn, nn - 1]) + abs(a[nn - 1, nn - 2])
                x = y = 0.75 * s
                w = -0.4375 * s * s
            its += 1
            # form the shift and look for two consecutive small subdiagonal elements
            m = nn - 2
            while m >= low:
                z = a[m, m]
                r = x - z
                s = y - z
                p = (r * s - w) / a[m + 1, m] + a[m, m + 1]
                q = a[m + 1, m + 1] - z - r - s
                r = a[m + 2, m + 1]
                s = abs(p) + abs(q) + abs(r)
                p /= s
                q /= s
                r /= s
                if m == low:
                    break
                u = abs(a[m, m - 1]) * (abs(q) + abs(r))
                v = abs(p) * (abs(a[m - 1, m - 1]) + abs(z) + abs(a[m + 1, m + 1]))
                if u + v == v:
                    break
                m -= 1
            for i in range(m + 2, nn + 1):
                a[i, i - 2] = 0.0
                if i != m + 2:
                    a[i, i - 3] = 0.0
            # the double QR step on rows low..nn and columns m..nn
            for k in range(m, nn):
                if k != m:
                    p = a[k, k - 1]
                    q = a[k + 1, k - 1]
                    r = a[k + 2, k - 1] if k != nn - 1 else 0.0
                    x = abs(p) + abs(q) + abs(r)
                    if x != 0.0:
                        p /= x
                        q /= x
                        r /= x
                s = math.copysign(math.sqrt(p * p + q * q + r * r), p)
                if s == 0.0:
                    continue
                if k == m:
                    if low != m:
                        a[k, k - 1] = -a[k, k - 1]
                else:
                    a[k, k - 1] = -s * x
                p += s
                x = p / s
                y = q / s
                z = r / s
                q /= p
                r /= p
                for j in range(k, nn + 1):  # row modification
                    p = a[k, j] + q * a[k + 1, j]
                    if k != nn - 1:
                        p += r * a[k + 2, j]
                        a[k + 2, j] -= p * z
                    a[k + 1, j] -= p * y
                    a[k, j] -= p * x
                for i in range(low, min(nn, k + 3) + 1):  # column modification
                    p = x * a[i, k] + y * a[i, k + 1]
                    if k != nn - 1:
                        p += z * a[i, k + 2]
                        a[i, k + 2] -= p * r
                    a[i, k + 1] -= p * q
                    a[i, k] -= p
    return True


@njit(cache=True)
def real_polynomial_roots(p):  # type: ignore[no-untyped-def]
    """The roots of the real polynomial p (ascending coefficients; trailing zeros, i.e.
    a lower degree, allowed), complex, in no particular order. Falls back to LAPACK
    in the rare case the QR iteration does not converge."""
    d = p.shape[0] - 1
    while d >= 0 and p[d] == 0.0:
        d -= 1
    if d <= 0:
        return np.zeros(0, dtype=np.complex128)
    a = np.zeros((d, d))
    for j in range(d):  # the companion matrix: −(monic coefficients) on the first row
        a[0, j] = -(p[d - 1 - j] / p[d])
    for i in range(1, d):
        a[i, i - 1] = 1.0
    _balance(a)
    wr = np.zeros(d)
    wi = np.zeros(d)
    roots = np.empty(d, dtype=np.complex128)
    if _hessenberg_qr(a.copy(), wr, wi):
        for i in range(d):
            roots[i] = complex(wr[i], wi[i])
        return roots
    return lapack_eigenvalues(a)


@njit(cache=True)
def lapack_eigenvalues(a):  # type: ignore[no-untyped-def]
    """The eigenvalues of a by LAPACK (numba calls scipy's)."""
    return np.linalg.eigvals(a.astype(np.complex128))

