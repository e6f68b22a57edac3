"""`deadtime reproduce` on a reduced study: every file, its columns, the figures, the claims."""

from __future__ import annotations

import csv
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from deadtime.cli import main
from deadtime.report import TABLES
from deadtime.study import PAPER_COST, StudyConfig, load_config, run_study
from deadtime.study.verdicts import idle_cost, judge

REDUCED = """
[study]
seeds = 2
pop_size = 6
iterations = 4
workers = 2
"""


@pytest.fixture(scope="module")
def reduced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("reproduce")
    config = folder / "reduced.toml"
    config.write_text(REDUCED)
    out = folder / "out"
    assert main(["reproduce", "--out", str(out), "--config", str(config)]) == 0
    return out


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as handle:
        return list(csv.DictReader(handle))


def test_every_output_is_written(reduced: Path) -> None:
    for name in TABLES:
        assert (reduced / "tables" / f"{name}.csv").stat().st_size > 0
    assert (reduced / "report.html").stat().st_size > 10_000
    assert (reduced / "results.json").exists() and (reduced / "config.toml").exists()
    assert not list(reduced.rglob("*.tmp")), "a temporary file was left behind"


def test_tables_have_the_paper_shape_and_statistics(reduced: Path) -> None:
    cost = read_csv(reduced / "tables" / "table_cost.csv")
    assert {"objective", "plant", "optimizer", "structure", "F_best", "F_median",
            "paper_F"} <= set(cost[0])
    # 2 objectives × 3 plants × 3 structures × 5 optimizers
    assert len(cost) == 90
    paper = {(r["plant"], r["optimizer"], r["structure"]): r["paper_F"] for r in cost
             if r["objective"] == "paper"}
    assert float(paper[("G1", "hbo", "msp-pipd")]) == PAPER_COST[("G1", "hbo", "msp-pipd")]
    gains = read_csv(reduced / "tables" / "table_gains.csv")
    assert {"Kp1", "Ki", "Kd", "Kp2", "Kc1", "Kc2", "paper_Kp1", "at_bound"} <= set(gains[0])
    stats = read_csv(reduced / "tables" / "cell_statistics.csv")
    assert {"best", "median", "mean", "std", "worst", "iqr", "n"} <= set(stats[0])
    for row in stats:
        assert float(row["best"]) <= float(row["median"]) <= float(row["worst"])
    ranks = read_csv(reduced / "tables" / "rank_sum.csv")
    pairs = {(r["optimizer_a"], r["optimizer_b"]) for r in ranks}
    assert ("hbo", "fpa") in pairs and len(pairs) == 10
    verdicts = read_csv(reduced / "tables" / "verdicts.csv")
    assert {v["verdict"] for v in verdicts} <= {"holds", "partly holds", "does not hold",
                                                "not tested"}
    assert len(verdicts) == 12
    resim = read_csv(reduced / "tables" / "paper_gains_resimulated.csv")
    assert {r["diverged"] for r in resim if r["structure"] == "pipd"} == {"True"}
    assert {r["diverged"] for r in resim if r["structure"] == "sp-pipd"} == {"False"}
    baselines = read_csv(reduced / "tables" / "baselines.csv")
    assert {r["rule"] for r in baselines} == {"SIMC PI", "SIMC PID", "AMIGO PI", "AMIGO PID"}


def test_figures_are_valid_images_and_the_report_references_everything(reduced: Path) -> None:
    html = (reduced / "report.html").read_text()
    pngs = sorted((reduced / "figures").glob("*.png"))
    # per objective and plant: convergence, box plot, robustness, HBO vs FPA, 2 responses
    assert len(pngs) == 2 * 3 * 6
    for png in pngs:
        assert png_size(png) == (900, 500)
        assert png.with_suffix(".svg").read_text().lstrip().startswith("<?xml")
        assert f"figures/{png.name}" in html
    for name in TABLES:
        assert f"tables/{name}.csv" in html
    assert html.count("data:image/png;base64,") == len(pngs)  # embedded: opens offline
    assert "[study.objectives]" in html  # the configuration is printed


def test_results_json_has_every_run_and_its_seed(reduced: Path) -> None:
    data = json.loads((reduced / "results.json").read_text())
    assert len(data["runs"]) == 2 * 3 * 3 * 5 * 2
    assert data["config"]["root_seed"] == 2026
    indices = {r["index"] for r in data["runs"]}
    assert len(indices) == len(data["runs"])
    assert all(len(r["history_best"]) == 5 for r in data["runs"])


def test_existing_output_is_not_overwritten_without_force(
    reduced: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["reproduce", "--out", str(reduced), "--seeds", "1"]) == 2
    assert "--force" in capsys.readouterr().err


@pytest.fixture(scope="module")
def study():
    config = StudyConfig(seeds=2, pop_size=8, iterations=5, optimizers=("hbo", "fpa", "pso"),
                         structures=("pipd", "msp-pipd"))
    return run_study(config, executor=2, progress=False)


def test_main_claim_msp_beats_standalone_pipd_for_every_plant(study) -> None:
    # Under an objective where control pays (w1 = 10), for every plant.
    for plant in study.config.plants:
        msp = min(r["fun"] for r in study.runs if r["objective"] == "tracking"
                  and r["plant"] == plant and r["structure"] == "msp-pipd")
        alone = min(r["fun"] for r in study.runs if r["objective"] == "tracking"
                    and r["plant"] == plant and r["structure"] == "pipd")
        assert msp < alone
    verdict = next(v for v in judge(study) if v["objective"] == "tracking"
                   and v["claim"].startswith("MSP+PI-PD reaches a lower F"))
    assert verdict["verdict"] == "holds"


def test_the_paper_cost_is_minimized_by_doing_nothing(study) -> None:
    # u ≡ 0: y is the delayed response to the disturbance alone, so
    # IAE = 100 − 0.1·∫_{54}^{100} (1 − e^{-τ}(1 + τ)) dτ on G1 (θ = 4, double lag).
    tau = np.linspace(0.0, 46.0, 460_001)
    analytic = 100.0 - 0.1 * np.trapezoid(1.0 - np.exp(-tau) * (1.0 + tau), tau)
    assert idle_cost(study, "G1", "paper") == pytest.approx(analytic, abs=2e-3)
    for plant in study.config.plants:
        idle = idle_cost(study, plant, "paper")
        assert idle < min(v for (p, _, _), v in PAPER_COST.items() if p == plant)
    verdict = next(v for v in judge(study) if v["objective"] == "paper"
                   and v["claim"].startswith("The cost F rewards control"))
    assert verdict["verdict"] == "does not hold"


def test_study_result_to_frame(study) -> None:
    pytest.importorskip("pandas")
    frame = study.to_frame()
    assert len(frame) == len(study.runs)
    assert {"objective", "plant", "structure", "optimizer", "fun", "gain_Kp1"} <= set(frame)


def test_config_round_trips_and_rejects_typos(tmp_path: Path) -> None:
    config = StudyConfig(seeds=3, objectives={"a": (2.0, 1.0)}, presets={"hbo": "paper"})
    path = tmp_path / "c.toml"
    path.write_text(config.to_toml())
    assert load_config(path) == config
    bad = tmp_path / "bad.toml"
    for text, fragment in [
        ("[study]\nseed = 3\n", "unknown key(s) in [study]: ['seed']"),
        ("[studdy]\n", "unknown table"),
        ("[study]\nseeds = 'many'\n", "seeds must be an int"),
        ("[study]\nt_final = nan\n", "t_final must be finite"),
        ("[study]\nplants = ['exp(-s)/(s+1']\n", "cannot parse plant"),
        ("[study]\noptimizers = ['cmaes']\n", "unknown 'cmaes'"),
        ("[study.objectives]\nx = [1.0]\n", "must be [w1, w2]"),
        ("[study]\nseeds = 10000000\n", "seeds must be an int in"),
        ("not = toml = at all", "not valid TOML"),
    ]:
        bad.write_text(text)
        with pytest.raises(ValueError, match=fragment.replace("[", r"\[").replace("]", r"\]")
                           .replace("(", r"\(").replace(")", r"\)")):
            load_config(bad)
