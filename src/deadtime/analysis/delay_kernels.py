"""The crossing scan of a predictor loop, compiled: one candidate per call.

For F = A0 + A1·e^{−θm s} + B0·e^{−θ s} the frequencies where |A| = |B|,
A = A0 + A1·e^{−jωθm}, B = B0, are not the roots of a polynomial: |A| ripples
with period 2π/θm. The scan (``docs/structures.md`` §7) walks a fixed log
ladder (100 points per decade from 1e-6 rad/s) up to the candidate's ω_K,
above which |A| > |B| (the tail bound). |A| lies in [|A0| − |A1|, |A0| + |A1|],
so a crossing needs ||A0| − |B0|| ≤ |A1|: only the ladder cells near that band
(within ``margin``·|A1|, and their neighbours) are walked in fine steps
π/(32 θm) that follow the ripple; every sign change of log|A| − log|B| between
consecutive points is refined by the Illinois method.

Everything depends on the candidate alone (its coefficients, θm and ω_K), so
its crossings are the same to the last bit alone or in any batch.

Written with explicit loops, not array expressions or slice assignments (numba
compiles a broadcasting setitem with its shape-error formatting, seconds each) and
with a merge sort of its own (numba's generic argsort costs seconds more): on a
fresh machine these kernels are compiled before a first ``tune`` can print its
result (benchmarks/README.md, "Cold start").
"""

from __future__ import annotations

import cmath
import math
from typing import Any

import numpy as np
from numba import njit

from deadtime.analysis.polynomial_roots import real_polynomial_roots
from deadtime.errors import DeadtimeError

# The fixed log ladder, 1e-6 to 1e12 rad/s (ω_K above it is refused by the caller).
LADDER = np.array([10.0 ** (k / 100.0) for k in range(-600, 1201)])  # the C library's pow
FINE_STEPS_PER_RIPPLE = 64  # a step of π/(32 θm): 64 points per period 2π/θm
# The fine point k·step has the phase ω·θm = k·2π/64: its cos and sin repeat with k
# and are read from these tables (see ``scan_crossings``).
_FINE_PHASES = np.arange(FINE_STEPS_PER_RIPPLE) * (2.0 * np.pi / FINE_STEPS_PER_RIPPLE)
# the C library's cos and sin (numpy's are SVML's on AVX-512 CPUs: other bits)
FINE_COS = np.array([math.cos(p) for p in _FINE_PHASES.tolist()])
FINE_SIN = np.array([math.sin(p) for p in _FINE_PHASES.tolist()])
# |g(tabled) − g(libm)| ≤ 32ε(1 + ω·θm)·S at a fine point (the phase computed as
# fl(fl(step·k)·θm) is within 4.4ε·ω·θm of k·2π/64, both trig values within an ulp;
# S = (|Re A0| + |Im A0| + |Re A1| + |Im A1|)² + |B0|²): a point whose tabled g is
# within this many ε(1 + ω·θm)·S of zero is recomputed with libm (8× that bound).
_TABLE_GUARD = 256.0 * np.finfo(np.float64).eps
_ILLINOIS_STEPS = 30
_ILLINOIS_TOL = 1e-12
# Fine scan steps walked at most (a crossing scan up to ω_K with model delay θm may
# walk up to ω_K·θm·FINE_STEPS_PER_RIPPLE/2π of them).
MAX_SCAN_POINTS = 3_000_000
# Crossing delays walked at most (a crossover at ω gives horizon·ω/2π of them).
MAX_CROSSING_DELAYS = 100_000


@njit(cache=True)
def _at_jw(p, w):  # type: ignore[no-untyped-def]
    """p(jω) = Σ c_2i (−ω²)^i + jω Σ c_2i+1 (−ω²)^i: two real Horner passes."""
    x = -w * w
    re = 0.0
    im = 0.0
    top = p.shape[0] - 1
    for k in range(top - (top % 2), -1, -2):
        re = re * x + p[k]
    for k in range(top - ((top + 1) % 2), 0, -2):
        im = im * x + p[k]
    return re, im * w


@njit(cache=True)
def _parts(a0, a1, b0, model_delay, w):  # type: ignore[no-untyped-def]
    """A(jω) = A0 + A1·e^{−jωθm} and B(jω) = B0, as (re, im) pairs."""
    r0, i0 = _at_jw(a0, w)
    r1, i1 = _at_jw(a1, w)
    c, sn = math.cos(w * model_delay), -math.sin(w * model_delay)
    rb, ib = _at_jw(b0, w)
    return r0 + (r1 * c - i1 * sn), i0 + (r1 * sn + i1 * c), rb, ib


@njit(cache=True, error_model="numpy")
def _log_ratio(a0, a1, b0, model_delay, w):  # type: ignore[no-untyped-def]
    """log|A(jω)| − log|B(jω)|."""
    ra, ia, rb, ib = _parts(a0, a1, b0, model_delay, w)
    return 0.5 * (np.log(ra * ra + ia * ia) - np.log(rb * rb + ib * ib))


@njit(cache=True, error_model="numpy")
def _illinois(a0, a1, b0, model_delay, left, right, f_left, f_right):  # type: ignore[no-untyped-def]
    """The root in [left, right] (f changes sign): regula falsi with the Illinois
    modification (an end kept twice in a row has its value halved)."""
    x = 0.5 * (left + right)
    kept_left_last = False
    kept_right_last = False
    for _ in range(_ILLINOIS_STEPS):
        x = (left * f_right - right * f_left) / (f_right - f_left)
        fx = _log_ratio(a0, a1, b0, model_delay, x)
        if abs(fx) <= _ILLINOIS_TOL:
            break
        moves_left = np.sign(fx) == np.sign(f_left)  # x replaces the left end
        if moves_left:
            if kept_right_last:
                f_right = 0.5 * f_right
            left, f_left = x, fx
        else:
            if kept_left_last:
                f_left = 0.5 * f_left
            right, f_right = x, fx
        kept_right_last, kept_left_last = moves_left, not moves_left
    return x


@njit(cache=True)
def _no_crossing_below(a0, a1, b0, model_delay, w):  # type: ignore[no-untyped-def]
    """True when |A(jω)| < |B(jω)| on all of [0, w], by bounds that grow (or shrink)
    monotonically with w: |A| ≤ |A0 + A1| + |A1|·|1 − e^{−jωθm}| ≤ Σ|c_k|w^k +
    θm·w·Σ|a1_k|w^k (c = A0 + A1), and |B| ≥ |b_0| − Σ_{k≥1}|b_k|w^k."""
    upper = 0.0
    power = 1.0
    for k in range(max(a0.shape[0], a1.shape[0])):
        c0 = a0[k] if k < a0.shape[0] else 0.0
        c1 = a1[k] if k < a1.shape[0] else 0.0
        upper += (abs(c0 + c1) + model_delay * w * abs(c1)) * power
        power *= w
    lower = abs(b0[0])
    power = w
    for k in range(1, b0.shape[0]):
        lower -= abs(b0[k]) * power
        power *= w
    return upper < lower


@njit(cache=True)
def fine_scan_points(w_k, model_delay):  # type: ignore[no-untyped-def]
    """The most fine points a crossing scan up to ω_K walks (ω_K·θm·64/2π)."""
    return w_k * model_delay * FINE_STEPS_PER_RIPPLE / (2.0 * math.pi)


@njit(cache=True)
def within_reach(w_k, model_delay, ladder):  # type: ignore[no-untyped-def]
    """Whether a crossing scan up to ω_K fits the ladder and MAX_SCAN_POINTS."""
    return 0.0 <= w_k < ladder[-1] and fine_scan_points(w_k, model_delay) <= MAX_SCAN_POINTS


@njit(cache=True, error_model="numpy")
def _scan_points(a0, a1, b0, model_delay, w_k, ladder, margin):  # type: ignore[no-untyped-def]
    """The points walked: the flagged ladder cells' ends and the fine steps inside,
    from the last ladder point below which no crossing can be (with integral action
    A(0) = 0 < |B(0)|: usually several decades of the ladder) up to ω_K; and each
    point's fine step index k (the point is k·step), −1 for a ladder point."""
    # log points below ω_K, then ω_K itself: np.searchsorted(ladder, w_k) by hand (numba's
    # compiles comparators for every dtype, ~0.8 s on a fresh machine); NaN sorts last
    top = ladder.shape[0]
    n_log = 0 if w_k == w_k else top
    while n_log < top:
        mid = (n_log + top) // 2
        if ladder[mid] < w_k:
            n_log = mid + 1
        else:
            top = mid
    first = 0  # the bounds are monotone in ω: bisect for the last ladder point they clear
    top = n_log
    while first < top:
        mid = (first + top + 1) // 2
        if mid < n_log and _no_crossing_below(a0, a1, b0, model_delay, ladder[mid]):
            first = mid
        else:
            top = mid - 1
    n_log -= first
    coarse = np.empty(n_log + 1)
    for i in range(n_log):
        coarse[i] = ladder[first + i]
    coarse[n_log] = w_k
    size = coarse.shape[0]
    near = np.zeros(size, dtype=np.bool_)
    for i in range(size):
        r0, i0 = _at_jw(a0, coarse[i])
        r1, i1 = _at_jw(a1, coarse[i])
        rb, ib = _at_jw(b0, coarse[i])
        near[i] = (abs(math.sqrt(r0 * r0 + i0 * i0) - math.sqrt(rb * rb + ib * ib))
                   <= margin * math.sqrt(r1 * r1 + i1 * i1))
    flag = np.zeros(size, dtype=np.bool_)  # a point near the band, or beside one
    for i in range(size):
        flag[i] = near[i] or (i > 0 and near[i - 1]) or (i + 1 < size and near[i + 1])
    fine = model_delay > 0.0  # without a model delay |A| does not ripple
    step = math.pi / (0.5 * FINE_STEPS_PER_RIPPLE * model_delay) if fine else 1.0
    total = 0
    for c in range(size - 1):
        if flag[c] or flag[c + 1]:
            total += 2
            if fine:
                total += max(math.floor(coarse[c + 1] / step)
                             - math.ceil(coarse[c] / step) + 1, 0)
    points = np.empty(total)
    index = np.empty(total, dtype=np.int64)
    n = 0
    for c in range(size - 1):
        if not (flag[c] or flag[c + 1]):
            continue
        lo, hi = coarse[c], coarse[c + 1]
        if n == 0 or lo > points[n - 1]:
            points[n] = lo
            index[n] = -1
            n += 1
        if fine:
            for k in range(math.ceil(lo / step), math.floor(hi / step) + 1):
                w = step * k
                if w > points[n - 1] and w < hi:
                    points[n] = w
                    index[n] = k
                    n += 1
        points[n] = hi
        index[n] = -1
        n += 1
    return points[:n], index[:n]


@njit(cache=True, error_model="numpy")
def scan_crossings(a0, a1, b0, model_delay, w_k, ladder, margin):  # type: ignore[no-untyped-def]
    """(ω, arg(−A/B), direction) of every crossing of one candidate below ω_K.

    Only the sign of g = |A|² − |B|² at the points is used (the crossings are refined
    from libm values): at a fine point g uses the tabled cos and sin of its phase
    (libm's are 2/3 of a point's cost), and is recomputed with libm's where it is
    within the tables' error bound of zero, so every sign, and every crossing, is
    what libm's cos and sin give."""
    points, index = _scan_points(a0, a1, b0, model_delay, w_k, ladder, margin)
    g = np.empty(points.shape[0])  # |A|² − |B|²: the sign of log|A| − log|B|, no logs
    for i in range(points.shape[0]):
        w = points[i]
        k = index[i]
        if k < 0:
            ra, ia, rb, ib = _parts(a0, a1, b0, model_delay, w)
            g[i] = (ra * ra + ia * ia) - (rb * rb + ib * ib)
            continue
        r0, i0 = _at_jw(a0, w)
        r1, i1 = _at_jw(a1, w)
        rb, ib = _at_jw(b0, w)
        c, sn = FINE_COS[k % FINE_STEPS_PER_RIPPLE], -FINE_SIN[k % FINE_STEPS_PER_RIPPLE]
        ra, ia = r0 + (r1 * c - i1 * sn), i0 + (r1 * sn + i1 * c)
        value = (ra * ra + ia * ia) - (rb * rb + ib * ib)
        size = abs(r0) + abs(i0) + abs(r1) + abs(i1)
        if abs(value) <= _TABLE_GUARD * (1.0 + w * model_delay) * (size * size
                                                                    + rb * rb + ib * ib):
            ra, ia, rb, ib = _parts(a0, a1, b0, model_delay, w)
            value = (ra * ra + ia * ia) - (rb * rb + ib * ib)
        g[i] = value
    found = 0
    for i in range(points.shape[0] - 1):
        if np.sign(g[i]) * np.sign(g[i + 1]) < 0.0:
            found += 1
    w = np.empty(found)
    phase = np.empty(found)
    direction = np.empty(found, dtype=np.int64)
    j = 0
    for i in range(points.shape[0] - 1):
        if np.sign(g[i]) * np.sign(g[i + 1]) < 0.0:
            left, right = points[i], points[i + 1]
            f_left = _log_ratio(a0, a1, b0, model_delay, left)
            f_right = _log_ratio(a0, a1, b0, model_delay, right)
            if np.sign(f_left) * np.sign(f_right) < 0.0:
                root = _illinois(a0, a1, b0, model_delay, left, right, f_left, f_right)
            else:  # the logs round to a zero at an end: the root is there
                root = left if abs(f_left) <= abs(f_right) else right
            ra, ia, rb, ib = _parts(a0, a1, b0, model_delay, root)
            w[j] = root
            phase[j] = cmath.phase(-complex(ra, ia) / complex(rb, ib))
            direction[j] = 1 if g[i] < 0.0 else -1
            j += 1
    return w, phase, direction


@njit(cache=True)
def _horner_real(p, x):  # type: ignore[no-untyped-def]
    out = 0.0
    for k in range(p.shape[0] - 1, -1, -1):
        out = out * x + p[k]
    return out


@njit(cache=True)
def _slope(p, x):  # type: ignore[no-untyped-def]
    """p'(x) for real x."""
    out = 0.0
    for k in range(p.shape[0] - 1, 0, -1):
        out = out * x + k * p[k]
    return out


@njit(cache=True)
def single_delay_crossings(xs, p, q, g):  # type: ignore[no-untyped-def]
    """(ω, arg(−p/q), direction) where p(s) + q(s)·e^{−τs} has roots ±jω for some τ,
    from the roots xs of g(x) = |p(j√x)|² − |q(j√x)|²: its real positive roots."""
    keep = np.zeros(xs.shape[0], dtype=np.bool_)
    direction = np.zeros(xs.shape[0], dtype=np.int64)
    for i in range(xs.shape[0]):
        x = xs[i]
        scale = max(1.0, abs(x))
        if abs(x.imag) <= 1e-9 * scale and x.real > 1e-14 * scale:
            direction[i] = int(np.sign(_slope(g, x.real)))
            keep[i] = direction[i] != 0
    count = 0
    for i in range(xs.shape[0]):
        count += 1 if keep[i] else 0
    w = np.empty(count)
    phase = np.empty(count)
    out_direction = np.empty(count, dtype=np.int64)
    j = 0
    for i in range(xs.shape[0]):
        if keep[i]:
            w[j] = math.sqrt(xs[i].real)
            rp, ip = _at_jw(p, w[j])
            rq, iq = _at_jw(q, w[j])
            phase[j] = cmath.phase(-complex(rp, ip) / complex(rq, iq))
            out_direction[j] = direction[i]
            j += 1
    return w, phase, out_direction


@njit(cache=True)
def _crossing_indices(w, phase, horizon):  # type: ignore[no-untyped-def]
    """The k of the crossing delays (2πk − φ)/ω in [0, horizon] at frequency ω, phase φ:
    range(first, last + 1)."""
    return (0 if phase <= 0.0 else 1), math.floor((horizon * w + phase) / (2.0 * math.pi))


@njit(cache=True)
def _crossing_delay(k, w, phase):  # type: ignore[no-untyped-def]
    """The k-th crossing delay at frequency ω, phase φ: every caller computes it so."""
    return (2.0 * math.pi * k - phase) / w


@njit(cache=True)
def _stable_order(keys):  # type: ignore[no-untyped-def]
    """The permutation that sorts ``keys``, ties in their order: what
    np.argsort(kind="mergesort") gives (any stable sort gives the same), by bottom-up
    merges."""
    n = keys.shape[0]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[i] = i
    spare = np.empty(n, dtype=np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):
                # the right run's head goes first only when strictly smaller: stable
                if j < hi and (i >= mid or keys[order[j]] < keys[order[i]]):
                    spare[k] = order[j]
                    j += 1
                else:
                    spare[k] = order[i]
                    i += 1
        order, spare = spare, order
        width *= 2
    return order


@njit(cache=True)
def crossing_count(w, phase, horizon):  # type: ignore[no-untyped-def]
    """How many crossing delays θ = (2πk − φ)/ω lie in [0, horizon]."""
    total = 0
    for i in range(w.shape[0]):
        first, last = _crossing_indices(w[i], phase[i], horizon)
        total += max(last - first + 1, 0)
    return total


@njit(cache=True)
def crossing_delays(w, phase, direction, horizon):  # type: ignore[no-untyped-def]
    """Every crossing delay θ = (2πk − φ)/ω ≤ horizon, increasing (ties in the order of
    the frequencies): (delays, ω, directions); at most MAX_CROSSING_DELAYS."""
    total = crossing_count(w, phase, horizon)
    if total > MAX_CROSSING_DELAYS:
        raise ValueError("too many crossing delays")
    delays = np.empty(total)
    freq = np.empty(total)
    dirs = np.empty(total, dtype=np.int64)
    n = 0
    for i in range(w.shape[0]):
        first, last = _crossing_indices(w[i], phase[i], horizon)
        for k in range(first, last + 1):
            delays[n] = _crossing_delay(k, w[i], phase[i])
            freq[n] = w[i]
            dirs[n] = direction[i]
            n += 1
    order = _stable_order(delays)
    sorted_delays = np.empty(total)
    sorted_freq = np.empty(total)
    sorted_dirs = np.empty(total, dtype=np.int64)
    for j in range(total):
        sorted_delays[j] = delays[order[j]]
        sorted_freq[j] = freq[order[j]]
        sorted_dirs[j] = dirs[order[j]]
    return sorted_delays, sorted_freq, sorted_dirs


@njit(cache=True)
def walk_to(count, w, phase, direction, delay):  # type: ignore[no-untyped-def]
    """The root count at ``delay`` from the count at 0 and the crossings before it, and
    whether a crossing sits at ``delay`` itself (a root on the axis there); "on the
    axis" too when the crossings are too many to walk (a crossover far beyond any
    loop's bandwidth)."""
    if crossing_count(w, phase, delay) > MAX_CROSSING_DELAYS:
        return count, True
    delays, _, dirs = crossing_delays(w, phase, direction, delay)
    on_axis = False
    for k in range(delays.shape[0]):
        if delays[k] < delay:
            count += 2 * dirs[k]
        if abs(delays[k] - delay) <= 1e-12 * delay:
            on_axis = True
    return count, on_axis


@njit(cache=True)
def walked_share(count_at_zero, w, phase, direction, horizon, low, high):  # type: ignore[no-untyped-def]
    """The walk: the stable share of [low, high] (0 ≤ low ≤ high) and the roots at
    ``low``, from the count at θ = 0 and the crossing delays up to ``high`` (and up to
    ``horizon``: beyond it the last segment is taken to run on). The roots at low are
    the count at 0 walked through the delays in (0, low] (in any order: a sum of
    integers); the share sums the stable segments' lengths between the delays in
    (low, high), in increasing delay. For one delay (high ≤ low) the share is 1 when
    the loop is stable there and no crossing sits at it, else 0."""
    roots = count_at_zero
    inside = False
    n_in = 0
    for i in range(w.shape[0]):
        first, last = _crossing_indices(w[i], phase[i], horizon)
        for k in range(first, last + 1):
            delay = _crossing_delay(k, w[i], phase[i])
            if delay > high:
                break
            if delay <= low:
                roots += 2 * direction[i] if delay > 0.0 else 0
                inside |= delay == low
            elif delay < high:
                n_in += 1
    if high <= low:
        return (1.0 if roots == 0 and not inside else 0.0), roots
    delays = np.empty(n_in)
    dirs = np.empty(n_in, dtype=np.int64)
    n = 0
    for i in range(w.shape[0]):
        first, last = _crossing_indices(w[i], phase[i], horizon)
        for k in range(first, last + 1):
            delay = _crossing_delay(k, w[i], phase[i])
            if delay >= high:
                break
            if delay > low:
                delays[n] = delay
                dirs[n] = direction[i]
                n += 1
    order = _stable_order(delays)
    count = roots
    start = low
    stable = 0.0
    for j in order:
        if count == 0:
            stable += max(min(delays[j], high) - max(start, low), 0.0)
        count += 2 * dirs[j]
        start = delays[j]
    if count == 0:
        stable += max(high - max(start, low), 0.0)
    return stable / (high - low), roots


@njit(cache=True)
def nearest_stable(count_at_zero, w, phase, direction, horizon, low, high):  # type: ignore[no-untyped-def]
    """The distance from [low, high] to the nearest delay in [0, horizon] at which the
    loop is stable (inf: none; 0: part of the range is), from every crossing delay up
    to the horizon."""
    delays, _, dirs = crossing_delays(w, phase, direction, horizon)
    m = delays.shape[0]
    start = 0.0
    count = count_at_zero
    here = 0  # the crossings at θ = 0 do not change the count after 0
    while here < m and delays[here] <= 0.0:
        here += 1
    gap = np.inf
    for k in range(here, m + 1):
        end = delays[k] if k < m else horizon
        if count == 0 and end > start:
            if end <= low:
                gap = min(gap, low - end)
            elif start >= high:
                gap = min(gap, start - high)
            else:
                gap = 0.0
        if k < m:
            count += 2 * dirs[k]
            start = delays[k]
    return gap


@njit(cache=True)
def coverage_of(count_at_zero, w, phase, direction, horizon, low, high):  # type: ignore[no-untyped-def]
    """(stable share of [low, high], distance from it to the nearest stable delay in
    [0, horizon] when none of it is stable (inf: none; 0 otherwise), roots at ``low``)
    of one candidate (0 ≤ low ≤ high): ``walked_share``, and ``nearest_stable`` when
    the share is 0 (share 0, gap inf, roots −1 when the crossings are too many)."""
    if crossing_count(w, phase, horizon) > MAX_CROSSING_DELAYS:
        return 0.0, np.inf, -1
    share, roots = walked_share(count_at_zero, w, phase, direction, horizon, low, high)
    if share > 0.0:
        return share, 0.0, roots
    return share, nearest_stable(count_at_zero, w, phase, direction, horizon, low, high), roots


@njit(cache=True)
def _tail_ratio(w, radii, lead, bound):  # type: ignore[no-untyped-def]
    below = abs(lead)
    for r in radii:
        below *= w - r
    return _horner_real(bound, w) / below


@njit(cache=True)
def tail_frequency(radii, lead, bound, limit):  # type: ignore[no-untyped-def]
    """The first ω above 1.1·ρ (ρ = max radii) on a doubling ladder, then on 64 steps of
    the cell it falls in, where Σ bound_k ω^k / (|lead|·Π(ω − r_i)) < limit: a valid
    ω_K (``delay_stability._tail_start``); −1 when none is below 2^40·ρ."""
    rho = 0.0
    for r in radii:
        rho = max(rho, r)
    start = max(1.1 * rho, 1e-6)

    for k in range(41):
        top = start * 2.0 ** k
        if _tail_ratio(top, radii, lead, bound) < limit:
            if k == 0:
                return top
            bottom = start * 2.0 ** (k - 1)
            for j in range(65):
                w = bottom + (top - bottom) * (j / 64.0)
                if _tail_ratio(w, radii, lead, bound) < limit:
                    return w
            return top
    return -1.0


@njit(cache=True)
def _times_rows(p, c):  # type: ignore[no-untyped-def]
    """Every row of p (n, L) times the polynomial c (ascending powers)."""
    n, width = p.shape
    out = np.zeros((n, width + c.shape[0] - 1))
    for i in range(c.shape[0]):
        if c[i] != 0.0:
            for r in range(n):
                for k in range(width):
                    out[r, i + k] += c[i] * p[r, k]
    return out


@njit(cache=True)
def _plus_rows(p, q):  # type: ignore[no-untyped-def]
    """p + q row by row (n, L1) and (n, L2), ascending coefficients."""
    out = np.zeros((p.shape[0], max(p.shape[1], q.shape[1])))
    for r in range(p.shape[0]):
        for k in range(p.shape[1]):
            out[r, k] += p[r, k]
        for k in range(q.shape[1]):
            out[r, k] += q[r, k]
    return out


@njit(cache=True)
def _scaled_rows(p, c):  # type: ignore[no-untyped-def]
    """Row r of p (n, L) times the number c[r]."""
    out = np.empty(p.shape)
    for r in range(p.shape[0]):
        for k in range(p.shape[1]):
            out[r, k] = p[r, k] * c[r]
    return out


@njit(cache=True)
def loop_polynomials(h, kc1, kc2, dh, mden, mnum, den, num, fnum, fden):  # type: ignore[no-untyped-def]
    """A0, A1, B0 and the model loop's E0, E1 (ascending coefficients, one row per
    candidate) from the controller's numerators h (n, 3) over dH, the gains Kc1, Kc2,
    the model and plant polynomials and the prediction filter Fr = fnum/fden
    (``delay_stability.CharacteristicTerms``; Fr = 1 multiplies nothing)."""
    n = h.shape[0]
    dh_rows = np.zeros((n, dh.shape[0]))
    for r in range(n):
        for k in range(dh.shape[0]):
            dh_rows[r, k] = dh[k]
    h_nm = _times_rows(h, mnum)
    kc1_dh_nm = _scaled_rows(_times_rows(dh_rows, mnum), kc1)
    e0 = _plus_rows(_plus_rows(_times_rows(dh_rows, mden), h_nm), kc1_dh_nm)
    h_dm = _times_rows(h, mden)
    if fnum.shape[0] > 1 or fden.shape[0] > 1:  # yf = ym + Fr·(y − ymd)
        e0 = _times_rows(e0, fden)
        h_nm = _times_rows(h_nm, fnum)
        h_dm = _times_rows(h_dm, fnum)
    kc2_e0 = _scaled_rows(e0, kc2)
    e1 = np.empty(h_nm.shape)  # −h·Nm
    for r in range(n):
        for k in range(h_nm.shape[1]):
            e1[r, k] = -h_nm[r, k]
    return (_times_rows(e0, den), _times_rows(e1, den),
            _times_rows(_plus_rows(h_dm, kc2_e0), num), e0, e1)


@njit(cache=True)
def _degree_of(p):  # type: ignore[no-untyped-def]
    """The degree of p (ascending; −1 for the zero polynomial)."""
    for k in range(p.shape[0] - 1, -1, -1):
        if p[k] != 0.0:
            return k
    return -1


@njit(cache=True)
def polynomial_sum(p, q):  # type: ignore[no-untyped-def]
    """p + q, ascending coefficients of any lengths."""
    out = np.zeros(max(p.shape[0], q.shape[0]))
    for k in range(p.shape[0]):
        out[k] += p[k]
    for k in range(q.shape[0]):
        out[k] += q[k]
    return out


@njit(cache=True)
def _squared_magnitude(p):  # type: ignore[no-untyped-def]
    """|p(jω)|² as a polynomial in x = ω² (ascending), p real (ascending)."""
    width = p.shape[0]
    product = np.zeros(2 * width - 1)
    for k in range(width):
        for i in range(width):
            product[k + i] += p[k] * (p[i] * (-1.0) ** i)  # p(s)·p(−s): even powers only
    even = np.zeros(width)
    for i in range(width):
        even[i] = product[2 * i] * (-1.0) ** i
    return even


@njit(cache=True)
def pair_crossings(p, q):  # type: ignore[no-untyped-def]
    """(ω, arg(−p/q), direction) where p(s) + q(s)·e^{−τs} has roots ±jω for some τ: the
    positive roots x = ω² of |p(j√x)|² − |q(j√x)|², a polynomial, exactly."""
    width = max(p.shape[0], q.shape[0])
    pp, qq = np.zeros(width), np.zeros(width)
    # element by element: a slice assignment compiles its shape-mismatch message
    # (numba's string formatting, ~3 s on a fresh machine)
    for k in range(p.shape[0]):
        pp[k] = p[k]
    for k in range(q.shape[0]):
        qq[k] = q[k]
    mag_p, mag_q = _squared_magnitude(pp), _squared_magnitude(qq)
    g = np.empty(width)
    for k in range(width):
        g[k] = mag_p[k] - mag_q[k]
    return single_delay_crossings(real_polynomial_roots(g), pp, qq, g)


@njit(cache=True)
def right_half_plane_roots(p):  # type: ignore[no-untyped-def]
    """(roots of the polynomial p with Re > 0, whether one is on the imaginary axis)."""
    if _degree_of(p) < 0:
        return 0, True
    roots = real_polynomial_roots(p)
    scale = 1.0
    for r in roots:
        scale = max(scale, abs(r))
    count = 0
    on_axis = False
    for r in roots:
        count += 1 if r.real > 1e-9 * scale else 0
        on_axis |= abs(r.real) <= 1e-9 * scale
    return count, on_axis


@njit(cache=True)
def swept_count(p, q, delay, divide_by_s):  # type: ignore[no-untyped-def]
    """Right-half-plane roots of p(s) + q(s)·e^{−delay·s} (of it over s when
    ``divide_by_s``: its root at 0 by construction taken out), and whether one is on the
    axis: the polynomial's count at delay 0 walked through the crossings in the delay."""
    at_zero = polynomial_sum(p, q)
    if divide_by_s:
        at_zero = at_zero[1:]
    count, on_axis = right_half_plane_roots(at_zero)
    if on_axis or _degree_of(q) < 0 or delay == 0.0:
        return count, on_axis
    w, phase, direction = pair_crossings(p, q)
    if w.shape[0] == 0:
        return count, on_axis
    return walk_to(count, w, phase, direction, delay)


@njit(cache=True)
def tail_start(principal, bound, limit):  # type: ignore[no-untyped-def]
    """ω_K (see ``tail_frequency``) and the principal polynomial's roots."""
    roots = real_polynomial_roots(principal)
    radii = np.empty(roots.shape[0])
    for i in range(roots.shape[0]):
        radii[i] = abs(roots[i])
    return tail_frequency(radii, principal[max(_degree_of(principal), 0)], bound, limit), roots


@njit(cache=True, error_model="numpy")
def loop_coverage(a0, a1, b0, model_delay, predictor, ladder, margin,  # type: ignore[no-untyped-def]
                  tail_limit, horizon, low, high, fixed_roots):
    """(stable share of [low, high], gap, roots at low; see ``coverage_of``) of one
    candidate's F = A0 + A1·e^{−θm s} + B0·e^{−θ s}, everything in one compiled call;
    share 0, gap inf and roots −1 when it is neutral, has a root on the axis at θ = 0
    or needs a scan beyond the ladder. ``fixed_roots``: right-half-plane roots F has
    at every θ that the loop does not (a split predictor's cancelled model poles)."""
    degree = _degree_of(a0)
    if not (degree > _degree_of(a1) and degree > _degree_of(b0)):
        return 0.0, np.inf, -1
    # bool(0), not False: numba types a literal False apart, and would compile
    # swept_count a second time for it (seconds on a fresh machine)
    count, on_axis = swept_count(polynomial_sum(a0, b0), a1, model_delay, bool(0))
    if on_axis:
        return 0.0, np.inf, -1
    count -= fixed_roots
    if _degree_of(b0) < 0:
        w, phase, direction = (np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))
    elif predictor:
        w_k = tail_start(a0, polynomial_sum(np.abs(a1), np.abs(b0)), tail_limit)[0]
        if not within_reach(w_k, model_delay, ladder):
            return 0.0, np.inf, -1
        w, phase, direction = scan_crossings(a0, a1, b0, model_delay, w_k, ladder, margin)
    else:
        w, phase, direction = pair_crossings(a0, b0)
    return coverage_of(count, w, phase, direction, horizon, low, high)


def predictor_crossings(a0: Any, a1: Any, b0: Any, model_delay: float, w_k: float,
                        margin: float) -> tuple[Any, Any, Any]:
    """``scan_crossings`` of one candidate's rows: (ω, arg(−A/B), direction) arrays."""
    if not within_reach(w_k, model_delay, LADDER):
        raise DeadtimeError(f"the loop's crossings reach up to ω_K = {w_k:.3g} rad/s, beyond "
                            "what the crossing scan walks (its gains are far too large for a "
                            "delay-stability interval)")
    return scan_crossings(np.ascontiguousarray(a0, dtype=np.float64),  # type: ignore[no-any-return]
                          np.ascontiguousarray(a1, dtype=np.float64),
                          np.ascontiguousarray(b0, dtype=np.float64),
                          float(model_delay), float(w_k), LADDER, float(margin))

