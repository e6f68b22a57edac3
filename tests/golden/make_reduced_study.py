"""Write ``reduced_study.json``: the golden values of a pinned reduced study.

Run from the repository root: ``python -m tests.golden.make_reduced_study``.
The values were first recorded before the run pipeline was unified (issue 12)
with the code of that time and the content-keyed seeds of
``deadtime.campaign.keys``; rerunning this script must reproduce the file
exactly, and ``test_golden.py`` checks the pipeline against it.
"""

from __future__ import annotations

import json
from pathlib import Path

from deadtime.campaign.keys import run_content, run_id, seed_sequence
from deadtime.cost import Objective
from deadtime.optimize import make_optimizer
from deadtime.plant import get_plant
from deadtime.simulate import Scenario
from deadtime.structures import make_structure
from deadtime.study import tune

ROOT_SEED = 2026
SEEDS = 2
POP, ITERATIONS = 6, 4
PLANTS = ("G1", "G2")
STRUCTURES = ("pipd", "sp-pipd", "msp-pipd")
OPTIMIZERS = (("hbo", {}), ("fpa", {"preset": "paper"}), ("pso", {}), ("de", {}),
              ("random", {}))
OBJECTIVES = {"tracking": (10.0, 1.0)}
OUT = Path(__file__).with_name("reduced_study.json")


def main() -> None:
    rows = []
    scenario = Scenario()
    for objective_name, (w1, w2) in OBJECTIVES.items():
        objective = Objective.paper(w1, w2)
        for plant_name in PLANTS:
            plant = get_plant(plant_name)
            for key in STRUCTURES:
                structure = make_structure(key, derivative="ideal")
                for opt_name, options in OPTIMIZERS:
                    optimizer = make_optimizer(opt_name, pop_size=POP, **options)
                    content = run_content(plant, structure, optimizer, ITERATIONS, scenario,
                                          objective)
                    for s in range(SEEDS):
                        seed = seed_sequence(content, ROOT_SEED, s)
                        result = tune(plant, structure, optimizer, scenario=scenario,
                                      objective=objective, max_iter=ITERATIONS, seed=seed)
                        rows.append({
                            "objective": objective_name, "plant": plant_name,
                            "structure": key, "optimizer": opt_name, "seed_index": s,
                            "run_id": run_id(content, ROOT_SEED, s),
                            "spawn_key": list(seed.spawn_key),
                            "fun": result.fun, "gains": result.gains,
                            "nfev": result.optimization.nfev,
                            "history_best": result.optimization.history.best.tolist(),
                        })
    OUT.write_text(json.dumps({"root_seed": ROOT_SEED, "runs": rows}, indent=1) + "\n")
    print(f"{len(rows)} runs written to {OUT}")


if __name__ == "__main__":
    main()
