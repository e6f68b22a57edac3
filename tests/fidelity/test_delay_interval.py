"""The exact delay-stability interval against time-domain simulation and independent counts."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from deadtime import G1, G2, DeadtimeError, Plant, Scenario, get_plant, make_structure, simulate
from deadtime.analysis import loop_response, margins, stability_interval, stable_fractions
from deadtime.analysis.delay_stability import CharacteristicTerms, stability_intervals

TUNED_MSP = {"Kp1": 5.8106, "Ki": 2.0, "Kd": 4.7736, "Kp2": 0.0, "Kc1": 1.3278,
             "Kc2": 0.19726}  # deadtime tune --plant G2 --structure msp-pipd --weights 10,1


def controllers():
    return [
        ("PI-PD on G2", G2, make_structure("pipd"),
         {"Kp1": 0.5, "Ki": 0.1, "Kd": 0.5, "Kp2": 0.1}),
        ("paper HBO gains, SP + PI-PD on G2", G2, make_structure("sp-pipd"),
         {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2}),
        ("tuned MSP + PI-PD on G2, Kc2 > 0", G2, make_structure("msp-pipd"), TUNED_MSP),
        ("MSP + PI-P on an unstable plant", get_plant("exp(-0.5s)/(s-1)"),
         make_structure("msp-pipd", bounds_override={"Kc2": (0.0, 4.0)}),
         {"Kp1": 2.0, "Ki": 0.5, "Kd": 0.0, "Kp2": 0.0, "Kc1": 0.5, "Kc2": 1.3}),
        ("MSP + PI-PD on an integrating plant", get_plant("exp(-2s)/(s(s+1))"),
         make_structure("msp-pipd"),
         {"Kp1": 0.5, "Ki": 0.05, "Kd": 0.3, "Kp2": 0.0, "Kc1": 0.2, "Kc2": 0.3}),
    ]


def growth(plant, structure, gains, delay: float, t_final: float = 400.0) -> float:
    """max|e| over the last third / over the middle third of a long set-point run with
    the true delay ``delay``; the model keeps the nominal delay (inf: diverged)."""
    if structure.uses_predictor and structure.model is None:
        structure = replace(structure, model_plant=plant)
    response = simulate(plant.with_delay(delay), structure, gains,
                        Scenario(t_final=t_final, disturbance=0.0))
    if response.diverged[0]:
        return math.inf
    e = np.abs(response.e[0])
    n = e.size
    return float(e[2 * n // 3:].max() / e[n // 3: 2 * n // 3].max())


@pytest.mark.parametrize("name, plant, structure, gains", controllers(),
                         ids=[c[0] for c in controllers()])
def test_the_interval_ends_are_where_simulations_change_from_decaying_to_growing(
        name, plant, structure, gains) -> None:
    iv = stability_interval(plant, structure, gains)
    assert iv.nominal_stable and 0.0 <= iv.lo < plant.delay < iv.hi < math.inf, name
    assert growth(plant, structure, gains, iv.hi * 0.98) < 1.0, f"{name}: inside, below hi"
    assert growth(plant, structure, gains, iv.hi * 1.02) > 1.0, f"{name}: outside, above hi"
    if iv.lo > 0.0:
        assert growth(plant, structure, gains, iv.lo * 1.02) < 1.0, f"{name}: inside, above lo"
        assert growth(plant, structure, gains, iv.lo * 0.98) > 1.0, f"{name}: outside, below lo"
    else:  # stable down to no delay at all
        assert growth(plant, structure, gains, 0.02 * plant.delay) < 1.0, name
    # hi − θ is the delay margin, least PM_i/ω_i over every gain crossover
    dm = margins(plant, structure, gains).delay_margin
    assert iv.hi - plant.delay == pytest.approx(dm, rel=1e-6), name


def test_intervals_that_do_not_reach_zero_exist_among_the_cases() -> None:
    lows = [stability_interval(p, s, g).lo for _, p, s, g in controllers()]
    assert sum(lo > 0.0 for lo in lows) >= 2  # so the lower-end checks above ran


def test_several_crossovers_need_every_crossing_not_the_first() -> None:
    # The tuned MSP has seven gain crossovers. The delay margin read at the first
    # (lowest) one alone claims stability up to θ + 4.70 s; the binding crossover is
    # the fourth, and the loop is already unstable half-way there.
    iv = stability_interval(G2, make_structure("msp-pipd"), TUNED_MSP)
    assert len(iv.crossing_frequencies) == 7
    w1 = iv.crossing_frequencies[0]
    value = complex(loop_response(G2, make_structure("msp-pipd"), TUNED_MSP, [w1])[0])
    first_only = ((math.atan2(value.imag, value.real) + math.pi) % (2 * math.pi)) / w1
    assert first_only > 3.0 and iv.hi - G2.delay < 0.4
    between = G2.delay + 0.5 * (iv.hi - G2.delay + first_only)
    assert growth(G2, make_structure("msp-pipd"), TUNED_MSP, between) > 1.0
    # the lower end comes from a stabilizing crossing below θ0, which a margin cannot give
    assert iv.lo > 4.5 and next(c for c in iv.crossings if c.delay == iv.lo).direction == -1


def test_root_counts_agree_with_polynomial_roots_without_delays() -> None:
    # With no plant and no model delay F is a polynomial: count its roots directly.
    # An unstable plant and gains of either sign give counts of 1, 2, 3 …
    rng = np.random.default_rng(3)
    plant = get_plant("1/((s-1)(s+2)(s+3))")
    seen = set()
    for key in ("pipd", "sp-pipd", "msp-pipd"):
        structure = make_structure(key, model_plant=plant) if key != "pipd" \
            else make_structure(key)
        for _ in range(40):
            full = structure.expand(rng.uniform(-3.0, 3.0, (1, len(structure.free_names))))
            terms = CharacteristicTerms(plant, structure, full)
            poly = np.polynomial.polynomial.polyadd(np.polynomial.polynomial.polyadd(
                terms.a0[0], terms.a1[0]), terms.b0[0])
            roots = np.roots(np.trim_zeros(poly, "b")[::-1])
            if np.min(np.abs(roots.real)) < 1e-6:
                continue  # a root on the axis: no count to compare
            expected = int(np.sum(roots.real > 0))
            seen.add(expected)
            iv = stability_interval(plant, structure,
                                    dict(zip(structure.gain_names, full[0], strict=True)))
            assert iv.unstable_roots == expected, (key, full)
    assert len(seen) >= 3  # several different counts were compared


def _stepan_count(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, model_delay: float,
                  delay: float) -> int | None:
    """Reference: right-half-plane roots of A0 + A1·e^{−θm s} + B0·e^{−θ s} by Stépán's
    formula N = deg A0/2 − Δ_{ω∈[0,∞)} arg F(jω)/π, the winding summed on a dense grid
    up to a ω_K beyond which A0 dominates and the rest of A0's phase taken from its
    roots (numpy); None when a root is too close to the axis to count."""
    from numpy.polynomial import polynomial as P

    a0 = np.trim_zeros(a0, "b")
    roots = np.roots(a0[::-1])

    def f(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        return (P.polyval(s, a0) + P.polyval(s, a1) * np.exp(-s * model_delay)
                + P.polyval(s, b0) * np.exp(-s * delay))

    w_k = 2.0 * max(1.0, float(np.abs(roots).max()))
    beyond = np.geomspace(1.0, 1e4, 400)
    while np.any(np.abs(P.polyval(1j * w_k * beyond, np.abs(a1)) + P.polyval(
            1j * w_k * beyond, np.abs(b0))) >= 0.5 * np.abs(P.polyval(1j * w_k * beyond, a0))):
        w_k *= 2.0  # (magnitudes of the coefficient-wise bounds: |A1| + |B0| < |A0|/2)
    step = min(math.pi / (16.0 * (model_delay + delay)), w_k / 20000.0)
    w = np.unique(np.concatenate((np.geomspace(1e-9, w_k, 4000), np.arange(0.0, w_k, step),
                                  [w_k])))
    values = f(w)
    size = sum(np.abs(P.polyval(1j * w, p)) for p in (a0, a1, b0))
    if not np.all(np.abs(values) > 1e-6 * size):  # F nearly cancels: a root near the axis
        return None
    for _ in range(20):  # halve the steps that turn too far
        turns = np.angle(values[1:] / values[:-1])
        coarse = np.abs(turns) > math.pi / 4
        if not coarse.any():
            break
        mids = 0.5 * (w[:-1][coarse] + w[1:][coarse])
        w = np.concatenate((w, mids))
        order = np.argsort(w)
        w, values = w[order], np.concatenate((values, f(mids)))[order]
    else:
        return None
    remainder = np.sum(math.pi / 2 - np.angle(1j * w_k - roots)) - np.angle(
        values[-1] / P.polyval(1j * w_k, a0))
    count = (a0.size - 1) / 2 - (turns.sum() + remainder) / math.pi
    assert abs(count - round(count)) < 0.05
    return round(float(count))


def test_root_counts_agree_with_stepans_formula_on_the_exact_quasi_polynomial() -> None:
    # The library counts at θ = 0 by algebra and walks the crossings to θ0; the
    # argument principle on the exact-delay F at θ0 is an independent count.
    rng = np.random.default_rng(8)
    seen = set()
    for plant in (G2, get_plant("exp(-0.5s)/((s-1)(s+2)(s+3))"),
                  get_plant("exp(-2s)/(s(s+1)^2)")):
        for key in ("pipd", "sp-pipd", "msp-pipd"):
            structure = make_structure(key, derivative="filtered")
            low, high = np.array(structure.bounds).T
            full = structure.expand(low + (high - low) * rng.random((8, len(low))) ** 2)
            terms = CharacteristicTerms(plant, structure, full)
            for i, interval in enumerate(stability_intervals(plant, structure, full)):
                expected = _stepan_count(terms.a0[i], terms.a1[i], terms.b0[i],
                                         terms.model_delay, plant.delay)
                if expected is None:
                    continue
                seen.add(expected)
                assert interval.unstable_roots == expected, (plant, key, full[i])
    assert 0 in seen and len(seen) >= 3  # stable loops and several unstable counts


def test_stable_fractions_agree_with_the_interval() -> None:
    structure = make_structure("msp-pipd")
    full = structure.gains_from_mapping(TUNED_MSP)
    iv = stability_interval(G2, structure, TUNED_MSP)
    count0, (w, phase, direction) = iv.count_at_zero, iv.frequencies
    for low, high in ((4.7, 5.3), (4.0, 6.0), (4.9, 4.9), (5.5, 7.0), (3.0, 5.0)):
        ours = stable_fractions(G2, structure, full, low, high)[0]
        assert ours == pytest.approx(iv.stable_fraction(low, high), abs=1e-12), (low, high)
        # the interval's walk against the Python walk along every crossing delay
        reference = _walked_coverage(count0, w, phase, direction, iv.horizon, low, high)
        assert iv.stable_fraction(low, high) == reference[0]
        assert iv.unstable_roots_at(low) == reference[2]
    assert stable_fractions(G2, structure, full, 4.7, 5.3)[0] == 1.0
    assert iv.covers(4.7, 5.3) and not iv.covers(4.0, 5.3)
    share = stable_fractions(G2, structure, full, 4.0, 6.0)[0]
    assert 0.0 < share < 1.0


def test_a_neutral_loop_is_refused_with_the_way_out() -> None:
    # ideal derivative, Kd > 0, relative degree one: the equation is neutral
    with pytest.raises(DeadtimeError, match=r"neutral.*filtered"):
        stability_interval(get_plant("exp(-s)/(s+1)"), make_structure("pipd"),
                           {"Kp1": 1.0, "Ki": 0.5, "Kd": 0.5, "Kp2": 0.0})
    filtered = make_structure("pipd", derivative="filtered")
    iv = stability_interval(get_plant("exp(-s)/(s+1)"), filtered,
                            {"Kp1": 1.0, "Ki": 0.5, "Kd": 0.5, "Kp2": 0.0})
    assert iv.nominal_stable


def test_the_predictor_model_loop_is_checked() -> None:
    # The paper's HBO gains make the Smith predictor's own controller unstable: with
    # the plant output held at zero (a zero plant), its model loop diverges.
    gains = {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2}
    mild = {"Kp1": 1.0, "Ki": 0.2, "Kd": 1.0, "Kp2": 0.3}
    structure = make_structure("sp-pipd", model_plant=G2)
    zero = Plant((0.0,), G2.den, G2.delay)  # y ≡ 0: only the controller and its model run
    for g, stable in ((gains, False), (mild, True)):
        assert stability_interval(G2, structure, g).model_loop_stable is stable
        run = simulate(zero, structure, g, Scenario(t_final=200.0, disturbance=0.0))
        assert bool(run.diverged[0]) is not stable
    assert stability_interval(G2, make_structure("pipd"), mild).model_loop_stable is None


@pytest.mark.slow
def test_random_loops_agree_with_long_simulations() -> None:
    # 60 random loops on the paper's plants, true delays 0.5–1.5 θ0; loops whose delay
    # is within 0.02 s of a change of stability are skipped (the sampled loop adds about
    # dt/2 of delay).
    from deadtime import G3

    rng = np.random.default_rng(11)
    checked = 0
    for trial in range(60):
        plant = (G1, G2, G3)[trial % 3]
        key = ("pipd", "sp-pipd", "msp-pipd")[(trial // 3) % 3]
        structure = make_structure(key)
        low, high = np.array(structure.bounds).T
        gains = dict(zip(structure.free_names, low + (high - low) * rng.random(len(low)) ** 2,
                         strict=True))
        true = plant.with_delay(plant.delay * rng.uniform(0.5, 1.5))
        model = replace(structure, model_plant=plant) if structure.uses_predictor \
            else structure
        iv = stability_interval(true, model, gains)
        near = [iv.unstable_roots_at(true.delay + d) == 0 for d in (-0.02, 0.02)]
        if near != [iv.nominal_stable] * 2:
            continue  # stability changes within 0.02 s
        stable = growth(true, model, gains, true.delay, t_final=400.0) < 1.0
        assert stable == iv.nominal_stable, (key, plant, true.delay, gains)
        checked += 1
    assert checked >= 50


def test_coverage_is_the_same_to_the_last_bit_alone_or_in_a_batch() -> None:
    # Tuning in lockstep evaluates candidates of several runs in one call: a
    # candidate's coverage must not depend on its neighbours.
    from deadtime.analysis.delay_stability import delay_coverage

    structure = make_structure("msp-pipd", model_plant=G2)
    rng = np.random.default_rng(2)
    low, high = np.array(structure.bounds).T
    full = structure.expand(low + (high - low) * rng.random((30, len(low))) ** 2)
    full[[3, 17]] = structure.gains_from_mapping(  # robust-tuned: covers 4–6 s
        {"Kp1": 0.69596, "Ki": 2.0, "Kd": 1.7022, "Kp2": 0.0, "Kc1": 3.087, "Kc2": 0.0})
    batch = delay_coverage(G2, structure, full, 4.0, 6.0)
    assert 0 < int(np.sum(batch.share == 1.0)) and np.any((batch.share > 0) & (batch.share < 1))
    for i in range(len(full)):
        alone = delay_coverage(G2, structure, full[i:i + 1], 4.0, 6.0)
        assert alone.share[0] == batch.share[i] and alone.roots[0] == batch.roots[i], i
        assert alone.gap[0] == batch.gap[i] or (np.isinf(alone.gap[0]) and np.isinf(batch.gap[i]))
    # ... and with a range per candidate (runs tuned for other ranges checked together)
    lows, highs = rng.uniform(3.0, 5.0, len(full)), rng.uniform(5.0, 8.0, len(full))
    mixed = delay_coverage(G2, structure, full, lows, highs)
    assert len(set(mixed.share.tolist())) > 2
    for i in range(len(full)):
        alone = delay_coverage(G2, structure, full[i:i + 1], float(lows[i]), float(highs[i]))
        assert alone.share[0] == mixed.share[i] and alone.roots[0] == mixed.roots[i], i
        assert alone.gap[0] == mixed.gap[i] or (np.isinf(alone.gap[0]) and np.isinf(mixed.gap[i]))


def _dense_crossings(terms: CharacteristicTerms, i: int) -> list[float]:
    """Reference for the banded scan: every point of the fine grid π/(32 θm) and the log
    ladder up to ω_K, sign changes of log|A| − log|B| refined by bisection."""
    from numpy.polynomial import polynomial as P

    w_k = terms.tail(i)[0]

    def g(w):
        s = 1j * w
        a = P.polyval(s, terms.a0[i]) + P.polyval(s, terms.a1[i]) * np.exp(-s * terms.model_delay)
        return np.log(np.abs(a)) - np.log(np.abs(P.polyval(s, terms.b0[i])))

    step = math.pi / (32.0 * terms.model_delay)
    ladder = 10.0 ** (np.arange(-600, 100 * math.log10(w_k) + 1) / 100.0)
    w = np.unique(np.concatenate((ladder, step * np.arange(1, math.floor(w_k / step) + 1),
                                  [w_k])))
    w = w[w <= w_k]
    values = g(w)
    roots = []
    for c in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        lo, hi, f_lo = w[c], w[c + 1], values[c]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if np.sign(g(np.array([mid]))[0]) == np.sign(f_lo):
                lo = mid
            else:
                hi = mid
        roots.append(0.5 * (lo + hi))
    return roots


def test_the_banded_predictor_scan_finds_what_a_dense_scan_finds() -> None:
    # The scan walks fine steps only near the band ||A0| − |B0|| ≤ 2|A1|; a dense
    # walk of every fine step is the reference (unstable and integrating plants too).
    from deadtime.analysis.delay_stability import _crossing_frequencies

    compared = with_crossings = 0
    for plant in (G1, G2, get_plant("exp(-0.5s)/((s-1)(s+2)(s+3))"),
                  get_plant("exp(-2s)/(s(s+1)^2)")):
        for key in ("sp-pipd", "msp-pipd"):
            structure = make_structure(key, model_plant=plant)
            rng = np.random.default_rng(4)
            low, high = np.array(structure.bounds).T
            full = structure.expand(low + (high - low) * rng.random((25, len(low))) ** 2)
            terms = CharacteristicTerms(plant, structure, full)
            found = _crossing_frequencies(terms)
            for i in np.flatnonzero(terms.retarded):
                ours = sorted(found[i][0].tolist())
                reference = _dense_crossings(terms, int(i))
                assert len(ours) == len(reference), (plant, key, i)
                np.testing.assert_allclose(ours, reference, rtol=1e-9)
                compared += 1
                with_crossings += bool(ours)
    assert compared >= 150 and with_crossings >= 100


@pytest.mark.parametrize("kd", [1e15, 1e6])
def test_absurd_gains_cover_nothing_and_get_a_clear_error_for_their_interval(kd: float) -> None:
    # Crossovers far beyond any loop's bandwidth would need billions of scan points
    # or crossing delays (this was a MemoryError): coverage says "not covered", the
    # interval refuses by name.
    from deadtime.analysis.delay_stability import delay_coverage

    structure = make_structure("msp-pipd")
    gains = {"Kp1": 1e4, "Ki": 1e-3, "Kd": kd, "Kp2": 0.0, "Kc1": 1e4, "Kc2": 0.0}
    coverage = delay_coverage(G2, structure, structure.gains_from_mapping(gains), 4.0, 6.0)
    assert coverage.share[0] == 0.0 and coverage.roots[0] == -1
    with pytest.raises(DeadtimeError, match="far too large"):
        stability_interval(G2, structure, gains)


def _walked_coverage(count0, w, phase, direction, horizon, low, high):
    """coverage_of's definition, in Python: every crossing delay up to the horizon,
    sorted, and the root count walked along them segment by segment."""
    from bisect import bisect_right

    items = []
    for wi, ph, d in zip(w.tolist(), phase.tolist(), direction.tolist(), strict=True):
        for k in range(0 if ph <= 0.0 else 1,
                       math.floor((horizon * wi + ph) / (2.0 * math.pi)) + 1):
            items.append(((2.0 * math.pi * k - ph) / wi, d))
    items.sort(key=lambda item: item[0])
    starts = [0.0] + [d for d, _ in items]
    counts = [0]
    for _, d in items:
        counts.append(counts[-1] + 2 * d)
    offset = count0 - counts[bisect_right(starts, 0.0) - 1]
    counts = [c + offset for c in counts]
    roots = counts[bisect_right(starts, low) - 1]
    ends = [*starts[1:], max(horizon, high)]
    if high <= low:
        share = 1.0 if roots == 0 and all(d != low for d, _ in items) else 0.0
    else:
        stable = 0.0
        for s, e, c in zip(starts, ends, counts, strict=True):
            if c == 0:
                stable += max(min(e, high) - max(s, low), 0.0)
        share = stable / (high - low)
    gap = 0.0
    if share == 0.0:
        gap = math.inf
        for s, e, c in zip(starts, [*starts[1:], horizon], counts, strict=True):
            if c == 0 and e > s:
                gap = min(gap, low - e) if e <= low else (
                    min(gap, s - high) if s >= high else 0.0)
    return share, gap, roots


def test_coverage_from_the_range_alone_equals_the_walk_of_every_crossing() -> None:
    # coverage_of walks only the crossing delays up to the range's end (and lists them
    # all only for the gap, when none of the range is stable); share, gap and roots
    # must be those of the walk along every delay up to the horizon, to the last bit:
    # tuned and random candidates, ranges that start at 0, start, end or sit exactly at
    # a crossing delay, hold none, or run past the horizon.
    from deadtime.analysis.delay_kernels import coverage_of
    from deadtime.analysis.delay_stability import _count_at_zero, _crossing_frequencies

    compared = partly = 0
    for plant in (G1, G2, get_plant("exp(-2s)/(s(s+1)^2)")):
        for key in ("pipd", "sp-pipd", "msp-pipd"):
            structure = make_structure(key, derivative="filtered")
            rng = np.random.default_rng(8)
            low, high = np.array(structure.bounds).T
            full = structure.expand(low + (high - low) * rng.random((20, len(low))) ** 2)
            terms = CharacteristicTerms(plant, structure, full)
            found = _crossing_frequencies(terms)
            theta = plant.delay
            for i in range(terms.size):
                w, phase, direction = found[i]
                count0 = _count_at_zero(terms, i)[0]
                delays = sorted((2 * math.pi * k - p) / f for f, p in zip(w, phase, strict=True)
                                for k in range(0 if p <= 0 else 1, 3))
                edges = [(d, d + 0.5) for d in delays[:2]] + [(d - 0.5, d) for d in delays[:2]]
                edges += [(d, d) for d in delays[:1]]
                ranges = [(0.8 * theta, 1.2 * theta), (theta, theta),
                          (0.5 * theta, 2.0 * theta), (0.0, theta), (0.0, 0.0), *edges]
                for lo, hi in ranges:
                    if lo < 0.0:
                        continue
                    # the tuning's horizon, and one the range runs past (the walk then
                    # takes the last segment on to the range's end)
                    for horizon in (3.0 * max(hi, theta), 0.75 * hi):
                        if horizon <= 0.0:
                            continue
                        ours = coverage_of(count0, w, phase, direction, horizon, lo, hi)
                        reference = _walked_coverage(count0, w, phase, direction, horizon,
                                                     lo, hi)
                        assert (float(ours[0]), float(ours[1]), int(ours[2])) == reference, (
                            plant, key, i, lo, hi, horizon)
                        compared += 1
                        partly += 0.0 < reference[0] < 1.0
    assert compared >= 1400 and partly >= 100


def _libm_scan(a0, a1, b0, model_delay, w_k):
    """scan_crossings with every point's g from libm's cos and sin (``_parts``)."""
    import cmath

    from deadtime.analysis.delay_kernels import LADDER, _illinois, _log_ratio, _parts, _scan_points
    from deadtime.analysis.delay_stability import _BAND_MARGIN

    points, _ = _scan_points(a0, a1, b0, model_delay, w_k, LADDER, _BAND_MARGIN)
    g = []
    for w in points.tolist():
        ra, ia, rb, ib = _parts(a0, a1, b0, model_delay, w)
        g.append((ra * ra + ia * ia) - (rb * rb + ib * ib))
    found = []
    for i in range(len(points) - 1):
        if np.sign(g[i]) * np.sign(g[i + 1]) < 0.0:
            left, right = float(points[i]), float(points[i + 1])
            f_left = _log_ratio(a0, a1, b0, model_delay, left)
            f_right = _log_ratio(a0, a1, b0, model_delay, right)
            root = (_illinois(a0, a1, b0, model_delay, left, right, f_left, f_right)
                    if np.sign(f_left) * np.sign(f_right) < 0.0
                    else (left if abs(f_left) <= abs(f_right) else right))
            ra, ia, rb, ib = _parts(a0, a1, b0, model_delay, root)
            found.append((root, cmath.phase(-complex(ra, ia) / complex(rb, ib)),
                          1 if g[i] < 0.0 else -1))
    return found


def test_the_scan_s_tabled_phases_give_libm_s_crossings_to_the_last_bit() -> None:
    # The fine points read cos and sin of their phase from tables and fall back on
    # libm near g = 0: every crossing (ω, phase, direction) must be the one a scan
    # with libm's values at every point finds.
    from deadtime.analysis.delay_kernels import LADDER, scan_crossings
    from deadtime.analysis.delay_stability import _BAND_MARGIN

    compared = crossings = 0
    for plant in (G1, G2, get_plant("exp(-0.5s)/((s-1)(s+2)(s+3))"),
                  get_plant("exp(-2s)/(s(s+1)^2)")):
        for key in ("sp-pipd", "msp-pipd"):
            structure = make_structure(key, model_plant=plant)
            rng = np.random.default_rng(9)
            low, high = np.array(structure.bounds).T
            full = structure.expand(low + (high - low) * rng.random((15, len(low))) ** 2)
            terms = CharacteristicTerms(plant, structure, full)
            for i in np.flatnonzero(terms.retarded):
                w_k = terms.tail(int(i))[0]
                args = (terms.a0[i], terms.a1[i], terms.b0[i], terms.model_delay)
                w, phase, direction = scan_crossings(*args, w_k, LADDER, _BAND_MARGIN)
                ours = list(zip(w.tolist(), phase.tolist(), direction.tolist(), strict=True))
                assert ours == _libm_scan(*args, w_k), (plant, key, i)
                compared += 1
                crossings += len(ours)
    assert compared >= 100 and crossings >= 500


def test_a_split_predictor_s_count_leaves_out_only_the_cancelled_model_pole() -> None:
    # The unstable rule's FSP runs as one stable system (docs/structures.md §4b), so
    # the model's pole at +1/T, a root of F at every θ, is no root of the loop: the
    # library's count is Stépán's on the exact quasi-polynomial less one, at θ0 and
    # beyond the interval, where the loop is unstable for real.
    from deadtime.tuning.rules import fsp_rule

    plant = get_plant("0.8*exp(-1.2s)/(5s-1)")
    design = fsp_rule(plant, t0=3.0, tf=1.0)
    gains = np.atleast_2d(design.structure.gains_from_mapping(design.gains))
    counts = []
    for theta in (1.2, 2.5):
        moved = plant.with_delay(theta)
        terms = CharacteristicTerms(moved, design.structure, gains)
        assert terms.fixed_roots == 1
        expected = _stepan_count(terms.a0[0], terms.a1[0], terms.b0[0],
                                 terms.model_delay, theta)
        assert expected is not None
        counts.append(expected)
        assert stability_intervals(moved, design.structure, gains)[0].unstable_roots == (
            expected - 1)
    assert counts[0] == 1 and counts[1] >= 3  # stable at θ0; a pair has crossed at 2.5
