"""The paper's claims as rows: the statistic, the threshold it is judged by, the number of samples
and the verdict. Every threshold is fixed here, before any run, with the reason for its value;
no report states a verdict that is not one of these rows.

A verdict is ``holds``, ``fails`` or ``undecided`` (the statistic is not finite, or there are
fewer samples than the claim needs).
"""

from __future__ import annotations

import math
import operator
from dataclasses import asdict, dataclass

HOLDS, FAILS, UNDECIDED = "holds", "fails", "undecided"

# --- Thresholds --------------------------------------------------------------------------------
# Minimal intervention (paper §3.4): a push along the demonstrations' largest-variance direction
# deviates more than one of equal size along the smallest. "More" means by at least 20 %, a
# difference far beyond the snapping of core.stats, at a majority of 80 % of the instants (a
# sign test on 25 instants rejects chance, p = 0.5, at p < 0.002 there).
MIC_RATIO = 1.2
MIC_SHARE = 0.8
MIC_MIN_INSTANTS = 25  # fewer instants leave the direction rows undecided
# Deviation against the variance along the push, over all pushes: Spearman's rho >= 0.3 is
# significant at p < 0.02 (one-sided) for the 50 pushes of the shipped config.
MIC_SPEARMAN = 0.3
MIC_MIN_PUSHES = 50  # fewer pushes leave the time row undecided
# A closed loop whose per-step spectral radius exceeds 1 amplifies a disturbance at that step.
SPECTRAL_RADIUS = 1.0 + 1e-9
# Seeds: a claim holds over seeds when it holds for at least 80 % of them (4 of 5).
SEED_SHARE = 0.8
# The fused trajectory meets both spaces' constraints when FK of its mean keeps within 20 % of the
# safety radius of the Cartesian GMR mean: an error the obstacle margin can absorb.
FUSION_ERROR_SHARE = 0.2
# A learned policy is "at the optimum" when its cost is within 10 % of the grid's best: the same
# 10 % that defines the landscape's valley.
REGRET = 0.10
# The learned policy is "safe where it matters" when it keeps the safety radius at >= 80 % of the
# held-out obstacles that need avoiding: the same 4-in-5 majority as SEED_SHARE.
HELDOUT_SAFE = 0.8
# The toy (Table 1): a claim holds at the paper's magnitude when its ratio reaches at least half
# the paper's effect on a log scale, log(ratio) >= 0.5 log(paper's ratio).
MAGNITUDE = 0.5

_OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le, "==": operator.eq}


@dataclass(frozen=True)
class Verdict:
    """One claim judged on one run (or over seeds).

    Attributes
    ----------
    claim : str
        The paper's claim, in a few words.
    statistic : str
        What was measured.
    value : float
    op, threshold : str, float
        The claim holds when ``value op threshold``.
    n : int
        The number of samples the statistic is computed from.
    verdict : str
        holds, fails or undecided.
    unit : str
    """

    claim: str
    statistic: str
    value: float
    op: str
    threshold: float
    n: int
    verdict: str
    unit: str = ""

    def row(self) -> list[str]:
        """claim, statistic, value, threshold, n, verdict as text cells."""
        unit = f" {self.unit}" if self.unit else ""
        return [self.claim, self.statistic, f"{self.value:.4g}{unit}", f"{self.op} {self.threshold:.4g}{unit}", str(self.n), self.verdict]

    def to_json(self) -> dict:
        data = asdict(self)
        if not math.isfinite(data["value"]):
            data["value"] = None
        return data


HEADER = ["claim", "statistic", "value", "threshold", "n", "verdict"]


def judge(claim: str, statistic: str, value: float, op: str, threshold: float, n: int, *, min_n: int = 1, unit: str = "") -> Verdict:
    """The verdict of ``value op threshold`` on ``n`` samples; undecided if value is not finite or
    n < min_n."""
    if op not in _OPS:
        raise ValueError(f"unknown comparison {op!r}; use one of {', '.join(_OPS)}")
    value = float(value)
    if not math.isfinite(value) or n < min_n:
        verdict = UNDECIDED
    else:
        verdict = HOLDS if _OPS[op](value, threshold) else FAILS
    return Verdict(claim, statistic, value, op, float(threshold), int(n), verdict, unit)


def over_seeds(per_seed: list[Verdict]) -> Verdict:
    """The claim over seeds: the share of seeds on which it holds, against SEED_SHARE.

    Every element must be the same claim and statistic; undecided seeds count as not holding.
    """
    if not per_seed:
        raise ValueError("over_seeds needs at least one verdict")
    first = per_seed[0]
    if any((v.claim, v.statistic) != (first.claim, first.statistic) for v in per_seed):
        raise ValueError("over_seeds needs verdicts of one claim and statistic")
    share = sum(v.verdict == HOLDS for v in per_seed) / len(per_seed)
    return judge(first.claim, f"share of seeds where {first.statistic} {first.op} {first.threshold:.4g}", share, ">=", SEED_SHARE, len(per_seed))


def from_json(data: dict) -> Verdict:
    value = data["value"]
    return Verdict(**{**data, "value": float("nan") if value is None else float(value)})
