"""Results to the bit on other machines, emulated here: the workload (a small study, a
small benchmark, two identifications, an Ms-constrained tuning with its margins) under
other OpenBLAS kernels, numpy's baseline loops and numba's generic x86-64 target gives
the numbers recorded in ``machines.json`` before the change it guards."""

from __future__ import annotations

import json
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

from .environments import environments, run_workload
from .workload import GOLDEN, VERSIONS, versions

pytestmark = [pytest.mark.slow, pytest.mark.ci_sample]

ENVIRONMENTS = {"native": {}, **environments()}


def leaves(value: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield from leaves(v, f"{path}/{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from leaves(v, f"{path}[{i}]")
    else:
        yield path, value


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any] | str]:
    folder = tmp_path_factory.mktemp("machines")

    def one(name: str) -> dict[str, Any] | str:
        out = folder / f"{name}.json"
        done = run_workload(ENVIRONMENTS[name], out)
        if done.returncode:
            return f"exit {done.returncode}: {done.stderr[-3000:]}"
        return dict(json.loads(out.read_text()))

    native = one("native")  # alone first: it fills numba's cache the others load from
    others = [name for name in ENVIRONMENTS if name != "native"]
    with ThreadPoolExecutor(2) as pool:  # one interpreter per core
        return {"native": native, **dict(zip(others, pool.map(one, others), strict=True))}


@pytest.mark.parametrize("name", list(ENVIRONMENTS))
def test_every_result_is_the_recorded_bits(outcomes: dict[str, dict[str, Any] | str],
                                           name: str) -> None:
    got = outcomes[name]
    assert not isinstance(got, str), f"{name} {ENVIRONMENTS[name]}: the workload failed, {got}"
    recorded = json.loads(VERSIONS.read_text())
    if versions() == recorded:  # the guarantee: these bits, for these versions
        reference, what = json.loads(GOLDEN.read_text()), "the recorded bits"
    else:  # other versions may round otherwise; the machines must still agree
        if name == "native":
            pytest.skip(f"machines.json was recorded with {recorded}, this is {versions()}: "
                        "the other environments are compared with this native run")
        native = outcomes["native"]
        assert not isinstance(native, str), f"the native workload failed, {native}"
        reference, what = native, "this machine's native run"
    want, have = dict(leaves(reference)), dict(leaves(got))
    moved = [path for path in want.keys() | have.keys() if want.get(path) != have.get(path)]
    assert not moved, (f"{name} {ENVIRONMENTS[name]}: {len(moved)} of {len(want)} numbers "
                       f"differ from {what}, e.g. {sorted(moved)[:8]}")


def test_the_environments_really_select_other_kernels() -> None:
    # an environment a library ignored would prove nothing: ask each library what it runs
    import os
    import subprocess
    import sys

    probe = ("import threadpoolctl, numpy\n"
             "from numpy._core._multiarray_umath import __cpu_features__ as f\n"
             "print(sorted({i['architecture'] for i in threadpoolctl.threadpool_info()}),"
             " sorted(k for k, v in f.items() if v))")

    mine = {k: v for k, v in os.environ.items()  # the machine's own choice, whatever
            if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}  # CI sets

    def ask(env: dict[str, str]) -> str:
        return subprocess.run([sys.executable, "-c", probe], env={**mine, **env},
                              capture_output=True, text=True, check=True).stdout

    native = ask({})
    for name, env in ENVIRONMENTS.items():
        if "NPY_DISABLE_CPU_FEATURES" in env or env.get("OPENBLAS_CORETYPE") == "Prescott":
            assert ask(env) != native, f"{name} {env} runs the native kernels"
