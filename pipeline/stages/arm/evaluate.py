"""Stage evaluate for the arm: the metrics of the executed motion.

The executed end-effector path (control) is compared, time-indexed, with the demonstrated one
(FK of the fused mean at the same instants, from train-cdmp):

* ``procrustes`` (Algorithm 1) and ``rmse`` (m);
* ``min_obstacle_distance`` (m) of the executed path, and ``min_obstacle_distance_without_field``
  of the CDMP reproduced without the obstacle; ``executed_clearance`` (m), the first minus the
  safety radius; ``cdmp_reproduction_error`` (rad), the largest joint error of that CDMP against
  the fused mean;
* ``joint_limit_violations``: samples x joints of the executed q outside the URDF limits, and
  ``min_joint_limit_margin`` (rad, negative for a violation);
* ``tracking_rmse`` (rad): executed q against the reference; ``goal_error`` (m): executed final
  hand position against the demonstrated one;
* ``learned_gamma``, ``learned_beta``, ``final_cost_mean``, ``final_cost_std`` from learn-hyper;
* where the executed hand passed the obstacle (core.approach): ``steer_vertical`` and
  ``steer_radial`` (m), the steering displacement from the path without a field, up and away from
  the shoulder, at the closest approach; ``reach_margin`` (m), the arm's reach ``arm_reach`` (m)
  less the hand's distance from the shoulder there; the attr ``steering_side`` names the side;
* the statistics of both readings of minimal intervention control (control) and of what
  learn-hyper learned (regret, held-out shares, saturated share), see their stages.

The verdicts of the paper's claims (pipeline.verdicts) on this run are gathered here: those
control and learn-hyper judged, and the executed motion's own (the safety radius kept, no joint
limit violated, the fused trajectory meeting both spaces' constraints). A run whose executed hand
enters the safety radius is flagged.

Written to runs/<run>/metrics.h5 (metrics/<name> datasets, the attrs ``verdicts`` and ``flags`` as
JSON) and to reports/<run>/metrics.json: {"metrics": {name: number}, "verdicts": [row], "flags":
[text]}, where `lamic compare` reads "metrics".
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import verdicts
from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core import approach
from pipeline.core.metrics import min_distance, procrustes_distance, rmse
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult

UNITS = {
    "procrustes": "1",
    "rmse": "m",
    "min_obstacle_distance": "m",
    "min_obstacle_distance_without_field": "m",
    "executed_clearance": "m",
    "cdmp_reproduction_error": "rad",
    "joint_limit_violations": "1",
    "min_joint_limit_margin": "rad",
    "tracking_rmse": "rad",
    "goal_error": "m",
    "learned_gamma": "s",
    "learned_beta": "1/rad",
    "final_cost_mean": "1",
    "final_cost_std": "1",
    "steer_vertical": "m",
    "steer_radial": "m",
    "reach_margin": "m",
    "arm_reach": "m",
}


def upstream_json(art: Artifact, key: str, default):
    """A JSON attribute an upstream stage wrote (its ``metrics`` or ``verdicts``)."""
    text = art.attrs.get(key)
    return default if text is None else json.loads(text)


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    cdmp, crkr, control, fused = inputs["train-cdmp"], inputs["learn-hyper"], inputs["control"], inputs["fuse"]
    robot = make_robot(config)
    n = robot.n_joints
    t = control.array("t", (None,))
    executed = control.array("x", (t.shape[0], 3))
    states = control.array("states", (t.shape[0], 2 * n))
    demonstrated = cdmp.array("reference/x", (t.shape[0], 3))
    obstacle = np.asarray(config.obstacle.position, dtype=float)
    safety = config.obstacle.safety_radius
    q = states[:, :n]
    margin = np.minimum(q - robot.limits.lower, robot.limits.upper - q)
    closest = min_distance(executed, obstacle)[0]
    metrics = {
        "procrustes": procrustes_distance(executed, demonstrated),
        "rmse": rmse(executed, demonstrated),
        "min_obstacle_distance": closest,
        "min_obstacle_distance_without_field": float(cdmp.array("rollouts/none/min_distance", ())),
        "executed_clearance": closest - safety,
        "cdmp_reproduction_error": float(cdmp.attrs["reproduction_max_error_rad"]),
        "joint_limit_violations": int(np.sum(margin < 0)),
        "min_joint_limit_margin": float(margin.min()),
        "tracking_rmse": float(control.attrs["tracking_rmse"]),
        "goal_error": float(np.linalg.norm(executed[-1] - demonstrated[-1])),
        "learned_gamma": float(crkr.attrs["learned_gamma"]),
        "learned_beta": float(crkr.attrs["learned_beta"]),
        "final_cost_mean": float(crkr.attrs["final_cost_mean"]),
        "final_cost_std": float(crkr.attrs["final_cost_std"]),
    }
    # where the executed hand passed the obstacle: which side it was steered to, the reach left
    shoulder = robot.shoulder
    reach = approach.reach(robot.fk_jacobian_batch, robot.limits.lower, robot.limits.upper, shoulder, rng)
    passed = approach.passage(cdmp.array("rollouts/none/x", (t.shape[0], 3)), executed, obstacle, shoulder, reach)
    metrics.update({"steer_vertical": passed.vertical, "steer_radial": passed.radial, "reach_margin": passed.reach_margin,
                    "arm_reach": reach})
    units = dict(UNITS)
    for art in (control, crkr):
        for key, (value, unit) in upstream_json(art, "metrics", {}).items():
            if value is not None and np.isfinite(value):  # a share of no samples is no metric
                metrics[key], units[key] = value, unit
    fusion_error = float(fused.attrs["cartesian_error_max_mm"]) / 1e3
    rows = [
        verdicts.judge(
            "the fused trajectory meets both spaces' constraints (§3.1)",
            "largest distance of FK(fused mean) from the Cartesian GMR mean",
            fusion_error, "<=", verdicts.FUSION_ERROR_SHARE * safety, t.shape[0], unit="m",
        ),
        verdicts.judge(
            "no joint leaves its limits during avoidance (§4.2)",
            "samples x joints of the executed q outside the URDF limits",
            metrics["joint_limit_violations"], "==", 0, q.size,
        ),
        verdicts.judge(
            "the field bypasses the obstacle (§4.2)",
            "closest approach of the executed hand to the obstacle",
            closest, ">=", safety, t.shape[0], unit="m",
        ),
    ]
    table = [row.to_json() for row in rows]
    for art in (crkr, control):
        table += upstream_json(art, "verdicts", [])
    flags = []
    if closest < safety:
        flags.append(
            f"the executed hand enters the safety radius: it passes {1e3 * closest:.1f} mm from the obstacle, "
            f"{1e3 * (safety - closest):.1f} mm inside the {1e3 * safety:g} mm radius"
        )
    text = json.dumps({"metrics": metrics, "verdicts": table, "flags": flags}, indent=2, sort_keys=True) + "\n"
    return StageResult(
        datasets={f"metrics/{k}": Data(np.float64(v), units[k]) for k, v in metrics.items()},
        attrs={"verdicts": json.dumps(table), "flags": json.dumps(flags), "steering_side": passed.side},
        files={"metrics.json": text.encode()},
        warnings=flags,
        summary=(
            f"Procrustes {metrics['procrustes']:.3f}, RMSE {metrics['rmse']:.4f} m, closest approach "
            f"{closest:.3f} m (without the field {metrics['min_obstacle_distance_without_field']:.3f} m), "
            f"{metrics['joint_limit_violations']} joint-limit violations, tracking RMSE {metrics['tracking_rmse']:.2e} rad; "
            f"{sum(v['verdict'] == verdicts.HOLDS for v in table)} of {len(table)} claims hold"
        ),
    )
