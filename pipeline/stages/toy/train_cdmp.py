"""Stage train-cdmp (toy): fit the DMP of eq. (23), reproduce it without and with each field.

The demonstration (the first, for the toy's single one) is fitted in the DMP's coordinates: tanh
space (22) when the robot has limits, the coordinates themselves otherwise. Each rollout spans the
demonstration's duration at the configured integration step. A rollout that turns non-finite or
leaves the demonstration's bounding box grown by ``divergence_margin`` is an error, never a result.

Artifact: ``dmp/*`` (weights, start, goal, centres, widths) and, for each rollout name in
``none`` and the configured fields, ``rollouts/<name>/{t, q, qd, xi, xid, x, xd, coupling}`` and
``rollouts/<name>/min_distance``, the closest approach to any obstacle's surface (m).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core import dmp as dmp_core
from pipeline.errors import LamicError
from pipeline.stages.base import StageResult
from pipeline.core import fields
from pipeline.core.cdmp import step_index
from pipeline.stages.shared.scene import Scene, scene_of


def field_coupling(name: str, params, scene: Scene, dt: float, n_steps: int):
    """The coupling term p(t, x, xd) of one field of a scene, for core.dmp.rollout on positions x
    (..., d) m and velocities xd (..., d) m/s; the obstacles move on the rollout's own grid k dt."""
    centres, rates = scene.tracks(np.arange(n_steps + 1) * dt)
    falloff = getattr(params, "falloff", 0.0)
    if getattr(params, "motion", "relative") == "static":  # the field of each obstacle where it is now, as if it stood
        rates = np.zeros_like(rates)
    if name == "khatib":
        return lambda t, x, xd: fields.khatib_scene(x, centres[step_index(t, dt)], scene.radii, params.eta, params.rho0,
                                                     falloff=falloff)
    return lambda t, x, xd: fields.fajen_scene(x, xd, centres[step_index(t, dt)], rates[step_index(t, dt)], scene.radii,
                                               params.gamma, params.beta, falloff=falloff, cutoff=params.cutoff)


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.train_cdmp
    demos = inputs["demos"]
    t = demos.array("t", (None,))
    q = demos.array("q", (None, t.shape[0], config.robot.dim))[0]
    scene = scene_of(config)

    bounds = None
    y = q
    if config.robot.lower is not None:
        bounds = dmp_core.TanhBounds(np.asarray(config.robot.lower), np.asarray(config.robot.upper))
        try:
            y = bounds.to_free(q)
        except ValueError:
            raise LamicError(
                f"{demos.path}: the demonstration touches or leaves robot.lower/robot.upper; "
                "the limits must enclose it strictly"
            ) from None
    try:
        model = dmp_core.fit(
            t, y, n_basis=spec.n_basis, alpha=spec.alpha, kp=spec.kp, kv=spec.damping_gain, ridge=spec.ridge
        )
    except ValueError as err:
        raise LamicError(f"{demos.path}: cannot fit a DMP: {err}") from None

    n_steps = max(1, int(round(model.tau / spec.dt)))
    box = (q.min(axis=0) - spec.divergence_margin, q.max(axis=0) + spec.divergence_margin)
    datasets = {
        "dmp/weights": Data(model.weights, "1"),
        "dmp/start": Data(model.start, "1"),
        "dmp/goal": Data(model.goal, "1"),
        "dmp/centres": Data(model.centres, "1"),
        "dmp/widths": Data(model.widths, "1"),
    }
    runs = [("none", None, None)] + [(n, p, field_coupling(n, p, scene, spec.dt, n_steps)) for n, p in spec.fields.items()]
    for name, params, coupling in runs:
        try:
            out = dmp_core.rollout(
                model, dt=spec.dt, n_steps=n_steps, coupling=coupling, bounds=bounds, damping=spec.damping, box=box
            )
        except dmp_core.DivergenceError as err:
            shown = "" if params is None else ", ".join(f"{k}={v:g}" for k, v in params.model_dump().items())
            raise LamicError(
                f"train-cdmp: the {name} rollout diverged at {err}; parameters: {shown or 'no field'}, "
                f"kp={spec.kp:g}, kv={spec.damping_gain:g}, dt={spec.dt:g}"
            ) from None
        x = out.q[0]
        dist = scene.distances(out.t, x).min()
        group = f"rollouts/{name}"
        datasets.update(
            {
                f"{group}/t": Data(out.t, "s"),
                f"{group}/q": Data(x, "m"),
                f"{group}/qd": Data(out.qd[0], "m/s"),
                f"{group}/xi": Data(out.xi[0], "1"),
                f"{group}/xid": Data(out.xid[0], "1/s"),
                f"{group}/x": Data(x, "m"),
                f"{group}/xd": Data(out.qd[0], "m/s"),
                f"{group}/coupling": Data(out.coupling[0], "m"),
                f"{group}/min_distance": Data(np.float64(dist), "m"),
            }
        )
    return StageResult(
        datasets=datasets,
        attrs={"tau": model.tau, "rollouts": ",".join(name for name, _, _ in runs)},
    )
