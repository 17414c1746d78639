"""Write a baseline for `lamic compare` from a run's metrics.json: `python -m pipeline.baseline NEW OUT`.

Tolerances: the pipeline is deterministic for a seed, so metrics computed without learning must
match to rounding (rel 1e-6). Metrics that depend on the 4,100 sequential CrKR trials (the learned
field, the paths and control built on it) may amplify last-bit differences of another BLAS build
through the learning, so they get rel 5 %: a real regression moves them more than that.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

LEARNED = {
    "learned_gamma",
    "learned_beta",
    "final_cost_mean",
    "final_cost_std",
    "procrustes",
    "rmse",
    "min_obstacle_distance",
    "min_joint_limit_margin",
    "tracking_rmse",
    "goal_error",
    "push_spearman",
}


def main(argv: list[str]) -> int:
    source, target = Path(argv[0]), Path(argv[1])
    metrics = json.loads(source.read_text())
    tolerances = {"default": {"abs": 1e-9, "rel": 1e-6}}
    tolerances.update({key: {"abs": 1e-6, "rel": 0.05} for key in metrics if key in LEARNED})
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps({"metrics": metrics, "tolerances": tolerances}, indent=2, sort_keys=True) + "\n")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
