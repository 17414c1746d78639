"""Stage report for the arm: reports/<run>/fig5_gmm.png and fused_joints.png.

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
    demos, fit, fused = inputs["demos"], inputs["fit"], inputs["fuse"]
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
    files = {
        "fig5_gmm.png": arm.figure5(t, x, q, (cart.means, cart.covariances), (joint.means, joint.covariances), names, dpi),
        "fused_joints.png": arm.fused_joints(t, q, mean[:, :n], std, robot.limits.lower, robot.limits.upper, names, dpi),
    }
    summary = {
        "cartesian_log_likelihood": fit.attrs["cartesian_log_likelihood"],
        "joint_log_likelihood": fit.attrs["joint_log_likelihood"],
        "cartesian_error_mean_mm": fused.attrs["cartesian_error_mean_mm"],
        "cartesian_error_max_mm": fused.attrs["cartesian_error_max_mm"],
        "demos_min_limit_margin": demos.attrs["min_limit_margin"],
        "fused_min_limit_margin": fused.attrs["min_limit_margin"],
    }
    return StageResult(datasets={f"summary/{k}": Data(np.float64(v), "") for k, v in summary.items()}, files=files)
