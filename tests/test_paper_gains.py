"""The paper's tuned gains (Tables 2/4/6) re-simulated in our structures (docs/paper.md)."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import BatchCost, Objective, make_structure
from deadtime.plant import PAPER_PLANTS
from tests.conftest import PAPER_GAINS


@pytest.mark.parametrize(("plant", "optimizer"), list(PAPER_GAINS))
def test_paper_gains_diverge_standalone_and_are_stable_in_a_smith_predictor(
    plant: str, optimizer: str
) -> None:
    gains = np.array([PAPER_GAINS[(plant, optimizer)]])
    standalone = BatchCost(PAPER_PLANTS[plant], make_structure("pipd"))
    predictor = BatchCost(PAPER_PLANTS[plant], make_structure("sp-pipd"))
    m_alone = standalone.metrics(gains)
    m_sp = predictor.metrics(gains)
    assert m_alone.diverged[0], "the delay in the loop makes these gains unstable"
    f_alone = standalone(gains)[0]
    assert np.isfinite(f_alone) and f_alone >= Objective().penalty_base(standalone.scenario)
    assert not m_sp.diverged[0]
    # docs/paper.md: with d = 0.1 at 50 s over 100 s these predictor gains give F ≈ 103–106,
    # dominated by ∫|u| ≈ 100·(1 − d/2)... close to 100.
    f_sp = predictor(gains)[0]
    assert 100.0 < f_sp < 110.0
    assert m_sp.iau[0] > m_sp.iae[0]
