"""The local stage's starts (``benchmark.certify``): where a global search's seeds all
sit in one basin, the screened random starts find the better one an independent,
ten times longer search finds; the extra starts can only improve on the seeds'
optimum; and a looser Ms bound never costs more than a tighter one."""

from __future__ import annotations

import pytest

from deadtime.benchmark import certify
from deadtime.benchmark.batches import load_batch
from deadtime.benchmark.certify import Cell, certify_cells
from deadtime.benchmark.optimal import OptimalSettings, optimal_campaigns
from deadtime.benchmark.run import prepare

# FSP-PI-PD on P8 a=0.5 (the default batch) at Ms <= 1.4: two HBO 25 x 30 seeds both
# ended with Kd = Kp2 = 0, i.e. at the FSP-PI's optimum (load IAE 3.796);
# benchmarks/optimality_gap.py (DE and PSO with 7 500 evaluations each, the local stage
# from them and 20 random feasible starts) found 2.4044 (benchmarks/README.md).
SEEDS = ({"Kp1": 0.6856130313642042, "Ki": 0.2630207132354605, "Kd": 0.0, "Kp2": 0.0},
         {"Kp1": 0.22371027888809908, "Ki": 0.2785531727708992, "Kd": 0.0, "Kp2": 0.0})
LONG_SEARCH = 2.4044


@pytest.fixture(scope="module")
def p8():  # type: ignore[no-untyped-def]
    (case,) = prepare([p for p in load_batch("default") if p.label == "P8 a=0.5"])
    return case


def _cells(case, label, levels, seeds):  # type: ignore[no-untyped-def]
    experiments = case.experiments
    (campaign,) = optimal_campaigns(case.plant, case.model, experiments, levels, (label,),
                                    OptimalSettings(seeds=1))
    load = next(e.value for e in campaign.scenarios if e.label == "load")
    return [Cell(label, campaign.structure(label), "load", load, f"ms-{ms:g}",
                 campaign.objective(f"ms-{ms:g}"), seeds,
                 (experiments.load, experiments.setpoint)) for ms in levels]


def test_screened_starts_find_the_basin_the_seeds_missed(p8, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    cells = _cells(p8, "FSP-PI-PD", (1.4,), SEEDS)
    (found,) = certify_cells(p8.plant.plant, cells)
    assert found is not None and found.certificate.certified
    assert found.fun <= LONG_SEARCH * 1.01
    assert any(s.startswith("screened") for s in found.starts[:1])  # the winner's start
    monkeypatch.setattr(certify, "SCREENED_STARTS", 0)
    (seeds_only,) = certify_cells(p8.plant.plant, cells)
    assert seeds_only is not None and seeds_only.fun > 1.01 * LONG_SEARCH  # another basin
    assert found.fun < seeds_only.fun


def test_a_looser_bound_never_costs_more(p8) -> None:  # type: ignore[no-untyped-def]
    seeds = ({"Kp": 0.3, "Ki": 0.2},)  # a timid PI: feasible at every bound
    tight, loose = certify_cells(p8.plant.plant, _cells(p8, "PI", (1.4, 2.0), seeds))
    assert tight is not None and loose is not None
    assert loose.fun <= tight.fun
    assert loose.certificate.ms > 1.4 + 1e-3  # the looser bound is used, not only met
