"""learn-hyper's claims (paper §3.3, §4.2) as verdict rows, judged against the thresholds REGRET and
HELDOUT_SAFE of pipeline.verdicts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipeline.verdicts import HELDOUT_SAFE, REGRET, Verdict, judge


def verdict_rows(
    *,
    greedy_cost: np.ndarray,
    start_cost: np.ndarray,
    regret: np.ndarray,
    median_distance: float,
    safety: float,
    needy_share: float,
    fixed_needy_share: float,
    n_needy: int,
    variant: str = "",
) -> list[Verdict]:
    """The five learning claims.

    Parameters
    ----------
    greedy_cost, start_cost, regret : ndarray, shape (R,)
        Per run at the paper's obstacle: the final greedy policy's cost, that before the first
        trial, and the final regret (c - c*) / c*.
    median_distance : float
        The greedy rollout's d_min of the median-cost run (core.learning.median_run), m.
    safety : float
        The safety radius r, m.
    needy_share, fixed_needy_share : float
        Shares of held-out rollouts needing avoidance that keep r: the CrKR policies' (over runs x
        obstacles) and the grid optimum's.
    n_needy : int
        The held-out obstacles needing avoidance.
    variant : str
        The CrKR weighting judged (core.learning.WEIGHTS), carried by every row.
    """
    runs = greedy_cost.shape[0]
    rows = [
        judge("learning lowers the greedy cost at the paper's obstacle", "median over runs of 1 - c_final / c_trial0",
              float(np.median(1.0 - greedy_cost / start_cost)), ">", 0.0, runs),
        judge("the learned policy reaches the landscape's optimum", "median over runs of the regret (c - c*) / c*",
              float(np.median(regret)), "<=", REGRET, runs),
        judge("the learned policy's CDMP rollout keeps the safety radius at the paper's obstacle",
              "greedy d_min of the median-cost run", median_distance, ">=", safety, 1, unit="m"),
        judge("the learned policy avoids held-out obstacles that need avoiding",
              "share of greedy rollouts with d_min >= r, over runs x needy obstacles", needy_share, ">=", HELDOUT_SAFE, runs * n_needy),
        judge("the position-dependent CrKR policy beats the best fixed (gamma, beta)",
              "needy safe share, CrKR minus grid optimum", needy_share - fixed_needy_share, ">", 0.0, n_needy),
    ]
    return [replace(row, variant=variant) for row in rows]
