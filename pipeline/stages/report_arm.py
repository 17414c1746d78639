"""Stage report for the arm: report.md and a self-contained report.html in reports/<run>/, with
the metrics beside the paper's values, a sentence on each of the paper's claims, and the figures
fig5_gmm.png, fused_joints.png, fig7_cartesian.png, fig8_learning.png, joints.png and gains.png.

runs/<run>/report.h5 records the sha256 of every file written, so that a report file edited or
deleted afterwards makes the stage stale.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.report import arm, document
from pipeline.report.paper import ARM
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult
from pipeline.stages.evaluate_arm import UNITS
from pipeline.stages.fuse import load_gmm


def _figures(config: Config, inputs: dict[str, Artifact]) -> dict[str, bytes]:
    demos, fit, fused, cdmp, crkr, control = (
        inputs[k] for k in ("demos", "fit", "fuse", "train-cdmp", "learn-hyper", "control")
    )
    robot = make_robot(config)
    n, dpi = robot.n_joints, config.report.dpi
    names = json.loads(demos.attrs["joint_names"])
    t = demos.array("t", (None,))
    x = demos.array("x", (None, t.shape[0], 3))
    q = demos.array("q", (x.shape[0], t.shape[0], n))
    cart, joint = load_gmm(fit, "cartesian"), load_gmm(fit, "joint")
    mean = fused.array("fused/mean", (t.shape[0], 2 * n))
    cov = fused.array("fused/cov", (t.shape[0], 2 * n, 2 * n))
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2)[:, :n], 0.0))

    field = cdmp.attrs["field"]
    t_roll = cdmp.array("rollouts/none/t", (None,))
    k = t_roll.shape[0]
    greedy_x = crkr.array("greedy/x", (None, k, 3))
    runs = greedy_x.shape[0]
    median = int(np.argsort(crkr.array("greedy/cost", (runs,)))[runs // 2])
    gamma, beta = crkr.array("greedy/gamma", (runs,))[median], crkr.array("greedy/beta", (runs,))[median]
    configured = config.train_cdmp.fields.fajen or config.train_cdmp.fields.khatib
    shown = ", ".join(f"{key} = {value:g}" for key, value in configured.model_dump().items())
    cartesian = {
        "demonstrated (fused)": (cdmp.array("reference/x", (k, 3)), dict(color="tab:blue", lw=2.2)),
        "CDMP, no obstacle": (cdmp.array("rollouts/none/x", (k, 3)), dict(color="0.5", ls=":", lw=1.4)),
        f"{field} field, {shown}": (cdmp.array(f"rollouts/{field}/x", (k, 3)), dict(color="tab:orange", lw=1.4)),
        f"learned (median run), gamma = {gamma:.0f}, beta = {beta:.2f}": (greedy_x[median], dict(color="tab:green", lw=1.4)),
        "executed by the controller": (control.array("x", (k, 3)), dict(color="tab:red", ls="--", lw=1.2)),
    }
    joints = {
        "no obstacle": (cdmp.array("rollouts/none/q", (k, n)), dict(color="0.4", lw=1.2)),
        f"{field} field": (cdmp.array(f"rollouts/{field}/q", (k, n)), dict(color="tab:orange", lw=1.4)),
        "executed (learned field)": (control.array("states", (k, 2 * n))[:, :n], dict(color="tab:red", ls="--", lw=1.2)),
    }
    obstacle = np.asarray(config.obstacle.position, dtype=float)
    return {
        "fig5_gmm.png": arm.figure5(t, x, q, (cart.means, cart.covariances), (joint.means, joint.covariances), names, dpi),
        "fused_joints.png": arm.fused_joints(t, q, mean[:, :n], std, robot.limits.lower, robot.limits.upper, names, dpi),
        "fig7_cartesian.png": arm.figure7(t_roll, cartesian, obstacle, config.obstacle.safety_radius, dpi),
        "fig8_learning.png": arm.figure8(
            crkr.array("curves/mean", (None,)),
            crkr.array("curves/std", (None,)),
            crkr.array("curves/greedy_trial", (None,)),
            crkr.array("curves/greedy_cost", (runs, None)),
            dpi,
        ),
        "joints.png": arm.joints_figure(t_roll, joints, robot.limits.lower, robot.limits.upper, names, dpi),
        "gains.png": arm.gains_figure(
            t_roll,
            control.array("stiffness", (k, n)),
            control.array("variance", (k,)),
            control.array("pushes/variance", (None,)),
            control.array("pushes/deviation", (None,)),
            names,
            dpi,
        ),
    }


def claims(config: Config, metrics: dict, inputs: dict[str, Artifact]) -> list[str]:
    """One sentence per claim of the paper's §4.2, judged on this run."""
    fused, crkr = inputs["fuse"], inputs["learn-hyper"]
    safety = config.obstacle.safety_radius
    probe = crkr.array("curves/greedy_cost", (None, None)).mean(axis=0)
    violations = int(metrics["joint_limit_violations"])
    return [
        f"The fused trajectory satisfies both constraints (§3.1): FK of the fused mean lies "
        f"{fused.attrs['cartesian_error_mean_mm']:.2f} mm (mean) and {fused.attrs['cartesian_error_max_mm']:.2f} mm "
        "(max) from the Cartesian GMR mean.",
        f"No joint violates its limits during obstacle avoidance: {'holds' if violations == 0 else 'does not hold'} "
        f"({violations} violations; smallest margin {metrics['min_joint_limit_margin']:.4f} rad).",
        f"The Fajen field bypasses the obstacle: the executed hand passes {metrics['min_obstacle_distance']:.3f} m "
        f"from it, against {metrics['min_obstacle_distance_without_field']:.3f} m without the field; the "
        f"{safety:g} m safety radius is {'kept' if metrics['min_obstacle_distance'] >= safety - 1e-4 else 'not kept'}.",
        f"CrKR learns gamma = {ARM['learned_gamma']:g}, beta = {ARM['learned_beta']:g} for the paper's obstacle: not "
        f"reproduced in value; here gamma = {metrics['learned_gamma']:.4g}, beta = {metrics['learned_beta']:.3g} "
        "(mean over runs). eq. (23) adds p beside tau^2 xi'', so gamma's scale depends on the movement's "
        "duration and units, which the paper does not give.",
        f"Learning lowers the cost (Figure 8): {'holds' if probe[-1] < probe[0] else 'does not hold'}; the greedy "
        f"policy's cost at the paper's obstacle goes from {probe[0]:.3f} to {probe[-1]:.3f} "
        f"(final {metrics['final_cost_mean']:.3f} ± {metrics['final_cost_std']:.3f} over runs).",
        f"Minimal intervention control is compliant where the demonstrations vary: "
        f"{'holds' if metrics['push_spearman'] > 0 else 'does not hold'}; the rank correlation between a push's "
        f"deviation and the demonstrations' variance at its time is {metrics['push_spearman']:+.2f}. With the "
        f"paper's R = {config.control.control_weight:g} I the demonstrations' precisions dwarf R, the damping "
        "saturates near 1/dt and absorbs a push alike everywhere (gains.png), and the velocity precision is "
        "highest where the demonstrations are at rest, which holds position errors there longest.",
    ]


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    evaluated = inputs["evaluate"]
    metrics = {key: float(evaluated.array(f"metrics/{key}", ())) for key in UNITS}
    figures = _figures(config, inputs)
    rows = [
        [key, f"{value:.6g}", UNITS[key], f"{ARM[key]:g}" if key in ARM else "—"] for key, value in metrics.items()
    ]
    captions = {
        "fig5_gmm.png": "Figure 5: GMM of the demonstrations in Cartesian and joint space.",
        "fused_joints.png": "The fused joint trajectory with ±2σ and the joint limits.",
        "fig7_cartesian.png": "Figure 7: the hand's path with and without the obstacle.",
        "fig8_learning.png": "Figure 8: CrKR learning curves.",
        "joints.png": "Each joint with its limits, with and without the obstacle.",
        "gains.png": "Impedance over time, and deviation after a push against the demonstrations' variance.",
    }
    blocks = [
        ("h", f"lamic report: {config.run.name}", 1),
        ("p", f"Arm experiment (Duan et al. 2020, §4.2) from {config.source}, seed {config.run.seed}."),
        ("h", "Metrics"),
        ("table", ["metric", "this run", "unit", "paper"], rows),
        ("h", "The paper's claims"),
        ("list", claims(config, metrics, inputs)),
        ("h", "Figures"),
        *[("figure", name, captions[name], data) for name, data in figures.items()],
    ]
    files = {
        **figures,
        "report.md": document.markdown(blocks).encode(),
        "report.html": document.html_page(f"lamic report: {config.run.name}", blocks).encode(),
    }
    return StageResult(datasets={f"metrics/{k}": Data(np.float64(v), UNITS[k]) for k, v in metrics.items()}, files=files)
