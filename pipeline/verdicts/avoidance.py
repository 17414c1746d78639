"""Whether the arm's avoidance does its job over many seeds: the acceptance of issue 22 as verdict
rows, each a count of seeds against a threshold fixed here, before any run.

Each row reads one metric per seed (an evaluate artifact's metrics, the executed weighting's where
learning is concerned) and counts the seeds where it meets its per-seed test.
"""

from __future__ import annotations

import numpy as np

from pipeline.verdicts import HELDOUT_SAFE, REGRET, Verdict, judge, needed_seeds

# The executed hand must keep the safety radius at the paper's obstacle on at least 90 % of the
# seeds (9 of 10): one geometry-induced failure in ten is tolerated, two are a method that fails.
KEEPS_RADIUS = 0.9
# The learning claims must hold on at least 80 % of the seeds (8 of 10), the SEED_SHARE majority.
LEARNING_SEEDS = 0.8


def _count(claim: str, test: str, passed: list[bool], share: float) -> Verdict:
    n = len(passed)
    return judge(claim, f"seeds where {test}", sum(passed), ">=", needed_seeds(share, n), n, unit="seeds")


def acceptance_rows(metrics: list[dict[str, float]], safety: float) -> list[Verdict]:
    """The avoidance claims over seeds.

    Parameters
    ----------
    metrics : list of dict of str to float
        One evaluate artifact's metrics per seed.
    safety : float
        The safety radius r, m.
    """
    get = lambda key: [float(m.get(key, np.nan)) for m in metrics]  # noqa: E731
    executed, violations = get("min_obstacle_distance"), get("joint_limit_violations")
    cells, regret = get("landscape_tanh_safe_cells"), get("regret_median")
    needy, fixed = get("heldout_needy_safe_share"), get("fixed_needy_safe_share")
    mean_needy = float(np.mean(needy)) if needy else float("nan")
    return [
        _count("the executed hand keeps the safety radius at the paper's obstacle", f"closest approach >= r = {safety:g} m",
               [d >= safety for d in executed], KEEPS_RADIUS),
        _count("the tanh-map landscape has unsaturated cells keeping the radius", "landscape cells with d_min >= r, unsaturated > 0",
               [c > 0 for c in cells], 1.0),
        _count("the learned policy reaches the landscape's optimum", f"median regret <= {REGRET:g}", [r <= REGRET for r in regret],
               LEARNING_SEEDS),
        judge("the learned policy avoids held-out obstacles that need avoiding", "mean over seeds of the held-out needy safe share",
              mean_needy, ">=", HELDOUT_SAFE, len(needy)),
        _count("the learned policy avoids held-out obstacles that need avoiding", f"held-out needy safe share >= {HELDOUT_SAFE:g}",
               [s >= HELDOUT_SAFE for s in needy], LEARNING_SEEDS),
        _count("the position-dependent CrKR policy beats the best fixed (gamma, beta)", "needy safe share, CrKR minus grid optimum > 0",
               [s - f > 0 for s, f in zip(needy, fixed)], LEARNING_SEEDS),
        _count("no joint leaves its limits during avoidance", "executed joint-limit violations == 0", [v == 0 for v in violations], 1.0),
    ]
