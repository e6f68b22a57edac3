"""The exact set of true plant delays for which a closed loop is stable.

For every structure here (``docs/structures.md`` §7) the characteristic equation
in the true plant delay θ, with the controller and the predictor's model fixed,
is a quasi-polynomial

    F(s; θ) = A0(s) + A1(s)·e^{−θm s} + B0(s)·e^{−θ s} = A(s) + B(s)·e^{−θ s},

A0, A1, B0 polynomials, θm the model's delay; A and B do not depend on θ.
Roots cross the imaginary axis only at frequencies where |A(jω)| = |B(jω)|
(the gain crossovers of the loop, which do not move with θ), and then at the
delays θ = (2πk − arg(−A/B))/ω, k ∈ ℤ, θ ≥ 0. A pair of roots moves into the
right half-plane as θ grows through such a delay when d(|A| − |B|)/dω > 0 there,
out of it otherwise (Cooke & van den Driessche 1986). The number of
right-half-plane roots at one delay comes from the argument principle on the
exact-delay F (Stépán's formula for retarded quasi-polynomials,
N = deg A0/2 − Δ_{ω∈[0,∞)} arg F(jω)/π); walking the crossing delays from there
gives the count at every delay, hence the stability interval around the nominal
delay and how much of any delay range is stable.

The loop must be *retarded* (deg A0 larger than deg A1 and deg B0): with an
ideal derivative the plant and the model need relative degree ≥ 2 unless Kd = 0.
Otherwise the equation is neutral, the root count is not defined this way, and
``DeadtimeError`` says so (use the filtered derivative).

References:
    K. L. Cooke, P. van den Driessche, "On zeroes of some transcendental
    equations", Funkcialaj Ekvacioj 29 (1986) 77–90 (crossing directions).
    G. Stépán, "Retarded Dynamical Systems: Stability and Characteristic
    Functions", Longman 1989, §2 (the root-count formula).
    K. Gu, V. L. Kharitonov, J. Chen, "Stability of Time-Delay Systems",
    Birkhäuser 2003, §2.3 (single-delay crossing analysis).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from deadtime.analysis.delay_kernels import (
    coverage_of,
    crossing_delays,
    predictor_crossings,
    single_delay_crossings,
    tail_frequency,
    walk_to,
)
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures.base import KC1, KC2, KD, KI, KPY, Structure

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
Tail = tuple[float, ComplexArray]  # (ω_K, roots of the principal polynomial)
# Crossing frequencies of one candidate: ω, arg(−A/B) there, direction (+1: roots move
# into the right half-plane as the delay grows).
Frequencies = tuple[FloatArray, FloatArray, NDArray[np.int64]]
_NO_FREQUENCIES: Frequencies = (np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))

# Beyond ω_K the non-principal terms are below half the principal one (bound below).
_TAIL_RATIO = 0.5
# Phase steps on the argument-principle grid are refined until below this.
_MAX_PHASE_STEP = math.pi / 4
# The argument-principle grid starts this far below ω_K.
_DECADES_BELOW = 7
# Where ||A0| − |B0|| is within this many |A1| of zero, a predictor loop's crossing
# scan takes fine steps (a crossing needs it within one |A1|; the rest is margin).
_BAND_MARGIN = 2.0


@dataclass(frozen=True)
class Crossing:
    """A delay at which a pair of characteristic roots sits on the imaginary axis.

    Attributes:
        delay: the true plant delay θ [s].
        frequency: ω [rad/s] of the roots ±jω.
        direction: +1 when the pair moves into the right half-plane as θ grows
            through ``delay``, −1 when it moves out.
    """

    delay: float
    frequency: float
    direction: int


@dataclass(frozen=True)
class DelayMap:
    """Right-half-plane root counts as a function of the true delay: a count at one
    delay and every crossing delay up to a horizon."""

    reference_delay: float
    reference_count: int
    delays: FloatArray  # every crossing delay up to the horizon, increasing
    directions: NDArray[np.int64]  # +1 / −1 for each
    horizon: float

    @cached_property
    def segments(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """Segment starts (0, then every crossing delay) and the root count on each,
        from one sweep up and one down from the reference delay."""
        delays = np.concatenate(([0.0], self.delays))
        counts = np.cumsum(np.concatenate(([0], 2 * self.directions)))  # up to a constant
        here = int(np.searchsorted(delays, self.reference_delay, side="right")) - 1
        return delays, counts - counts[here] + self.reference_count

    def unstable_roots_at(self, delay: float) -> int:
        """Right-half-plane roots at a delay in [0, horizon] that is not a crossing."""
        starts, counts = self.segments
        return int(counts[int(np.searchsorted(starts, delay, side="right")) - 1])

    def stable_fraction(self, low: float, high: float) -> float:
        """The share of the delays in [low, high] (within the horizon) that are stable."""
        if high <= low:
            inside = bool(np.any(self.delays == low))
            return 1.0 if self.unstable_roots_at(low) == 0 and not inside else 0.0
        starts, counts = self.segments
        ends = np.append(starts[1:], max(self.horizon, high))
        overlap = np.clip(np.minimum(ends, high) - np.maximum(starts, low), 0.0, None)
        return float(overlap[counts == 0].sum() / (high - low))

    def gap_to_stable(self, low: float, high: float) -> float:
        """Distance from [low, high] to the nearest stable delay in [0, horizon] (inf:
        none; 0: part of the range is stable)."""
        starts, counts = self.segments
        ends = np.append(starts[1:], self.horizon)
        stable = (counts == 0) & (ends > starts)
        if not stable.any():
            return math.inf
        a, b = starts[stable], ends[stable]
        gaps = np.where(b <= low, low - b, np.where(a >= high, a - high, 0.0))
        return float(gaps.min())


@dataclass(frozen=True)
class StabilityInterval:
    """The delays θ for which the closed loop is stable, around the nominal delay.

    Attributes:
        nominal_delay: the plant's (nominal) delay θ0.
        lo, hi: the stable interval containing θ0 (``lo`` may be 0, ``hi`` inf
            when the loop never crosses); NaN when the loop is unstable at θ0.
        nominal_stable: no characteristic root in the closed right half-plane at θ0.
        unstable_roots: right-half-plane roots at θ0.
        crossings: every crossing delay up to ``horizon``, in increasing delay.
        horizon: the largest delay examined [s].
        model_loop_stable: the predictor's own loop (controller and model, with y
            held) has no pole in the closed right half-plane other than the
            integrator's; None without a predictor. It does not depend on θ.
    """

    nominal_delay: float
    lo: float
    hi: float
    nominal_stable: bool
    unstable_roots: int
    crossings: tuple[Crossing, ...]
    horizon: float
    model_loop_stable: bool | None

    @property
    def crossing_frequencies(self) -> tuple[float, ...]:
        """The distinct frequencies of the crossings (the loop's gain crossovers)."""
        return tuple(sorted({c.frequency for c in self.crossings}))

    @property
    def delay_map(self) -> DelayMap:
        return DelayMap(self.nominal_delay, self.unstable_roots,
                        np.array([c.delay for c in self.crossings]),
                        np.array([c.direction for c in self.crossings], dtype=np.int64),
                        self.horizon)

    def stable_fraction(self, low: float, high: float) -> float:
        """The share of the delays in [low, high] at which the loop is stable (1: all)."""
        if high < low:
            raise DeadtimeError(f"the delay range [{low:g}, {high:g}] is inverted")
        if high > self.horizon:
            raise DeadtimeError(f"the delay range ends at {high:g} s, beyond the horizon "
                                f"{self.horizon:g} s of this interval")
        return self.delay_map.stable_fraction(low, high)

    def covers(self, low: float, high: float) -> bool:
        """True when the loop is stable at every delay of [low, high]."""
        return bool(self.nominal_stable and self.lo < low and high < self.hi) or (
            high <= self.horizon and self.stable_fraction(low, high) == 1.0
            and not any(low <= c.delay <= high for c in self.crossings))

    def to_dict(self) -> dict[str, object]:
        return {"nominal_delay": self.nominal_delay, "lo": self.lo, "hi": self.hi,
                "nominal_stable": self.nominal_stable, "unstable_roots": self.unstable_roots,
                "model_loop_stable": self.model_loop_stable, "horizon": self.horizon,
                "crossings": [[c.delay, c.frequency, c.direction] for c in self.crossings]}


# ---------------------------------------------------------------------- polynomials
def _times(p: FloatArray, c: Sequence[float] | FloatArray) -> FloatArray:
    """Batch polynomials p (n, L) times a fixed polynomial c (ascending powers)."""
    c = np.asarray(c, dtype=float)
    out = np.zeros((p.shape[0], p.shape[1] + c.size - 1))
    for i, ci in enumerate(c):
        if ci:
            out[:, i:i + p.shape[1]] += ci * p
    return out


def _plus(*terms: FloatArray) -> FloatArray:
    width = max(t.shape[1] for t in terms)
    out = np.zeros((terms[0].shape[0], width))
    for t in terms:
        out[:, :t.shape[1]] += t
    return out


def _degree(p: FloatArray) -> NDArray[np.int64]:
    """Degree of each row (−1 for the zero polynomial)."""
    nonzero = p != 0.0
    last = p.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    return np.where(nonzero.any(axis=1), last, -1).astype(np.int64)


def _at(p: FloatArray, s: ComplexArray) -> ComplexArray:
    """p(s) for every row of p (n, L) and every point of s (M,) → (n, M), by Horner."""
    out = np.zeros((p.shape[0], s.size), dtype=complex)
    for k in range(p.shape[1] - 1, -1, -1):
        out = out * s[None, :] + p[:, k:k + 1]
    return out


class CharacteristicTerms:
    """A0, A1, B0 of a batch of candidates (ascending coefficients, one row each).

    With H = h/dH the feedback part of the law (kpy + ki/s + kd·D, D = s or
    N s/(s + N)), G = N/D, Gm = Nm/Dm (docs/structures.md §7):

        E  = dH·Dm + h·Nm·(1 − e^{−θm s}) + kc1·dH·Nm      (the model loop)
        A  = E·D,    B = (h·Dm + kc2·E0)·N,                 E0 = E without its delay term

    Without a predictor Nm = 0 and Dm = 1. A candidate without integral action
    has the factor s cancelled (it would be a spurious root at 0).
    """

    def __init__(self, plant: Plant, structure: Structure, gains: FloatArray,
                 model: Plant | None = None) -> None:
        law = structure.law(gains)
        kpy, ki, kd, kc1, kc2 = (law[:, c] for c in (KPY, KI, KD, KC1, KC2))
        n = law.shape[0]
        if structure.derivative == "ideal":
            h = np.stack([ki, kpy, kd], axis=1)
            dh: list[float] = [0.0, 1.0]
        else:
            nf = structure.filter_n
            h = np.stack([ki * nf, kpy * nf + ki, kpy + kd * nf], axis=1)
            dh = [0.0, nf, 1.0]
        den = np.asarray(plant.den[::-1])
        num = np.asarray(plant.num[::-1])
        if structure.uses_predictor:
            m = model or structure.model or plant
            mden, mnum, self.model_delay = np.asarray(m.den[::-1]), np.asarray(m.num[::-1]), m.delay
        else:
            mden, mnum, self.model_delay = np.ones(1), np.zeros(1), 0.0
        ones = np.ones((n, 1))
        dh_dm = _times(_times(ones, dh), mden)
        h_nm = _times(h, mnum)
        e0 = _plus(dh_dm, h_nm, kc1[:, None] * _times(_times(ones, dh), mnum))
        self.a0 = _times(e0, den)
        self.a1 = _times(-h_nm, den)
        self.b0 = _times(_plus(_times(h, mden), kc2[:, None] * e0), num)
        self.e0, self.e1 = e0, -h_nm  # the model loop E = e0 + e1·e^{−θm s}
        no_integral = ki == 0.0
        if no_integral.any():
            for name in ("a0", "a1", "b0", "e0", "e1"):
                p = getattr(self, name)
                p[no_integral, :-1] = p[no_integral, 1:]
                p[no_integral, -1] = 0.0
        self.integral = ~no_integral
        self.predictor = structure.uses_predictor
        self.degree = _degree(self.a0)
        self.retarded = (self.degree > _degree(self.a1)) & (self.degree > _degree(self.b0))
        self._tails: dict[int, Tail] = {}

    @property
    def size(self) -> int:
        return int(self.a0.shape[0])

    def tail(self, i: int) -> Tail:
        """ω_K and the principal roots of candidate i (all candidates' at the first call)."""
        if not self._tails:
            bound = _plus(np.abs(self.a1), np.abs(self.b0))
            retarded = np.flatnonzero(self.retarded)
            w_k, roots = _tail_starts(self.a0[retarded], bound[retarded])
            self._tails = {int(r): (float(w_k[j]), roots[j]) for j, r in enumerate(retarded)}
        if i not in self._tails:
            raise DeadtimeError("the characteristic equation is not retarded")
        return self._tails[i]

    def parts(self, w: FloatArray) -> tuple[ComplexArray, ComplexArray]:
        """A(jω) and B(jω), (n, M) each."""
        s = 1j * np.asarray(w, dtype=float)
        a = _at(self.a0, s) + _at(self.a1, s) * np.exp(-s * self.model_delay)[None, :]
        return a, _at(self.b0, s)

    def check_retarded(self) -> None:
        if not self.retarded.all():
            raise DeadtimeError(
                "the loop's characteristic equation is neutral (an ideal derivative on a "
                "plant or model of relative degree 1): its delay-stability interval is not "
                "defined by crossings alone; use derivative='filtered'")


# ---------------------------------------------------------------------- root counts
def _tail_start(principal: FloatArray, others: Sequence[FloatArray]) -> Tail:
    """ω_K beyond which Σ|other terms| < |principal|/2 on the imaginary axis, and the
    principal polynomial's roots.

    For ω > ρ = max |roots|, |A0(jω)| ≥ |c|·Π(ω − |r_i|) and |P(jω)| ≤ Σ|p_k|ω^k, and
    the ratio of the bounds decreases (its log-derivative is ≤ (m − n)/ω < 0), so
    the first ω above 1.1ρ where it is below 1/2 is a valid ω_K (searched on a
    doubling ladder, then tightened within its cell: smaller ω_K, smaller grids).
    """
    coefs = np.trim_zeros(principal, "b")
    bound = np.zeros(max((p.size for p in others), default=1))
    for p in others:
        bound[:p.size] += np.abs(p)
    w_k, roots = _tail_starts(coefs[None, :], bound[None, :])
    return float(w_k[0]), roots[0]


def _tail_starts(principal: FloatArray, bound: FloatArray) -> tuple[FloatArray, list[ComplexArray]]:
    """``_tail_start`` for a batch: principal (n, L) ascending coefficients, bound (n, L')
    the summed magnitudes of the other terms' coefficients (roots in one eigvals call
    per degree, the search compiled, candidate by candidate)."""
    roots = _batch_roots(principal)
    degree = _degree(principal)
    w_k = np.array([tail_frequency(np.abs(r), principal[i, max(degree[i], 0)], bound[i],
                                   _TAIL_RATIO) for i, r in enumerate(roots)])
    if np.any(w_k < 0.0):
        raise DeadtimeError("the characteristic equation is not retarded")
    return w_k, roots


def _phase_grid(w_max: float, rate: float) -> FloatArray:
    """0, a log grid at low frequency and a linear grid fine enough for phase
    that turns at ``rate`` rad per rad/s."""
    logs = np.geomspace(w_max * 10.0**-_DECADES_BELOW, w_max, 40 * _DECADES_BELOW)
    step = math.pi / (8.0 * rate) if rate > 0 else w_max / 400.0
    lin = np.arange(0.0, w_max, min(step, w_max / 400.0))
    return np.unique(np.concatenate(([0.0], logs, lin, [w_max])))


def _winding(f: ComplexArray, w: FloatArray, evaluate: object) -> FloatArray:
    """Δ arg f over the grid, refining intervals where one step turns too far."""
    grid, values = w, f
    for _ in range(14):
        steps = np.angle(values[:, 1:] / values[:, :-1])
        coarse = np.abs(steps).max(axis=0) > _MAX_PHASE_STEP
        if not coarse.any():
            return np.asarray(steps.sum(axis=1))
        mids = 0.5 * (grid[:-1][coarse] + grid[1:][coarse])
        grid = np.concatenate((grid, mids))
        order = np.argsort(grid, kind="stable")
        values = np.concatenate((values, evaluate(mids)), axis=1)[:, order]  # type: ignore[operator]
        grid = grid[order]
    raise DeadtimeError("the argument principle did not converge: a characteristic root "
                        "lies on (or extremely close to) the imaginary axis")


def _count(polys: Sequence[FloatArray], delays: Sequence[float], *, tail: Tail | None = None,
           divide_by_s: bool = False) -> tuple[int, bool]:
    """Right-half-plane zeros of f(s) = Σ polys[i](s)·e^{−delays[i] s} (polys[0] the
    principal part, delays[0] = 0), or of f(s)/s when f(0) = 0 by construction; and
    whether a zero sits on (or numerically at) the imaginary axis.

    Stépán's formula: N = deg/2 − Δ_{ω∈[0,∞)} arg f(jω)/π, the winding counted on a
    grid refined until no step turns more than π/4, and the tail beyond ω_K, where
    f stays within 30° of its principal part, added exactly from that part's roots.
    """
    principal, others = polys[0], list(polys[1:])
    degree = int(_degree(principal[None, :])[0]) - (1 if divide_by_s else 0)
    w_k, roots = tail if tail is not None else _tail_start(principal, others)

    def value(w: FloatArray) -> ComplexArray:
        s = 1j * w
        out = np.polynomial.polynomial.polyval(s, principal).astype(complex)
        for poly, delay in zip(others, delays[1:], strict=True):
            out = out + np.polynomial.polynomial.polyval(s, poly) * np.exp(-s * delay)
        if divide_by_s:  # f/s at 0 is f'(0) = Σ p_i'(0) − d_i·p_i(0)
            slope = sum((poly[1] if poly.size > 1 else 0.0) - delay * poly[0]
                        for poly, delay in zip(polys, delays, strict=True))
            out = np.where(w == 0.0, slope, out / np.where(w == 0.0, 1.0, s))
        return np.asarray(out, dtype=complex)[None, :]

    w = _phase_grid(w_k, float(sum(delays)))
    f = value(w)
    magnitude = np.abs(f)
    if magnitude.min() <= 1e-12 * magnitude.max():
        return 0, True
    try:
        turned = float(_winding(f, w, value)[0])
    except DeadtimeError:
        return 0, True
    principal_k = complex(np.polynomial.polynomial.polyval(1j * w_k, principal))
    if divide_by_s:
        principal_k /= 1j * w_k  # arg(jω) is constant above 0: no tail of its own
    remainder = float(np.sum(math.pi / 2 - np.angle(1j * w_k - roots)))
    remainder -= float(np.angle(f[0, -1] / principal_k))
    count = degree / 2 - (turned + remainder) / math.pi
    rounded = round(count)
    if abs(count - rounded) > 0.1 or rounded < 0:
        raise DeadtimeError(f"the root count came out as {count:.3f}, not a whole number "
                            "(a root close to the imaginary axis?)")
    return int(rounded), False


def _counts(terms: CharacteristicTerms, rows: NDArray[np.intp],
            delay: float) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """``_count`` of F(s; delay) for the candidates ``rows`` at once, on one grid.

    The grid holds every candidate's ω_K and is refined wherever any candidate's
    phase step is too large; a root count is an integer, so it does not depend on
    the other candidates as long as each winding is resolved.
    """
    counts = np.zeros(rows.size, dtype=np.int64)
    on_axis = np.zeros(rows.size, dtype=bool)
    if rows.size == 0:
        return counts, on_axis
    w_k = np.array([terms.tail(int(i))[0] for i in rows])
    a0, a1, b0 = terms.a0[rows], terms.a1[rows], terms.b0[rows]

    def value(w: FloatArray) -> ComplexArray:
        s: ComplexArray = np.asarray(1j * w, dtype=complex)
        out: ComplexArray = (_at(a0, s) + _at(a1, s) * np.exp(-s * terms.model_delay)[None, :]
                             + _at(b0, s) * np.exp(-s * delay)[None, :])
        return out

    grid = np.unique(np.concatenate((_phase_grid(float(w_k.max()), terms.model_delay + delay),
                                     w_k)))
    f = value(grid)
    for _ in range(14):
        inside = grid[None, 1:] <= w_k[:, None]  # the steps of each candidate's [0, ω_K]
        steps = np.where(inside, np.angle(f[:, 1:] / f[:, :-1]), 0.0)
        coarse = (np.abs(steps) > _MAX_PHASE_STEP).any(axis=0)
        if not coarse.any():
            break
        mids = 0.5 * (grid[:-1][coarse] + grid[1:][coarse])
        grid = np.concatenate((grid, mids))
        order = np.argsort(grid, kind="stable")
        f = np.concatenate((f, value(mids)), axis=1)[:, order]
        grid = grid[order]
    else:
        coarse_rows = (np.abs(steps) > _MAX_PHASE_STEP).any(axis=1)
        on_axis |= coarse_rows  # did not converge: a root on (or at) the axis
    mask = grid[None, :] <= w_k[:, None]
    magnitude = np.where(mask, np.abs(f), np.nan)
    on_axis |= np.nanmin(magnitude, axis=1) <= 1e-12 * np.nanmax(magnitude, axis=1)
    turned = steps.sum(axis=1)
    at_k = np.array([int(np.searchsorted(grid, wk)) for wk in w_k])
    f_k = f[np.arange(rows.size), at_k]
    principal_k = np.array([complex(np.polynomial.polynomial.polyval(1j * wk, a0[j]))
                            for j, wk in enumerate(w_k)])
    for j, i in enumerate(rows):
        roots = terms.tail(int(i))[1]
        remainder = float(np.sum(math.pi / 2 - np.angle(1j * w_k[j] - roots)))
        remainder -= float(np.angle(f_k[j] / principal_k[j]))
        count = terms.degree[i] / 2 - (turned[j] + remainder) / math.pi
        rounded = round(count)
        if on_axis[j]:
            continue
        if abs(count - rounded) > 0.1 or rounded < 0:
            raise DeadtimeError(f"the root count came out as {count:.3f}, not a whole number "
                                "(a root close to the imaginary axis?)")
        counts[j] = rounded
    return counts, on_axis


# ---------------------------------------------------------------------- counts by algebra
def _sum(p: FloatArray, q: FloatArray) -> FloatArray:
    """p + q, ascending coefficients of any lengths."""
    return np.asarray(np.polynomial.polynomial.polyadd(p, q), dtype=float)


def _trimmed(p: FloatArray) -> FloatArray:
    return np.trim_zeros(np.asarray(p, dtype=float), "b")


def _polynomial_count(p: FloatArray) -> tuple[int, bool]:
    """Right-half-plane roots of a polynomial (ascending), and whether one is on the axis."""
    coefs = _trimmed(p)
    if coefs.size <= 1:
        return 0, coefs.size == 0
    roots = np.roots(coefs[::-1])
    scale = max(1.0, float(np.abs(roots).max()))
    return int(np.sum(roots.real > 1e-9 * scale)), bool(np.any(np.abs(roots.real)
                                                                <= 1e-9 * scale))


def _squared_magnitude(p: FloatArray) -> FloatArray:
    """|p(jω)|² as a polynomial in x = ω² (ascending), p real (ascending)."""
    coefs = _trimmed(p)
    if coefs.size == 0:
        return np.zeros(1)
    mirrored = coefs * (-1.0) ** np.arange(coefs.size)  # p(−s)
    product = np.polynomial.polynomial.polymul(coefs, mirrored)  # even powers only
    even = product[::2]
    return np.asarray(even * (-1.0) ** np.arange(even.size))


def _single_delay_crossings(p: FloatArray, q: FloatArray) -> Frequencies:
    """(ω, arg(−p/q), direction) where p(s) + q(s)·e^{−τs} has roots ±jω for some τ:
    the positive roots x = ω² of |p|² − |q|², exact (a polynomial in x)."""
    g = _trimmed(_sum(_squared_magnitude(p), -_squared_magnitude(q)))
    if g.size <= 1:
        return _NO_FREQUENCIES
    xs = np.roots(g[::-1]).astype(complex)
    width = max(p.size, q.size)
    return single_delay_crossings(xs, np.pad(p, (0, width - p.size)),  # type: ignore[no-any-return]
                                  np.pad(q, (0, width - q.size)), g)


def _batch_roots(polys: FloatArray) -> list[ComplexArray]:
    """The roots of every row (ascending coefficients), one eigvals call per degree."""
    degree = _degree(polys)
    out: list[ComplexArray] = [np.zeros(0, dtype=complex)] * polys.shape[0]
    for d in np.unique(degree):
        rows = np.flatnonzero(degree == d)
        if d <= 0:
            continue
        monic = polys[rows, :d] / polys[rows, d][:, None]
        companion = np.zeros((rows.size, d, d))
        companion[:, 0, :] = -monic[:, ::-1]
        companion[:, np.arange(1, d), np.arange(d - 1)] = 1.0
        roots = np.linalg.eigvals(companion).astype(complex)
        for j, row in enumerate(rows):
            out[row] = roots[j]
    return out


def _squared_magnitudes(p: FloatArray) -> FloatArray:
    """``_squared_magnitude`` of every row at once."""
    n, width = p.shape
    mirrored = p * (-1.0) ** np.arange(width)
    product = np.zeros((n, 2 * width - 1))
    for k in range(width):
        product[:, k:k + width] += p[:, k:k + 1] * mirrored
    even = product[:, ::2]
    return np.asarray(even * (-1.0) ** np.arange(even.shape[1]))


def _crossings_of_rows(p: FloatArray, q: FloatArray) -> list[Frequencies]:
    """``_single_delay_crossings`` of every row pair (p, q) at once."""
    g = _plus(_squared_magnitudes(p), -_squared_magnitudes(q))
    return [single_delay_crossings(xs, p[i], q[i], g[i]) if xs.size else _NO_FREQUENCIES
            for i, xs in enumerate(_batch_roots(g))]


def _counts_at_zero(terms: CharacteristicTerms) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """``_count_at_zero`` for every candidate at once (neutral ones: on the axis)."""
    n = terms.size
    counts = np.zeros(n, dtype=np.int64)
    on_axis = ~terms.retarded.copy()
    principal = _plus(terms.a0, terms.b0)
    for i, roots in enumerate(_batch_roots(_plus(principal, terms.a1))):
        scale = max(1.0, float(np.abs(roots).max(initial=0.0)))
        counts[i] = int(np.sum(roots.real > 1e-9 * scale))
        on_axis[i] |= bool(np.any(np.abs(roots.real) <= 1e-9 * scale))
    if terms.model_delay == 0.0 or not np.any(_degree(terms.a1) >= 0):
        return counts, on_axis
    for i, frequencies in enumerate(_crossings_of_rows(principal, terms.a1)):
        if on_axis[i] or not frequencies[0].size:
            continue
        counts[i], hit = walk_to(int(counts[i]), *frequencies, terms.model_delay)
        on_axis[i] |= hit
    return counts, on_axis


def _walk(count: int, frequencies: Frequencies, delay: float) -> int:
    """The root count at ``delay`` from the count at 0 and the crossings in between."""
    return int(walk_to(count, *frequencies, delay)[0])


def _count_at_zero(a0: FloatArray, a1: FloatArray, b0: FloatArray,
                   model_delay: float) -> tuple[int, bool]:
    """Right-half-plane roots of F(s; θ = 0) = (A0 + B0) + A1·e^{−θm s}: the polynomial's
    count at θm = 0, walked through the crossings in θm up to the model's delay."""
    principal = _sum(a0, b0)
    count, on_axis = _polynomial_count(_sum(principal, a1))
    if on_axis or not _trimmed(a1).size or model_delay == 0.0:
        return count, on_axis
    walked, hit = walk_to(count, *_single_delay_crossings(principal, a1), model_delay)
    return int(walked), bool(hit)


# ---------------------------------------------------------------------- crossings
def _crossing_frequencies(terms: CharacteristicTerms) -> list[Frequencies]:
    """Per candidate: (ω, arg(−A/B), direction) at every ω > 0 with |A(jω)| = |B(jω)|.

    Above ω_K, |A| > |B| (the tail bound), so the scan ends there.
    """
    n = terms.size
    found: list[Frequencies] = [_NO_FREQUENCIES] * n
    scan = (_degree(terms.b0) >= 0) & terms.retarded
    if not terms.predictor:  # |A|² − |B|² is a polynomial in ω²: its roots, exactly
        rows = np.flatnonzero(scan)
        for i, crossings in zip(rows, _crossings_of_rows(terms.a0[rows], terms.b0[rows]),
                                strict=True):
            found[i] = crossings
        return found
    for i in np.flatnonzero(scan):
        found[int(i)] = predictor_crossings(terms.a0[i], terms.a1[i], terms.b0[i],
                                            terms.model_delay, terms.tail(int(i))[0],
                                            _BAND_MARGIN)
    return found


def _crossing_arrays(frequencies: Frequencies,
                     horizon: float) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Every crossing delay θ = (2πk − φ)/ω ≤ horizon, increasing: (delays, ω, directions)."""
    return crossing_delays(*frequencies, horizon)  # type: ignore[no-any-return]


def _delays_of(frequencies: Frequencies, horizon: float) -> list[Crossing]:
    delays, w, directions = _crossing_arrays(frequencies, horizon)
    return [Crossing(float(d), float(f), int(k))
            for d, f, k in zip(delays, w, directions, strict=True)]


# ---------------------------------------------------------------------- the API
def _terms_of(terms: CharacteristicTerms, i: int,
              delay: float) -> tuple[list[FloatArray], list[float]]:
    return [terms.a0[i], terms.a1[i], terms.b0[i]], [0.0, terms.model_delay, delay]


def _model_loop_stable(terms: CharacteristicTerms, i: int) -> bool | None:
    """E(s) (the controller's inner loop with the model) free of the closed RHP, but for
    the integrator's root at s = 0, which E has by construction."""
    if not terms.predictor:
        return None
    e0, e1 = terms.e0[i], terms.e1[i]
    at_zero = _sum(e0, e1)  # E at θm = 0, the integrator's s taken out
    if terms.integral[i]:
        at_zero = at_zero[1:]
    count, on_axis = _polynomial_count(at_zero)
    if on_axis:
        return False
    if terms.model_delay > 0.0 and _trimmed(e1).size:
        frequencies = _single_delay_crossings(e0, e1)
        count = _walk(count, frequencies, terms.model_delay)
    return count == 0


def _next_delay(frequencies: Frequencies, after: float) -> float:
    """The first crossing delay above ``after`` (inf when the loop never crosses)."""
    best = math.inf
    for w, phase in zip(frequencies[0].tolist(), frequencies[1].tolist(), strict=True):
        k = max(0 if phase <= 0.0 else 1, math.floor((after * w + phase) / (2 * math.pi)) + 1)
        best = min(best, (2.0 * math.pi * k - phase) / w)
    return best


def _interval(terms: CharacteristicTerms, i: int, nominal: float,
              frequencies: Frequencies, horizon: float | None) -> StabilityInterval:
    if horizon is None:  # three times the nominal delay, and past the first crossing
        first = _next_delay(frequencies, 0.0)
        horizon = max(3.0 * nominal, 2.0 * first if math.isfinite(first) else 1.0)
    crossings = _delays_of(frequencies, horizon)
    at_zero, on_axis = _count_at_zero(terms.a0[i], terms.a1[i], terms.b0[i],
                                      terms.model_delay)
    count = _walk(at_zero, frequencies, nominal)
    at_nominal = any(abs(c.delay - nominal) <= 1e-12 * max(1.0, nominal) for c in crossings)
    stable = count == 0 and not on_axis and not at_nominal
    lo = hi = math.nan
    if stable:
        lo = max((c.delay for c in crossings if c.delay < nominal), default=0.0)
        hi = _next_delay(frequencies, nominal)
    return StabilityInterval(nominal, lo, hi, stable, count, tuple(crossings), horizon,
                             _model_loop_stable(terms, i))


def stability_intervals(plant: Plant, structure: Structure, gains: FloatArray, *,
                        model: Plant | None = None,
                        horizon: float | None = None) -> list[StabilityInterval]:
    """The stability interval of every candidate of a batch (gains (n, d), all gains)."""
    terms = CharacteristicTerms(plant, structure, np.atleast_2d(gains), model)
    terms.check_retarded()
    frequencies = _crossing_frequencies(terms)
    return [_interval(terms, i, plant.delay, frequencies[i], horizon)
            for i in range(terms.size)]


def stability_interval(plant: Plant, structure: Structure, gains: Mapping[str, float], *,
                       model: Plant | None = None,
                       horizon: float | None = None) -> StabilityInterval:
    """The true plant delays θ for which the loop is stable, around the plant's delay.

    Args:
        plant: the plant; its delay is the nominal θ0.
        structure: the loop; a predictor's model defaults to its ``model_plant``,
            else the plant itself (fixed: it keeps its delay while θ varies).
        gains: every gain of the structure by name (fixed ones may be omitted).
        model: a predictor model to use instead.
        horizon: the largest delay to list crossings up to (default: 3·θ0, and at
            least twice the first crossing delay).
    """
    return stability_intervals(plant, structure, structure.gains_from_mapping(gains),
                               model=model, horizon=horizon)[0]


def check_retarded(plant: Plant, structure: Structure, gains: FloatArray, *,
                   model: Plant | None = None) -> None:
    """Raise DeadtimeError when these candidates' characteristic equation is neutral."""
    CharacteristicTerms(plant, structure, np.atleast_2d(gains), model).check_retarded()


@dataclass(frozen=True)
class Coverage:
    """How a batch of candidates covers a delay range.

    Attributes:
        share: (n,) the stable share of [low, high] (1.0: covered).
        gap: (n,) for a candidate stable nowhere in the range, the distance [s] from
            the range to the nearest stable delay in [0, 3·high]; inf if none; 0
            when part of the range is stable.
        roots: (n,) right-half-plane roots at ``low`` (−1: not counted, neutral or
            a root on the axis).
    """

    share: FloatArray
    gap: FloatArray
    roots: NDArray[np.int64]


def delay_coverage(plant: Plant, structure: Structure, gains: FloatArray, low: float,
                   high: float, *, model: Plant | None = None) -> Coverage:
    """The stable share of [low, high] for each candidate (gains (n, d), all gains), and
    for those stable nowhere in it how far the nearest stable delay is. A neutral
    candidate, or one with a root on the imaginary axis at ``low``, covers nothing."""
    terms = CharacteristicTerms(plant, structure, np.atleast_2d(gains), model)
    frequencies = _crossing_frequencies(terms)
    n = terms.size
    share, gap = np.zeros(n), np.full(n, math.inf)
    roots = np.full(n, -1, dtype=np.int64)
    horizon = 3.0 * max(high, plant.delay)
    at_zero, on_axis_at_zero = _counts_at_zero(terms)
    for i in range(n):
        if not on_axis_at_zero[i]:  # the DelayMap of the count at 0, compiled
            share[i], gap[i], roots[i] = coverage_of(int(at_zero[i]), *frequencies[i],
                                                     horizon, low, high)
    return Coverage(share, gap, roots)


def stable_fractions(plant: Plant, structure: Structure, gains: FloatArray, low: float,
                     high: float, *, model: Plant | None = None) -> FloatArray:
    """For each candidate (gains (n, d), all gains), the share of the true delays in
    [low, high] at which its loop is stable: 1.0 when it covers the range."""
    return delay_coverage(plant, structure, gains, low, high, model=model).share
