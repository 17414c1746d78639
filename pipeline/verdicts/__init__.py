"""The paper's claims as rows: the statistic, the threshold it is judged by, the number of samples
and the verdict. Every threshold is fixed here, before any run, with the reason for its value;
no report states a verdict that is not one of these rows.

A verdict is ``holds``, ``fails``, ``undecided`` (the statistic is not finite, or there are
fewer samples than the claim needs) or ``infeasible``: the claim asks what no parameter of the grid
searched could give on this scene (issue 23), so the row judges the scene, not the method.
"""

from __future__ import annotations

import math
import operator
from dataclasses import asdict, dataclass

HOLDS, FAILS, UNDECIDED, INFEASIBLE = "holds", "fails", "undecided", "infeasible"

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
# A scene's goal is reached when the executed hand ends within half the safety radius of the
# demonstrated goal: above the pipeline's own error budget there (fusion <= 7.4 mm, CDMP
# reproduction ~2 mm, tracking), below the radius at which the obstacle margin calls two positions
# distinct.
GOAL_SHARE = 0.5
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
    variant : str
        Which of several computations of the same claim this row judges (e.g. the CrKR weighting
        ``cost`` or ``reward``), "" where a claim is judged once. Reports give a variant a column.
    """

    claim: str
    statistic: str
    value: float
    op: str
    threshold: float
    n: int
    verdict: str
    unit: str = ""
    variant: str = ""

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


def judge(claim: str, statistic: str, value: float, op: str, threshold: float, n: int, *, min_n: int = 1, unit: str = "",
          variant: str = "", feasible: bool = True) -> Verdict:
    """The verdict of ``value op threshold`` on ``n`` samples; undecided if value is not finite or
    n < min_n; infeasible, whatever the value, where ``feasible`` is False (no parameter of the
    searched grid meets the claim on this scene)."""
    if op not in _OPS:
        raise ValueError(f"unknown comparison {op!r}; use one of {', '.join(_OPS)}")
    value = float(value)
    if not feasible:
        verdict = INFEASIBLE
    elif not math.isfinite(value) or n < min_n:
        verdict = UNDECIDED
    else:
        verdict = HOLDS if _OPS[op](value, threshold) else FAILS
    return Verdict(claim, statistic, value, op, float(threshold), int(n), verdict, unit, variant)


def over_seeds(per_seed: list[Verdict]) -> Verdict:
    """The claim over seeds: the number of seeds on which it holds, against SEED_SHARE of them.

    Every element must be the same claim, statistic and variant; undecided seeds count as not
    holding. The row's value is that number of seeds, its n the seeds judged.
    """
    if not per_seed:
        raise ValueError("over_seeds needs at least one verdict")
    first = per_seed[0]
    if any((v.claim, v.statistic, v.variant) != (first.claim, first.statistic, first.variant) for v in per_seed):
        raise ValueError("over_seeds needs verdicts of one claim, statistic and variant")
    holding = sum(v.verdict == HOLDS for v in per_seed)
    return judge(first.claim, f"seeds where {first.statistic} {first.op} {first.threshold:.4g}", holding, ">=",
                 needed_seeds(SEED_SHARE, len(per_seed)), len(per_seed), unit="seeds", variant=first.variant)


def needed_seeds(share: float, n: int) -> int:
    """The fewest of n seeds that make ``share`` of them (80 % of 15 is 12, though 0.8 * 15 is
    12.000000000000002 in floating point)."""
    return math.ceil(round(share * n, 9))


def variant_table(rows: list[Verdict], variants: tuple[str, ...], labels: dict[str, str]) -> tuple[list[str], list[list[str]]]:
    """The rows judged once per variant as one table, a claim per row and a (value, verdict) pair of
    columns per variant (headed by ``labels``); (header, rows)."""
    by_claim: dict[tuple[str, str], dict[str, Verdict]] = {}
    for row in rows:
        by_claim.setdefault((row.claim, row.statistic), {})[row.variant] = row
    header = ["claim", "statistic", "threshold", "n", *(f"{labels.get(v, v)}: {c}" for v in variants for c in ("value", "verdict"))]
    table = []
    for (claim, statistic), cells in by_claim.items():
        any_row = next(iter(cells.values()))
        out = [claim, statistic, any_row.row()[3], " / ".join(str(cells[v].n) if v in cells else "—" for v in variants)]
        for v in variants:
            out += cells[v].row()[2:6:3] if v in cells else ["—", "—"]
        table.append(out)
    return header, table


def from_json(data: dict) -> Verdict:
    value = data["value"]
    return Verdict(**{**data, "value": float("nan") if value is None else float(value)})
