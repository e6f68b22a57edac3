"""Golden values: a pinned reduced study, recorded before the run pipeline was unified.

``reduced_study.json`` was written by the code of that time (see
``make_reduced_study.py``); the pipeline must reproduce every run's id, generator,
F, gains and convergence history on any executor.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deadtime.campaign import campaign_from_mapping, run_campaign
from tests.golden.make_reduced_study import SPEC

GOLDEN = json.loads(Path(__file__).with_name("reduced_study.json").read_text())["runs"]


@pytest.mark.parametrize("executor", [None, 2])
def test_the_pipeline_reproduces_the_golden_runs(executor: int | None) -> None:
    records = run_campaign(campaign_from_mapping(SPEC), executor, progress=False).records
    assert len(records) == len(GOLDEN) == 60
    for golden, record in zip(GOLDEN, records, strict=True):
        where = f"{golden['plant']} {golden['structure']} {golden['optimizer']} " \
                f"seed {golden['seed_index']}"
        assert record.run_id == golden["run_id"], where  # the content key did not move
        assert list(record.spawn_key) == golden["spawn_key"], where
        assert record.fun == pytest.approx(golden["fun"], rel=1e-12, abs=0.0), where
        assert record.gains == pytest.approx(golden["gains"], rel=1e-12, abs=1e-300), where
        assert record.nfev == golden["nfev"], where
        assert record.convergence is not None
        assert list(record.convergence.best) == pytest.approx(golden["history_best"],
                                                              rel=1e-12), where
