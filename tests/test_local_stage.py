"""The local stage (``deadtime.tuning.local``): it reaches published constrained optima,
analytic minima (inside, on a structural bound, beyond the box), is never worse than
its starts, and its certificate holds when checked from outside."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime.analysis.sensitivity import max_sensitivity
from deadtime.cost.objective import Objective
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import make_structure
from deadtime.tuning.local import CERTIFICATE_STEP, embedded, refine
from deadtime.tuning.tune import tuning_cost

PI = make_structure("pid", fixed={"Kd": 0.0},
                    bounds_override={"Kp": (0.0, 1.0), "Ki": (0.0, 0.1)})


def _load(t_final: float, dt: float) -> Scenario:
    return Scenario(t_final=t_final, dt=dt, reference=0.0, disturbance=1.0,
                    disturbance_time=0.0)


@pytest.mark.parametrize(("plant", "horizon", "published"), [
    (Plant((1.0,), (8.0, 1.0), 1.0), 100.0, 1.135),
    (Plant((1.0,), (1.0, 0.0), 1.0), 300.0, 15.09),
])
def test_the_optimal_pi_at_ms_159_is_grimholt_and_skogestad_s(plant, horizon, published):
    """Grimholt & Skogestad (J. Process Control 70 (2018) 36–46, Table 2 and §5): the
    PI minimizing the IAE of a unit load step at the plant input at Ms = 1.59 has
    IAE 1.135 on e^{−s}/(8s + 1) and 15.09 on e^{−s}/s. From a timid start in a box
    that excludes the optimum (Kp ≤ 1, Ki ≤ 0.1 on the first plant), dt = 0.002."""
    cost = tuning_cost(plant, PI, _load(horizon, 0.002), Objective({"iae": 1.0}, ms_max=1.59))
    result = refine(cost, [[0.3, 0.02]], keep_upper=False)
    assert result.fun == pytest.approx(published, rel=0.002)
    c = result.certificate
    assert c.certified and c.active
    assert 1.59 - 1e-3 <= c.ms <= 1.59


class Quadratic:
    """A TuningCost on two gains: (x − a)ᵀ(x − a) + 1, penalized (≥ 100) outside
    x0 + x1 ≤ limit; bounds [0, 1]²; ``below`` exact (no abandoning)."""

    names = ("a", "b")

    def __init__(self, a, limit=np.inf):
        self.a, self.limit = np.asarray(a, dtype=float), limit
        self.bounds = [(0.0, 1.0), (0.0, 1.0)]

    def __call__(self, x):
        x = np.atleast_2d(x)
        f = np.sum((x - self.a) ** 2, axis=1) + 1.0
        return np.where(x.sum(axis=1) <= self.limit, f, 100.0 + x.sum(axis=1))

    def below(self, x, thresholds):
        return self(x)


@pytest.mark.parametrize(("a", "keep_upper", "expected"), [
    ((0.3, 0.7), True, (0.3, 0.7)),        # inside
    ((-0.5, 0.4), True, (0.0, 0.4)),       # on the structural bound 0
    ((3.0, 0.4), False, (3.0, 0.4)),       # beyond the box, which is not kept
    ((3.0, 0.4), True, (1.0, 0.4)),        # at the box's bound, when it is kept
])
def test_it_reaches_the_analytic_minimum(a, keep_upper, expected):
    result = refine(Quadratic(a), [[0.5, 0.5]], keep_upper=keep_upper, scale=[0.01, 0.01])
    assert result.x == pytest.approx(expected, abs=2e-3)
    assert result.certificate.certified


class ConstrainedQuadratic(Quadratic):
    """``Quadratic`` with g(x) = x0 + x1 ≤ 1 as a constraint the local stage can see
    (``inner``, ``bound``, ``sensitivity``, ``within_bound``: the shape of
    SensitivityConstrainedCost)."""

    bound = 1.0

    def __init__(self, a):
        super().__init__(a, limit=1.0)
        self.inner = Quadratic(a)

    def sensitivity(self, x, *, stable=False):
        return np.atleast_2d(x).sum(axis=1)

    def within_bound(self, x, values):
        return np.asarray(values, dtype=float)  # within the bound, the inner cost's F


def test_it_follows_an_active_constraint_and_is_never_worse_than_its_starts():
    # the minimum on x0 + x1 = 1 is (0.5, 0.5); a pattern search alone stalls on the
    # constraint where its feasible descent cone is narrow (here ~7°)
    cost = ConstrainedQuadratic((1.0, 1.0))
    starts = np.array([[0.1, 0.2], [0.9, 0.05], [5.0, 5.0]])  # the last one infeasible
    result = refine(cost, starts, keep_upper=False, scale=[0.01, 0.01])
    assert result.fun <= cost(starts).min()
    assert result.x == pytest.approx((0.5, 0.5), abs=1e-4)
    assert result.x.sum() <= 1.0
    assert len(result.funs) == 3 and result.certificate.starts == 3
    c = result.certificate
    assert c.certified and c.active and c.ms == pytest.approx(1.0, abs=1e-6)


class UnstableBeyond(Quadratic):
    """F = (x − (1, 0))ᵀ(x − (1, 0)) + 1, but the loop is unstable for x0 > 0.6 (Ms = inf
    there: the cost penalizes it), with an Ms bound far above 10 that the stable loops
    meet everywhere (Ms = 1 + x0)."""

    bound = 12.0

    def __init__(self):
        super().__init__((1.0, 0.0))
        self.inner = Quadratic((1.0, 0.0))

    def sensitivity(self, x, *, stable=False):
        x = np.atleast_2d(x)
        return np.where(x[:, 0] > 0.6, np.inf, 1.0 + x[:, 0])

    def __call__(self, x):
        x = np.atleast_2d(x)
        return np.where(x[:, 0] > 0.6, 100.0 + x[:, 0], self.inner(x))

    def within_bound(self, x, values):
        return np.asarray(values, dtype=float)


def test_the_polish_never_steps_into_an_unstable_loop_under_a_loose_bound():
    # an unstable loop's Ms is inf; the polish caps it for its differences, and the
    # cap must stay above any bound, or its steps would take the inner F of a loop
    # that is unstable (here beyond x0 = 0.6, where F keeps falling)
    cost = UnstableBeyond()
    result = refine(cost, [[0.3, 0.3]], scale=[0.01, 0.01])
    assert result.x[0] <= 0.6
    assert result.fun == pytest.approx(1.16, abs=1e-3)
    assert np.isfinite(cost.sensitivity(result.x)[0])


def test_its_certificate_holds_when_checked_from_outside():
    """Every ±0.5 % step of a gain and 200 random directions of that length (other
    than the certificate's own), each measured anew — the IAE by a fresh cost, Ms by
    ``max_sensitivity`` — lower the IAE by at most 10⁻⁴ relative among those with
    Ms ≤ bound."""
    plant = Plant((1.0,), (2.0, 1.0), 0.5)
    pipd = make_structure("pipd", derivative="filtered", filter_n=20.0)
    scenario, bound = _load(30.0, 0.01), 1.6
    cost = tuning_cost(plant, pipd, scenario, Objective({"iae": 1.0}, ms_max=bound))
    result = refine(cost, [[1.0, 0.5, 0.1, 0.0]], keep_upper=False)
    assert result.certificate.certified
    x = result.x
    rng = np.random.default_rng(12345)
    directions = np.vstack([np.eye(4), -np.eye(4), rng.standard_normal((200, 4))])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    # the search's coordinates asinh(x/s) make a step h in them ≈ a relative step h
    points = np.maximum(x * np.exp(CERTIFICATE_STEP * directions), 0.0)
    fresh = tuning_cost(plant, pipd, scenario, Objective({"iae": 1.0}))
    iae = fresh(points)
    ms = max_sensitivity(plant, pipd, pipd.expand(points)).ms
    better = (iae < result.fun * (1 - 1e-4)) & (ms <= bound)
    assert not better.any(), points[better]


def test_a_contained_structure_s_gains_are_the_same_loop_in_the_containing_one():
    """The nesting the benchmark relies on: a PI as a PID (Kd = 0) and as a PI-PD
    (Kp1 = Kp, Kd = Kp2 = 0), an SP-PI as an SP-PI-PD, an SP-PI-PD as an MSP-PI-PD
    (Kc1 = Kc2 = 0), an FSP-PI as an FSP-PI-PD: the same load IAE."""
    plant = Plant((1.0,), (2.0, 1.0), 1.0)
    model = Plant((1.1,), (2.2, 1.0), 0.9)
    scenario = _load(40.0, 0.01)
    iae = Objective({"iae": 1.0})
    pairs = [(make_structure("pid", fixed={"Kd": 0.0}), make_structure("pid")),
             (make_structure("pid", fixed={"Kd": 0.0}), make_structure("pipd")),
             (make_structure("sp-pi", model_plant=model), make_structure("sp-pipd",
                                                                         model_plant=model)),
             (make_structure("sp-pipd", model_plant=model),
              make_structure("msp-pipd", model_plant=model)),
             (make_structure("fsp-pi", model_plant=model),
              make_structure("fsp-pipd", model_plant=model))]
    for inner, outer in pairs:
        gains = {"Kp": 0.8, "Kp1": 0.8, "Ki": 0.3, "Kd": 0.4, "Kp2": 0.2}
        mine = {n: gains[n] for n in inner.free_names}
        a = tuning_cost(plant, inner, scenario, iae)(np.array([[mine[n] for n in
                                                                inner.free_names]]))
        b = tuning_cost(plant, outer, scenario, iae)(
            embedded(dict(zip(inner.gain_names, inner.expand(
                np.array([[mine[n] for n in inner.free_names]]))[0], strict=True)),
                outer.free_names)[None, :])
        assert b[0] == pytest.approx(a[0], rel=1e-9), (inner.key, outer.key)



@pytest.mark.parametrize(("plant", "structure", "horizon", "start", "bound"), [
    (Plant((1.0,), (1.0, 4.0, 6.0, 4.0, 1.0), 0.0), "pid", 60.0, [0.5, 0.2, 0.2], 1.4),
    (Plant((1.0,), (1.0, 0.0), 1.0), "pipd", 200.0, [0.3, 0.01, 0.1, 0.1], 2.0),
    (Plant((1.0,), (100.0, 20.0, 1.0), 1.0), "pipd", 80.0, [1.0, 0.1, 1.0, 0.5], 2.0),
])
def test_it_reaches_what_slsqp_reaches_along_an_ms_bound(plant, structure, horizon, start,
                                                         bound):
    """scipy's SLSQP (the Ms bound as an inequality constraint, finite differences, a
    tight ftol) from the same timid start is the reference: the local stage ends no
    more than 10⁻⁴ above it. Along these Ms bounds the optimum lies at the end of a long
    curved valley (a steepest-descent polish of 40 steps ended 3 %, 33 % and 15× above)."""
    from scipy.optimize import minimize

    law = make_structure(structure, derivative="filtered", filter_n=10.0)
    cost = tuning_cost(plant, law, _load(horizon, 0.02), Objective({"iae": 1.0}, ms_max=bound))
    result = refine(cost, [start], keep_upper=False)

    def load_iae(x):
        return float(cost.inner(np.maximum(x, 0.0)[None, :])[0])

    def margin(x):
        return bound - float(min(cost.sensitivity(np.maximum(x, 0.0)[None, :])[0], 10.0))

    reference = minimize(load_iae, start, method="SLSQP", bounds=[(0.0, None)] * len(start),
                         constraints=[{"type": "ineq", "fun": margin}],
                         options={"maxiter": 500, "ftol": 1e-10})
    assert margin(reference.x) >= -1e-9
    assert result.fun <= reference.fun * (1.0 + 1e-4)
    assert result.certificate.certified and result.certificate.ms <= bound
