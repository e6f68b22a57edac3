"""Verdicts judged from hand-made studies whose answer is known."""

from __future__ import annotations

from collections.abc import Mapping

from deadtime.campaign import RunRecord, campaign_from_mapping
from deadtime.cost import BatchCost
from deadtime.study import StudyResult
from deadtime.study.verdicts import judge

CALM_PIPD = {"Kp1": 0.3, "Ki": 0.1, "Kd": 0.0, "Kp2": 0.0}  # no overshoot on G1 (0 %)
OVERSHOOTING_PIPD = {"Kp1": 0.5, "Ki": 0.25, "Kd": 0.0, "Kp2": 0.0}  # 62 % overshoot on G1
CALM_MSP = {"Kp1": 1.0, "Ki": 0.2, "Kd": 1.0, "Kp2": 0.5, "Kc1": 0.0, "Kc2": 0.0}
OVERSHOOTING_MSP = {"Kp1": 3.0, "Ki": 2.0, "Kd": 0.0, "Kp2": 0.0, "Kc1": 0.0, "Kc2": 0.0}  # 25 %


def _study(gains: Mapping[tuple[str, str], Mapping[str, float]]) -> StudyResult:
    """One run per (structure, optimizer) on G1 with the given gains and their true F."""
    campaign = campaign_from_mapping({"campaign": {
        "plants": ["G1"], "structures": ["pipd", "msp-pipd"],
        "optimizers": [{"name": "hbo"}, {"name": "fpa"}],
        "objectives": {"tracking": {"w1": 10.0, "w2": 1.0}}}})
    records = []
    for run in campaign.runs():
        g = gains[(run.labels.structure, run.labels.optimizer)]
        cost = BatchCost(run.plant, run.structure, run.scenario, run.objective)
        free = run.structure.free_from_mapping(g)
        records.append(RunRecord(run.run_id, run.labels, "done", run.root_seed, run.spawn_key,
                                 "test", gains=dict(g), fun=float(cost(free)[0]),
                                 metrics=cost.metrics(free).at(0)))
    return StudyResult(campaign, records)


def _shape_verdict(result: StudyResult):
    return next(v for v in judge(result) if v.claim.startswith("Adding the MSP removes"))


def test_pairs_without_overshoot_to_remove_are_no_evidence_against_the_claim() -> None:
    calm = _study({("pipd", "hbo"): CALM_PIPD, ("pipd", "fpa"): CALM_PIPD,
                   ("msp-pipd", "hbo"): CALM_MSP, ("msp-pipd", "fpa"): CALM_MSP})
    verdict = _shape_verdict(calm)
    assert verdict.verdict == "not tested"
    assert verdict.evidence.count("premise absent") == 2


def test_only_pairs_with_the_premise_decide_the_verdict() -> None:
    mixed = _study({("pipd", "hbo"): OVERSHOOTING_PIPD, ("pipd", "fpa"): CALM_PIPD,
                    ("msp-pipd", "hbo"): CALM_MSP, ("msp-pipd", "fpa"): CALM_MSP})
    verdict = _shape_verdict(mixed)
    assert verdict.verdict == "holds"  # the one pair with overshoot had it removed
    assert "G1/FPA" in verdict.evidence and "premise absent" in verdict.evidence
    kept = _study({("pipd", "hbo"): OVERSHOOTING_PIPD, ("pipd", "fpa"): CALM_PIPD,
                   ("msp-pipd", "hbo"): OVERSHOOTING_MSP,
                   ("msp-pipd", "fpa"): CALM_MSP})
    assert _shape_verdict(kept).verdict == "does not hold"


def test_the_studys_summary_lists_every_verdict_as_judged() -> None:
    from deadtime.report.markdown import study_summary

    result = _study({("pipd", "hbo"): OVERSHOOTING_PIPD, ("pipd", "fpa"): CALM_PIPD,
                     ("msp-pipd", "hbo"): CALM_MSP, ("msp-pipd", "fpa"): CALM_MSP})
    result.verdicts = judge(result)
    text = study_summary(result, "deadtime reproduce")
    rows = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line]
    assert rows[0] == "| claim of the paper | tracking |"
    assert len(rows) - 1 == len(result.verdicts)
    shape = next(v for v in result.verdicts if v.claim.startswith("Adding the MSP removes"))
    assert f"| {shape.claim} | holds (1 of 1) |" in rows
