"""Stage evaluate for the arm: the metrics of the executed motion.

The executed end-effector path (control) is compared, time-indexed, with the demonstrated one
(FK of the fused mean at the same instants, from train-cdmp):

* ``procrustes`` (Algorithm 1) and ``rmse`` (m);
* ``min_obstacle_distance`` (m) of the executed path, and ``min_obstacle_distance_without_field``
  of the CDMP reproduced without the obstacle;
* ``joint_limit_violations``: samples x joints of the executed q outside the URDF limits, and
  ``min_joint_limit_margin`` (rad, negative for a violation);
* ``tracking_rmse`` (rad): executed q against the reference; ``goal_error`` (m): executed final
  hand position against the demonstrated one;
* ``learned_gamma``, ``learned_beta``, ``final_cost_mean``, ``final_cost_std`` from learn-hyper;
* ``push_spearman``: rank correlation between a push's deviation and the demonstrations'
  variance at its time (control).

Written to runs/<run>/metrics.h5 and, as flat JSON, reports/<run>/metrics.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.core.metrics import min_distance, procrustes_distance, rmse
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult

UNITS = {
    "procrustes": "1",
    "rmse": "m",
    "min_obstacle_distance": "m",
    "min_obstacle_distance_without_field": "m",
    "joint_limit_violations": "1",
    "min_joint_limit_margin": "rad",
    "tracking_rmse": "rad",
    "goal_error": "m",
    "learned_gamma": "s",
    "learned_beta": "1/rad",
    "final_cost_mean": "1",
    "final_cost_std": "1",
    "push_spearman": "1",
}


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    cdmp, crkr, control = inputs["train-cdmp"], inputs["learn-hyper"], inputs["control"]
    robot = make_robot(config)
    n = robot.n_joints
    t = control.array("t", (None,))
    executed = control.array("x", (t.shape[0], 3))
    states = control.array("states", (t.shape[0], 2 * n))
    demonstrated = cdmp.array("reference/x", (t.shape[0], 3))
    obstacle = np.asarray(config.obstacle.position, dtype=float)
    q = states[:, :n]
    margin = np.minimum(q - robot.limits.lower, robot.limits.upper - q)
    metrics = {
        "procrustes": procrustes_distance(executed, demonstrated),
        "rmse": rmse(executed, demonstrated),
        "min_obstacle_distance": min_distance(executed, obstacle)[0],
        "min_obstacle_distance_without_field": float(cdmp.array("rollouts/none/min_distance", ())),
        "joint_limit_violations": int(np.sum(margin < 0)),
        "min_joint_limit_margin": float(margin.min()),
        "tracking_rmse": float(control.attrs["tracking_rmse"]),
        "goal_error": float(np.linalg.norm(executed[-1] - demonstrated[-1])),
        "learned_gamma": float(crkr.attrs["learned_gamma"]),
        "learned_beta": float(crkr.attrs["learned_beta"]),
        "final_cost_mean": float(crkr.attrs["final_cost_mean"]),
        "final_cost_std": float(crkr.attrs["final_cost_std"]),
        "push_spearman": float(control.attrs["push_spearman"]),
    }
    text = json.dumps(metrics, indent=2, sort_keys=True) + "\n"
    return StageResult(
        datasets={f"metrics/{k}": Data(np.float64(v), UNITS[k]) for k, v in metrics.items()},
        files={"metrics.json": text.encode()},
        summary=(
            f"Procrustes {metrics['procrustes']:.3f}, RMSE {metrics['rmse']:.4f} m, closest approach "
            f"{metrics['min_obstacle_distance']:.3f} m (without the field {metrics['min_obstacle_distance_without_field']:.3f} m), "
            f"{metrics['joint_limit_violations']} joint-limit violations, tracking RMSE {metrics['tracking_rmse']:.2e} rad"
        ),
    )
