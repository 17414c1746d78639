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

* the whole arm (issue 23, pipeline.clearance on the URDF's collision meshes): see ``whole_arm``;
  the datasets clearance/hand (K, M) and clearance/links (K, L, M), m, the attr ``link_names``.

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
from pipeline.clearance import ArmClearance, NoGeometry
from pipeline.core.metrics import procrustes_distance, rmse
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult
from pipeline.stages.shared.scene import scene_of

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
    "min_link_distance": "m",
    "min_link_distance_without_hand": "m",
    "nearest_link_index": "1",
    "links_nearer_than_hand_share": "1",
    "goal_posture_clearance": "m",
}
# the simulated motion's (issue 24), scored as the kinematic one
UNITS |= {f"sim_{key}": UNITS[key] for key in ("min_obstacle_distance", "goal_error", "joint_limit_violations", "min_joint_limit_margin",
                                              "min_link_distance", "min_link_distance_without_hand", "nearest_link_index",
                                              "links_nearer_than_hand_share")}


def upstream_json(art: Artifact, key: str, default):
    """A JSON attribute an upstream stage wrote (its ``metrics`` or ``verdicts``)."""
    text = art.attrs.get(key)
    return default if text is None else json.loads(text)


# the link the hand frame sits in (iCub's r_hand frame is that link's origin, at the wrist)
HAND_LINK = "r_hand"


def whole_arm(links: np.ndarray, names: tuple[str, ...], hand: np.ndarray) -> dict[str, float]:
    """The whole arm's clearance metrics from every link's distance to every obstacle's surface,
    links (K, L, M) m (pipeline.clearance), and the hand point's, hand (K, M) m:

    * ``min_link_distance`` (m): the closest any link's surface comes to any obstacle's (<= 0: touching);
    * ``min_link_distance_without_hand`` (m): the same over every link but the hand's (absent if it is the only one);
    * ``nearest_link_index``: which of ``names`` that closest link is;
    * ``links_nearer_than_hand_share``: the share of instants at which some other link's surface is
      nearer an obstacle than the hand point is (1: the hand never leads).
    """
    per_link = links.min(axis=(0, 2))  # (L,)
    out = {"min_link_distance": float(per_link.min()), "nearest_link_index": int(np.argmin(per_link))}
    others = [i for i, name in enumerate(names) if name != HAND_LINK]
    if others:  # a robot whose only link is the hand has no other to compare
        nearest_other = links[:, others].min(axis=(1, 2))
        out["min_link_distance_without_hand"] = float(nearest_other.min())
        out["links_nearer_than_hand_share"] = float(np.mean(nearest_other < hand.min(axis=1)))
    return out


def goal_posture_clearance(clearance, q_goal: np.ndarray, scene, end: float) -> float:
    """The closest any link of the arm at its demonstrated goal posture q_goal (n,) rad comes to
    any obstacle's surface at the motion's end time ``end`` (s), m; NaN without collision geometry."""
    if clearance is None:
        return float("nan")
    return float(clearance.distances(q_goal[None], scene.tracks(np.array([end]))[0], scene.radii).min())


def dynamic_scores(sim: Artifact, robot, scene, clearance, t: np.ndarray, goal: np.ndarray, safety: float,
                   feasible: bool) -> tuple[dict[str, float], list[verdicts.Verdict]]:
    """The simulated motion (simulate's executed controller, sim.h5 on the control stage's grid t)
    scored as the kinematic one is: the hand's and every link's clearance, the goal and the joint
    limits, as ``sim_`` metrics and "under dynamics" rows."""
    n = robot.n_joints
    x, q = sim.array("x", (t.shape[0], 3)), sim.array("q", (t.shape[0], n))
    hand = scene.distances(t, x)
    margin = np.minimum(q - robot.limits.lower, robot.limits.upper - q)
    metrics = {"sim_min_obstacle_distance": float(hand.min()), "sim_goal_error": float(np.linalg.norm(x[-1] - goal)),
               "sim_joint_limit_violations": int(np.sum(margin < 0)), "sim_min_joint_limit_margin": float(margin.min())}
    links = None
    if clearance is not None:
        links = clearance.distances(q, scene.tracks(t)[0], scene.radii)
        metrics.update({f"sim_{key}": value for key, value in whole_arm(links, clearance.link_names, hand).items()})
    controller = str(sim.attrs["controller"])
    rows = [
        verdicts.judge(f"under dynamics ({controller}): no joint leaves its limits", "samples x joints of the simulated q outside the URDF limits",
                       metrics["sim_joint_limit_violations"], "==", 0, q.size),
        verdicts.judge(f"under dynamics ({controller}): the hand keeps the safety radius", "closest approach of the simulated hand to any obstacle's surface",
                       metrics["sim_min_obstacle_distance"], ">=", safety, t.shape[0], unit="m", feasible=feasible),
        verdicts.judge(f"under dynamics ({controller}): no arm link touches an obstacle", "closest approach of any link's collision mesh to any obstacle's surface",
                       metrics.get("sim_min_link_distance", float("nan")), ">", 0.0, 0 if links is None else links.size, unit="m"),
        verdicts.judge(f"under dynamics ({controller}): the goal is reached", "distance of the simulated hand's end from the demonstrated goal",
                       metrics["sim_goal_error"], "<=", verdicts.GOAL_SHARE * safety, 1, unit="m"),
    ]
    return metrics, rows


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    cdmp, crkr, control, fused = inputs["train-cdmp"], inputs["learn-hyper"], inputs["control"], inputs["fuse"]
    robot = make_robot(config)
    n = robot.n_joints
    t = control.array("t", (None,))
    executed = control.array("x", (t.shape[0], 3))
    states = control.array("states", (t.shape[0], 2 * n))
    demonstrated = cdmp.array("reference/x", (t.shape[0], 3))
    scene = scene_of(config)
    safety = config.safety_radius
    q = states[:, :n]
    margin = np.minimum(q - robot.limits.lower, robot.limits.upper - q)
    hand = scene.distances(t, executed)  # (K, M): the hand to each obstacle's surface
    k_near, m_near = np.unravel_index(np.argmin(hand), hand.shape)
    closest = float(hand[k_near, m_near])
    obstacle = scene.tracks(t[k_near : k_near + 1])[0][0, m_near]  # the nearest obstacle, where the hand passed it
    try:
        clearance = ArmClearance(robot)
        links = clearance.distances(q, scene.tracks(t)[0], scene.radii)  # (K, L, M), coal
    except NoGeometry:  # a URDF without collision meshes: the whole arm's row is undecided
        clearance, links = None, None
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
    if links is not None:
        metrics.update(whole_arm(links, clearance.link_names, hand))
    # where the executed hand passed the obstacle: which side it was steered to, the reach left
    shoulder = robot.shoulder
    reach = approach.reach(robot.fk_jacobian_batch, robot.limits.lower, robot.limits.upper, shoulder, rng)
    passed = approach.passage(cdmp.array("rollouts/none/x", (t.shape[0], 3)), executed, obstacle, shoulder, reach)
    metrics.update({"steer_vertical": passed.vertical, "steer_radial": passed.radial, "reach_margin": passed.reach_margin,
                    "arm_reach": reach})
    units = dict(UNITS)
    for art in (control, crkr, *([inputs["simulate"]] if "simulate" in inputs else [])):
        for key, (value, unit) in upstream_json(art, "metrics", {}).items():
            if value is not None and np.isfinite(value):  # a share of no samples is no metric
                metrics[key], units[key] = value, unit
    fusion_error = float(fused.attrs["cartesian_error_max_mm"]) / 1e3
    # the hand's radius can be kept on this scene only if some (gamma, beta) of learn-hyper's
    # landscape grid keeps it there; else the row says "infeasible", not "fails"
    feasible = metrics["landscape_safe_cells"] > 0
    # every rollout, whatever its (gamma, beta), ends at the demonstrated goal posture: an obstacle
    # that meets the arm resting there at the end cannot be avoided, and the link row says so
    settled = goal_posture_clearance(clearance, fused.array("fused/mean", (None, 2 * n))[-1, :n], scene, t[-1])
    if np.isfinite(settled):  # none without collision geometry
        metrics["goal_posture_clearance"] = settled
    links_feasible = not settled <= 0.0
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
            closest, ">=", safety, t.shape[0], unit="m", feasible=feasible,
        ),
        verdicts.judge(
            "no arm link touches an obstacle (issue 23)",
            "closest approach of any link's collision mesh to any obstacle's surface",
            metrics.get("min_link_distance", float("nan")), ">", 0.0, 0 if links is None else links.size, unit="m",
            feasible=links_feasible,
        ),
        verdicts.judge(
            "the goal is reached (issue 23)",
            "distance of the executed hand's end from the demonstrated goal",
            metrics["goal_error"], "<=", verdicts.GOAL_SHARE * safety, 1, unit="m",
        ),
    ]
    table = [row.to_json() for row in rows]
    for art in (crkr, control):
        table += upstream_json(art, "verdicts", [])
    if "simulate" in inputs:  # the same motion under rigid-body dynamics (issue 24), scored alike
        simulated, sim_rows = dynamic_scores(inputs["simulate"], robot, scene, clearance, t, demonstrated[-1], safety, feasible)
        metrics.update(simulated)
        table += upstream_json(inputs["simulate"], "verdicts", []) + [row.to_json() for row in sim_rows]
    flags = []
    if closest < safety:
        flags.append(
            f"the executed hand enters the safety radius: it passes {1e3 * closest:.1f} mm from the obstacle, "
            f"{1e3 * (safety - closest):.1f} mm inside the {1e3 * safety:g} mm radius"
        )
    text = json.dumps({"metrics": metrics, "verdicts": table, "flags": flags}, indent=2, sort_keys=True) + "\n"
    return StageResult(
        datasets={
            **{f"metrics/{k}": Data(np.float64(v), units[k]) for k, v in metrics.items()},
            "clearance/hand": Data(hand, "m"),
            **({} if links is None else {"clearance/links": Data(links, "m")}),
        },
        attrs={"verdicts": json.dumps(table), "flags": json.dumps(flags), "steering_side": passed.side,
               "link_names": json.dumps([] if clearance is None else list(clearance.link_names))},
        files={"metrics.json": text.encode()},
        warnings=flags,
        summary=(
            f"Procrustes {metrics['procrustes']:.3f}, RMSE {metrics['rmse']:.4f} m, closest approach "
            f"{closest:.3f} m (without the field {metrics['min_obstacle_distance_without_field']:.3f} m), "
            f"{metrics['joint_limit_violations']} joint-limit violations, tracking RMSE {metrics['tracking_rmse']:.2e} rad; "
            f"{sum(v['verdict'] == verdicts.HOLDS for v in table)} of {len(table)} claims hold"
        ),
    )
