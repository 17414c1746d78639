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

from pipeline import verdicts
from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.errors import LamicError
from pipeline.report import arm, document
from pipeline.report.paper import ARM
from pipeline.robots import make_robot
from pipeline.stages.base import COMPANION, StageResult
from pipeline.stages.fuse import load_gmm


CAPTIONS = {
    "fig5_gmm.png": "Figure 5: GMM of the demonstrations in Cartesian and joint space.",
    "fused_joints.png": "The fused joint trajectory with ±2σ and the joint limits.",
    "fig7_cartesian.png": "Figure 7: the hand's path with and without the obstacle.",
    "fig8_learning.png": "Figure 8: CrKR learning curves.",
    "joints.png": "Each joint with its limits, with and without the obstacle.",
    "gains.png": "Impedance over time, and deviation after a push against the demonstrations' variance.",
}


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


# The per-seed table's columns: metric name in metrics.h5, header.
SEED_COLUMNS = (
    ("final_cost_mean", "greedy cost"),
    ("regret_mean", "regret"),
    ("min_obstacle_distance", "executed closest approach (m)"),
    ("heldout_needy_safe_share", "held-out safe share (needing avoidance)"),
    ("mic_position_ratio", "MIC position: median ratio"),
    ("mic_position_share", "MIC position: share"),
    ("mic_position_spearman", "MIC position: Spearman"),
    ("mic_full_ratio", "MIC full: median ratio"),
    ("mic_full_share", "MIC full: share"),
    ("mic_full_spearman", "MIC full: Spearman"),
)


def seed_runs(config: Config, inputs: dict[str, Artifact]) -> dict[int, Artifact]:
    """The evaluate artifact of this run and of each companion seed run, by seed, in seed order."""
    runs = {config.run.seed: inputs["evaluate"]}
    for key, art in inputs.items():
        if key.startswith(COMPANION):
            runs[int(art.attrs["seed"])] = art
    return dict(sorted(runs.items()))


def seed_tables(runs: dict[int, Artifact]) -> tuple[list[str], list[list[str]], list[verdicts.Verdict]]:
    """The per-seed table (header, rows) and each claim judged over the seeds."""
    def value(art: Artifact, key: str) -> str:
        try:
            return f"{float(art.array(f'metrics/{key}', ())):.4g}"
        except LamicError:
            return "—"

    header = ["seed", *(title for _, title in SEED_COLUMNS)]
    rows = [[str(seed), *(value(art, key) for key, _ in SEED_COLUMNS)] for seed, art in runs.items()]
    per_claim: dict[tuple[str, str], list[verdicts.Verdict]] = {}
    for art in runs.values():
        for data in json.loads(art.attrs.get("verdicts", "[]")):
            row = verdicts.from_json(data)
            per_claim.setdefault((row.claim, row.statistic), []).append(row)
    return header, rows, [verdicts.over_seeds(group) for group in per_claim.values()]


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    evaluated = inputs["evaluate"]
    names = [name.removeprefix("metrics/") for name in evaluated.dataset_names() if name.startswith("metrics/")]
    metrics = {key: float(evaluated.array(f"metrics/{key}", ())) for key in names}
    units = {key: evaluated.units(f"metrics/{key}") for key in names}
    own = [verdicts.from_json(v) for v in json.loads(evaluated.attrs["verdicts"])]
    flags = json.loads(evaluated.attrs["flags"])
    figures = _figures(config, inputs)
    rows = [[key, f"{value:.6g}", units[key], f"{ARM[key]:g}" if key in ARM else "—"] for key, value in metrics.items()]
    runs = seed_runs(config, inputs)
    seed_header, seed_rows, over = seed_tables(runs)
    blocks = [
        ("h", f"lamic report: {config.run.name}", 1),
        *[("p", f"FLAG: {flag}.") for flag in flags],
        ("p", f"Arm experiment (Duan et al. 2020, §4.2) from {config.source}, seed {config.run.seed}."),
        ("h", "The paper's claims on this run"),
        ("table", verdicts.HEADER, [v.row() for v in own]),
        ("h", f"Over {len(runs)} seed{'s' * (len(runs) > 1)}"),
        ("p", f"Each seed redraws the demonstrations, the GMM initialisation and learning. A claim holds over "
              f"the seeds when it holds on at least {100 * verdicts.SEED_SHARE:.0f} % of them."),
        ("table", seed_header, seed_rows),
        ("table", verdicts.HEADER, [v.row() for v in over]),
        ("h", "Metrics"),
        ("table", ["metric", "this run", "unit", "paper"], rows),
        ("h", "Figures"),
        *[("figure", name, CAPTIONS[name], data) for name, data in figures.items()],
    ]
    files = {
        **figures,
        "report.md": document.markdown(blocks).encode(),
        "report.html": document.html_page(f"lamic report: {config.run.name}", blocks).encode(),
    }
    over_json = json.dumps([v.to_json() for v in over])
    return StageResult(
        datasets={f"metrics/{k}": Data(np.float64(v), units[k]) for k, v in metrics.items()},
        attrs={"seeds": json.dumps(list(runs)), "verdicts_over_seeds": over_json},
        files=files,
    )
