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
    # the seeds' own polish now walks most of the way there (2.426, where the steepest-
    # descent polish stayed at 2.522); the screened start's basin is still lower
    assert seeds_only is not None and found.fun < seeds_only.fun
    assert seeds_only.certificate.certified  # a local optimum too: another basin's


def test_a_looser_bound_never_costs_more(p8) -> None:  # type: ignore[no-untyped-def]
    seeds = ({"Kp": 0.3, "Ki": 0.2},)  # a timid PI: feasible at every bound
    tight, loose = certify_cells(p8.plant.plant, _cells(p8, "PI", (1.4, 2.0), seeds))
    assert tight is not None and loose is not None
    assert loose.fun <= tight.fun
    assert loose.certificate.ms > 1.4 + 1e-3  # the looser bound is used, not only met


class _Box:
    """A structure's search box, all ``_screened`` reads of it."""

    bounds = ((0.0, 10.0), (0.0, 10.0), (0.0, 1.0))


class _OneBasin:
    """A cost with one sharp basin (every draw feasible): the cheapest draws crowd."""

    def below(self, x, thresholds):  # type: ignore[no-untyped-def]
        import numpy as np

        return np.sum((x - np.array([1.0, 2.0, 0.5])) ** 2, axis=1)


def test_screened_starts_are_spread_out_cheapest_first(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from deadtime import portable
    from deadtime.tuning.local import SCALE

    box = np.asarray(_Box.bounds)
    scale = SCALE * (box[:, 1] - box[:, 0])
    span = portable.arcsinh(box[:, 1] / scale) - portable.arcsinh(box[:, 0] / scale)

    def where(x):  # type: ignore[no-untyped-def]
        return portable.arcsinh(x / scale) / span

    crowded = certify._screened(_OneBasin(), _Box(), 7, 1e9)  # type: ignore[arg-type]
    monkeypatch.setattr(certify, "SCREEN_SPREAD", 0.0)
    cheapest = certify._screened(_OneBasin(), _Box(), 7, 1e9)  # type: ignore[arg-type]
    assert len(crowded) == len(cheapest) == certify.SCREENED_STARTS
    np.testing.assert_array_equal(crowded[0], cheapest[0])  # the cheapest draw first
    costs = _OneBasin().below(np.array(crowded), None)
    assert list(costs) == sorted(costs)
    gaps = [np.abs(where(a) - where(b)).max() for i, a in enumerate(crowded)
            for b in crowded[i + 1:]]
    assert min(gaps) >= 0.3 - 1e-12
    near = [np.abs(where(a) - where(b)).max() for i, a in enumerate(cheapest)
            for b in cheapest[i + 1:]]
    assert min(near) < 0.3  # without the spread the four crowd into the basin


@pytest.fixture(scope="module")
def g2():  # type: ignore[no-untyped-def]
    (case,) = prepare([p for p in load_batch("default") if p.label == "G2"])
    return case


def test_the_pi_pd_feeds_back_what_the_pid_does(g2) -> None:  # type: ignore[no-untyped-def]
    """Without a set-point change the PI-PD's loop is the PID's with Kp = Kp1 + Kp2 (the
    same derivative filter): the same load IAE and Ms, whatever the split."""
    import numpy as np

    from deadtime.tuning.tune import tuning_cost

    (pid,) = _cells(g2, "PID", (1.4,), ())
    (pipd,) = _cells(g2, "PI-PD", (1.4,), ())
    pid_cost = tuning_cost(g2.plant.plant, pid.structure, pid.scenario, pid.objective)
    pipd_cost = tuning_cost(g2.plant.plant, pipd.structure, pipd.scenario, pipd.objective)
    kp, ki, kd = 0.2972, 0.0964, 0.6424
    x_pid = np.array([[kp, ki, kd]])
    iae, ms = pid_cost.inner(x_pid)[0], pid_cost.sensitivity(x_pid)[0]
    for share in (1.0, 0.6, 0.0):  # Kp1 = share·Kp, Kp2 = the rest
        x = np.array([[share * kp, ki, kd, (1.0 - share) * kp]])
        assert pipd_cost.inner(x)[0] == pytest.approx(iae, rel=1e-9)
        assert pipd_cost.sensitivity(x)[0] == pytest.approx(ms, rel=1e-9)


def test_the_pi_pd_starts_from_the_pids_optimum(g2, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    timid_pid = ({"Kp": 0.1, "Ki": 0.03, "Kd": 0.0},)
    timid_pipd = ({"Kp1": 0.05, "Ki": 0.03, "Kd": 0.0, "Kp2": 0.05},)
    cells = _cells(g2, "PID", (1.4,), timid_pid) + _cells(g2, "PI-PD", (1.4,), timid_pipd)
    pid, pipd = certify_cells(g2.plant.plant, cells)
    assert pid is not None and pipd is not None
    assert "PID's optimum" in pipd.starts
    assert pipd.fun <= pid.fun * (1.0 + 1e-9)
