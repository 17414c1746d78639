"""Stage scan (toy): Table 1's two claims over a grid of demonstrations, bump x duration.

For every bump height b of ``scan.bumps`` and every duration T of ``scan.durations``, the toy
demonstration of config.ToyDemos with that b and T (start, goal and dt as configured) is fitted
and reproduced with each configured field exactly as train-cdmp and evaluate do for one: the same
DMP, integration step, bounds, divergence box, resampling and metrics. The only change is that
the demonstrations of one duration are fitted and integrated together, as the 2 B coordinates of
one DMP whose coupling term is evaluated per demonstration (the coordinates of (23) are
independent but for the coupling), so a scan costs one rollout per duration and field.

A batch that fails (a demonstration on a robot limit, or a diverging rollout) is redone one
demonstration at a time, and the demonstrations that fail alone are marked invalid.

Artifact: ``bumps`` (B,) m and ``durations`` (T,) s; ``grids/<metric>_<field>`` (B, T) for
rmse (m), procrustes (1) and min_obstacle_distance (m); ``grids/ratio_procrustes`` and
``grids/ratio_rmse`` (B, T), the claims' ratios of stages.evaluate; ``valid`` (B, T), 1 where
every field's rollout succeeded. Invalid cells hold 0 in every grid.

The scan varies the synthetic toy path; LASA and recorded demonstrations have no bump or duration
to vary. For them the artifact holds no grid, only the attributes ``applicable`` (False) and
``reason``, and the report leaves the scan's section out, saying why.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core import demos as demos_core
from pipeline.core import dmp as dmp_core
from pipeline.stages.base import StageResult
from pipeline.stages.toy.evaluate import path_metrics, resample
from pipeline.verdicts.table1 import MAGNITUDE_RATIO, claim_ratios
from pipeline.stages.shared.scene import scene_of
from pipeline.stages.toy.train_cdmp import field_coupling

METRICS = ("rmse", "procrustes", "min_obstacle_distance")
UNITS = {"rmse": "m", "procrustes": "1", "min_obstacle_distance": "m"}


def _batched(coupling, n_cells: int, dim: int):
    """A coupling over one DMP of n_cells * dim coordinates, evaluated per demonstration."""

    def p(t, q, qd):
        return coupling(t, q.reshape(n_cells, dim), qd.reshape(n_cells, dim)).reshape(1, n_cells * dim)

    return p


def _cells(config: Config, bumps: list[float], duration: float) -> list[dict[str, float]]:
    """The metrics of every field for the demonstrations (bumps, duration), in one batch."""
    demos, spec = config.demos, config.train_cdmp
    dim = config.robot.dim
    n = len(bumps)
    n_samples = int(round(duration / demos.dt)) + 1
    paths = [demos_core.toy_path(demos.start, demos.goal, b, duration, n_samples) for b in bumps]
    t = paths[0][0]
    x = np.concatenate([p[1] for p in paths], axis=1)  # (K, n * dim)
    scene = scene_of(config)
    bounds, y = None, x
    if config.robot.lower is not None:
        bounds = dmp_core.TanhBounds(np.tile(config.robot.lower, n), np.tile(config.robot.upper, n))
        y = bounds.to_free(x)  # ValueError on a limit
    model = dmp_core.fit(t, y, n_basis=spec.n_basis, alpha=spec.alpha, kp=spec.kp, kv=spec.damping_gain, ridge=spec.ridge)
    n_steps = max(1, int(round(model.tau / spec.dt)))
    box = (x.min(axis=0) - spec.divergence_margin, x.max(axis=0) + spec.divergence_margin)
    grid = np.linspace(t[0], t[-1], config.evaluate.n_samples)
    references = [resample(t, p[1], grid) for p in paths]
    out: list[dict[str, float]] = [{} for _ in bumps]
    for name, params in config.train_cdmp.fields.items():
        coupling = _batched(field_coupling(name, params, scene, spec.dt, n_steps), n, dim)
        roll = dmp_core.rollout(model, dt=spec.dt, n_steps=n_steps, coupling=coupling, bounds=bounds, damping=spec.damping, box=box)
        for i in range(n):
            xi = roll.q[0][:, i * dim : (i + 1) * dim]
            found = path_metrics(roll.t, xi, grid, references[i], paths[i][1][-1], scene)
            out[i].update({f"{key}_{name}": found[key] for key in METRICS})
    return out


def not_applicable(config: Config) -> str:
    """Why the scan does not apply to this config's demonstrations (one sentence)."""
    what = "a LASA shape's human demonstrations" if config.demos.kind == "lasa" else "recorded demonstrations"
    return (f"The scan judges the claims over the bump and duration of the toy's synthetic path (demos.kind toy); "
            f"this run learns from {what} (demos.kind {config.demos.kind}), which have neither, so it has no scan.")


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    if not config.synthetic:
        reason = not_applicable(config)
        return StageResult(datasets={}, attrs={"applicable": False, "reason": reason}, summary=f"not applicable: {reason}")
    bumps, durations = list(config.scan.bumps), list(config.scan.durations)
    fields = [name for name, _ in config.train_cdmp.fields.items()]
    keys = [f"{m}_{f}" for m in METRICS for f in fields]
    shape = (len(bumps), len(durations))
    grids = {key: np.zeros(shape) for key in keys}
    valid = np.zeros(shape, dtype=np.uint8)
    for j, duration in enumerate(durations):
        try:
            batches = [(list(range(len(bumps))), _cells(config, bumps, duration))]
        except (ValueError, dmp_core.DivergenceError):
            batches = []
            for i, b in enumerate(bumps):
                try:
                    batches.append(([i], _cells(config, [b], duration)))
                except (ValueError, dmp_core.DivergenceError):
                    pass
        for rows, found in batches:
            for i, cell in zip(rows, found):
                valid[i, j] = 1
                for key in keys:
                    grids[key][i, j] = cell[key]
    ratios = {"procrustes": np.zeros(shape), "rmse": np.zeros(shape)}
    for i, j in zip(*np.nonzero(valid)):
        for key, value in claim_ratios({k: grids[k][i, j] for k in keys}).items():
            ratios[key][i, j] = value if np.isfinite(value) else 0.0
    datasets = {
        "bumps": Data(np.asarray(bumps, dtype=float), "m"),
        "durations": Data(np.asarray(durations, dtype=float), "s"),
        "valid": Data(valid, "1"),
        **{f"grids/{key}": Data(value, UNITS[key.rsplit("_", 1)[0]]) for key, value in grids.items()},
        **{f"grids/ratio_{key}": Data(value, "1") for key, value in ratios.items()},
    }
    ok = valid.astype(bool)
    a, b = (ratios["procrustes"] > 1) & ok, (ratios["rmse"] > 1) & ok
    mag = a & b & (ratios["procrustes"] >= MAGNITUDE_RATIO["procrustes"]) & (ratios["rmse"] >= MAGNITUDE_RATIO["rmse"])
    summary = (
        f"{ok.sum()} demonstrations: (a) holds in {a.sum()}, (b) in {b.sum()}, both in {(a & b).sum()}, "
        f"both at the paper's magnitudes in {mag.sum()}"
    )
    warnings = [] if ok.all() else [f"scan: {int((~ok).sum())} of {ok.size} demonstrations failed (limits or divergence); marked invalid"]
    return StageResult(
        datasets=datasets,
        attrs={"magnitude_ratio": json.dumps(MAGNITUDE_RATIO, sort_keys=True)},
        summary=summary,
        warnings=warnings,
    )
