"""``deadtime design``: from a step test (or a model) to the controller to run, with the
evidence (docs/design.md).

1. The model: identified from the data as ``identify`` does; a fit its own
   diagnostics doubt stops here with their reason (a model that fails its checks
   would make every later number a guess).
2. Every structure tuned on the model at the Ms target as the certified benchmark
   tunes it (``candidates``), and at the other Ms levels of the price-of-robustness
   figure.
3. Each candidate across the uncertainty (``spread``): every draw of the fit's 95 %
   confidence region (``region``), the exact delay interval against the delay range.
4. The rule (``choice``): the recommendation, the runner-up, what would change it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field

from tqdm.auto import tqdm

from deadtime.benchmark.optimal import OBJECTIVES, STRUCTURES, OptimalSettings
from deadtime.design.candidates import ModelCase, Tuned, model_case, tune_structures
from deadtime.design.choice import Candidate, explanation, judge, ranked, recommended
from deadtime.design.controller import Deliverable, deliverable
from deadtime.design.region import Region, confidence_region, nominal_region
from deadtime.design.spread import Band, Spread, bands, spread
from deadtime.errors import DeadtimeError
from deadtime.identify import Identification, delay_range_hint
from deadtime.plant.model import Plant

PRICE_MS = (1.2, 1.4, 1.6, 2.0)  # the price-of-robustness figure's Ms targets
SHOWN = 3  # candidates whose responses the report draws


@dataclass(frozen=True)
class DesignSettings:
    """What ``design`` is asked.

    Attributes:
        ms: the Ms target.
        delay_range: the delay range to be stable over, seconds (None: θ's 95 %
            interval widened to at least θ ± 10 % with data, θ ± 10 % without).
        structures: the candidates (``benchmark.optimal.STRUCTURES``' labels).
        objective: "load" (load IAE) or "combined" (set-point + load IAE).
        draws, seed: the sample of the confidence region.
        price_ms: the other Ms targets of the price-of-robustness figure (empty: none).
        optimal: the global search's setting (the benchmark's by default).
    """

    ms: float = 1.6
    delay_range: tuple[float, float] | None = None
    structures: tuple[str, ...] = tuple(STRUCTURES)
    objective: str = "load"
    draws: int = 30
    seed: int = 0
    price_ms: tuple[float, ...] = PRICE_MS
    optimal: OptimalSettings = field(default_factory=OptimalSettings)

    def __post_init__(self) -> None:
        for b in (self.ms, *self.price_ms):
            if not (isinstance(b, int | float) and math.isfinite(b) and b > 1.0):
                raise DeadtimeError(f"--ms: an Ms target must be a number > 1, got {b!r}")
        unknown = [s for s in self.structures if s not in STRUCTURES]
        if unknown or not self.structures:
            raise DeadtimeError(f"--structures: give one or more of {', '.join(STRUCTURES)}"
                                + (f"; unknown {', '.join(unknown)}" if unknown else ""))
        if self.objective not in OBJECTIVES:
            raise DeadtimeError(f"--objective: one of {', '.join(OBJECTIVES)}, got "
                                f"{self.objective!r}")
        if not (isinstance(self.draws, int) and 0 <= self.draws <= 1000):
            raise DeadtimeError(f"--draws must be a whole number in [0, 1000], got "
                                f"{self.draws!r}")
        if self.delay_range is not None:
            lo, hi = self.delay_range
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
                raise DeadtimeError(f"--delay-range: need 0 < low < high, got {lo:g}:{hi:g}")


@dataclass
class DesignResult:
    """Everything ``design`` found; the report formats it (``report.design``)."""

    source: str
    fit: Identification | None
    case: ModelCase
    settings: DesignSettings
    delay_range: tuple[float, float]
    range_source: str
    region: Region
    order: list[Candidate]
    pick: Candidate | None
    words: list[str]
    price: list[Tuned]
    responses: dict[str, dict[str, Band]]
    controller: Deliverable | None = None
    info: dict[str, float] = field(default_factory=dict)

    @property
    def model_text(self) -> str:
        """The model as the user reads it (the fit's own parametrization)."""
        return self.fit.expression if self.fit is not None else self.source

    @property
    def theta(self) -> float:
        return self.case.plant.delay

    @property
    def what(self) -> str:
        return OBJECTIVES[self.settings.objective]


def _delay_range(settings: DesignSettings, fit: Identification | None, theta: float
                 ) -> tuple[tuple[float, float], str]:
    if settings.delay_range is not None:
        return settings.delay_range, "as given"
    if fit is not None:
        return (delay_range_hint(fit.theta_interval, theta),
                "θ's 95 % interval, widened to at least θ ± 10 %")
    if theta <= 0.0:
        return (1e-3, 1e-2), "a token range (the model has no delay)"
    return (0.9 * theta, 1.1 * theta), "θ ± 10 %"


def design_model(plant: Plant, settings: DesignSettings | None = None, *,
                 fit: Identification | None = None, source: str = "",
                 executor: int | Executor | None = None, progress: bool = False
                 ) -> DesignResult:
    """The design for ``plant`` (the model; ``fit``: the identification it came from,
    whose confidence region is sampled). Module docstring."""
    settings = settings or DesignSettings()
    start = time.perf_counter()
    case = model_case(plant)
    span, span_source = _delay_range(settings, fit, plant.delay)
    region = (confidence_region(fit, settings.draws, settings.seed) if fit is not None
              else nominal_region(plant))
    levels = sorted({settings.ms, *settings.price_ms})
    tuned = tune_structures(case, settings.structures, levels, settings.objective,
                            settings.optimal, executor, progress)
    at_target = [t for t in tuned if t.ms_target == settings.ms]
    spreads = _spreads(at_target, case, region, settings.objective, executor, progress)
    candidates = [judge(t, s, settings.ms, span) for t, s in zip(at_target, spreads,
                                                                 strict=True)]
    order = ranked(candidates)
    pick = recommended(order)
    words = explanation(order, pick, plant.delay, settings.ms, OBJECTIVES[settings.objective])
    shown = [c for c in order if c.tuned.structure is not None][:SHOWN]
    if pick is not None and pick not in shown:
        shown = [pick, *shown[:SHOWN - 1]]
    responses = {c.label: bands(c.tuned, case, region) for c in shown}
    controller = None if pick is None else deliverable(pick, case, span,
                                                       settings.optimal.optimizer)
    result = DesignResult(source or str(plant), fit, case, settings, span, span_source, region,
                          order, pick, words, tuned, responses, controller)
    result.info = {"seconds": time.perf_counter() - start}
    return result


def _spreads(tuned: Sequence[Tuned], case: ModelCase, region: Region, objective: str,
             executor: int | Executor | None, progress: bool) -> list[Spread | None]:
    """Each controller across the region (``spread``), on the executor's workers when it
    has some (one task per candidate: the same computation wherever it runs)."""
    jobs: list[Future[Spread] | Spread | None] = []
    for t in tuned:
        if t.structure is None:
            jobs.append(None)
        elif isinstance(executor, Executor):
            jobs.append(executor.submit(spread, t, case, region, objective))
        else:
            jobs.append(spread(t, case, region, objective))
    out: list[Spread | None] = []
    for job in tqdm(jobs, desc="uncertainty", unit="structure", disable=not progress,
                    dynamic_ncols=True):
        out.append(job.result() if isinstance(job, Future) else job)
    return out


def rejection(fit: Identification) -> str:
    """Why the design cannot start from this fit ("" : it can): residuals that are not
    white leave structure the model does not explain (a wrong family, a record that
    did not start at rest), so every later number would rest on a wrong model. A
    fit % lowered by noise alone (white residuals) is no reason: the confidence
    region, which the design samples, is wider for it."""
    if fit.exact or fit.whiteness.white:
        return ""
    return fit.doubt_note().replace("check the model first: ", "", 1)


def design_fit(fit: Identification, settings: DesignSettings | None = None, *,
               source: str = "", executor: int | Executor | None = None,
               progress: bool = False) -> DesignResult:
    """The design from an identification (``design_model`` with its confidence region).

    Raises:
        DeadtimeError: the fit fails its diagnostics (``rejection``: the reason and
            what to try).
    """
    why = rejection(fit)
    if why:
        raise DeadtimeError(f"{source or 'the data'}: no design from this {fit.model.name} "
                            f"model: {why}")
    return design_model(fit.plant, settings, fit=fit, source=source, executor=executor,
                        progress=progress)


def price_points(result: DesignResult) -> dict[str, list[tuple[float, float, float]]]:
    """Per structure: (Ms target, the delay interval's width (hi − lo)/θ in %, nominal
    score) at every Ms tuned, for the price-of-robustness figure."""
    from deadtime.design.spread import score

    theta = result.theta
    out: dict[str, list[tuple[float, float, float]]] = {}
    for t in result.price:
        if t.criteria is None or t.interval is None or theta <= 0.0:
            continue
        width = 100.0 * (t.interval[1] - t.interval[0]) / theta
        out.setdefault(t.label, []).append((t.ms_target, width,
                                            score(t.criteria, result.settings.objective)))
    return out


__all__ = ["PRICE_MS", "DesignResult", "DesignSettings", "design_fit", "design_model",
           "price_points", "rejection"]
