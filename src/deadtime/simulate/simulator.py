"""Build the discrete loop once, then run batches of gains through the compiled kernel."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.batch import (
    NO_ABANDONING,
    NO_FILTER,
    SHARED_DELAY,
    Abandoning,
    KernelOutput,
    LoopTables,
    PlantTables,
    RunOptions,
    Sources,
    matrix_coefficients,
    model_tables,
    predictor_tables,
    row,
    run_batch,
    switches,
)
from deadtime.simulate.discretize import DelayedZOH, discretize, discretize_varying
from deadtime.simulate.kernel import VECTOR_LANES
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import CW, Structure
from deadtime.structures.filters import cancellation_errors, cancelled_poles

FloatArray = NDArray[np.float64]

# Memory the simulator may ask for at once (traces, delay histories).
MAX_BYTES = 4 * 1024**3


def _check_memory(what: str, nbytes: float, fix: str) -> None:
    if nbytes > MAX_BYTES:
        raise DeadtimeError(f"{what} would need {nbytes / 1024**3:.1f} GiB (limit "
                            f"{MAX_BYTES / 1024**3:.0f} GiB); {fix}")


# Zero-size trace arrays: the kernel's "do not trace" (never written).
_NO_TRACE = (np.zeros((0, 0)), np.zeros((0, 0)))
# Running costs are compared with the thresholds every this many steps.
ABANDON_CHECK = 64


@dataclass(frozen=True)
class Abandon:
    """Early abandoning: stop a candidate once Σ weights[q]·∫(accumulator columns[q]) dt
    exceeds its threshold. The terms must be those of the objective's F, in its order
    (``Objective.abandoning``), so that the running sum never exceeds F.

    Attributes:
        thresholds: (n,) per candidate (inf: never stop it).
        columns: accumulator columns (``kernel.ACC_COLUMNS`` 0–5) of the running cost,
            (terms,) for every candidate or (n, terms) per candidate.
        weights: their weights, the same shape; a weight of 0 pads a shorter row.
    """

    thresholds: FloatArray
    columns: NDArray[np.int64]
    weights: FloatArray


class InternalStabilityWarning(UserWarning):
    """The chosen structure cannot be internally stable for this plant."""


def check_internal_stability(plant: Plant, structure: Structure) -> None:
    """Warn when a Smith predictor is used where it cannot be internally stable.

    In the classical predictor the error y − ymd carries G·e^{-θs}·d through no
    feedback at all, so any pole of G with Re ≥ 0 is a mode of the loop that no
    controller gain can move. The modified predictor closes that path through
    Kc2 (1 + Kc2·G·e^{-θs}); the filtered predictor feeds it back through Fr, which
    rejects loads on an integrating plant (Fr(0) = 1), and on an unstable model runs
    as one stable system (``stable_predictor``) — when Fr cancels the model's
    unstable poles, Fr(p)·e^{−Lp} = 1; otherwise the pole stays a mode of S.
    """
    if (not structure.uses_predictor or structure.signals.model_error_loop
            or plant.order == 0):
        return
    import warnings

    fr = structure.error_filter
    if not fr.is_identity:
        model = structure.model_for(plant) or plant
        errors = cancellation_errors(model, fr)
        if errors.size and not cancelled_poles(model, fr):
            warnings.warn(
                f"{structure.key}: this filtered Smith predictor is not internally stable: "
                f"its Fr does not cancel the model's unstable poles "
                f"{np.round(model.poles[np.real(model.poles) > 0], 6).tolist()} in "
                f"S = Gn − Fr·Gn·e^(−Ls) (|Fr(p)·e^(−Lp) − 1| = "
                f"{', '.join(f'{e:.3g}' for e in errors)}, needs < 1e-6), so the pole is a "
                "mode of the controller. Use the unstable rule's filter (deadtime tune --rule "
                "fsp; tuning.rules.fsp_filter_unstable), or msp-pipd with Kc2 > 0.",
                InternalStabilityWarning, stacklevel=3)
        return
    poles = plant.poles
    bad = poles[np.real(poles) >= -1e-12]
    if not bad.size:
        return
    unstable = bool(np.any(np.real(bad) > 1e-12))
    poles_text = np.round(bad, 6).tolist()
    advice = ("Use a structure that closes the model error (msp-pipd with Kc2 > 0, or fsp-* "
              "with a filter Fr).")
    if unstable:
        why = "disturbances reach the output through G·e^{-θs} without feedback"
        text = "this Smith predictor cannot be internally stable for an unstable plant"
    else:
        why = "the prediction error y − ymd integrates a load without feedback"
        text = "the classical Smith predictor leaves an offset after a load on an integrating plant"
    warnings.warn(f"{structure.key}: {text} (poles {poles_text}): {why}. {advice}",
                  InternalStabilityWarning, stacklevel=3)


@dataclass(frozen=True)
class Simulator:
    """A plant, a structure and a scenario, discretized once and ready for batches.

    Picklable (plain arrays), so it can be shipped to worker processes.
    """

    plant: Plant
    structure: Structure
    scenario: Scenario = field(default_factory=Scenario)
    _plant_zoh: DelayedZOH = field(init=False, repr=False)
    _model_zoh: DelayedZOH = field(init=False, repr=False)
    _noise: FloatArray = field(init=False, repr=False)
    _window: tuple[int, int] = field(init=False, repr=False)
    # what the kernel takes that does not change between calls, built once: per-call
    # Python work is a measurable share of a sequential optimizer's run
    _tables: LoopTables = field(init=False, repr=False)
    _options: RunOptions = field(init=False, repr=False)

    def __post_init__(self) -> None:
        check_internal_stability(self.plant, self.structure)
        dt = self.scenario.dt
        profile = self.scenario.plant_delay
        true_plant = self.plant
        delays = None
        if profile is not None:
            delays = profile.values(self.time)
            if np.all(delays == delays[0]):  # constant: the exact constant-delay path
                true_plant, delays = self.plant.with_delay(float(delays[0])), None
        longest = max(true_plant.delay, profile.max_delay if profile else 0.0,
                      (self.structure.model_for(self.plant) or self.plant).delay)
        _check_memory(f"a delay of {longest:g} s at dt = {dt:g} s",
                      2 * 8 * VECTOR_LANES * (longest / dt + 2),  # plant and model rings
                      "raise dt or shorten the delay")
        plant_zoh = discretize(true_plant, dt)
        # The predictor's model defaults to the nominal plant (its constant delay). On
        # an unstable model whose poles Fr cancels, the predictor runs split.
        model = self.structure.model_for(self.plant) or self.plant
        if self.structure.uses_predictor:
            model_zoh, fr_tables, split = predictor_tables(model, self.structure.error_filter,
                                                           dt)
        else:
            model_zoh, fr_tables, split = plant_zoh, NO_FILTER, None
        object.__setattr__(self, "_plant_zoh", plant_zoh)
        object.__setattr__(self, "_model_zoh", model_zoh)
        if delays is None:
            gamma0, gamma1 = plant_zoh.gamma0[None, :], plant_zoh.gamma1[None, :]
            whole = np.array([plant_zoh.m], dtype=np.int64)
            fractional = np.array([plant_zoh.fractional])
        else:
            v = discretize_varying(self.plant, dt, delays)
            gamma0, gamma1, whole, fractional = v.gamma0, v.gamma1, v.m, v.fractional
        sc = self.scenario
        noise = np.zeros(0)
        if sc.noise_std > 0.0:
            rng = np.random.default_rng(sc.noise_seed)
            noise = rng.normal(0.0, sc.noise_std, sc.steps + 1)
        object.__setattr__(self, "_noise", noise)
        object.__setattr__(self, "_window", self._compute_window())
        m = model_zoh
        plant_tables = PlantTables(matrix_coefficients(plant_zoh.phi), gamma0, gamma1,
                                   row(plant_zoh.c), row(plant_zoh.ca), plant_zoh.cb, whole,
                                   fractional)
        object.__setattr__(self, "_tables", LoopTables(
            plant_tables, self.structure.uses_predictor,
            model_tables(m if self.structure.uses_predictor else None, split), fr_tables,
            split is not None))
        object.__setattr__(self, "_options", RunOptions(
            self.structure.filter_n, sc.dt, sc.steps, sc.reference,
            sc.index_of(sc.reference_time), sc.disturbance, sc.index_of(sc.disturbance_time),
            sc.u_min, sc.u_max, sc.signal_bound, self._noise, self._window[1]))

    @property
    def time(self) -> FloatArray:
        """Sample times t_k = k·dt, k = 0..K."""
        return np.arange(self.scenario.steps + 1, dtype=np.float64) * np.float64(self.scenario.dt)

    def reference(self) -> FloatArray:
        sc = self.scenario
        r = np.zeros(sc.steps + 1)
        r[sc.index_of(sc.reference_time):] = sc.reference
        return r

    def disturbance(self) -> FloatArray:
        sc = self.scenario
        d = np.zeros(sc.steps + 1)
        d[sc.index_of(sc.disturbance_time):] = sc.disturbance
        return d

    def step_window(self) -> tuple[int, int]:
        """Sample range [start, end) used for overshoot, rise and settling time.

        It runs from the reference step to the disturbance step (or the end),
        so that step-response figures are not polluted by the load response.
        """
        return self._window

    def _compute_window(self) -> tuple[int, int]:
        sc = self.scenario
        start = sc.index_of(sc.reference_time)
        end = sc.steps + 1
        k_dist = sc.index_of(sc.disturbance_time)
        if sc.disturbance != 0.0 and start < k_dist < end:
            end = k_dist
        return start, end

    def run(self, gains: ArrayLike, *, trace: bool = False, abandon: Abandon | None = None,
            columns: Collection[int] | None = None) -> KernelOutput:
        """Simulate all gains (n, d) of the structure in one compiled call.

        With ``abandon`` a candidate stops as soon as its running cost exceeds its
        threshold (``stop_step`` says where); the others run exactly as without.
        ``columns``: the accumulator columns the caller needs (None: all); the
        kernel may skip others (they are NaN then), which makes a step cheaper,
        and those it gives are the same to the last bit.
        """
        return self._run(gains, trace, abandon, self._tables, SHARED_DELAY, columns)

    @property
    def tables(self) -> LoopTables:
        """The discretized loop as the kernel takes it (``batch.LoopTables``)."""
        return self._tables

    def _run(self, gains: ArrayLike, trace: bool, abandon: Abandon | None,
             loop: LoopTables, sources: Sources,
             outputs: Collection[int] | None = None) -> KernelOutput:
        law = np.ascontiguousarray(self.structure.law(gains))
        if self.structure.derivative == "ideal" and (law[:, CW] != 0.0).any():
            raise DeadtimeError("a derivative set-point weight needs derivative='filtered'")
        if not np.isfinite(law).all():  # (method forms: half the call overhead)
            raise DeadtimeError("gains must be finite")
        sc = self.scenario
        n = law.shape[0]
        steps = sc.steps
        if trace:
            _check_memory(f"tracing {n} candidates over {steps + 1} samples",
                          2 * 8 * n * (steps + 1), "trace fewer candidates or raise dt")
        acc = np.empty((n, 10))  # the kernel writes every entry
        div = np.empty(n, dtype=np.int64)
        ty, tu = (np.zeros((n, steps + 1)), np.zeros((n, steps + 1))) if trace else _NO_TRACE
        # (a compile-time constant of the kernel: a row with Kd = 0 gives the same bits
        # either way, so it is the structure's alone)
        ideal = self.structure.derivative == "ideal"
        stop = np.empty(n, dtype=np.int64)
        if abandon is None:
            args = NO_ABANDONING
        else:
            if abandon.thresholds.shape != (n,):
                raise ValueError(f"thresholds must have shape ({n},), got "
                                 f"{abandon.thresholds.shape}")
            columns, weights = abandon.columns, abandon.weights
            if columns.ndim == 1:  # one row of terms for every candidate
                columns, weights = columns[None, :], weights[None, :]
            elif columns.shape[0] != n:
                raise ValueError(f"abandoning terms must have {n} rows, got {columns.shape[0]}")
            args = Abandoning(np.ascontiguousarray(abandon.thresholds, dtype=float),
                              np.ascontiguousarray(columns, dtype=np.int64),
                              np.ascontiguousarray(weights, dtype=float), ABANDON_CHECK)
        filled = KernelOutput(acc, div, ty, tu, stop)
        run_batch(law, loop, ideal, self._options, args, filled, sources,
                  switches(None if outputs is None else frozenset(outputs)))
        if trace:
            for i in np.flatnonzero(div >= 0):
                ty[i, div[i]:] = np.nan
                tu[i, div[i]:] = np.nan
            return filled
        return filled._replace(y=None, u=None)

    def gains_array(self, gains: Mapping[str, float] | ArrayLike) -> FloatArray:
        """Accept a name → value mapping, one gain vector (d,) or a batch (n, d)."""
        if isinstance(gains, Mapping):
            return self.structure.gains_from_mapping(gains)
        arr = np.asarray(gains, dtype=float)
        return arr[None, :] if arr.ndim == 1 else arr


@dataclass(frozen=True)
class DelayLanes:
    """Simulators that differ only in the true plant's delay, run as one batch.

    ``run(gains, which)`` simulates row i of ``gains`` at simulator ``which[i]``'s
    delay, every row a lane of the same kernel call (the delay tables stacked, each
    lane reading its own): a candidate's scenarios of a robust cost fill one block
    instead of running one lane each. Results are those of each simulator's own
    ``run`` to the last bit.

    Attributes:
        simulators: the same plant, structure and scenario but for the scenario's
            ``plant_delay``.
    """

    simulators: tuple[Simulator, ...]
    _loop: LoopTables = field(init=False, repr=False)
    _rows: NDArray[np.int64] = field(init=False, repr=False)
    _varying: NDArray[np.bool_] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        sims = tuple(self.simulators)
        if not self.fit(sims):
            raise DeadtimeError("delay lanes need simulators that differ only in the "
                                "plant's delay")
        plants = [sim.tables.plant for sim in sims]
        sizes = np.array([p.m.shape[0] for p in plants])

        def stacked(name: str) -> Any:
            return np.ascontiguousarray(np.concatenate([getattr(p, name) for p in plants]))

        first = sims[0].tables
        plant = first.plant._replace(gamma0=stacked("gamma0"), gamma1=stacked("gamma1"),
                                     m=stacked("m"), fractional=stacked("fractional"))
        object.__setattr__(self, "simulators", sims)
        object.__setattr__(self, "_loop", first._replace(plant=plant))
        object.__setattr__(self, "_rows", np.concatenate(([0], np.cumsum(sizes)[:-1])))
        object.__setattr__(self, "_varying", sizes > 1)

    @staticmethod
    def fit(simulators: Sequence[Simulator]) -> bool:
        """Whether these simulators (at least one) differ only in the plant's delay."""
        if not simulators:
            return False
        first = simulators[0]
        bare = replace(first.scenario, plant_delay=None)
        return all(sim.plant == first.plant and sim.structure == first.structure
                   and replace(sim.scenario, plant_delay=None) == bare
                   for sim in simulators[1:])

    def run(self, gains: ArrayLike, which: ArrayLike, abandon: Abandon | None = None,
            columns: Collection[int] | None = None) -> KernelOutput:
        """Row i of gains (n, d) at the delay of ``simulators[which[i]]`` (``columns`` as
        in ``Simulator.run``)."""
        index = np.asarray(which, dtype=np.int64)
        if index.ndim != 1 or np.any(index < 0) or np.any(index >= len(self.simulators)):
            raise ValueError("which must be indices of the simulators, one per row")
        return self.simulators[0]._run(gains, False, abandon, self._loop,
                                       Sources(self._rows[index], self._varying[index]),
                                       columns)
