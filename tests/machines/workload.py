"""A small workload whose every result must be the same bits on any x86-64 machine.

Run as ``python -m tests.machines.workload OUT.json`` (from the repository root): it
runs a small recorded study (every optimizer, a nominal and a delay-range objective),
a small benchmark (rules, Ms-constrained tuning, every controller's criteria), two
identifications of a stored record and an Ms-constrained tuning with its margins and
exact delay interval, and writes every number as ``float.hex`` so that a comparison
is to the bit. ``test_machines.py`` runs it under other BLAS kernels, numpy CPU
dispatch levels and numba CPU targets and compares with ``machines.json``, recorded
before the change it guards (docs/campaigns.md, "Reproducible where").

``python -m tests.machines.workload --record`` rewrites ``machines.json``: only in a
commit of its own, saying which numbers moved and why.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).parent
GOLDEN = HERE / "machines.json"
VERSIONS = HERE / "versions.json"  # what GOLDEN was recorded with
# A PRBS test (period 4 s, 1200 samples at 0.1 s, noise σ = 0.02, seed 39) of
# 1.5·e^{-3.43s}/((4s + 1)(1.5s + 1)), made once with tests/identify/records.exact_output
# and stored: that simulation goes through BLAS, so it is an input here, not a result.
RECORD = HERE / "record.csv"

STUDY: dict[str, Any] = {"campaign": {
    "name": "machines", "root_seed": 39, "seeds": 2, "pop_size": 6, "iterations": 4,
    "plants": ["G2"], "structures": ["pipd", "msp-pipd"],
    "optimizers": [{"name": "hbo"}, {"name": "fpa"}, {"name": "fpa", "label": "fpa-paper",
                                                       "preset": "paper"},
                   {"name": "pso"}, {"name": "de"}, {"name": "random"}],
    "objectives": {"tracking": {"w1": 10.0, "w2": 1.0},
                   "robust": {"w1": 10.0, "w2": 1.0, "delay_range": ["-20%", "+20%"],
                              "delay_grid": 3}},
}}

# tests/benchmark's small batch, pinned here: editing that test must not move these bits
BATCH = """
[[plant]]
label = "SOPDT"
plant = "exp(-1s)/((2s+1)(0.5s+1))"
family = "lag"
[[plant]]
label = "integrating"
plant = "exp(-0.5s)/(s(0.5s+1))"
family = "integrating"
"""


def exact(value: Any) -> Any:
    """Every float as its hex digits (to the bit); containers recursively."""
    if isinstance(value, float):
        return value.hex() if math.isfinite(value) else repr(value)
    if isinstance(value, dict):
        return {str(k): exact(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [exact(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return exact(value.tolist())
    return value


def study() -> list[dict[str, Any]]:
    from deadtime.campaign import campaign_from_mapping, run_campaign

    records = run_campaign(campaign_from_mapping(STUDY), None, progress=False).records
    return [{"run": f"{r.labels.objective} {r.labels.structure} {r.labels.optimizer} "
                    f"{r.labels.seed_index}",
             "fun": r.fun, "gains": dict(r.gains), "nfev": r.nfev,
             "best": list(r.convergence.best) if r.convergence else None}
            for r in records]


def benchmark(folder: Path) -> dict[str, Any]:
    from deadtime.benchmark.batches import load_batch
    from deadtime.benchmark.optimal import OptimalSettings
    from deadtime.benchmark.run import BenchmarkSettings, run_benchmark

    path = folder / "batch.toml"
    path.write_text(BATCH)
    settings = BenchmarkSettings(
        ms_levels=(1.6,), methods=("simc-pi", "fsp", "ppi"),
        structures=("PI", "PI-PD", "MSP-PI-PD", "FSP-PI"),
        optimal=OptimalSettings(pop_size=8, iterations=6, seeds=2))
    data = run_benchmark("machines", load_batch(str(path)), settings, None).to_dict()
    data.pop("info")
    return dict(data)


def identification() -> dict[str, Any]:
    import numpy as np

    from deadtime.identify import identify

    with RECORD.open() as f:
        rows = [tuple(float(x) for x in row) for row in list(csv.reader(f))[1:]]
    t, u, y = (np.array(column) for column in zip(*rows, strict=True))
    fits = {}
    for model in ("fopdt", "sopdt"):
        fit = identify(t, u, y, model)
        fits[model] = {"parameters": fit.parameters, "stderr": fit.stderr,
                       "ci95": fit.ci95, "fit_percent": fit.fit_percent,
                       "holdout": fit.holdout_fit_percent, "nrmse": fit.nrmse,
                       "criterion": fit.criterion, "ljung_box": fit.whiteness.statistic}
    return fits


def tuning() -> dict[str, Any]:
    import deadtime as dt

    result = dt.tune(dt.G2, dt.ModifiedSmithPredictor(), dt.HBO(), max_iter=30, seed=3,
                     objective=dt.Objective.paper(10.0, 1.0, ms_max=1.6))
    margins = result.loop.margins(points=20_001)
    return {"fun": result.fun, "gains": dict(result.gains), "nfev": result.optimization.nfev,
            "best": list(result.optimization.history.best),
            "margins": margins.to_dict()}


def workload(folder: Path) -> dict[str, Any]:
    from deadtime.blas import one_blas_thread

    with one_blas_thread():
        return exact({"study": study(), "benchmark": benchmark(folder),
                      "identification": identification(), "tuning": tuning()})


def main(argv: list[str]) -> None:
    import tempfile

    out = GOLDEN if argv == ["--record"] else Path(argv[0])
    with tempfile.TemporaryDirectory() as folder:
        data = workload(Path(folder))
    out.write_text(json.dumps(data, indent=0, sort_keys=True) + "\n")
    if argv == ["--record"]:
        VERSIONS.write_text(json.dumps(versions(), indent=1, sort_keys=True) + "\n")


def versions() -> dict[str, str]:
    """The versions the bits depend on (the guarantee is for the same ones)."""
    from importlib.metadata import version

    return {name: version(name) for name in ("numpy", "scipy", "numba", "llvmlite")}


if __name__ == "__main__":
    main(sys.argv[1:])
