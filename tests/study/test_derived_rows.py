"""A study's derived rows (baselines, paper gains, robustness, margins, responses, the
compensators' measurements) are tasks on the executor it is given, and the same rows as
computed in this process."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np

from deadtime.campaign import campaign_from_mapping
from deadtime.study import paper_study_mapping, run_study


class RecordingExecutor(ThreadPoolExecutor):
    """A pool that notes the name of every function submitted to it."""

    def __init__(self) -> None:
        super().__init__(max_workers=2)
        self.names: list[str] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.names.append(fn.__name__)
        return super().submit(fn, *args, **kwargs)


def _campaign() -> Any:
    mapping = paper_study_mapping(seeds=1)
    mapping["campaign"] |= {"name": "tiny", "pop_size": 4, "iterations": 2,
                            "plants": ["G1", "G2"], "structures": ["pipd", "msp-pipd"],
                            "optimizers": [{"name": "hbo"}, {"name": "fpa"}]}
    return campaign_from_mapping(mapping)


def test_the_derived_rows_run_on_the_executor_and_match_this_process() -> None:
    here = run_study(_campaign(), executor=None, progress=False)
    with RecordingExecutor() as pool:
        there = run_study(_campaign(), executor=pool, progress=False)
    cells = len(here.cells())
    assert cells > 0  # the cells with a controller: one task each
    for name, count in (("classical_baselines", 2), ("paper_gains_rows", 2),
                        ("robustness_rows", cells), ("margins_row", cells)):
        assert pool.names.count(name) == count, name
    assert pool.names.count("response_of") == len(here.responses) > 0
    # every compensator with a controller (tuned or a rule's) is measured there
    assert pool.names.count("measured_row") == sum(bool(r.gains) for r in here.compensators) > 0
    # the same rows to the bit (repr prints every float exactly; NaN != NaN for ==)
    for rows in ("baselines", "paper_gains", "robustness", "margins", "compensators"):
        assert repr(getattr(there, rows)) == repr(getattr(here, rows)), rows
    assert here.responses.keys() == there.responses.keys()
    for cell, response in here.responses.items():
        np.testing.assert_array_equal(there.responses[cell].y, response.y)
