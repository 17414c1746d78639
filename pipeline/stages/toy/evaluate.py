"""Stage evaluate: imitation metrics of every rollout against the demonstration, and the paper's
two claims on Table 1 judged as verdict rows.

The demonstration is the one the DMP learned: the single demonstration, or with several (LASA's
7, or a recording's) their GMR mean, which train-cdmp recorded (``gmr/t``, ``gmr/mean``). The
obstacles and the safety radius are the scene train-cdmp resolved for LASA or recorded
demonstrations (stages.shared.scene.resolved_scene), else the config's.

Both paths are resampled by linear interpolation to ``evaluate.n_samples`` instants evenly spaced
over the demonstration's duration, so that sample k of one is matched to sample k of the other
(time-indexed, as the RMSE of the paper's Table 1 is). Metrics per rollout name ``r``:

* ``rmse_<r>`` (m) and ``procrustes_<r>`` (dimensionless, Algorithm 1) against the demonstration;
* ``min_obstacle_distance_<r>`` (m), over every integration step;
* ``goal_error_<r>`` (m), the distance from the rollout's last point to the demonstration's.

With both fields, also the claims' two ratios (see ``claim_verdicts``):
``ratio_procrustes`` = procrustes_khatib / procrustes_fajen and
``ratio_rmse`` = rmse_fajen / rmse_khatib.

The metrics go to runs/<run>/metrics.h5 (datasets ``metrics/*``, their names in the attribute
``metric_names``; attribute ``verdicts``, a JSON list of pipeline.verdicts.Verdict; attribute
``setup``, JSON describing the demonstration and the obstacle) and to reports/<run>/metrics.json as {"metrics": {...}, "verdicts": [...]}.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core.metrics import procrustes_distance, rmse
from pipeline.stages.base import StageResult
from pipeline.stages.shared.scene import Scene, resolved_scene
from pipeline.verdicts.table1 import claim_ratios, claim_verdicts, together_sentence

def resample(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of x (K, d) from times t (K,) onto grid (G,)."""
    return np.stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def path_metrics(t: np.ndarray, x: np.ndarray, grid: np.ndarray, reference: np.ndarray, demo_end: np.ndarray, scene: Scene) -> dict[str, float]:
    """rmse, procrustes, min_obstacle_distance (to any obstacle's surface) and goal_error of one rollout (t, x)."""
    path = resample(t, x, grid)
    return {
        "rmse": rmse(path, reference),
        "procrustes": procrustes_distance(path, reference),
        "min_obstacle_distance": float(scene.distances(t, x).min()),
        "goal_error": float(np.linalg.norm(x[-1] - demo_end)),
    }


def setup(config: Config, scene: Scene | None = None, demos: Artifact | None = None, reference: np.ndarray | None = None,
          duration: float = 0.0, cdmp: Artifact | None = None) -> dict:
    """The demonstration and obstacle of this run, for a report that shows it beside another. For
    the synthetic toy, from the config; for LASA or recorded demonstrations (which need ``scene``,
    ``demos``, the ``reference`` path (K, d) m, its ``duration`` s and ``cdmp``), from the artifacts:
    the resolved obstacles and safety radius, what was demonstrated and how it was placed."""
    if not getattr(config, "resolves_scene", False):
        where = ({"obstacle": list(config.obstacle.position)} if config.obstacles is None and not config.obstacle.moving and not config.obstacle.radius
                 else {"obstacles": [o.model_dump(mode="json") for o in config.scene]})
        return {
            "bump": config.demos.bump,
            "duration": config.demos.duration,
            "start": list(config.demos.start),
            "goal": list(config.demos.goal),
            **where,
            "safety_radius": config.safety_radius,
        }
    obstacles = []
    for i, o in enumerate(config.scene):
        placed = o.model_dump(mode="json")
        placed["position"] = scene.positions[i].tolist()
        if getattr(o, "on_path", False):
            placed.update(at=o.at, offset=o.offset)
        obstacles.append(placed)
    one = obstacles[0]
    plain = config.obstacles is None and not config.obstacle.moving and not config.obstacle.radius
    where = {"obstacle": one["position"], **{k: one[k] for k in ("at", "offset") if k in one}} if plain else {"obstacles": obstacles}
    made = {"demos": config.demos.kind, "count": int(demos.array("durations", (None,)).shape[0])}
    if config.demos.kind == "lasa":
        made.update(shape=demos.attrs["shape"], scale=float(demos.attrs["scale"]), time_scale=float(demos.attrs["time_scale"]))
    else:
        made.update(path=str(config.demos.path))
    return {
        **made,
        "duration": duration,
        "start": reference[0].tolist(),
        "goal": reference[-1].tolist(),
        **where,
        "safety_radius": scene.safety,
        "safety_fraction": config.safety_radius,
        "size": float(cdmp.array("scene/size", ())),
    }


def reference_path(config: Config, demos: Artifact, cdmp: Artifact) -> tuple[np.ndarray, np.ndarray]:
    """The demonstration the DMP learned, t (K,) s and x (K, d) m: the one demonstration, or the GMR
    mean of several (train-cdmp's ``gmr/*``)."""
    dim = config.robot.dim
    t = demos.array("t", (None,))
    x = demos.array("x", (None, t.shape[0], dim))
    if x.shape[0] == 1:
        return t, x[0]
    t = cdmp.array("gmr/t", (None,))
    return t, cdmp.array("gmr/mean", (t.shape[0], dim))


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    demos, cdmp = inputs["demos"], inputs["train-cdmp"]
    dim = config.robot.dim
    t_demo, x_demo = reference_path(config, demos, cdmp)
    grid = np.linspace(t_demo[0], t_demo[-1], config.evaluate.n_samples)
    reference = resample(t_demo, x_demo, grid)
    scene = resolved_scene(config, cdmp)

    metrics: dict[str, float] = {}
    n_steps: dict[str, int] = {}
    for name in cdmp.attrs["rollouts"].split(","):
        t = cdmp.array(f"rollouts/{name}/t", (None,))
        x = cdmp.array(f"rollouts/{name}/x", (t.shape[0], dim))
        n_steps[name] = t.shape[0]
        for key, value in path_metrics(t, x, grid, reference, x_demo[-1], scene).items():
            metrics[f"{key}_{name}"] = value
    rows = claim_verdicts(metrics, scene.safety, grid.shape[0], n_steps)
    units = {"rmse": "m", "procrustes": "1", "min_obstacle_distance": "m", "goal_error": "m", "ratio": "1"}
    for key, value in claim_ratios(metrics).items():
        if math.isfinite(value):
            metrics[f"ratio_{key}"] = value

    verdicts = [r.to_json() for r in rows]
    text = json.dumps({"metrics": metrics, "verdicts": verdicts}, indent=2, sort_keys=True) + "\n"
    datasets = {
        f"metrics/{key}": Data(np.float64(value), units[key.rsplit("_", 1)[0]]) for key, value in metrics.items()
    }
    datasets["grid"] = Data(grid, "s")
    return StageResult(
        datasets=datasets,
        attrs={
            "verdicts": json.dumps(verdicts, sort_keys=True),
            "setup": json.dumps(setup(config, scene, demos, x_demo, float(t_demo[-1] - t_demo[0]), cdmp), sort_keys=True),
            "metric_names": json.dumps(sorted(metrics)),
        },
        files={"metrics.json": text.encode()},
        summary=together_sentence(rows),
    )
