"""The loop's frequency parts and Ms's grid scan, compiled, against the numpy
expressions they replace (``deadtime.portable``, written out here): the same bits,
since Ms decides which controllers are feasible and the benchmark's results must not
depend on how the parts are computed (docs/campaigns.md, "Reproducible where")."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, Plant, make_structure, portable
from deadtime.analysis.loop_frequency import LoopFrequency
from deadtime.structures import lead_lag

LOOPS = [
    ("PI-PD, filtered D, integrating plant", Plant((0.2,), (3.0, 1.0, 0.0), 2.0),
     make_structure("pipd", derivative="filtered", filter_n=7.0)),
    ("MSP + PI-PD, ideal D", G2, make_structure("msp-pipd")),
    ("SP-PI-PD, unstable plant", Plant((1.0,), (2.0, -1.0), 0.5), make_structure("sp-pipd")),
    ("FSP-PI with a lead-lag filter", Plant((1.0, 1.0), (1.0, 0.2, 1.0), 0.3),
     make_structure("fsp-pi", fr=lead_lag(0.8, 0.4))),
]


def _numpy_parts(plant, structure, omega):  # type: ignore[no-untyped-def]
    """The parts as numpy computed them before they were compiled."""
    s = (1j * omega).astype(np.complex128)
    deriv = s if structure.derivative == "ideal" else portable.divide(
        s, 1.0 + portable.divide(s, structure.filter_n))
    inv_s = portable.divide(1.0, s)
    g = portable.multiply(portable.divide(portable.polyval(plant.num, s),
                                          portable.polyval(plant.den, s)),
                          portable.delay_factor(omega * plant.delay))
    parts = {"inv_s": inv_s, "deriv": deriv, "g": g}
    if structure.uses_predictor:
        model = structure.model_for(plant) or plant
        parts["gm"] = portable.divide(portable.polyval(model.num, s),
                                      portable.polyval(model.den, s))
        fr = structure.error_filter
        if not fr.is_identity:
            parts["f"] = portable.divide(portable.polyval(fr.num, s), portable.polyval(fr.den, s))
    return parts


@pytest.mark.parametrize(("name", "plant", "structure"), LOOPS, ids=[c[0] for c in LOOPS])
def test_the_compiled_parts_have_numpys_bits(name, plant, structure) -> None:  # type: ignore[no-untyped-def]
    omega = np.concatenate([[0.0], np.geomspace(1e-5, 1e4, 3001),
                            np.random.default_rng(1).random(500) * 40.0])
    ours = LoopFrequency(plant, structure, omega)
    with np.errstate(all="ignore"):  # ω = 0: 1/s and an integrator's G are inf
        reference = _numpy_parts(plant, structure, omega)
    got = {"inv_s": ours._inv_s, "deriv": ours._deriv, "g": ours._g}
    if "gm" in reference:
        got["gm"] = ours._gm
    if "f" in reference:
        got["f"] = ours._f
    assert set(got) == set(reference)
    for key, value in reference.items():
        assert got[key].tobytes() == value.tobytes(), (name, key)  # nan and inf included


@pytest.mark.parametrize(("name", "plant", "structure"), LOOPS, ids=[c[0] for c in LOOPS])
def test_the_peak_scan_is_the_maximum_of_the_sensitivity_array(name, plant, structure) -> None:  # type: ignore[no-untyped-def]
    omega = np.geomspace(1e-3, 1e2, 2000)
    parts = LoopFrequency(plant, structure, omega)
    low, high = np.array(structure.bounds).T
    gains = low + (high - low) * np.random.default_rng(2).random((40, low.size))
    gains[3] = 0.0  # |S| = 1 everywhere: the first index
    sens = parts.sensitivity(gains)
    sens = np.where(np.isnan(sens), np.inf, sens)
    peak, index = parts.sensitivity_peak(gains)
    assert np.array_equal(index, np.argmax(sens, axis=1)), name
    assert peak.tobytes() == sens[np.arange(40), index].tobytes(), name
    assert index[3] == 0


def _numpy_zoom(plant, structure, x, a, b, points, levels):  # type: ignore[no-untyped-def]
    """The zoom as numpy and Python's math computed it before it was compiled: each
    level's samples, 10^x with math.pow, the parts as ``_numpy_parts`` (plus the
    model's delay factor), |S| by the compiled per-point formula, numpy's argmax."""
    from deadtime.analysis.loop_frequency import _sensitivity_values

    n = x.shape[0]
    law = structure.law_blocks(x)
    rows = [np.ascontiguousarray(np.repeat(v, points)) for v in
            (law.kpy, law.ki, law.kd, law.kc1, law.kc2)]
    steps = np.linspace(0.0, 1.0, points)
    best, where = np.full(n, -np.inf), 0.5 * (a + b)
    for _ in range(levels):
        lw = a[:, None] + (b - a)[:, None] * steps
        omega = portable.exp10(lw.ravel())
        with np.errstate(all="ignore"):
            parts = _numpy_parts(plant, structure, omega)
        g = parts["g"]
        if structure.uses_predictor:
            model = structure.model_for(plant) or plant
            gm, dm = parts["gm"], portable.delay_factor(omega * model.delay)
        else:
            gm = dm = g
        f = parts.get("f", np.ones_like(g))
        out = np.empty((omega.size, 1))
        _sensitivity_values(*rows, parts["inv_s"], parts["deriv"], g, gm, dm, f,
                            structure.uses_predictor, True, out)
        sens = out[:, 0].reshape(n, points)
        j = np.argmax(sens, axis=1)
        value = sens[np.arange(n), j]
        better = value > best
        best = np.where(better, value, best)
        where = np.where(better, lw[np.arange(n), j], where)
        a = lw[np.arange(n), np.maximum(j - 1, 0)]
        b = lw[np.arange(n), np.minimum(j + 1, points - 1)]
    return best, where


@pytest.mark.parametrize(("name", "plant", "structure"), LOOPS, ids=[c[0] for c in LOOPS])
def test_the_compiled_zoom_is_numpys(name, plant, structure) -> None:  # type: ignore[no-untyped-def]
    low, high = np.array(structure.bounds).T
    rng = np.random.default_rng(3)
    gains = low + (high - low) * rng.random((30, low.size))
    a = rng.uniform(-3.0, 1.5, 30)
    b = a + rng.uniform(0.0, 0.5, 30)
    b[0] = a[0]  # an empty bracket
    parts = LoopFrequency(plant, structure, np.ones(1))
    ours = parts.zoom_peak(gains, a, b, 33, 4)
    reference = _numpy_zoom(plant, structure, gains, a, b, 33, 4)
    assert ours[0].tobytes() == reference[0].tobytes(), name
    assert ours[1].tobytes() == reference[1].tobytes(), name
