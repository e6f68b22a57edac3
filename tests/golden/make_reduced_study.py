"""Write ``reduced_study.json``: the golden values of a pinned reduced study.

Run from the repository root: ``python -m tests.golden.make_reduced_study``.
The values were first recorded before the run pipeline was unified (issue 12),
by this script's first version, which called the ``tune`` of that time with the
content-keyed seeds of ``deadtime.campaign.keys``; this version runs the spec
through today's pipeline and rewrote the file byte for byte. ``test_golden.py``
checks the pipeline against it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from deadtime.campaign import campaign_from_mapping, run_campaign

OUT = Path(__file__).with_name("reduced_study.json")
SPEC: dict[str, Any] = {"campaign": {
    "name": "golden", "root_seed": 2026, "seeds": 2, "pop_size": 6, "iterations": 4,
    "plants": ["G1", "G2"], "structures": ["pipd", "sp-pipd", "msp-pipd"],
    "optimizers": [{"name": "hbo"}, {"name": "fpa", "preset": "paper"}, {"name": "pso"},
                   {"name": "de"}, {"name": "random"}],
    "objectives": {"tracking": {"w1": 10.0, "w2": 1.0}},
}}


def main() -> None:
    records = run_campaign(campaign_from_mapping(SPEC)).records
    rows = [{
        "objective": r.labels.objective, "plant": r.labels.plant,
        "structure": r.labels.structure, "optimizer": r.labels.optimizer,
        "seed_index": r.labels.seed_index, "run_id": r.run_id, "spawn_key": list(r.spawn_key),
        "fun": r.fun, "gains": dict(r.gains), "nfev": r.nfev,
        "history_best": list(r.convergence.best) if r.convergence else None,
    } for r in records]
    OUT.write_text(json.dumps({"root_seed": 2026, "runs": rows}, indent=1) + "\n")
    print(f"{len(rows)} runs written to {OUT}")


if __name__ == "__main__":
    main()
