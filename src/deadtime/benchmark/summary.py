"""What the benchmark's numbers say: the comparison matrices, the headline table,
the winners and the paper's claim restated at equal Ms (docs/benchmark.md, "Report").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from deadtime.benchmark.profiles import FloatArray, performance_profile, performance_ratios
from deadtime.benchmark.run import PUBLISHED_MSP, BenchmarkResult, Entry

PROFILE_TAUS = (1.0, 1.1, 1.25, 1.5, 2.0, 3.0)  # the headline's columns ρ(τ)
PAPER = "MSP-PI-PD"
RIVALS = ("PI-PD", "FSP-PI-PD")  # what the paper's claim is checked against


@dataclass(frozen=True)
class Comparison:
    """Load IAE of every method on every plant at one Ms (inf: failed or missing)."""

    ms_target: float | None  # None: the published settings
    plants: list[str]
    methods: list[str]
    costs: FloatArray  # (plants, methods)
    entries: dict[tuple[str, str], Entry]

    @property
    def ratios(self) -> FloatArray:
        return performance_ratios(self.costs)

    def profile(self, taus: tuple[float, ...] | list[float]) -> FloatArray:
        return performance_profile(self.costs, taus)


def comparison(result: BenchmarkResult, ms_target: float | None) -> Comparison:
    """The methods compared at ``ms_target`` (detuned rules, optimal structures), or
    with None every method at its published setting (Ms whatever it gives)."""
    if ms_target is None:
        chosen = [e for e in result.entries if e.kind == "published"]
    else:
        chosen = result.at(ms_target)
    plants = [c.plant.label for c in result.cases]
    methods = list(dict.fromkeys(e.method for e in chosen))
    entries = {(e.plant, e.method): e for e in chosen}
    costs = np.full((len(plants), len(methods)), np.inf)
    for i, p in enumerate(plants):
        for j, m in enumerate(methods):
            entry = entries.get((p, m))
            if entry is not None:
                costs[i, j] = entry.load_iae
    return Comparison(ms_target, plants, methods, costs, entries)


def _ms_name(ms_target: float | None) -> str:
    return "published" if ms_target is None else f"Ms ≤ {ms_target:g}"


def headline(result: BenchmarkResult) -> list[dict[str, object]]:
    """Per Ms and method: the profile at PROFILE_TAUS (ρ(1): how often it is the best),
    the share that works, the geometric mean of its ratio where it works, and the
    share covering ±10 % and ±20 % of the delay (of the plants that have one)."""
    rows: list[dict[str, object]] = []
    delays = {c.plant.label: c.plant.plant.delay for c in result.cases}
    for target in [*result.settings.ms_levels, None]:
        comp = comparison(result, target)
        if not comp.methods:
            continue
        prof = comp.profile(list(PROFILE_TAUS))
        ratios = comp.ratios
        for j, method in enumerate(comp.methods):
            finite = ratios[:, j][np.isfinite(ratios[:, j])]
            crit = [comp.entries[(p, method)].criteria for p in comp.plants
                    if (p, method) in comp.entries]
            ok = [c for c in crit if c is not None and c.works]
            delayed = sum(1 for p in comp.plants if delays[p] > 0.0) or 1
            row: dict[str, object] = {"ms": _ms_name(target), "method": method}
            row |= {f"best within {t:g}×": float(prof[k, j]) for k, t in enumerate(PROFILE_TAUS)}
            row |= {"works": float(np.mean(np.isfinite(comp.costs[:, j]))),
                    "geomean ratio": _geomean(finite) if finite.size
                    else math.nan,
                    "covers ±10 %": sum(c.covers_10 for c in ok) / delayed,
                    "covers ±20 %": sum(c.covers_20 for c in ok) / delayed,
                    "median Ms": float(np.median([c.ms for c in ok])) if ok else math.nan}
            rows.append(row)
    return rows


def winners(result: BenchmarkResult) -> list[dict[str, object]]:
    """Per plant and Ms: the method with the lowest load IAE and its margin over the
    runner-up (how much worse the second best is, %)."""
    rows: list[dict[str, object]] = []
    tau = {c.plant.label: c.tau for c in result.cases}
    family = {c.plant.label: c.plant.family for c in result.cases}
    for target in result.settings.ms_levels:
        comp = comparison(result, target)
        for i, p in enumerate(comp.plants):
            order = np.argsort(comp.costs[i], kind="stable")
            first = comp.costs[i, order[0]] if comp.methods else math.inf
            if not math.isfinite(first):
                rows.append({"plant": p, "family": family[p], "tau": tau[p],
                             "ms": target, "winner": "", "load IAE": math.nan,
                             "runner-up": "", "margin %": math.nan})
                continue
            second = comp.costs[i, order[1]] if len(order) > 1 else math.inf
            rows.append({"plant": p, "family": family[p], "tau": tau[p], "ms": target,
                         "winner": comp.methods[order[0]], "load IAE": float(first),
                         "runner-up": comp.methods[order[1]] if len(order) > 1 else "",
                         "margin %": float(100.0 * (second / first - 1.0))})
    return rows


@dataclass(frozen=True)
class ClaimCheck:
    """The paper's MSP + PI-PD against one rival at one Ms, over the batch."""

    ms_target: float
    rival: str
    compared: int  # plants where both work
    wins: int  # of those, where the MSP's load IAE is lower
    median_ratio: float  # MSP / rival on those plants (< 1: the MSP better)
    msp_fails: int
    rival_fails: int


def claim_checks(result: BenchmarkResult) -> list[ClaimCheck]:
    out = []
    for target in result.settings.ms_levels:
        comp = comparison(result, target)
        if PAPER not in comp.methods:
            continue
        msp = comp.costs[:, comp.methods.index(PAPER)]
        for rival in RIVALS:
            if rival not in comp.methods:
                continue
            other = comp.costs[:, comp.methods.index(rival)]
            both = np.isfinite(msp) & np.isfinite(other)
            ratio = msp[both] / other[both]
            out.append(ClaimCheck(target, rival, int(both.sum()), int(np.sum(ratio < 1.0)),
                                  float(np.median(ratio)) if ratio.size else math.nan,
                                  int(np.sum(~np.isfinite(msp))),
                                  int(np.sum(~np.isfinite(other)))))
    return out


def claim_verdict(checks: list[ClaimCheck]) -> tuple[str, str]:
    """(verdict, why) for "MSP + PI-PD tuned by HBO beats the PI-PD", at equal Ms."""
    against = [c for c in checks if c.rival == "PI-PD" and c.compared]
    if not against:
        return "not tested", "no Ms level where both the MSP and the PI-PD were tuned"
    shares = [c.wins / c.compared for c in against]
    parts = [f"Ms ≤ {c.ms_target:g}: the MSP wins on {c.wins} of {c.compared} plants, "
             f"median load-IAE ratio MSP/PI-PD {c.median_ratio:.3g}" for c in against]
    if min(shares) >= 2 / 3:
        verdict = "holds"
    elif max(shares) <= 1 / 3:
        verdict = "does not hold"
    else:
        verdict = "partly holds"
    return verdict, "; ".join(parts)


@dataclass(frozen=True)
class Certification:
    """How the optimal controllers are known to be optima (docs/benchmark.md,
    "Certified optima"): of ``optimal`` controllers, ``certified`` passed the local
    stage's final poll, ``active`` of them with Ms on its bound (the others interior
    stationary points), ``beyond_box`` took a gain above the global search's box,
    ``at_box_bound`` have one on it (the box deciding them: 0 expected), ``at_cap`` one
    at the local stage's cap (``local.FAR`` × the box's width: the IAE still falling
    as that gain grows with Ms within the bound — a supremum, not an optimum), and
    ``violations`` are the (plant, Ms, objective, structure, contained, ratio) where a
    structure costs more than one it contains."""

    optimal: int
    certified: int
    active: int
    beyond_box: int
    at_box_bound: int
    violations: tuple[tuple[str, float, str, str, str, float], ...]
    at_cap: int = 0

    def describe(self) -> str:
        return (f"{self.certified} of {self.optimal} optimal controllers certified "
                f"({self.active} with Ms on its bound, {self.certified - self.active} "
                f"interior), {self.beyond_box} beyond the search box, {self.at_box_bound} on "
                f"its bound, {self.at_cap} at the local stage's cap (the IAE still falling "
                f"as a gain grows), {len(self.violations)} nesting violations")


def certification(result: BenchmarkResult) -> Certification:
    """The ``Certification`` of a result (the boxes those of ``methods.search_bounds``
    for each plant's model)."""
    from deadtime.benchmark.certify import violations
    from deadtime.benchmark.methods import search_bounds
    from deadtime.benchmark.optimal import STRUCTURES
    from deadtime.tuning.local import FAR

    optimal = [e for e in result.entries if e.kind == "optimal" and e.certificate]
    certified = [e for e in optimal if e.certificate and e.certificate["certified"]]
    models = {c.plant.label: c.model for c in result.cases}
    at_bound = at_cap = 0
    for e in optimal:
        model = models[e.plant]
        key, options = STRUCTURES[e.method.partition(" (")[0]]
        fixed = options.get("fixed", {})
        assert model is not None and isinstance(fixed, dict)
        box = {n: b for n, b in search_bounds(model, key).items() if n not in fixed}
        if any(abs(e.gains[n] - hi) <= 1e-6 * hi for n, (_, hi) in box.items()):
            at_bound += 1
        if any(e.gains[n] >= (1.0 - 1e-6) * FAR * (hi - lo) for n, (lo, hi) in box.items()):
            at_cap += 1
    found = []
    for target in result.settings.ms_levels:
        groups: dict[tuple[str, str], dict[str, float]] = {}
        for e in result.at(target):
            if e.kind != "optimal":
                continue
            base, _, objective = e.method.partition(" (")
            groups.setdefault((e.plant, objective.rstrip(")")), {})[base] = e.load_iae
        for (plant, objective), costs in groups.items():
            found += [(plant, target, objective or "load", outer, inner, ratio)
                      for outer, inner, ratio in violations(costs)]
    return Certification(
        len(optimal), len(certified),
        sum(bool(e.certificate and e.certificate["active"]) for e in certified),
        sum(bool(e.certificate and e.certificate["beyond_box"]) for e in optimal),
        at_bound, tuple(found), at_cap)


__all__ = ["PAPER", "PUBLISHED_MSP", "Certification", "ClaimCheck", "Comparison",
           "certification", "claim_checks", "claim_verdict", "comparison", "headline",
           "winners"]


def _geomean(values: NDArray[np.float64]) -> float:
    """exp(mean(log x)) with the C library's exp and log (numpy's are SVML's on AVX-512)."""
    return math.exp(math.fsum(math.log(float(x)) for x in values) / values.size)
