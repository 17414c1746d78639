"""Stage evaluate: imitation metrics of every rollout against the demonstration.

Both paths are resampled by linear interpolation to ``evaluate.n_samples`` instants evenly spaced
over the demonstration's duration, so that sample k of one is matched to sample k of the other
(time-indexed, as the RMSE of the paper's Table 1 is). Metrics per rollout name ``r``:

* ``rmse_<r>`` (m) and ``procrustes_<r>`` (dimensionless, Algorithm 1) against the demonstration;
* ``min_obstacle_distance_<r>`` (m), over every integration step;
* ``goal_error_<r>`` (m), the distance from the rollout's last point to the demonstration's.

The metrics are written to runs/<run>/metrics.h5 and, as flat JSON, to reports/<run>/metrics.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.core.metrics import min_distance, procrustes_distance, rmse
from pipeline.stages.base import StageResult


def resample(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of x (K, d) from times t (K,) onto grid (G,)."""
    return np.stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    demos, cdmp = inputs["demos"], inputs["train-cdmp"]
    dim = config.robot.dim
    t_demo = demos.array("t", (None,))
    x_demo = demos.array("x", (None, t_demo.shape[0], dim))[0]
    grid = np.linspace(t_demo[0], t_demo[-1], config.evaluate.n_samples)
    reference = resample(t_demo, x_demo, grid)
    obstacle = np.asarray(config.obstacle.position, dtype=float)

    metrics: dict[str, float] = {}
    for name in cdmp.attrs["rollouts"].split(","):
        t = cdmp.array(f"rollouts/{name}/t", (None,))
        x = cdmp.array(f"rollouts/{name}/x", (t.shape[0], dim))
        path = resample(t, x, grid)
        metrics[f"rmse_{name}"] = rmse(path, reference)
        metrics[f"procrustes_{name}"] = procrustes_distance(path, reference)
        metrics[f"min_obstacle_distance_{name}"] = min_distance(x, obstacle)[0]
        metrics[f"goal_error_{name}"] = float(np.linalg.norm(x[-1] - x_demo[-1]))

    text = json.dumps(metrics, indent=2, sort_keys=True) + "\n"
    units = {"rmse": "m", "procrustes": "1", "min_obstacle_distance": "m", "goal_error": "m"}
    datasets = {
        f"metrics/{key}": Data(np.float64(value), units[key.rsplit("_", 1)[0]]) for key, value in metrics.items()
    }
    datasets["grid"] = Data(grid, "s")
    return StageResult(datasets=datasets, files={"metrics.json": text.encode()})
