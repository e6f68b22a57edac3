"""HBO and FPA against line-by-line ports of their authors' code (25 × 30, 4-D).

Mean best costs use 30 seeds, as the HBO paper's protocol does. The rank-sum
comparisons with the ports use 100 seeds and a Bonferroni bound over the four
problems (family-wise p > 0.05, i.e. p > 0.0125 each): at 30 seeds and 0.05 per
problem, one of four identical algorithms "differs" about one run in five.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from deadtime.optimize import FPA, HBO, minimize
from tests.optimize.problems import PROBLEMS, scalar
from tests.optimize.reference_ports import fpa_reference, hbo_reference

RUNS = 100
FAMILY_ALPHA = 0.05 / len(PROBLEMS)


def ours(optimizer, name: str, runs: int = RUNS) -> np.ndarray:
    f, half = PROBLEMS[name]
    return np.array([minimize(f, optimizer, bounds=[(-half, half)] * 4, max_iter=30, seed=s).fun
                     for s in range(runs)])


def reference(port, name: str, runs: int = RUNS) -> np.ndarray:
    f, half = PROBLEMS[name]
    lb, ub = np.full(4, -half), np.full(4, half)
    return np.array([port(scalar(f), 25, 30, lb, ub, 4, np.random.default_rng(10_000 + s))[0]
                     for s in range(runs)])


# The HBO paper's protocol: 30 runs; a faithful port reaches sphere ≈ 1e-2 and
# Rosenbrock ≈ 10 here, mealpy's defective OriginalHBO ≈ 3.5 and ≈ 300.
HBO_CEILING = {"sphere": 0.03, "rosenbrock": 20.0, "rastrigin": 10.0, "ackley": 4.0}


@pytest.mark.slow
@pytest.mark.ci_sample
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_hbo_matches_a_port_of_the_authors_code(name: str) -> None:
    mine, theirs = ours(HBO(), name), reference(hbo_reference, name)
    assert mine[:30].mean() <= HBO_CEILING[name]
    assert theirs[:30].mean() <= HBO_CEILING[name]  # the port itself is faithful
    assert mannwhitneyu(mine, theirs).pvalue > FAMILY_ALPHA


@pytest.mark.slow
@pytest.mark.ci_sample
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_fpa_matches_a_port_of_yangs_code(name: str) -> None:
    mine, theirs = ours(FPA(), name), reference(fpa_reference, name)
    assert mannwhitneyu(mine, theirs).pvalue > FAMILY_ALPHA


@pytest.mark.slow
def test_fpa_direction_option_changes_the_algorithm() -> None:
    # rand < p with p = 0.8 (80 % Lévy moves) is a different algorithm from the code's
    # rand > p: the option must not be a no-op.
    code = ours(FPA(), "sphere", runs=30)
    pseudo = ours(FPA(global_when="below"), "sphere", runs=30)
    assert mannwhitneyu(code, pseudo).pvalue < 0.05
