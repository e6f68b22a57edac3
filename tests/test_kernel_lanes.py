"""The kernel's lane layout does not show in results.

A batch is cut into blocks of ``VECTOR_LANES`` (the last one padded) and a
remainder of single lanes; each is compiled code of its own. A candidate's
accumulators, divergence step and traces must be the same to the last bit
wherever it lands, including next to candidates that diverge early.
"""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, ModifiedSmithPredictor, Plant, Scenario, make_structure
from deadtime.delay.profiles import SineDelay
from deadtime.simulate.kernel import SCALAR_TAIL, VECTOR_LANES
from deadtime.simulate.simulator import Simulator

SIZES = sorted({1, SCALAR_TAIL, SCALAR_TAIL + 1, VECTOR_LANES - 1, VECTOR_LANES,
                VECTOR_LANES + 1, VECTOR_LANES + SCALAR_TAIL, VECTOR_LANES + SCALAR_TAIL + 1,
                2 * VECTOR_LANES + 3})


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


def test_a_study_warms_one_job_per_kernel_specialization() -> None:
    from deadtime.campaign import campaign_from_mapping
    from deadtime.campaign.executor import _warm_jobs
    from deadtime.simulate import kernel
    from deadtime.simulate.simulator import warm_kernels

    spec = campaign_from_mapping({"campaign": {
        "plants": ["G1", "G2"], "structures": ["pipd", "msp-pipd"], "seeds": 2,
        "optimizers": [{"name": "hbo"}, {"name": "pso"}]}})
    jobs = _warm_jobs(spec.runs())
    # G1 is second order, G2 third; with and without the predictor; 1 and 8 lanes
    assert len(jobs) == 2 * 2 * 2
    plant, structure, n = next(j for j in jobs if j[0].order == 2 and j[1].uses_predictor
                               and j[2] == 1)
    # In a full test run this specialization is compiled already: forget it first, so
    # that only the warm-up can bring it back.
    kernel._ENTRY_POINTS.pop((2, 2, 1, True), None)
    warm_kernels((plant, structure, n))
    assert (2, 2, 1, True) in kernel._ENTRY_POINTS  # orders, lanes, predictor
