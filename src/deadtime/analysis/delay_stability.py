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
right-half-plane roots at θ = 0 is algebraic: F(s; 0) = (A0 + B0) + A1·e^{−θm s}
is a polynomial at θm = 0, walked through its own crossings in θm up to the
model's delay; walking the crossing delays in θ from there gives the count at
every delay, hence the stability interval around the nominal delay and how much
of any delay range is stable. The tests check the counts against Stépán's
argument-principle formula (N = deg A0/2 − Δ_{ω∈[0,∞)} arg F(jω)/π) on the exact
quasi-polynomial. The compiled pieces are in ``delay_kernels``.

The loop must be *retarded* (deg A0 larger than deg A1 and deg B0): with an
ideal derivative the plant and the model need relative degree ≥ 2 unless Kd = 0.
Otherwise the equation is neutral, the root count is not defined this way, and
``DeadtimeError`` says so (use the filtered derivative).

References:
    K. L. Cooke, P. van den Driessche, "On zeroes of some transcendental
    equations", Funkcialaj Ekvacioj 29 (1986) 77–90 (crossing directions).
    G. Stépán, "Retarded Dynamical Systems: Stability and Characteristic
    Functions", Longman 1989, §2 (the root-count formula the tests use).
    K. Gu, V. L. Kharitonov, J. Chen, "Stability of Time-Delay Systems",
    Birkhäuser 2003, §2.3 (single-delay crossing analysis).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.analysis import delay_kernels as kernels
from deadtime.analysis.delay_kernels import LADDER, MAX_CROSSING_DELAYS
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure
from deadtime.structures.filters import cancelled_poles

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
Tail = tuple[float, ComplexArray]  # (ω_K, roots of the principal polynomial)
# Crossing frequencies of one candidate: ω, arg(−A/B) there, direction (+1: roots move
# into the right half-plane as the delay grows).
Frequencies = tuple[FloatArray, FloatArray, NDArray[np.int64]]
_NO_FREQUENCIES: Frequencies = (np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))

# Beyond ω_K the non-principal terms are below half the principal one
# (``delay_kernels.tail_frequency``).
_TAIL_RATIO = 0.5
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
    # what the walk over the delays starts from: the count at θ = 0 and the crossing
    # frequencies (ω, arg(−A/B), direction); -1 when the count is not defined there
    count_at_zero: int = field(default=-1, repr=False, compare=False)
    frequencies: Frequencies = field(default_factory=lambda: _NO_FREQUENCIES, repr=False,
                                     compare=False)

    @property
    def crossing_frequencies(self) -> tuple[float, ...]:
        """The distinct frequencies of the crossings (the loop's gain crossovers)."""
        return tuple(sorted({c.frequency for c in self.crossings}))

    def walk(self, low: float, high: float) -> tuple[float, int]:
        """The stable share of [low, high] and the roots at ``low`` (the compiled walk,
        ``delay_kernels.coverage_of``, the one the tuning's coverage check runs)."""
        if high < low:
            raise DeadtimeError(f"the delay range [{low:g}, {high:g}] is inverted")
        if high > self.horizon:
            raise DeadtimeError(f"the delay range ends at {high:g} s, beyond the horizon "
                                f"{self.horizon:g} s of this interval")
        if self.count_at_zero < 0:
            return 0.0, -1
        share, _, roots = kernels.coverage_of(self.count_at_zero, *self.frequencies,
                                                self.horizon, low, high)
        return float(share), int(roots)

    def stable_fraction(self, low: float, high: float) -> float:
        """The share of the delays in [low, high] at which the loop is stable (1: all)."""
        return self.walk(low, high)[0]

    def unstable_roots_at(self, delay: float) -> int:
        """Right-half-plane roots at a delay (not a crossing) within the horizon."""
        return self.walk(delay, delay)[1]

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
def _zeros_at_origin(p: FloatArray) -> NDArray[np.int64]:
    """Per row (ascending coefficients), how many times s divides it (its width for
    the zero polynomial)."""
    nonzero = p != 0.0
    counts: NDArray[np.int64] = np.where(nonzero.any(axis=1), np.argmax(nonzero, axis=1),
                                         p.shape[1]).astype(np.int64)
    return counts


def _divide_by_s(p: FloatArray, times: NDArray[np.int64]) -> None:
    """Divide row i by s^times[i], in place (the coefficients it drops are zero)."""
    for i in np.flatnonzero(times > 0):
        k = int(times[i])
        if k < p.shape[1]:
            p[i, :-k] = p[i, k:]
            p[i, -k:] = 0.0


def _degree(p: FloatArray) -> NDArray[np.int64]:
    """Degree of each row (−1 for the zero polynomial)."""
    nonzero = p != 0.0
    last = p.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    return np.where(nonzero.any(axis=1), last, -1).astype(np.int64)


class CharacteristicTerms:
    """A0, A1, B0 of a batch of candidates (ascending coefficients, one row each).

    With H = h/dH the feedback part of the law (kpy + ki/s + kd·D, D = s or
    N s/(s + N)), G = N/D, Gm = Nm/Dm and the prediction filter Fr = NF/DF
    (docs/structures.md §7):

        E0 = dH·Dm + h·Nm + kc1·dH·Nm
        E  = E0·DF − h·Nm·NF·e^{−θm s}                      (the model loop)
        A  = E·D,    B = (h·Dm·NF + kc2·E0·DF)·N

    Without a predictor Nm = 0 and Dm = 1. A root at s = 0 that A0, A1 and B0
    share (the controller's s without integral action, the model's integrator)
    is cancelled: no delay moves it and y does not see it. So are, in the counts, the
    unstable poles of a model that Fr cancels (``fixed_roots``): F vanishes there at
    every θ, and the predictor, realized as one stable system, does not have them.
    """

    def __init__(self, plant: Plant, structure: Structure, gains: FloatArray,
                 model: Plant | None = None) -> None:
        law = structure.law_blocks(gains)
        kpy, ki, kd, kc1, kc2 = law.kpy, law.ki, law.kd, law.kc1, law.kc2
        if structure.derivative == "ideal":
            h = np.stack([ki, kpy, kd], axis=1)
            dh = [0.0, 1.0]
        else:
            nf = structure.filter_n
            h = np.stack([ki * nf, kpy * nf + ki, kpy + kd * nf], axis=1)
            dh = [0.0, nf, 1.0]
        den = np.asarray(plant.den[::-1], dtype=float)
        num = np.asarray(plant.num[::-1], dtype=float)
        if structure.uses_predictor:
            m = model or structure.model_for(plant) or plant
            mden, mnum = np.asarray(m.den[::-1], dtype=float), np.asarray(m.num[::-1], dtype=float)
            self.model_delay = m.delay
        else:
            mden, mnum, self.model_delay = np.ones(1), np.zeros(1), 0.0
        # the model loop is E = e0 + e1·e^{−θm s}
        fr = structure.error_filter
        self.fixed_roots = cancelled_poles(m, fr) if structure.uses_predictor else 0
        self.a0, self.a1, self.b0, self.e0, self.e1 = kernels.loop_polynomials(
            np.ascontiguousarray(h), np.ascontiguousarray(kc1), np.ascontiguousarray(kc2),
            np.asarray(dh, dtype=float), mden, mnum, den, num,
            np.asarray(fr.num[::-1], dtype=float), np.asarray(fr.den[::-1], dtype=float))
        no_integral = ki == 0.0
        if no_integral.any():  # the controller's s in h and dH
            for name in ("e0", "e1"):
                _divide_by_s(getattr(self, name), no_integral.astype(np.int64))
        # A root at s = 0 that A0, A1 and B0 share for every θ: the controller's s
        # without integral action, or the model's integrator (an integrating plant in
        # a Smith predictor): a mode no delay moves and y does not see, which the
        # predictor realized as one filter, S = Gm·(1 − Fr·e^{−θm s}), does not have
        shared = np.minimum(np.minimum(_zeros_at_origin(self.a0), _zeros_at_origin(self.a1)),
                            _zeros_at_origin(self.b0))
        for name in ("a0", "a1", "b0"):
            _divide_by_s(getattr(self, name), shared)
        self.integral = ~no_integral
        self.predictor = structure.uses_predictor
        self.degree = _degree(self.a0)
        self.retarded = (self.degree > _degree(self.a1)) & (self.degree > _degree(self.b0))
        self._tails: dict[int, Tail] = {}

    @property
    def size(self) -> int:
        return int(self.a0.shape[0])

    def tail(self, i: int) -> Tail:
        """ω_K beyond which the delayed terms are below half of A0 on the imaginary axis,
        and A0's roots, of candidate i (``delay_kernels.tail_start``)."""
        if i not in self._tails:
            if not self.retarded[i]:
                raise DeadtimeError("the characteristic equation is not retarded")
            bound = kernels.polynomial_sum(np.abs(self.a1[i]), np.abs(self.b0[i]))
            w_k, roots = kernels.tail_start(self.a0[i], bound, _TAIL_RATIO)
            if w_k < 0.0:
                raise DeadtimeError("the characteristic equation is not retarded")
            self._tails[i] = (float(w_k), roots)
        return self._tails[i]

    def check_retarded(self) -> None:
        if not self.retarded.all():
            raise DeadtimeError(
                "the loop's characteristic equation is neutral (an ideal derivative on a "
                "plant or model of relative degree 1): its delay-stability interval is not "
                "defined by crossings alone; use derivative='filtered'")


# ---------------------------------------------------------------------- crossings
def _crossing_frequencies(terms: CharacteristicTerms) -> list[Frequencies]:
    """Per candidate: (ω, arg(−A/B), direction) at every ω > 0 with |A(jω)| = |B(jω)|.

    Above ω_K, |A| > |B| (the tail bound), so the scan ends there.
    """
    n = terms.size
    found: list[Frequencies] = [_NO_FREQUENCIES] * n
    scan = (_degree(terms.b0) >= 0) & terms.retarded
    if not terms.predictor:  # |A|² − |B|² is a polynomial in ω²: its roots, exactly
        for i in np.flatnonzero(scan):
            found[int(i)] = kernels.pair_crossings(terms.a0[i], terms.b0[i])
        return found
    for i in np.flatnonzero(scan):
        found[int(i)] = kernels.predictor_crossings(terms.a0[i], terms.a1[i], terms.b0[i],
                                            terms.model_delay, terms.tail(int(i))[0],
                                            _BAND_MARGIN)
    return found


def _crossing_arrays(frequencies: Frequencies,
                     horizon: float) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Every crossing delay θ = (2πk − φ)/ω ≤ horizon, increasing: (delays, ω, directions)."""
    if kernels.crossing_count(frequencies[0], frequencies[1], horizon) > MAX_CROSSING_DELAYS:
        raise DeadtimeError(
            f"the loop crosses the imaginary axis more than {MAX_CROSSING_DELAYS} times for "
            f"delays up to {horizon:g} s (a gain crossover at {frequencies[0].max():.3g} "
            "rad/s): its gains are far too large for a delay-stability interval")
    return kernels.crossing_delays(*frequencies, horizon)  # type: ignore[no-any-return]


def _delays_of(frequencies: Frequencies, horizon: float) -> list[Crossing]:
    delays, w, directions = _crossing_arrays(frequencies, horizon)
    return [Crossing(float(d), float(f), int(k))
            for d, f, k in zip(delays, w, directions, strict=True)]


# ---------------------------------------------------------------------- the API
def _model_loop_stable(terms: CharacteristicTerms, i: int) -> bool | None:
    """E(s) (the controller's inner loop with the model) free of the closed RHP, but for
    the integrator's root at s = 0, which E has by construction."""
    if not terms.predictor:
        return None
    count, on_axis = kernels.swept_count(terms.e0[i], terms.e1[i], terms.model_delay,
                                           bool(terms.integral[i]))
    return bool(count == terms.fixed_roots and not on_axis)


def _count_at_zero(terms: CharacteristicTerms, i: int) -> tuple[int, bool]:
    """Right-half-plane roots of F(s; θ = 0) = (A0 + B0) + A1·e^{−θm s}, and whether one
    is on the axis: the polynomial's count at θm = 0, walked through the crossings in
    θm up to the model's delay (docs/structures.md §7), less the fixed roots."""
    principal = kernels.polynomial_sum(terms.a0[i], terms.b0[i])
    count, on_axis = kernels.swept_count(principal, terms.a1[i], terms.model_delay, False)
    return int(count) - terms.fixed_roots, bool(on_axis)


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
    at_zero, on_axis = _count_at_zero(terms, i)
    count = int(kernels.walk_to(at_zero, *frequencies, nominal)[0])
    at_nominal = any(abs(c.delay - nominal) <= 1e-12 * max(1.0, nominal) for c in crossings)
    stable = count == 0 and not on_axis and not at_nominal
    lo = hi = math.nan
    if stable:
        lo = max((c.delay for c in crossings if c.delay < nominal), default=0.0)
        hi = _next_delay(frequencies, nominal)
    return StabilityInterval(nominal, lo, hi, stable, count, tuple(crossings), horizon,
                             _model_loop_stable(terms, i), -1 if on_axis else at_zero,
                             frequencies)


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
            the range to the nearest stable delay in [0, 3·max(high, θ0)]; inf if none; 0
            when part of the range is stable.
        roots: (n,) right-half-plane roots at ``low`` (−1: not counted, neutral or
            a root on the axis).
    """

    share: FloatArray
    gap: FloatArray
    roots: NDArray[np.int64]


def delay_coverage(plant: Plant, structure: Structure, gains: FloatArray,
                   low: float | ArrayLike, high: float | ArrayLike, *,
                   model: Plant | None = None) -> Coverage:
    """The stable share of [low, high] for each candidate (gains (n, d), all gains), and
    for those stable nowhere in it how far the nearest stable delay is. A neutral
    candidate, one with a root on the imaginary axis at θ = 0 or at ``low``, or one
    whose crossings lie beyond the scan's reach (ω_K ≥ 10¹² rad/s) covers nothing.
    ``low`` and ``high`` may be given per candidate ((n,) each)."""
    terms = CharacteristicTerms(plant, structure, np.atleast_2d(gains), model)
    n = terms.size
    lows = np.broadcast_to(np.asarray(low, dtype=float), (n,))
    highs = np.broadcast_to(np.asarray(high, dtype=float), (n,))
    share, gap = np.zeros(n), np.full(n, math.inf)
    roots = np.full(n, -1, dtype=np.int64)
    for i in range(n):  # count at 0, crossings and the walk in one compiled call
        lo, hi = float(lows[i]), float(highs[i])
        share[i], gap[i], roots[i] = kernels.loop_coverage(
            terms.a0[i], terms.a1[i], terms.b0[i], terms.model_delay, terms.predictor,
            LADDER, _BAND_MARGIN, _TAIL_RATIO, 3.0 * max(hi, plant.delay), lo, hi,
            terms.fixed_roots)
    return Coverage(share, gap, roots)


def stable_fractions(plant: Plant, structure: Structure, gains: FloatArray, low: float,
                     high: float, *, model: Plant | None = None) -> FloatArray:
    """For each candidate (gains (n, d), all gains), the share of the true delays in
    [low, high] at which its loop is stable: 1.0 when it covers the range."""
    return delay_coverage(plant, structure, gains, low, high, model=model).share
