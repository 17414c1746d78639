"""Stage train-cdmp (toy): fit the DMP of eq. (23), reproduce it without and with each field.

The DMP's demonstration is the one demonstration (the synthetic toy's, or a single recording's),
or, with several (LASA's 7, or a recording's), the GMR mean x(t) (4)-(8) of a GMM over [t, x]
(1)-(3) fitted by EM (train_cdmp.gmm, started from equal time slices: no random numbers) on their
common time grid. It is fitted in the DMP's coordinates: tanh space (22) when the robot has
limits, the coordinates themselves otherwise. Each rollout spans the demonstration's duration at
the configured integration step. A rollout that turns non-finite or leaves the demonstration's
bounding box grown by ``divergence_margin`` is an error, never a result.

With LASA or recorded demonstrations (config.ToyConfig.resolves_scene) the scene is resolved here,
the one stage that knows the path: an obstacle given by ``at`` is placed on the demonstration,
the safety radius is ``safety_radius`` times the demonstration's size (stages.shared.scene.
resolve_scene), and no obstacle may cover its start or goal or end its path before the motion does.

Artifact: ``dmp/*`` (weights, start, goal, centres, widths) and, for each rollout name in
``none`` and the configured fields, ``rollouts/<name>/{t, q, qd, xi, xid, x, xd, coupling}`` and
``rollouts/<name>/min_distance``, the closest approach to any obstacle's surface (m). With several
demonstrations also ``gmr/t`` (K,) s, ``gmr/mean`` (K, d) m and ``gmr/cov`` (K, d, d) m^2, the
GMR on the common grid, and ``gmm/{priors, means, covariances, log_likelihood}``; attributes
``gmm_converged`` and ``gmr_goal_gap`` (m, from the GMR mean's end to the mean of the
demonstrations' ends). With a resolved scene ``scene/positions`` (M, d) m (each obstacle's centre
at t = 0), ``scene/safety_radius`` m, ``scene/size`` m (the largest side of the demonstration's
bounding box) and ``scene/arc_length`` m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import GMM_BYTES, Config, check_bytes, refuse_size, steps_bound
from pipeline.config.sections import Obstacle, ends_clear, scene_checks
from pipeline.core import dmp as dmp_core
from pipeline.core.gmm import fit_gmm, gmr
from pipeline.errors import LamicError
from pipeline.stages.base import StageResult
from pipeline.core import fields
from pipeline.core.cdmp import step_index
from pipeline.stages.shared.scene import Scene, resolve_scene, scene_of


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


def demonstration(config: Config, demos: Artifact) -> tuple[np.ndarray, np.ndarray, dict[str, Data], dict, str]:
    """The DMP's demonstration: t (K,) s and q (K, d), with the GMR's datasets, attributes and
    summary when there are several demonstrations (none for one)."""
    t = demos.array("t", (None,))
    q = demos.array("q", (None, t.shape[0], config.robot.dim))
    if q.shape[0] == 1:
        return t, q[0], {}, {}, ""
    spec = config.train_cdmp.gmm
    m, k, d = q.shape
    samples = np.concatenate([np.broadcast_to(t, (m, k))[..., None], q], axis=2).reshape(m * k, 1 + d)
    refuse_size(config.source, check_bytes, f"train_cdmp.gmm.components: EM of {spec.components} components on {m * k:,} "
                f"samples in {1 + d} dimensions", GMM_BYTES * m * k * spec.components * (1 + d),
                "lower train_cdmp.gmm.components, or raise demos.dt")
    try:
        # equal time slices start EM, so no random number is drawn: the generator only fills the
        # argument (fit_gmm re-seeds a collapsed component from the worst-explained samples)
        gmm = fit_gmm(samples, spec.components, rng=np.random.default_rng(0), max_iter=spec.max_iter, tol=spec.tol,
                      reg_covar=spec.reg_covar, init="time")
    except ValueError as err:
        raise LamicError(f"train-cdmp: the GMM over [t, x] of the {m} demonstrations in {demos.path} "
                         f"(train_cdmp.gmm.components = {spec.components}): {err}") from None
    mean, cov = gmr(gmm, t)
    gap = float(np.linalg.norm(mean[-1] - q[:, -1].mean(axis=0)))
    datasets = {
        "gmr/t": Data(t, "s"),
        "gmr/mean": Data(mean, "m"),
        "gmr/cov": Data(cov, "m^2"),
        "gmm/priors": Data(gmm.priors, "1"),
        "gmm/means": Data(gmm.means, "s | m"),
        "gmm/covariances": Data(gmm.covariances, "products of the means' units"),
        "gmm/log_likelihood": Data(gmm.log_likelihood, "nat per sample"),
    }
    attrs = {"gmm_converged": bool(gmm.converged), "gmr_goal_gap": gap}
    state = "converged" if gmm.converged else "hit train_cdmp.gmm.max_iter"
    summary = (f"the GMR mean of {m} demonstrations ({spec.components} components, {gmm.log_likelihood.size} EM iterations, "
               f"{state}); it ends {gap:.3g} m from their mean end")
    return t, mean, datasets, attrs, summary


def _resolved(config: Config, q: np.ndarray, tau: float) -> tuple[Scene, dict[str, Data], str]:
    """The scene on the demonstration q (K, d) (stages.shared.scene.resolve_scene), refused where an
    obstacle covers its start or goal or a path ends before it does; its datasets and words."""
    try:
        scene, size, length = resolve_scene(config, q)
    except ValueError as err:
        raise LamicError(f"{config.source}: obstacle.at: {err}") from None
    obstacles, key = [], config.scene_key
    for i, obstacle in enumerate(config.scene):
        update = {"safety_radius": scene.safety}
        if getattr(obstacle, "on_path", False):
            update["position"] = scene.positions[i].tolist()
        obstacles.append(Obstacle.model_construct(**{**{name: getattr(obstacle, name) for name in Obstacle.model_fields}, **update}))
    try:
        scene_checks(obstacles, key, config.robot.dim, tau)
    except ValueError as err:
        raise LamicError(f"{config.source}: {err}") from None
    point = lambda p: "(" + ", ".join(f"{c:.3g}" for c in p) + ")"  # noqa: E731
    ends = [(q[0], 0.0, f"the demonstration's start {point(q[0])}", "start"),
            (q[-1], tau, f"the demonstration's goal {point(q[-1])}", "end")]
    collision = ends_clear(obstacles, key, ends)
    if collision:
        placed = [f"{key}{'' if key == 'obstacle' else f'.{i}'} stands at {point(scene.positions[i])} by at = {o.at:g}, "
                  f"offset = {o.offset:g} m" for i, o in enumerate(config.scene) if getattr(o, "on_path", False)]
        raise LamicError(f"{config.source}: {collision}" + (f" ({'; '.join(placed)})" if placed else ""))
    datasets = {
        "scene/positions": Data(scene.positions, "m"),
        "scene/safety_radius": Data(np.float64(scene.safety), "m"),
        "scene/size": Data(np.float64(size), "m"),
        "scene/arc_length": Data(np.float64(length), "m"),
    }
    words = (f"obstacle{'s' * (scene.size > 1)} at {', '.join(point(p) for p in scene.positions)}; safety radius "
             f"{scene.safety:.3g} m ({config.safety_radius:g} of the demonstration's size, {size:.3g} m)")
    return scene, datasets, words


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.train_cdmp
    demos = inputs["demos"]
    t, q, gmr_data, gmr_attrs, summary = demonstration(config, demos)
    resolves = getattr(config, "resolves_scene", False)
    if resolves:  # a recording's duration is known only now
        refuse_size(config.source, steps_bound, float(t[-1] - t[0]), spec.dt)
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
    scene_data, words = {}, ""
    if resolves:
        scene, scene_data, words = _resolved(config, q, model.tau)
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
    datasets.update(gmr_data)
    datasets.update(scene_data)
    return StageResult(
        datasets=datasets,
        attrs={"tau": model.tau, "rollouts": ",".join(name for name, _, _ in runs), **gmr_attrs},
        summary="; ".join(part for part in (summary, words) if part),
    )
