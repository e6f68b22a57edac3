"""Campaigns: determinism across executors, kill and resume, failures, bad input."""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deadtime.campaign import (
    Execution,
    Store,
    StoreError,
    load_campaign,
    open_executor,
    run_campaign,
    run_campaigns,
)
from deadtime.cli import main

SPEC = """
[campaign]
name = "test"
root_seed = 11
seeds = 2
pop_size = 6
iterations = 3
plants = ["G1", "exp(-2s)/(s+1)^2"]
structures = ["pipd", "msp-pipd"]

[[campaign.optimizers]]
name = "hbo"

[[campaign.optimizers]]
name = "de"
mutation = [0.5, 1.0]

[[campaign.scenarios]]
name = "nominal"
t_final = 40.0

[[campaign.scenarios]]
name = "sine"
t_final = 40.0
plant_delay = "sine:mean=2,amplitude=0.2,period=20"

[campaign.objectives.tracking]
w1 = 10.0
w2 = 1.0
"""


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def stored(path: Path) -> dict[str, tuple[float, str]]:
    with Store(path) as store:
        return {r.run_id: (r.fun, repr(r.gains)) for r in store.all_records()}


def run(spec: Path, store: Path, executor: str) -> Execution:
    with open_executor(executor) as ex, Store(store) as s:
        return run_campaign(load_campaign(spec), ex, store=s, progress=False)


def test_same_results_on_every_executor(spec: Path, tmp_path: Path) -> None:
    reference = tmp_path / "serial.sqlite"
    assert run(spec, reference, "serial").computed == 32
    expected = stored(reference)
    assert len(expected) == 32 and all(v[0] is not None for v in expected.values())
    executors = ["process:2"]
    try:
        import distributed  # noqa: F401

        executors.append("dask:local")
    except ImportError:  # pragma: no cover
        pass
    for executor in executors:
        path = tmp_path / f"{executor.replace(':', '_')}.sqlite"
        assert run(spec, path, executor).computed == 32
        assert stored(path) == expected, executor  # gains and costs bit-identical


def test_campaigns_run_at_once_give_each_campaign_s_own_results(spec: Path,
                                                                 tmp_path: Path) -> None:
    # the second campaign's runs are submitted with the first's: each Execution comes
    # as soon as its own runs are in, the same records as the campaign run alone
    first = load_campaign(spec)
    second_spec = tmp_path / "second.toml"
    second_spec.write_text(SPEC.replace('name = "test"', 'name = "second"').replace(
        "w1 = 10.0", "w1 = 3.0"))
    second = load_campaign(second_spec)
    alone = {}
    for c in (first, second):
        alone[c.name] = [(r.run_id, r.fun, r.gains) for r in
                         run_campaign(c, None, progress=False).records]
    with open_executor("process:2") as ex, Store(tmp_path / "both.sqlite") as store:
        executions = run_campaigns([first, second], ex, store=store, progress=False)
        got = next(executions)
        assert [(r.run_id, r.fun, r.gains) for r in got.records] == alone["test"]
        assert got.computed == 32
        got = next(executions)
        assert [(r.run_id, r.fun, r.gains) for r in got.records] == alone["second"]
        assert store.count() == 64
    # left after the first (serial: runs start when asked for): the second never runs
    with Store(tmp_path / "first-only.sqlite") as store:
        executions = run_campaigns([first, second], None, store=store, progress=False)
        assert next(executions).computed == 32
        executions.close()
        assert store.count() == 32


def test_rerun_skips_what_is_stored(spec: Path, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    run(spec, path, "serial")
    again = run(spec, path, "serial")
    assert (again.skipped, again.computed, again.failed) == (32, 0, 0)
    with Store(path) as s:
        assert s.count() == 32
        assert all(g.pending == 0 for g in s.status().groups)


def test_runs_two_stages_share_count_once_computed_or_read_back(spec: Path,
                                                               tmp_path: Path) -> None:
    # the same campaign as two stages: its runs are computed once, for the first stage,
    # and read back from the store once on a rerun; the counts add up to 32 either way
    campaign = load_campaign(spec)
    with Store(tmp_path / "shared.sqlite") as store:
        for expected in ((32, 0), (0, 32)):
            first, second = run_campaigns([campaign, campaign], None, store=store,
                                          progress=False)
            assert first.records == second.records
            counts = (first.computed + second.computed, first.skipped + second.skipped)
            assert counts == expected
        assert store.count() == 32


def test_kill_and_resume_loses_nothing_and_stores_each_run_once(spec: Path,
                                                                tmp_path: Path) -> None:
    slow = tmp_path / "slow.toml"
    slow.write_text(SPEC.replace("iterations = 3", "iterations = 25")
                    .replace("seeds = 2", "seeds = 3"))
    total = load_campaign(slow).size
    path = tmp_path / "killed.sqlite"
    cmd = [sys.executable, "-m", "deadtime.cli", "campaign", "run", str(slow), "--store",
           str(path), "--executor", "process:2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        # only against a hang: on a fresh machine the first runs wait for their kernels
        # to compile, beside another test process doing the same
        deadline = time.monotonic() + 900
        while time.monotonic() < deadline:
            time.sleep(0.2)
            if path.exists():
                try:
                    done = sqlite3.connect(path).execute(
                        "SELECT COUNT(*) FROM results").fetchone()[0]
                except sqlite3.OperationalError:
                    continue
                if done >= 6:
                    break
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its workers, mid-way
    finally:
        proc.wait(timeout=30)
    partial = stored(path)
    done_before = sum(v[0] is not None for v in partial.values())
    assert 6 <= done_before < total, "the kill must come part-way"
    assert subprocess.run(cmd, check=False, capture_output=True).returncode == 0
    resumed = stored(path)
    with sqlite3.connect(path) as conn:
        ids = [r[0] for r in conn.execute("SELECT run_id FROM results")]
    assert len(ids) == len(set(ids)) == total
    uninterrupted = tmp_path / "whole.sqlite"
    run(slow, uninterrupted, "process:2")
    assert resumed == stored(uninterrupted)


def test_a_failing_run_is_recorded_and_the_campaign_goes_on(tmp_path: Path) -> None:
    spec = tmp_path / "f.toml"
    spec.write_text(SPEC.replace('plants = ["G1", "exp(-2s)/(s+1)^2"]',
                                 'plants = ["G1", "(s+2)/(s+1)"]'))
    path = tmp_path / "f.sqlite"
    counts = run(spec, path, "serial")
    assert counts.failed == 16 and counts.computed == 32
    with Store(path) as s:
        failed = [r for r in s.all_records() if not r.done]
    assert len(failed) == 16 and "strictly proper" in (failed[0].error or "")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("content", [b"hello, not sqlite at all" * 100, "foreign"])
def test_corrupt_or_foreign_stores_are_refused_untouched(
    spec: Path, tmp_path: Path, content: bytes | str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "x.sqlite"
    if content == "foreign":
        with sqlite3.connect(path) as conn:
            conn.execute("CREATE TABLE users (name TEXT)")
    else:
        path.write_bytes(content)  # type: ignore[arg-type]
    before = _digest(path)
    with pytest.raises(StoreError):
        Store(path)
    code = main(["campaign", "run", str(spec), "--store", str(path), "--executor", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "store" in err
    assert _digest(path) == before
    assert not Path(str(path) + "-wal").exists()


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (("seeds = 2", "sedes = 2"),
         "[campaign]: unknown key(s) 'sedes' (did you mean 'seeds'?)"),
        (('name = "hbo"', 'name = "hbx"'), "unknown optimizer 'hbx'"),
        (('name = "hbo"', 'name = "hbo"\npop = 3'), "unknown option(s) ['pop']"),
        (('name = "hbo"', 'name = "pso"\ninertia = "0.7"'), "inertia = '0.7' has the wrong type"),
        (("mutation = [0.5, 1.0]", "mutation = [0.5]"), "a (low, high) pair"),
        (("t_final = 40.0", "t_final = nan"), "t_final: must be finite"),
        (("t_final = 40.0", "t_final = 40.0\nwind = 3"), "unknown key(s) 'wind'"),
        (('"G1",', '"exp(-s/(s+1)",'), "campaign.plants[0]"),
        (("amplitude=0.2", "amplitude=3"), "amplitude (3) > mean (2)"),
        (("seeds = 2", "seeds = 2.5"), "campaign.seeds: must be an int"),
    ],
)
def test_spec_mistakes_name_the_key_and_touch_nothing(
    tmp_path: Path, edit: tuple[str, str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(SPEC.replace(*edit, 1))
    store = tmp_path / "never.sqlite"
    code = main(["campaign", "run", str(spec), "--store", str(store), "--executor", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and err.count("\n") == 1
    assert not store.exists()


def test_unreachable_dask_scheduler_is_one_clear_error(
    spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    store = tmp_path / "never.sqlite"
    code = main(["campaign", "run", str(spec), "--store", str(store), "--executor",
                 "dask:tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err
    assert not store.exists()


def test_status_export_and_report(spec: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.sqlite"
    run(spec, path, "serial")
    assert main(["campaign", "status", str(path)]) == 0
    out = capsys.readouterr().out
    assert "G1 | pipd | hbo | nominal | tracking" in out
    assert out.strip().splitlines()[-1].split()[1:] == ["32", "0", "0"]
    csv_path = tmp_path / "runs.csv"
    assert main(["campaign", "export", str(path), "--csv", str(csv_path)]) == 0
    lines = csv_path.read_text().splitlines()
    assert len(lines) == 33 and lines[0].startswith("run_id,objective,plant,structure,optimizer")
    assert main(["campaign", "report", str(path), "--out", str(tmp_path / "rep")]) == 0
    assert "statistics.csv" in (tmp_path / "rep" / "report.html").read_text()


@pytest.mark.parametrize("name", ["../../etc/passwd", "a/b", ".hidden", "", "x" * 100, "a b"])
def test_campaign_names_cannot_be_paths(tmp_path: Path, name: str) -> None:
    from deadtime.campaign import campaign_from_mapping

    with pytest.raises(ValueError, match=r"campaign\.name"):
        campaign_from_mapping({"campaign": {"name": name, "plants": ["G1"],
                                            "structures": ["pipd"],
                                            "optimizers": [{"name": "random"}]}})


@pytest.mark.parametrize(
    ("table", "fragment"),
    [
        ({"plants": "G1"}, "campaign.plants"),
        ({"structures": ["pipd", 3]}, "campaign.structures[1]: a structure is a name"),
        ({"optimizers": ["hbo"]}, "campaign.optimizers[0]"),
        ({"seeds": 10**9}, "campaign.seeds"),
        ({"root_seed": -1}, "campaign.root_seed"),
        ({"objectives": {"a": {"w1": float("nan")}}}, "campaign.objectives.a.w1"),
        ({"objectives": {"a": {"w3": 1.0}}}, "unknown key(s) 'w3'; known"),
        ({"objective": {"w1": 1.0}},  # the key's former name: a hint, not only a list
         "[campaign]: unknown key(s) 'objective' (did you mean 'objectives'?)"),
        ({"plants": ["G1", "exp(-4s)/(s^2+2s+1)"]}, "define the same runs"),
        ({"optimizers": [{"name": "random"}, {"name": "random", "label": "r2"}]},
         "define the same runs"),
        ({"structures": ["pipd", {"name": "pipd"}]}, "two entries are labelled 'pipd'"),
        ({"structures": [{"name": "pipd", "fixed": {"Kq": 1.0}}]}, "cannot fix unknown gain"),
        ({"scenarios": [{"dt": "fast"}]}, "campaign.scenarios[0].dt: must be a number"),
        ({"scenarios": [{"name": "a"}, {"name": "a"}]}, "two entries are labelled 'a'"),
        ({"scenarios": [{"t_final": 1e300, "dt": 1e-300}]}, "exceeds the limit"),
    ],
)
def test_spec_values_of_the_wrong_type_or_size(table: dict, fragment: str) -> None:
    from deadtime.campaign import campaign_from_mapping

    base = {"plants": ["G1"], "structures": ["pipd"], "optimizers": [{"name": "random"}]}
    with pytest.raises(ValueError, match=pytest.importorskip("re").escape(fragment)):
        campaign_from_mapping({"campaign": base | table})


GROWING = """
[campaign]
name = "grow"
root_seed = 5
seeds = {seeds}
pop_size = 4
iterations = 2
plants = {plants}
structures = ["pipd", "msp-pipd"]
{optimizers}
[[campaign.scenarios]]
name = "short"
t_final = 20.0
disturbance_time = 10.0
"""
HBO_DE = '[[campaign.optimizers]]\nname = "hbo"\n[[campaign.optimizers]]\nname = "de"\n'
DE_HBO = '[[campaign.optimizers]]\nname = "de"\n[[campaign.optimizers]]\nname = "hbo"\n'


def _grown(tmp_path: Path, name: str, seeds: int, plants: str, optimizers: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(GROWING.format(seeds=seeds, plants=plants, optimizers=optimizers))
    return path


def _results(path: Path) -> dict[str, tuple[float, tuple[int, ...], str]]:
    with Store(path) as store:
        return {r.run_id: (r.fun, r.spawn_key, repr(dict(r.gains)))
                for r in store.all_records()}


def test_growing_or_reordering_a_spec_computes_only_its_new_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = tmp_path / "grow.sqlite"
    two = '["G1", "exp(-2s)/(s+1)^2"]'
    steps = [  # (what changes, spec, runs in it, runs it must compute, groups)
        ("start", _grown(tmp_path, "a", 2, '["G1"]', HBO_DE), 8, 8, 4),
        ("one more seed", _grown(tmp_path, "b", 3, '["G1"]', HBO_DE), 12, 4, 4),
        ("one more plant", _grown(tmp_path, "c", 3, two, HBO_DE), 24, 12, 8),
        ("optimizers reordered", _grown(tmp_path, "d", 3, two, DE_HBO), 24, 0, 8),
    ]
    before: dict[str, tuple[float, tuple[int, ...], str]] = {}
    for what, spec, size, new, groups in steps:
        done = run(spec, store, "serial")
        assert (len(done.records), done.computed, done.skipped) == (size, new, size - new), what
        after = _results(store)
        assert len(after) == len(before) + new, what  # nothing stored twice
        assert all(after[k] == v for k, v in before.items()), what  # ids, seeds, F unchanged
        before = after
        assert main(["campaign", "status", str(store)]) == 0
        lines = capsys.readouterr().out.strip().splitlines()
        assert lines[0] == "spec 'grow'" and lines[-1].split()[1:] == [str(size), "0", "0"]
        assert len(lines) == 2 + groups + 1, what  # one line per group of this spec only
    # Shrinking the spec leaves the other runs stored, counted apart from its groups.
    small = _grown(tmp_path, "e", 1, '["G1"]', HBO_DE)
    assert run(small, store, "serial").computed == 0
    assert main(["campaign", "status", str(store)]) == 0
    out = capsys.readouterr().out
    assert out.strip().splitlines()[-2].split()[1:] == ["4", "0", "0"]
    assert "20 stored run(s) not in this spec" in out
    assert "exp(-2s)" not in out
    # Export speaks of one spec (the latest, or --spec), or of everything with --all.
    for extra, rows in (([], 4), (["--spec", str(steps[1][1])], 12), (["--all"], 24)):
        csv_path = tmp_path / "x.csv"
        assert main(["campaign", "export", str(store), "--csv", str(csv_path), *extra]) == 0
        assert len(csv_path.read_text().splitlines()) == rows + 1, extra
    capsys.readouterr()
    unrun = _grown(tmp_path, "f", 7, '["G1"]', HBO_DE)
    assert main(["campaign", "status", str(store), "--spec", str(unrun)]) == 2
    assert "has not been run against" in capsys.readouterr().err


def test_labels_and_positions_are_not_content(tmp_path: Path) -> None:
    from deadtime.campaign import campaign_from_mapping

    def runs(plants: list[str], label: str) -> dict[str, tuple[str, tuple[int, ...]]]:
        spec = {"campaign": {"plants": plants, "structures": ["pipd"], "seeds": 2,
                             "optimizers": [{"name": "random", "label": label}]}}
        return {r.labels.plant + r.labels.optimizer + str(r.labels.seed_index):
                (r.run_id, r.spawn_key) for r in campaign_from_mapping(spec).runs()}

    a = runs(["G1", "G2"], "random")
    b = runs(["G2", "G1"], "random")
    assert a == b
    renamed = runs(["G1", "G2"], "uniform")
    assert sorted(a.values()) == sorted(renamed.values())
    assert len({v[0] for v in a.values()}) == 4  # distinct runs, distinct ids
    assert len({v[1] for v in a.values()}) == 4  # and distinct generators


def test_a_store_of_the_old_schema_is_refused_untouched(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    with sqlite3.connect(path) as conn:
        conn.execute("PRAGMA application_id = 1684365668")  # "dead"
        conn.execute("PRAGMA user_version = 1")
        conn.execute("CREATE TABLE planned (run_id TEXT PRIMARY KEY)")
    before = _digest(path)
    with pytest.raises(StoreError, match="schema 1"):
        Store(path)
    assert _digest(path) == before


def test_the_documented_spec_is_a_valid_spec(tmp_path: Path) -> None:
    text = (Path(__file__).parents[2] / "docs" / "campaigns.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "documented.toml"
    path.write_text(block)
    spec = load_campaign(path)
    assert [e.label for e in spec.structures] == ["pipd", "sp-pipd", "msp-kc2-0",
                                                  "sp-short-model"]
    assert spec.structures[2].value.fixed == {"Kc2": 0.0}
    # a model delay without a model: each plant's own dynamics with that delay
    short = spec.structures[3].value
    for plant in (e.value for e in spec.plants):
        assert short.model_for(plant) == plant.with_delay(4.5)
    assert spec.optimizers[2].value.mutation == (0.5, 1.0)
    assert spec.size == 2 * 1 * 3 * 4 * 3 * 5


def test_lockstep_groups_are_families_of_at_most_sixteen_runs_longest_first() -> None:
    from deadtime.campaign.executor import LOCKSTEP, lockstep_groups
    from deadtime.study import paper_study

    runs = paper_study(seeds=7).runs()
    groups = lockstep_groups(runs)
    assert sorted(r.run_id for g in groups for r in g) == sorted(r.run_id for r in runs)
    for g in groups:
        assert 0 < len(g) <= LOCKSTEP == 16
        assert len({r.family for r in g}) == 1
        assert len({(r.labels.plant, r.labels.structure, r.labels.optimizer) for r in g}) == 1
    # a family spans objectives: 3 objectives × 7 seeds = 21 runs, in groups of 16 + 5
    assert {len(g) for g in groups} == {16, 5}
    assert any(len({r.labels.objective for r in g}) == 3 for g in groups)
    # the longest first: robust runs with a predictor lead, stand-alone loops close
    assert groups[0][0].structure.uses_predictor and any(
        r.objective.delay_range is not None for r in groups[0])
    assert not groups[-1][0].structure.uses_predictor


_BLAS_IN_A_WORKER = """
import threadpoolctl
from deadtime.campaign.executor import local_pool
here = [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]
with local_pool(1) as pool:
    there = pool.submit(threadpoolctl.threadpool_info).result()
print(max(here), max(i["num_threads"] for i in there if i["user_api"] == "blas"))
"""


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="BLAS runs one thread on one core")
def test_a_pool_worker_runs_blas_on_one_thread_whatever_job_it_runs() -> None:
    # a worker is one core's worth; OpenBLAS's thread per core beside the other workers
    # only spins (deadtime/blas.py). A fresh interpreter without the tests' own limit
    # (tests/conftest.py), so that OpenBLAS starts as it would for a user.
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", _BLAS_IN_A_WORKER], env=env, check=True,
                         capture_output=True, text=True, timeout=300).stdout.split()
    here, there = int(out[0]), int(out[1])
    assert here > 1  # what a worker would have had
    assert there == 1
