"""Stage report: the toy's Table 1 (CSV and Markdown) and Figure 4 in reports/<run>/.

runs/<run>/report.h5 records the table and the sha256 of every file written, so a report file
edited or deleted afterwards makes the stage stale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.report import toy
from pipeline.stages.base import StageResult


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    demos, cdmp, evaluated = inputs["demos"], inputs["train-cdmp"], inputs["evaluate"]
    dim = config.robot.dim
    names = cdmp.attrs["rollouts"].split(",")
    metrics = {}
    for name in names:
        for metric in ("rmse", "procrustes", "min_obstacle_distance", "goal_error"):
            key = f"{metric}_{name}"
            metrics[key] = float(evaluated.array(f"metrics/{key}", ()))

    table = toy.table1(metrics)
    safety = config.obstacle.safety_radius
    n_samples = evaluated.array("grid", (None,)).shape[0]
    t = demos.array("t", (None,))
    demo = demos.array("x", (None, t.shape[0], dim))[0]
    paths = {}
    for name in names:
        steps = cdmp.array(f"rollouts/{name}/t", (None,)).shape[0]
        paths[name] = cdmp.array(f"rollouts/{name}/x", (steps, dim))
    obstacle = np.asarray(config.obstacle.position, dtype=float)
    files = {
        "table1.csv": table.to_csv(index=False, float_format="%.6g").encode(),
        "table1.md": toy.table1_markdown(table, metrics, n_samples, safety).encode(),
        "fig4_toy.png": toy.figure4(demo[:, :2], {k: v[:, :2] for k, v in paths.items()}, obstacle[:2], safety, config.report.dpi),
    }
    units = {"rmse": "m", "procrustes": "1"}
    datasets = {
        f"table1/{key}": Data(np.float64(value), units[key.split("_")[0]])
        for key, value in metrics.items()
        if key.split("_")[0] in units
    }
    return StageResult(datasets=datasets, files=files)
