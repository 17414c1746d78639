"""Stage report for the toy: Table 1 (CSV and Markdown), Figure 4 and report.md / report.html with
the paper's two claims judged, in reports/<run>/.

runs/<run>/report.h5 records the table and the sha256 of every file written, so a report file
edited or deleted afterwards makes the stage stale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.report import document, toy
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
    table_md = toy.table1_markdown(table, metrics, n_samples, safety)
    figure = toy.figure4(demo[:, :2], {k: v[:, :2] for k, v in paths.items()}, obstacle[:2], safety, config.report.dpi)
    rows = [
        [row["metric"], *("n/a" if np.isnan(row[c]) else f"{row[c]:.4g}" for c in ("khatib", "fajen")), f"{row['paper_khatib']:g}", f"{row['paper_fajen']:g}"]
        for _, row in table.iterrows()
    ]
    blocks = [
        ("h", f"lamic report: {config.run.name}", 1),
        ("p", f"Toy example (Duan et al. 2020, §4.1) from {config.source}."),
        ("h", "Table 1"),
        ("table", ["metric", "Khatib", "Fajen", "paper Khatib", "paper Fajen"], rows),
        ("h", "The paper's claims"),
        ("list", toy.claims(table, metrics, safety)),
        ("p", toy.samples_note(n_samples)),
        ("h", "Figure 4"),
        ("figure", "fig4_toy.png", "Figure 4: the demonstration, both avoidance paths and the obstacle.", figure),
    ]
    files = {
        "table1.csv": table.to_csv(index=False, float_format="%.6g").encode(),
        "table1.md": table_md.encode(),
        "fig4_toy.png": figure,
        "report.md": document.markdown(blocks).encode(),
        "report.html": document.html_page(f"lamic report: {config.run.name}", blocks).encode(),
    }
    units = {"rmse": "m", "procrustes": "1"}
    datasets = {
        f"table1/{key}": Data(np.float64(value), units[key.split("_")[0]])
        for key, value in metrics.items()
        if key.split("_")[0] in units
    }
    return StageResult(datasets=datasets, files=files)
