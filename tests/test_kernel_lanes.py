"""The kernel's lane layout does not show in results.

A batch is cut into blocks of ``VECTOR_LANES`` (the last one padded) and a
remainder of up to ``SCALAR_TAIL`` single lanes; each is compiled code of its own. A candidate's
accumulators, divergence step and traces must be the same to the last bit
wherever it lands, including next to candidates that diverge early.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from deadtime import G2, ModifiedSmithPredictor, Plant, Scenario, make_structure
from deadtime.delay.profiles import SineDelay
from deadtime.simulate.batch import blocks
from deadtime.simulate.kernel import SCALAR_TAIL, VECTOR_LANES
from deadtime.simulate.simulator import Abandon, DelayLanes, Simulator

SIZES = sorted({1, SCALAR_TAIL, SCALAR_TAIL + 1, VECTOR_LANES - 1,
                VECTOR_LANES, VECTOR_LANES + 1, VECTOR_LANES + SCALAR_TAIL,
                VECTOR_LANES + SCALAR_TAIL + 1, 2 * VECTOR_LANES + 3})


def test_the_sizes_reach_every_kind_of_block() -> None:
    kinds = {(lanes, count == lanes) for n in SIZES for lanes, _, count in blocks(n)}
    # one lane alone and several one at a time; full and padded blocks of eight
    assert kinds >= {(1, True), (1, False), (VECTOR_LANES, True), (VECTOR_LANES, False)}
    for n in SIZES:  # every candidate in exactly one block
        covered = [i for _, first, count in blocks(n) for i in range(first, first + count)]
        assert covered == list(range(n))


def _cases() -> list[tuple[str, Simulator]]:
    short = Scenario(t_final=15.0, dt=0.02, disturbance_time=8.0)
    return [
        ("msp ideal", Simulator(G2, ModifiedSmithPredictor(), short)),
        # unstable, no delay: with FMA contraction vector and scalar code differed here
        ("msp unstable", Simulator(Plant((1.0,), (1.0, -0.375), 0.0), ModifiedSmithPredictor(),
                                   Scenario(t_final=20.0, dt=0.05, disturbance_time=10.0))),
        ("pid filtered", Simulator(G2.with_delay(0.0), make_structure("pid"), short)),
        ("sp varying delay", Simulator(
            G2, make_structure("sp-pipd"),
            Scenario(t_final=15.0, dt=0.02, disturbance_time=8.0,
                     plant_delay=SineDelay(mean=5.0, amplitude=0.4, period=6.0)))),
    ]


@pytest.mark.parametrize("name, sim", _cases(), ids=[c[0] for c in _cases()])
def test_every_candidate_is_bitwise_the_same_alone_or_in_any_batch(name: str,
                                                                   sim: Simulator) -> None:
    rng = np.random.default_rng(7)
    low, high = np.array(sim.structure.bounds).T
    pool = low + (high - low) * rng.random((max(SIZES), len(low)))
    pool[1] = high * 50.0  # far out of bounds: diverges within a few steps
    if name == "msp unstable":  # the draw that caught the difference (Ki, Kc1, Kc2 only)
        pool[2] = [0.0, 1.0, 0.0, 0.0, 1.0, 0.3125]
    full = sim.structure.expand(pool)
    alone = [sim.run(full[i:i + 1], trace=True) for i in range(len(full))]
    assert any(a.div_step[0] >= 0 for a in alone) and any(a.div_step[0] < 0 for a in alone)
    for n in SIZES:
        batch = sim.run(full[:n], trace=True)
        for i in range(n):
            np.testing.assert_array_equal(batch.acc[i], alone[i].acc[0], err_msg=f"n={n}, i={i}")
            assert batch.div_step[i] == alone[i].div_step[0]
            np.testing.assert_array_equal(batch.y[i], alone[i].y[0])
            np.testing.assert_array_equal(batch.u[i], alone[i].u[0])



# The output switches are run-time branches, the same whatever the plant: the
# unstable first-order case (there for vector against scalar code) adds nothing here.
_SWITCH_CASES = [c for c in _cases() if c[0] != "msp unstable"]


@pytest.mark.parametrize("name, sim", _SWITCH_CASES, ids=[c[0] for c in _SWITCH_CASES])
def test_a_call_that_needs_fewer_outputs_gives_the_same_bits_for_those(
        name: str, sim: Simulator) -> None:
    # A cost-only call skips the moments and step-response figures (the kernel's
    # run-time switches): what it computes must be what a call computing everything
    # gives, to the last bit, with early abandoning and divergence; the rest is NaN.
    from deadtime.simulate.kernel import (
        IAE,
        IAU,
        ISE,
        MOMENT_COLUMNS,
        PEAK,
        T90,
        WINDOW_COLUMNS,
    )

    rng = np.random.default_rng(5)
    low, high = np.array(sim.structure.bounds).T
    n = VECTOR_LANES + 1  # a block of eight and one lane
    full = sim.structure.expand(low + (high - low) * rng.random((n, len(low))))
    full[2] = sim.structure.expand((high * 50.0)[None, :])[0]  # diverges
    everything = sim.run(full)
    terms, weights = np.array([IAE, IAU]), np.array([10.0, 1.0])
    threshold = float(np.median(everything.acc[:, terms] @ weights))
    for abandon, trace in itertools.product(
            (None, Abandon(np.full(n, threshold), terms, weights)), (False, True)):
        reference = sim.run(full, abandon=abandon, trace=trace)
        for wanted in ({IAE, IAU}, {IAE, ISE}, {IAU, PEAK}, {T90}):
            out = sim.run(full, abandon=abandon, columns=wanted, trace=trace)
            if trace:  # a traced run skips what it is not asked for too, the same traces
                assert out.y is not None and out.u is not None
                assert out.y.tobytes() == reference.y.tobytes()
                assert out.u.tobytes() == reference.u.tobytes()
            groups = [(IAE, IAU)] + [g for g in (MOMENT_COLUMNS, WINDOW_COLUMNS)
                                     if set(g) & wanted]
            computed = sorted({c for g in groups for c in g})
            np.testing.assert_array_equal(out.acc[:, computed], reference.acc[:, computed],
                                          err_msg=f"{wanted}")
            skipped = sorted(set(range(out.acc.shape[1])) - set(computed))
            assert np.isnan(out.acc[:, skipped]).all()
            np.testing.assert_array_equal(out.div_step, reference.div_step)
            np.testing.assert_array_equal(out.stop_step, reference.stop_step)
        if abandon is not None:
            assert (reference.stop_step >= 0).any() and (reference.stop_step < 0).any()
    # (what the full call computes is there: the NaNs above are the switches' doing)
    assert (everything.div_step >= 0).any()
    assert not np.isnan(everything.acc[:, [*MOMENT_COLUMNS, PEAK]]).any()


def test_a_study_compiles_one_job_per_set_of_orders_and_lane_count() -> None:
    from deadtime.campaign import campaign_from_mapping
    from deadtime.precompile import compile_job, kernel_jobs
    from deadtime.simulate import batch

    spec = campaign_from_mapping({"campaign": {
        "plants": ["G1", "G2"], "structures": ["pipd", "pid", "sp-pipd", "msp-pipd"],
        "seeds": 2, "optimizers": [{"name": "hbo"}, {"name": "pso"}]}})
    jobs = kernel_jobs((run.plant, run.structure) for run in spec.runs())
    # G1 is second order, G2 third; the structures without a predictor share one set of
    # orders (no model), those with the plant as their model another: per plant two,
    # each in 8 lanes and in 1, whatever the derivative's form or the outputs
    assert len(jobs) == 2 * 2 * 2
    assert sorted((j.plant.order, j.structure.uses_predictor, j.lanes) for j in jobs) == [
        (order, predictor, lanes) for order in (2, 3) for predictor in (False, True)
        for lanes in (1, VECTOR_LANES)]
    job = next(j for j in jobs if j.plant.order == 2 and j.lanes == VECTOR_LANES
               and not j.structure.uses_predictor)
    # In a full test run this specialization is compiled already: forget it first, so
    # that only the job can bring it back. Orders (plant, model, filter), lanes.
    key = (2, 0, 0, VECTOR_LANES)
    batch._ENTRY_POINTS.pop(key, None)
    compile_job(job)
    assert key in batch._ENTRY_POINTS


def test_lanes_that_differ_in_the_delay_give_each_delay_s_own_results() -> None:
    # A robust cost runs a candidate's delays side by side (DelayLanes): every row
    # must equal its own simulator's run to the last bit, early abandoning and
    # divergence included, for constant delays on and off the sample grid, zero
    # delay, and a time-varying delay in the same blocks.
    from dataclasses import replace

    from deadtime.delay.profiles import ConstantDelay

    structure = make_structure("msp-pipd")
    base = Scenario(t_final=15.0, dt=0.02, disturbance_time=8.0)
    delays = [ConstantDelay(d) for d in (4.0, 4.51, 5.0, 6.013, 0.0)]
    delays.append(SineDelay(mean=5.0, amplitude=0.4, period=6.0))
    sims = [Simulator(G2, structure, replace(base, plant_delay=p)) for p in delays]
    lanes = DelayLanes(tuple(sims))
    rng = np.random.default_rng(11)
    low, high = np.array(structure.bounds).T
    n = 2 * VECTOR_LANES + 3
    full = structure.expand(low + (high - low) * rng.random((n, len(low))))
    full[1] = structure.expand((high * 50.0)[None, :])[0]  # diverges at once
    which = rng.integers(0, len(sims), n)
    which[:len(sims)] = np.arange(len(sims))
    columns, weights = np.array([0, 4]), np.array([10.0, 1.0])
    full_cost = lanes.run(full, which).acc[:, columns] @ weights
    for threshold in (None, float(np.median(full_cost))):  # about half of them stop
        abandon = None if threshold is None else Abandon(np.full(n, threshold), columns,
                                                         weights)
        out = lanes.run(full, which, abandon)
        for i in range(n):
            alone = sims[which[i]].run(full[i:i + 1], abandon=None if abandon is None else
                                       Abandon(np.full(1, threshold), columns, weights))
            np.testing.assert_array_equal(out.acc[i], alone.acc[0], err_msg=f"row {i}")
            assert out.div_step[i] == alone.div_step[0]
            assert out.stop_step[i] == alone.stop_step[0]
        if threshold is None:
            assert np.any(out.div_step >= 0)
        else:
            assert np.any(out.stop_step >= 0) and np.any(out.stop_step < 0)


def test_delay_lanes_refuse_simulators_that_differ_in_more_than_the_delay() -> None:
    from deadtime import DeadtimeError

    a = Simulator(G2, make_structure("msp-pipd"), Scenario(t_final=5.0))
    b = Simulator(G2, make_structure("msp-pipd"), Scenario(t_final=6.0))
    assert not DelayLanes.fit([a, b])
    with pytest.raises(DeadtimeError, match="differ only in the plant's delay"):
        DelayLanes((a, b))


def test_a_lockstep_group_uses_only_the_specializations_its_compile_phase_compiles(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """What ``kernel_jobs`` lists for a loop is all that tuning it in lockstep and
    measuring the results needs: a pool's workers then compile nothing."""
    from deadtime import Objective
    from deadtime.optimize import HBO
    from deadtime.precompile import compile_job, kernel_jobs
    from deadtime.simulate import batch
    from deadtime.tuning import tune_many

    used: list[tuple[object, ...]] = []
    real = batch._specialization

    def recording(constants: tuple[object, ...], args: tuple[object, ...]):  # type: ignore[no-untyped-def]
        used.append(constants)
        return real(constants, args)

    monkeypatch.setattr(batch, "_specialization", recording)
    structure = ModifiedSmithPredictor()
    objective = Objective()
    for job in kernel_jobs([(G2, structure)]):
        compile_job(job)
    warmed = set(used)
    used.clear()
    tune_many(G2, structure, HBO(pop_size=9), [1, 2, 3], objective=objective,
              scenario=Scenario(t_final=20.0, dt=0.05, disturbance_time=10.0), max_iter=2)
    assert used and set(used) <= warmed
