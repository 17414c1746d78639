"""The verdicts of a sweep over scenes (issue 23): the per-run rows of evaluate, counted over the
scene x seed cases, and the learned policy against the best fixed (gamma, beta).

A case is *feasible* when some (gamma, beta) of learn-hyper's landscape grid keeps the hand's
safety radius on its scene: evaluate then judges the hand's row, which is "infeasible" otherwise
(a NaN in the summary's ``holds:`` column). Shares are taken over the feasible cases that ran. The
link row is infeasible, too, where an obstacle meets the arm resting at its goal posture at the
end: every rollout ends there, whatever its (gamma, beta).
"""

from __future__ import annotations

import math

from pipeline.verdicts import SEED_SHARE, Verdict, judge

HAND = "holds: the field bypasses the obstacle (§4.2)"
LINKS = "holds: no arm link touches an obstacle (issue 23)"
GOAL = "holds: the goal is reached (issue 23)"
JOINTS = "holds: no joint leaves its limits during avoidance (§4.2)"
# The thresholds, fixed before the sweep ran: the hand keeps every safety radius in >= 80 %
# of the feasible cases, no link touches an obstacle in >= 90 %. The goal and the joint limits,
# for which it names none, take the 4-in-5 majority of SEED_SHARE.
SHARES = ((HAND, 0.8), (LINKS, 0.9), (GOAL, SEED_SHARE), (JOINTS, SEED_SHARE))
LEARNED, FIXED = "heldout_needy_safe_share", "fixed_needy_safe_share"


def rows(frame) -> list[Verdict]:
    """The sweep's rows from a summary table (pipeline.experiments.summary.table) whose variants
    ran evaluate on scenes; [] if it has no hand row (not a scene sweep of the arm)."""
    if HAND not in frame.columns:
        return []
    ok = frame[frame["status"] == "ok"]
    feasible = ok[ok[HAND].notna()]
    out = []
    for column, share in SHARES:
        if column not in frame.columns:
            continue
        values = feasible[column].dropna()
        out.append(judge(column.removeprefix("holds: "), "share of the feasible scene x seed cases where it holds",
                         float(values.mean()) if len(values) else math.nan, ">=", share, len(values)))
    if LEARNED in frame.columns and FIXED in frame.columns:
        pairs = feasible[[LEARNED, FIXED]].dropna()
        gain = (pairs[LEARNED] - pairs[FIXED]).mean() if len(pairs) else math.nan
        out.append(judge("the learned policy beats the best fixed (γ, β) on held-out scenes",
                         "mean over cases of CrKR's held-out needy safe share minus the grid optimum's",
                         gain, ">", 0.0, len(pairs)))
    return out


def counts(frame) -> dict[str, int]:
    """The cases behind ``rows``: those that ran, the feasible and infeasible among them, and CrKR's
    wins, ties and losses against the fixed optimum over the feasible ones (the spread behind the
    mean); {} for a table without the hand row."""
    if HAND not in frame.columns:
        return {}
    ok = frame[frame["status"] == "ok"]
    feasible = ok[ok[HAND].notna()]
    out = {"ran": len(ok), "feasible": len(feasible), "infeasible": len(ok) - len(feasible)}
    if LINKS in frame.columns:  # feasible for the hand, but ending in the arm's goal posture
        out["links_infeasible"] = int(feasible[LINKS].isna().sum())
    if {LEARNED, FIXED} <= set(frame.columns):
        diff = (feasible[LEARNED] - feasible[FIXED]).dropna()
        out |= {"wins": int((diff > 0).sum()), "ties": int((diff == 0).sum()), "losses": int((diff < 0).sum())}
    return out
