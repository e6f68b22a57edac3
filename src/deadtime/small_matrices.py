"""Products, exponentials and least squares of small matrices, in a fixed order of
operations (docs/campaigns.md, "Reproducible where").

Discretizations, realizations and fits work on matrices of a few rows or columns.
numpy's ``@`` and scipy's ``expm`` and ``lstsq`` hand them to the BLAS and LAPACK,
whose kernels are chosen for the CPU (OpenBLAS's for Haswell, SkylakeX, Zen …) and
sum in orders of their own: the last bits of a result, and of every search decided
by it, then depend on the machine. These loops are compiled by numba without
fast-math, so each sum runs in the written order, the same on every machine — and
at these sizes they cost less than a BLAS call.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TAYLOR_TERMS = 20  # with the scaled norm ≤ 1/2 the remainder is below 1e-26


@njit(cache=True)
def dot(p, q):  # type: ignore[no-untyped-def]
    """Σ p_i q_i, left to right."""
    out = 0.0
    for i in range(p.shape[0]):
        out += p[i] * q[i]
    return out


@njit(cache=True)
def matmul(p, q):  # type: ignore[no-untyped-def]
    """p @ q for 2-D p (n, k) and q (k, m)."""
    n, k, m = p.shape[0], p.shape[1], q.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for r in range(k):
            pir = p[i, r]
            for j in range(m):
                out[i, j] += pir * q[r, j]
    return out


@njit(cache=True)
def matvec(p, v):  # type: ignore[no-untyped-def]
    """p @ v for 2-D p (n, k) and 1-D v (k,)."""
    out = np.zeros(p.shape[0])
    for i in range(p.shape[0]):
        s = 0.0
        for j in range(p.shape[1]):
            s += p[i, j] * v[j]
        out[i] = s
    return out


@njit(cache=True)
def vecmat(v, p):  # type: ignore[no-untyped-def]
    """v @ p for 1-D v (n,) and 2-D p (n, m)."""
    out = np.zeros(p.shape[1])
    for j in range(p.shape[1]):
        s = 0.0
        for i in range(p.shape[0]):
            s += v[i] * p[i, j]
        out[j] = s
    return out


@njit(cache=True)
def expm(m):  # type: ignore[no-untyped-def]
    """e^M for a small matrix: Taylor series of M/2^s (‖M/2^s‖∞ ≤ 1/2), squared s times."""
    n = m.shape[0]
    norm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(m[i, j])
        norm = max(norm, row)
    s = 0
    while norm > 0.5:
        norm *= 0.5
        s += 1
    # element by element, not array expressions: the same operations, and numba
    # compiles loops in a fraction of the time its array-expression machinery takes
    scale = 2.0 ** s
    x = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            x[i, j] = m[i, j] / scale
    out = np.eye(n)
    term = np.eye(n)
    for k in range(1, _TAYLOR_TERMS + 1):
        term = matmul(term, x)
        for i in range(n):
            for j in range(n):
                term[i, j] = term[i, j] / k
                out[i, j] = out[i, j] + term[i, j]
    for _ in range(s):
        out = matmul(out, out)
    return out


@njit(cache=True)
def zoh(a, b, h):  # type: ignore[no-untyped-def]
    """(e^{Ah}, ∫_0^h e^{As} ds B) from one exponential of [[A, B], [0, 0]]·h."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    for i in range(n):  # no slice assignment: it compiles numba's shape-error messages
        for j in range(n):
            aug[i, j] = a[i, j] * h
        aug[i, n] = b[i] * h
    e = expm(aug)
    phi = np.empty((n, n))
    gamma = np.empty(n)
    for i in range(n):
        for j in range(n):
            phi[i, j] = e[i, j]
        gamma[i] = e[i, n]
    return phi, gamma


@njit(cache=True)
def step_values(a, b, c, d, taus):  # type: ignore[no-untyped-def]
    """C·∫_0^τ e^{As} ds·B + D at each τ ≥ 0: a unit step's response τ after it."""
    out = np.empty(taus.shape[0])
    for k in range(taus.shape[0]):
        _, w = zoh(a, b, taus[k])
        out[k] = dot(c, w) + d
    return out


@njit(cache=True)
def lstsq(x, y, rcond):  # type: ignore[no-untyped-def]
    """The least-squares β of X β ≈ y (X (n, p), n ≥ p) by Householder QR with column
    pivoting; columns whose pivot is below rcond·(the largest) get β = 0 (for the
    numerically dependent columns a fit can meet: a response that is all zero)."""
    n, p = x.shape
    r = x.copy()
    rhs = y.copy()
    order = np.arange(p)
    rank = 0
    first = -1.0
    for k in range(p):
        best, where = -1.0, k  # the remaining column of largest norm
        for j in range(k, p):
            s = 0.0
            for i in range(k, n):
                s += r[i, j] * r[i, j]
            if s > best:
                best, where = s, j
        if where != k:
            for i in range(n):
                r[i, k], r[i, where] = r[i, where], r[i, k]
            order[k], order[where] = order[where], order[k]
        norm = np.sqrt(best)
        if first < 0.0:
            first = norm
        if norm <= rcond * first or norm == 0.0:
            break
        alpha = -norm if r[k, k] >= 0.0 else norm
        vnorm2 = 2.0 * norm * (norm + abs(r[k, k]))  # |x − αe₁|², without cancellation
        r[k, k] -= alpha
        if vnorm2 > 0.0:
            for j in range(k + 1, p):
                s = 0.0
                for i in range(k, n):
                    s += r[i, k] * r[i, j]
                f = 2.0 * s / vnorm2
                for i in range(k, n):
                    r[i, j] -= f * r[i, k]
            s = 0.0
            for i in range(k, n):
                s += r[i, k] * rhs[i]
            f = 2.0 * s / vnorm2
            for i in range(k, n):
                rhs[i] -= f * r[i, k]
        r[k, k] = alpha
        rank += 1
    beta = np.zeros(p)
    solved = np.zeros(p)
    for k in range(rank - 1, -1, -1):
        s = rhs[k]
        for j in range(k + 1, rank):
            s -= r[k, j] * solved[j]
        solved[k] = s / r[k, k]
    for k in range(rank):
        beta[order[k]] = solved[k]
    return beta


@njit(cache=True)
def symmetric_pinv(m, rcond):  # type: ignore[no-untyped-def]
    """The pseudo-inverse of a small symmetric matrix by cyclic Jacobi rotations
    (eigenvalues below rcond·the largest in magnitude count as zero)."""
    n = m.shape[0]
    a = m.copy()
    v = np.eye(n)
    for _sweep in range(100):
        off, diag = 0.0, 0.0
        for i in range(n):
            diag += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if off <= 1e-36 * diag:  # converged (quadratically: one sweep past 1e-18)
            break
        for p in range(n):
            for q in range(p + 1, n):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # A ← Jᵀ A J, columns then rows
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
    largest = 0.0
    for i in range(n):
        largest = max(largest, abs(a[i, i]))
    out = np.zeros((n, n))
    for k in range(n):
        if abs(a[k, k]) <= rcond * largest or a[k, k] == 0.0:
            continue
        inv = 1.0 / a[k, k]
        for i in range(n):
            for j in range(n):
                out[i, j] += v[i, k] * inv * v[j, k]
    return out

