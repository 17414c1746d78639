"""Stage train-cdmp for the arm: the fused joint trajectory as a constrained DMP (Algorithm 2).

1. The fused mean q is mapped into tanh space (22) with the URDF limits. Samples closer than
   ``train_cdmp.limit_margin`` to a limit are pulled in to that margin first, with a warning.
2. The DMP weights are fitted in xi-space.
3. It is reproduced twice: without the obstacle, and with the configured field evaluated at the
   end effector (core.cdmp documents the map from Cartesian space to xi-space).

Artifact: dmp/* (see stages.cdmp_model); reference/x (K', 3), the fused Cartesian path FK(mu)
at the rollout's instants; and for ``none`` and the field, rollouts/<name>/{t, q, qd, xi, xid, x,
xd, coupling, min_distance, limit_margin}. ``coupling`` is the term as train_cdmp.field_map makes it:
the joint-space J^+ p_x (rad) for ``joint``, the xi-space (J D)^+ p_x (1) for ``tanh``.
rollouts/none/jacobian_xi_singular_values (K', 3), m per unit xi: the singular values of the tanh
coordinates' Jacobian J D along the path without a field, largest first; attrs field_map,
map_damping (the damping its pseudo-inverse used), jacobian_xi_sv_min and _median (the smallest
singular value's minimum and median along the path).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config, lqt_bound, refuse_size, rollout_bound, steps_bound
from pipeline.config.sections import ends_clear, scene_checks
from pipeline.core import dmp as dmp_core
from pipeline.core import fields
from pipeline.core.cdmp import avoidance_rollouts, scene_rollouts
from pipeline.errors import LamicError
from pipeline.robots import control_points, make_robot
from pipeline.stages.arm import cdmp_model
from pipeline.stages.base import StageResult
from pipeline.stages.shared.scene import scene_of


def check_scene_ends(config: Config, start: np.ndarray, goal: np.ndarray, tau: float) -> None:
    """Refuse a scene whose obstacle covers the hand's start or goal, or whose path ends before the
    motion does: known only now, from FK of the fused ends and the DMP's duration tau (s)."""
    obstacles, key = list(config.scene), config.scene_key
    try:
        scene_checks(obstacles, key, 3, tau)
    except ValueError as err:
        raise LamicError(f"{config.source}: {err}") from None
    ends = [(start, 0.0, f"the hand's start {np.round(start, 3).tolist()}", "start"),
            (goal, tau, f"the hand's goal {np.round(goal, 3).tolist()}", "end")]
    collision = ends_clear(obstacles, key, ends)
    if collision:
        raise LamicError(f"{config.source}: {collision}")


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.train_cdmp
    robot = make_robot(config)
    n = robot.n_joints
    fused = inputs["fuse"]
    t = fused.array("t", (None,))
    q = fused.array("fused/mean", (t.shape[0], 2 * n))[:, :n]
    bounds = dmp_core.TanhBounds(robot.limits.lower, robot.limits.upper)

    warnings = []
    inner = np.clip(q, bounds.lower + spec.limit_margin, bounds.upper - spec.limit_margin)
    pulled = np.any(inner != q, axis=0)
    if np.any(pulled):
        names = ", ".join(name for name, p in zip(robot.joint_names, pulled) if p)
        worst = float(np.max(np.abs(inner - q)))
        warnings.append(
            f"train-cdmp: the fused trajectory comes within train_cdmp.limit_margin = {spec.limit_margin:g} rad "
            f"of a limit in {names}; pulled inside by up to {worst:.3g} rad"
        )
    model = dmp_core.fit(
        t, bounds.to_free(inner), n_basis=spec.n_basis, alpha=spec.alpha, kp=spec.kp, kv=spec.damping_gain, ridge=spec.ridge
    )
    # recorded demonstrations fix the movement's length only now: bound what later stages allocate
    joints = len(config.robot.joints)
    refuse_size(config.source, steps_bound, model.tau, spec.dt)
    refuse_size(config.source, rollout_bound, model.tau / spec.dt + 1, joints)
    refuse_size(config.source, lqt_bound, model.tau / spec.dt + 1, config.control.horizon, joints)
    n_steps = max(1, int(round(model.tau / spec.dt)))
    check_scene_ends(config, robot.fk(inner[0]), robot.fk(inner[-1]), model.tau)
    scene = scene_of(config)
    (name, params), = spec.fields.items()
    common = dict(dt=spec.dt, n_steps=n_steps, damping=spec.damping, pinv_damping=spec.map_damping(), field_map=spec.field_map)
    t_grid = np.arange(n_steps + 1) * spec.dt

    def rollout(label: str):
        """The rollout without a field, or with the configured one over the scene (the numpy
        reference path, the field at the hand and the control points)."""
        if label == "none":
            return avoidance_rollouts(model, bounds, robot.fk_jacobian_batch, None, batch=1, **common)
        if name == "fajen":
            centres, rates = scene.tracks(t_grid)
            if scene.static:
                centres, rates = centres[:1], rates[:1]
            if params.motion == "static":  # the field of each obstacle where it is now, as if it stood
                rates = np.zeros_like(rates)
            rollouts = scene_rollouts(model, bounds, robot.fk_jacobian_batch, robot.chain, points=control_points(config, robot),
                                      cutoff=params.cutoff, falloff=params.falloff, compiled=False, **common)
            return rollouts(centres[None], rates[None], scene.radii[None], np.array([params.gamma]), np.array([params.beta]))
        if not scene.static:
            raise LamicError(f"{config.source}: train_cdmp.fields.khatib: the arm's Khatib field takes static obstacles; "
                             "give fields.fajen for a moving scene")
        centres = scene.positions
        field = lambda x, xd: fields.khatib_scene(x, centres, scene.radii, params.eta, params.rho0, falloff=params.falloff)  # noqa: E731
        return avoidance_rollouts(model, bounds, robot.fk_jacobian_batch, field, batch=1, **common)

    datasets = cdmp_model.datasets(model, bounds)
    summary = {}
    for label in ("none", name):
        try:
            out, x, xd = rollout(label)
        except dmp_core.DivergenceError as err:
            shown = ", ".join(f"{k}={v:g}" for k, v in params.model_dump().items())
            raise LamicError(f"train-cdmp: the {label} rollout diverged at {err}; parameters: {shown}, kp={spec.kp:g}, dt={spec.dt:g}") from None
        distance = scene.distances(out.t, x[0]).min(axis=1)  # to any obstacle's surface, per step
        margin = np.minimum(out.q[0] - bounds.lower, bounds.upper - out.q[0]).min(axis=1)
        group = f"rollouts/{label}"
        datasets.update(
            {
                f"{group}/t": Data(out.t, "s"),
                f"{group}/q": Data(out.q[0], "rad"),
                f"{group}/qd": Data(out.qd[0], "rad/s"),
                f"{group}/xi": Data(out.xi[0], "1"),
                f"{group}/xid": Data(out.xid[0], "1/s"),
                f"{group}/x": Data(x[0], "m"),
                f"{group}/xd": Data(xd[0], "m/s"),
                f"{group}/coupling": Data(out.coupling[0], "rad" if spec.field_map == "joint" else "1"),
                f"{group}/min_distance": Data(np.float64(distance.min()), "m"),
                f"{group}/limit_margin": Data(margin, "rad"),
            }
        )
        summary[label] = (distance.min(), margin.min())
    # the tanh coordinates' Jacobian J_xi = J D along the path without a field: its smallest
    # singular value is the scale the tanh map's damping is chosen against (README, "The field map")
    q_none, xi_none = datasets["rollouts/none/q"].values, datasets["rollouts/none/xi"].values
    _, jac = robot.fk_jacobian_batch(q_none)
    singular = np.linalg.svd(jac * bounds.derivative(xi_none)[:, None, :], compute_uv=False)
    datasets["rollouts/none/jacobian_xi_singular_values"] = Data(singular, "m")
    t_out = datasets["rollouts/none/t"].values
    reference = np.stack([np.interp(t_out, t, c) for c in fused.array("fused/x", (t.shape[0], 3)).T], axis=1)
    datasets["reference/x"] = Data(reference, "m")
    q_reference = np.stack([np.interp(t_out, t, c) for c in inner.T], axis=1)
    reproduction = float(np.max(np.abs(datasets["rollouts/none/q"].values - q_reference)))
    return StageResult(
        datasets=datasets,
        attrs={
            **cdmp_model.attrs(model),
            "field": name,
            "reproduction_max_error_rad": reproduction,
            "min_distance_none": float(summary["none"][0]),
            "min_distance_field": float(summary[name][0]),
            "min_limit_margin": float(min(m for _, m in summary.values())),
            "field_map": spec.field_map,
            "map_damping": spec.map_damping(),
            "jacobian_xi_sv_min": float(singular[:, -1].min()),
            "jacobian_xi_sv_median": float(np.median(singular[:, -1])),
        },
        warnings=warnings,
        summary=(
            f"without the obstacle the CDMP reproduces the fused joints within {reproduction:.2e} rad and passes "
            f"{summary['none'][0]:.3f} m from it; with the {name} field it passes {summary[name][0]:.3f} m; "
            f"smallest joint-limit margin {min(m for _, m in summary.values()):.4f} rad"
        ),
    )
