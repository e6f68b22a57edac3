"""Which candidate to run, by a stated rule, and why in words (docs/design.md,
"The rule").

A candidate qualifies when its loop works on the nominal model and on every draw of
the confidence region, its worst-case Ms is at most the target + ``MS_SLACK``, and
its exact delay-stability interval on the model covers the delay range. The
qualifying ones are ranked by their worst-case score (load IAE, or set-point +
load IAE); the recommendation is the simplest of those within ``SIMPLER_WITHIN`` of
the best (no predictor before a predictor, then fewer tuned gains): a simpler
controller that costs 2 % more is the one an engineer would commission. The ones
that do not qualify follow, each with its reasons.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from deadtime.design.candidates import Tuned
from deadtime.design.spread import Spread

MS_SLACK = 0.1
SIMPLER_WITHIN = 0.02
SAME_LOOP = 1e-4  # a containing structure this close to the pick is the pick's loop


@dataclass(frozen=True)
class Candidate:
    """A structure tuned at the target, across the uncertainty, judged by the rule.

    Attributes:
        tuned: the certified optimum on the model (``structure`` None: no controller).
        spread: its scores and Ms over the region (None: no controller).
        reasons: why it does not qualify (empty: it does).
    """

    tuned: Tuned
    spread: Spread | None
    reasons: tuple[str, ...]

    @property
    def label(self) -> str:
        return self.tuned.label

    @property
    def qualifies(self) -> bool:
        return not self.reasons

    @property
    def complexity(self) -> tuple[int, int]:
        """(a predictor, tuned gains): what commissioning it takes."""
        s = self.tuned.structure
        return (0, 0) if s is None else (int(s.uses_predictor), len(s.free_names))

    def coverage(self, theta: float) -> tuple[float, float] | None:
        """The delay interval as % of θ below and above it (None: none)."""
        i = self.tuned.interval
        if i is None or theta <= 0.0:
            return None
        return 100.0 * (i[0] / theta - 1.0), 100.0 * (i[1] / theta - 1.0)


def judge(tuned: Tuned, spread: Spread | None, ms_target: float,
          delay_range: tuple[float, float]) -> Candidate:
    """``tuned`` with the reasons it does not qualify (module docstring)."""
    if tuned.structure is None or tuned.criteria is None or spread is None:
        return Candidate(tuned, spread, (tuned.note or "no controller",))
    reasons = []
    if not tuned.criteria.works:
        reasons.append("does not work on the nominal model")
    if spread.failures:
        reasons.append(f"unstable or not settling on {spread.failures} of {spread.draws} "
                       "draws of the model's uncertainty")
    elif spread.ms_worst > ms_target + MS_SLACK:
        reasons.append(f"worst-case Ms {spread.ms_worst:.3g} > {ms_target + MS_SLACK:.3g}")
    lo, hi = delay_range
    interval = tuned.interval
    if interval is None or not (interval[0] <= lo and interval[1] >= hi):
        shown = "none" if interval is None else f"[{interval[0]:.4g}, {interval[1]:.4g}] s"
        reasons.append(f"its delay interval {shown} does not cover [{lo:.4g}, {hi:.4g}] s")
    return Candidate(tuned, spread, tuple(reasons))


def _worst(c: Candidate) -> float:
    return c.spread.worst if c.spread is not None else math.inf


def ranked(candidates: Sequence[Candidate]) -> list[Candidate]:
    """The qualifying candidates by worst-case score, then the others by how many
    conditions they fail and their worst-case score."""
    return sorted(candidates, key=lambda c: (len(c.reasons), _worst(c),
                                             c.spread.nominal if c.spread else math.inf))


def recommended(order: Sequence[Candidate]) -> Candidate | None:
    """The simplest qualifying candidate within ``SIMPLER_WITHIN`` of the best one
    (None: none qualifies)."""
    ok = [c for c in order if c.qualifies and math.isfinite(_worst(c))]
    if not ok:
        return None
    best = _worst(ok[0])
    close = [c for c in ok if _worst(c) <= best * (1.0 + SIMPLER_WITHIN)]
    return min(close, key=lambda c: (c.complexity, _worst(c)))


def _contains(outer: str, inner: str) -> bool:
    """Whether structure ``outer`` contains ``inner`` (``benchmark.certify.CONTAINS``)."""
    from deadtime.benchmark.certify import CONTAINS

    while outer in CONTAINS:
        outer = CONTAINS[outer]
        if outer == inner:
            return True
    return False


def _pct(a: float, b: float) -> str:
    return f"{100.0 * (a / b - 1.0):+.1f} %"


def _covers(c: Candidate, theta: float) -> str:
    cov = c.coverage(theta)
    return "no delay interval" if cov is None else f"{cov[0]:+.0f} % / {cov[1]:+.0f} % of θ"


def explanation(order: Sequence[Candidate], pick: Candidate | None, theta: float,
                ms_target: float, what: str) -> list[str]:
    """The recommendation, the runner-up and what would change the choice, in words."""
    if pick is None:
        lines = [f"No structure meets the rule at Ms ≤ {ms_target:g} over this delay range "
                 "and uncertainty."]
        for c in order[:3]:
            if c.spread is not None:
                lines.append(f"{c.label}: {'; '.join(c.reasons)}.")
        lines.append("A tighter Ms target (more robustness per controller) or a narrower "
                     "delay range would let some qualify; so would a better model (a "
                     "longer or richer test narrows the confidence region).")
        return lines
    assert pick.spread is not None
    ok = [c for c in order if c.qualifies and c.spread is not None]
    best = ok[0]
    assert best.spread is not None
    text = f"{pick.label}: "
    if pick is not best:
        text += (f"{_pct(pick.spread.worst, best.spread.worst)} against the best "
                 f"({best.label}) in worst-case {what} and simpler; ")
    else:
        text += f"the lowest worst-case {what} ({pick.spread.worst:.4g}); "
    text += (f"stable for the whole delay range (its interval {_covers(pick, theta)}), "
             f"worst-case Ms {pick.spread.ms_worst:.3g}.")
    lines = [text]
    others = [c for c in ok if c is not pick]
    same = [c for c in others if _contains(c.label, pick.label) and c.spread is not None
            and abs(c.spread.worst - pick.spread.worst) <= SAME_LOOP * pick.spread.worst]
    if same:
        lines.append(f"{', '.join(c.label for c in same)} reduce{'s' if len(same) == 1 else ''}"
                     f" to it here (within {100 * SAME_LOOP:g} %: the {pick.label}'s loop, its "
                     "extra gains at or near 0).")
        others = [c for c in others if c not in same]
    if others:
        r = others[0]
        assert r.spread is not None
        lines.append(f"Runner-up: {r.label}, worst-case {what} {r.spread.worst:.4g} "
                     f"({_pct(r.spread.worst, pick.spread.worst)} against the pick), "
                     f"interval {_covers(r, theta)}.")
    for c in order:
        if c.qualifies or c.spread is None or not c.spread.nominal < pick.spread.nominal:
            continue
        gain = 100.0 * (1.0 - c.spread.nominal / pick.spread.nominal)
        lines.append(f"{c.label} is {gain:.1f} % better at the nominal model but "
                     f"{'; '.join(c.reasons)}.")
        break
    cov = pick.coverage(theta)
    if cov is not None:
        lines.append(f"The pick holds for delay ranges within {cov[0]:+.0f} % / "
                     f"{cov[1]:+.0f} % of θ and while the plant's Ms at this tuning stays "
                     f"below {ms_target + MS_SLACK:.3g} (it reaches {pick.spread.ms_worst:.3g}"
                     " across the uncertainty); a tighter Ms target gives a wider interval "
                     "at a higher IAE (the price-of-robustness figure).")
    return lines


__all__ = ["MS_SLACK", "SIMPLER_WITHIN", "Candidate", "explanation", "judge", "ranked",
           "recommended"]
