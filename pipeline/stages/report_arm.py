"""Stage report for the arm: reports/<run>/fig5_gmm.png, fused_joints.png, fig7_cartesian.png,
fig8_learning.png and joints.png.

runs/<run>/report.h5 records the sha256 of every file written and the headline numbers of fit
and fuse, so that a report file edited or deleted afterwards makes the stage stale.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.report import arm
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult
from pipeline.stages.fuse import load_gmm


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    demos, fit, fused, cdmp, crkr = (inputs[k] for k in ("demos", "fit", "fuse", "train-cdmp", "learn-hyper"))
    robot = make_robot(config)
    n = robot.n_joints
    names = json.loads(demos.attrs["joint_names"])
    t = demos.array("t", (None,))
    x = demos.array("x", (None, t.shape[0], 3))
    q = demos.array("q", (x.shape[0], t.shape[0], n))
    cart, joint = load_gmm(fit, "cartesian"), load_gmm(fit, "joint")
    mean = fused.array("fused/mean", (t.shape[0], 2 * n))
    cov = fused.array("fused/cov", (t.shape[0], 2 * n, 2 * n))
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2)[:, :n], 0.0))
    dpi = config.report.dpi
    field = cdmp.attrs["field"]
    t_roll = cdmp.array("rollouts/none/t", (None,))
    k = t_roll.shape[0]
    greedy_x = crkr.array("greedy/x", (None, k, 3))
    greedy_cost = crkr.array("greedy/cost", (greedy_x.shape[0],))
    median_run = int(np.argsort(greedy_cost)[len(greedy_cost) // 2])
    gamma, beta = crkr.array("greedy/gamma", (None,))[median_run], crkr.array("greedy/beta", (None,))[median_run]
    configured = config.train_cdmp.fields.fajen or config.train_cdmp.fields.khatib
    shown = ", ".join(f"{key} = {value:g}" for key, value in configured.model_dump().items())
    cartesian = {
        "demonstrated (fused)": (cdmp.array("reference/x", (k, 3)), dict(color="tab:blue", lw=2.2)),
        "CDMP, no obstacle": (cdmp.array("rollouts/none/x", (k, 3)), dict(color="0.5", ls=":", lw=1.4)),
        f"{field} field, {shown}": (cdmp.array(f"rollouts/{field}/x", (k, 3)), dict(color="tab:orange", lw=1.4)),
        f"learned (median run), gamma = {gamma:.0f}, beta = {beta:.2f}": (greedy_x[median_run], dict(color="tab:green", lw=1.8)),
    }
    joints = {
        "no obstacle": (cdmp.array("rollouts/none/q", (k, n)), dict(color="0.4", lw=1.2)),
        f"{field} field": (cdmp.array(f"rollouts/{field}/q", (k, n)), dict(color="tab:orange", lw=1.4)),
    }
    obstacle = np.asarray(config.obstacle.position, dtype=float)
    curve_mean = crkr.array("curves/mean", (None,))
    curve_std = crkr.array("curves/std", curve_mean.shape)
    files = {
        "fig5_gmm.png": arm.figure5(t, x, q, (cart.means, cart.covariances), (joint.means, joint.covariances), names, dpi),
        "fused_joints.png": arm.fused_joints(t, q, mean[:, :n], std, robot.limits.lower, robot.limits.upper, names, dpi),
        "fig7_cartesian.png": arm.figure7(t_roll, cartesian, obstacle, config.obstacle.safety_radius, dpi),
        "fig8_learning.png": arm.figure8(
            curve_mean,
            curve_std,
            crkr.array("curves/greedy_trial", (None,)),
            crkr.array("curves/greedy_cost", (greedy_x.shape[0], None)),
            dpi,
        ),
        "joints.png": arm.joints_figure(t_roll, joints, robot.limits.lower, robot.limits.upper, names, dpi),
    }
    summary = {
        "cartesian_log_likelihood": fit.attrs["cartesian_log_likelihood"],
        "joint_log_likelihood": fit.attrs["joint_log_likelihood"],
        "cartesian_error_mean_mm": fused.attrs["cartesian_error_mean_mm"],
        "cartesian_error_max_mm": fused.attrs["cartesian_error_max_mm"],
        "demos_min_limit_margin": demos.attrs["min_limit_margin"],
        "fused_min_limit_margin": fused.attrs["min_limit_margin"],
        "cdmp_min_limit_margin": cdmp.attrs["min_limit_margin"],
        "learned_gamma": crkr.attrs["learned_gamma"],
        "learned_beta": crkr.attrs["learned_beta"],
        "final_cost_mean": crkr.attrs["final_cost_mean"],
        "final_cost_std": crkr.attrs["final_cost_std"],
    }
    return StageResult(datasets={f"summary/{k}": Data(np.float64(v), "") for k, v in summary.items()}, files=files)
