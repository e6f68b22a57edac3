"""The compile phase lists what a command then runs: no specialization is compiled
after it (which, with a pool, would be a worker compiling side by side with others)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from deadtime import precompile
from deadtime.benchmark.batches import load_batch
from deadtime.benchmark.optimal import OptimalSettings
from deadtime.benchmark.run import BenchmarkSettings, run_benchmark
from deadtime.simulate import batch

BATCH = """
[[plant]]
label = "integrating"
plant = "exp(-0.5s)/(s(0.5s+1))"
family = "integrating"
[[plant]]
label = "lag"
plant = "exp(-0.3s)/((3s+1)(s+1))"
family = "lag"
"""


class Recorder:
    """The specialization keys the phase compiles and those the runs then use."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.planned: set[tuple[int, ...]] = set()
        self.used: set[tuple[int, ...]] = set()
        self.in_phase = False
        real_job, real_spec = precompile.compile_job, batch._specialization

        def compile_job(job: precompile.KernelJob) -> None:
            self.in_phase = True
            try:
                real_job(job)
            finally:
                self.in_phase = False

        def specialization(constants: tuple[int, ...], args: tuple[Any, ...]) -> Any:
            (self.planned if self.in_phase else self.used).add(constants)
            return real_spec(constants, args)

        monkeypatch.setattr(precompile, "compile_job", compile_job)
        monkeypatch.setattr(batch, "_specialization", specialization)


@pytest.mark.slow
@pytest.mark.ci_sample
def test_a_benchmark_uses_only_the_specializations_its_compile_phase_compiled(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "two.toml"
    path.write_text(BATCH)
    recorder = Recorder(monkeypatch)
    settings = BenchmarkSettings(
        ms_levels=(1.6,), methods=("simc-pi", "amigo-pid", "fsp", "ppi"),
        structures=("PI", "PID", "PI-PD", "SP-PI", "SP-PI-PD", "MSP-PI-PD", "FSP-PI", "FSP-PI-PD"),
        optimal=OptimalSettings(pop_size=8, iterations=2, seeds=1))
    run_benchmark(str(path), load_batch(str(path)), settings, None)
    assert recorder.planned, "the phase compiled nothing: the test would prove nothing"
    assert recorder.used, "the runs simulated nothing"
    assert recorder.used <= recorder.planned, recorder.used - recorder.planned


def test_the_phase_compiles_each_set_of_orders_once_and_single_loops_in_one_lane() -> None:
    from deadtime import G1, G2, make_structure
    from deadtime.simulate.kernel import VECTOR_LANES

    jobs = precompile.kernel_jobs(
        [(G2, make_structure("pipd")), (G2, make_structure("msp-pipd")),
         (G2, make_structure("pid", derivative="filtered"))],
        single=[(G1, make_structure("pid")), (G2, make_structure("sp-pi"))])
    # G2 (third order): the structures without a predictor share (3, 0, 0), the PID's
    # filtered derivative included, the predictor with G2 as its model (3, 3, 0) — the
    # single loop sp-pi too —, each in 8 lanes and 1; G1 only in 1 lane
    assert sorted((j.plant.order, j.structure.uses_predictor, j.lanes) for j in jobs) == [
        (2, False, 1), (3, False, 1), (3, False, VECTOR_LANES), (3, True, 1),
        (3, True, VECTOR_LANES)]
    assert [t.label.split(":")[0] for t in precompile.plan(analysis=True)] == [
        "exact delay analysis, margins, Ms"]


def test_deadtime_compile_plans_the_study_tune_and_the_default_batch(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """The command builds its loops (every structure it names exists) and hands them to
    the phase; the phase itself is not run here (it is the tests above)."""
    from deadtime.cli import main

    seen: dict[str, Any] = {}

    def phase(loops: Any, single: Any = (), **options: Any) -> int:
        seen.update(loops=list(loops), single=list(single), **options)
        return len(precompile.kernel_jobs(seen["loops"], seen["single"])) + 2

    monkeypatch.setattr(precompile, "compile_phase", phase)
    assert main(["compile"]) == 0
    keys = {structure.key for _, structure in seen["loops"]}
    assert {"pid", "pipd", "sp-pipd", "msp-pipd"} <= keys
    assert seen["analysis"] and seen["identification"] and seen["single"]
    assert "simulator specializations" in capsys.readouterr().out
