"""Stage evaluate: imitation metrics of every rollout against the demonstration, and the paper's
two claims on Table 1 judged as verdict rows.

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
from pipeline.core.metrics import min_distance, procrustes_distance, rmse
from pipeline.report.paper import TABLE1
from pipeline.stages.base import StageResult
from pipeline.verdicts import HOLDS, MAGNITUDE, UNDECIDED, Verdict, judge

# The paper's two claims on Table 1, each as a ratio that exceeds 1 when the claim holds.
# (a) "the Procrustes distance prefers Fajen": procrustes_khatib / procrustes_fajen > 1;
# (b) "RMSE prefers Khatib" (the paper's case that RMSE misjudges): rmse_fajen / rmse_khatib > 1.
PAPER_RATIO = {
    "procrustes": TABLE1["procrustes"]["khatib"] / TABLE1["procrustes"]["fajen"],  # 3.33
    "rmse": TABLE1["rmse"]["fajen"] / TABLE1["rmse"]["khatib"],  # 1.11
}
# At the paper's magnitude: log(ratio) >= MAGNITUDE log(paper's ratio), i.e. ratio >= paper ** MAGNITUDE.
MAGNITUDE_RATIO = {key: value**MAGNITUDE for key, value in PAPER_RATIO.items()}
CLAIM = {
    "procrustes": ("(a) the Procrustes distance prefers Fajen", "procrustes_khatib / procrustes_fajen"),
    "rmse": ("(b) RMSE prefers Khatib", "rmse_fajen / rmse_khatib"),
}
BOTH = "(a) and (b) together"
BOTH_MAGNITUDE = "(a) and (b) together at the paper's magnitudes"


def ratio(numerator: float, denominator: float) -> float:
    """numerator / denominator; NaN unless both are finite and the denominator is positive."""
    if not (math.isfinite(numerator) and math.isfinite(denominator)) or denominator <= 0:
        return float("nan")
    return numerator / denominator


def claim_ratios(metrics: dict[str, float]) -> dict[str, float]:
    """The two claims' ratios (NaN where a field was not run)."""
    get = lambda key: float(metrics.get(key, float("nan")))  # noqa: E731
    return {
        "procrustes": ratio(get("procrustes_khatib"), get("procrustes_fajen")),
        "rmse": ratio(get("rmse_fajen"), get("rmse_khatib")),
    }


def effect_share(value: float, key: str) -> float:
    """log(ratio) / log(paper's ratio): 1 at the paper's effect, 0 at no effect."""
    if not math.isfinite(value) or value <= 0:
        return float("nan")
    return math.log(value) / math.log(PAPER_RATIO[key])


def claim_verdicts(metrics: dict[str, float], safety: float, n_samples: int, n_steps: dict[str, int]) -> list[Verdict]:
    """Table 1's claims on one run, as verdict rows.

    Parameters
    ----------
    metrics : dict
        rmse_<field>, procrustes_<field>, min_obstacle_distance_<field> for khatib and fajen.
    safety : float
        The safety radius, m.
    n_samples : int
        The number of samples both metrics compare.
    n_steps : dict
        Field -> the number of integration samples its minimum distance is taken over.

    Returns
    -------
    list of Verdict
        Per claim (procrustes, rmse): the claim, and the claim at the paper's magnitude; then both
        claims together (the smaller ratio > 1), both at the paper's magnitudes (the smaller
        effect share >= MAGNITUDE); then each field's safety.
    """
    ratios = claim_ratios(metrics)
    rows = []
    for key in ("procrustes", "rmse"):
        claim, statistic = CLAIM[key]
        rows.append(judge(claim, statistic, ratios[key], ">", 1.0, n_samples))
        rows.append(judge(f"{claim}, at the paper's magnitude", statistic, ratios[key], ">=", MAGNITUDE_RATIO[key], n_samples))
    values = list(ratios.values())
    smaller = min(values) if all(math.isfinite(v) for v in values) else float("nan")
    rows.append(judge(BOTH, "the smaller of the two ratios", smaller, ">", 1.0, n_samples))
    shares = [effect_share(ratios[key], key) for key in ("procrustes", "rmse")]
    least = min(shares) if all(math.isfinite(s) for s in shares) else float("nan")
    rows.append(
        judge(BOTH_MAGNITUDE, "the smaller of log(ratio) / log(paper's ratio)", least, ">=", MAGNITUDE, n_samples)
    )
    for field in ("khatib", "fajen"):
        value = float(metrics.get(f"min_obstacle_distance_{field}", float("nan")))
        rows.append(
            judge(
                f"the {field.capitalize()} path keeps the safety radius",
                f"min_obstacle_distance_{field}",
                value,
                ">=",
                safety,
                n_steps.get(field, 0),
                unit="m",
            )
        )
    return rows


def together_sentence(rows: list[Verdict]) -> str:
    """Whether both claims hold together, and at the paper's magnitudes, in words from ``rows``."""
    by = {r.claim: r for r in rows}
    a, b = by[CLAIM["procrustes"][0]], by[CLAIM["rmse"][0]]
    am, bm = by[f"{a.claim}, at the paper's magnitude"], by[f"{b.claim}, at the paper's magnitude"]
    both, mag = by[BOTH], by[BOTH_MAGNITUDE]

    def shown(r: Verdict) -> str:
        return f"{r.value:.3g}"

    numbers = (
        f"ratio (a) {shown(a)} (the paper's {PAPER_RATIO['procrustes']:.3g}; its magnitude needs "
        f">= {MAGNITUDE_RATIO['procrustes']:.3g}), ratio (b) {shown(b)} (the paper's "
        f"{PAPER_RATIO['rmse']:.3g}; its magnitude needs >= {MAGNITUDE_RATIO['rmse']:.3g})"
    )
    if UNDECIDED in (both.verdict, mag.verdict):
        return f"Whether both claims hold together cannot be judged on this set-up: {numbers}."
    if both.verdict != HOLDS:
        failing = [name for name, r in (("(a)", a), ("(b)", b)) if r.verdict != HOLDS]
        return f"The two claims do not hold together on this set-up: {' and '.join(failing)} {'fails' if len(failing) == 1 else 'fail'}; {numbers}."
    if mag.verdict == HOLDS:
        return f"Both claims hold together on this set-up, and both at the paper's magnitudes: {numbers}."
    short = [name for name, r in (("(a)", am), ("(b)", bm)) if r.verdict != HOLDS]
    return (
        f"Both claims hold together on this set-up, but not at the paper's magnitudes: "
        f"{' and '.join(short)} {'falls' if len(short) == 1 else 'fall'} short; {numbers}."
    )


def resample(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of x (K, d) from times t (K,) onto grid (G,)."""
    return np.stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def path_metrics(t: np.ndarray, x: np.ndarray, grid: np.ndarray, reference: np.ndarray, demo_end: np.ndarray, obstacle: np.ndarray) -> dict[str, float]:
    """rmse, procrustes, min_obstacle_distance and goal_error of one rollout (t, x)."""
    path = resample(t, x, grid)
    return {
        "rmse": rmse(path, reference),
        "procrustes": procrustes_distance(path, reference),
        "min_obstacle_distance": min_distance(x, obstacle)[0],
        "goal_error": float(np.linalg.norm(x[-1] - demo_end)),
    }


def setup(config: Config) -> dict:
    """The demonstration and obstacle of this run, for a report that shows it beside another."""
    return {
        "bump": config.demos.bump,
        "duration": config.demos.duration,
        "start": list(config.demos.start),
        "goal": list(config.demos.goal),
        "obstacle": list(config.obstacle.position),
        "safety_radius": config.obstacle.safety_radius,
    }


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    demos, cdmp = inputs["demos"], inputs["train-cdmp"]
    dim = config.robot.dim
    t_demo = demos.array("t", (None,))
    x_demo = demos.array("x", (None, t_demo.shape[0], dim))[0]
    grid = np.linspace(t_demo[0], t_demo[-1], config.evaluate.n_samples)
    reference = resample(t_demo, x_demo, grid)
    obstacle = np.asarray(config.obstacle.position, dtype=float)

    metrics: dict[str, float] = {}
    n_steps: dict[str, int] = {}
    for name in cdmp.attrs["rollouts"].split(","):
        t = cdmp.array(f"rollouts/{name}/t", (None,))
        x = cdmp.array(f"rollouts/{name}/x", (t.shape[0], dim))
        n_steps[name] = t.shape[0]
        for key, value in path_metrics(t, x, grid, reference, x_demo[-1], obstacle).items():
            metrics[f"{key}_{name}"] = value
    rows = claim_verdicts(metrics, config.obstacle.safety_radius, grid.shape[0], n_steps)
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
            "setup": json.dumps(setup(config), sort_keys=True),
            "metric_names": json.dumps(sorted(metrics)),
        },
        files={"metrics.json": text.encode()},
        summary=together_sentence(rows),
    )
