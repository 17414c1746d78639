"""Stage control: minimal intervention control of the arm along its avoidance trajectory.

The reference mu_t = [q, qd] is the CDMP avoidance trajectory (control.track). The precision Q_t is
the inverse of the fused covariance (11), interpolated to the reference's instants and
regularised. core.mic computes the receding-horizon LQT gains for every step; the closed loop
is simulated from the reference's first state. The equivalent impedance is read off the gains:
stiffness = -K_t[:, q] and damping = -K_t[:, qd], per joint on the diagonal.

The disturbance experiment repeats the run with one push at each configured time and records the
largest deviation that follows, beside the demonstrations' variance at that time: minimal
intervention means larger deviations where the demonstrations vary more.

Artifact: t (T,); reference (T, 2n); states (T, 2n); commands (T-1, n) rad/s^2; gains (T, n, 2n);
stiffness, damping (T, n); x (T, 3) the executed end-effector path; variance (T,) the trace of the
fused position covariance, rad^2; pushes/{time, deviation, variance} per push.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.core import mic
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult


def reference_trajectory(config: Config, cdmp: Artifact, crkr: Artifact, n: int) -> tuple[np.ndarray, np.ndarray, str]:
    """The times (T,), the reference [q, qd] (T, 2n) and a description of where it came from."""
    t = cdmp.array("rollouts/none/t", (None,))
    steps = t.shape[0]
    if config.control.track == "configured":
        field = cdmp.attrs["field"]
        q = cdmp.array(f"rollouts/{field}/q", (steps, n))
        qd = cdmp.array(f"rollouts/{field}/qd", (steps, n))
        return t, np.concatenate([q, qd], axis=1), f"train-cdmp's {field} rollout"
    cost = crkr.array("greedy/cost", (None,))
    run = int(np.argsort(cost)[len(cost) // 2])
    q = crkr.array("greedy/q", (cost.shape[0], steps, n))[run]
    qd = crkr.array("greedy/qd", (cost.shape[0], steps, n))[run]
    return t, np.concatenate([q, qd], axis=1), f"the learned field's rollout (learn-hyper run {run}, the median)"


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.control
    robot = make_robot(config)
    n = robot.n_joints
    fused = inputs["fuse"]
    t, reference, source = reference_trajectory(config, inputs["train-cdmp"], inputs["learn-hyper"], n)
    t_fused = fused.array("t", (None,))
    cov = fused.array("fused/cov", (t_fused.shape[0], 2 * n, 2 * n))
    # Entrywise linear interpolation: a convex combination of covariances is a covariance.
    flat = cov.reshape(t_fused.shape[0], -1)
    cov_t = np.stack([np.interp(t, t_fused, flat[:, j]) for j in range(flat.shape[1])], axis=1).reshape(-1, 2 * n, 2 * n)
    precision = np.linalg.inv(cov_t + spec.regularisation * np.eye(2 * n))
    dt = float(t[1] - t[0])
    a, b = mic.double_integrator(n, dt)
    gain, feedforward = mic.lqt_gains(
        reference, precision, a, b, horizon=spec.horizon, control_weight=spec.control_weight * np.eye(n)
    )
    states, commands = mic.simulate(reference[0], gain, feedforward, a, b)
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(commands))):
        raise LamicError(f"control: the closed loop diverged; raise control.regularisation (now {spec.regularisation:g})")
    variance = np.trace(cov_t[:, :n, :n], axis1=1, axis2=2)

    steps_window = max(1, int(round(spec.push_window / dt)))
    push_steps = [int(round(p / dt)) for p in spec.push_times]
    if max(push_steps) + 1 >= t.shape[0]:
        raise LamicError(f"{config.source}: control.push_times: {max(spec.push_times):g} s is past the movement's end at {t[-1]:g} s")
    impulse = np.r_[np.zeros(n), np.full(n, spec.push_speed)]
    deviation = []
    for k in push_steps:
        pushed, _ = mic.simulate(reference[0], gain, feedforward, a, b, pushes={k: impulse})
        gap = np.linalg.norm(pushed[k : k + steps_window, :n] - states[k : k + steps_window, :n], axis=1)
        deviation.append(gap.max())
    deviation = np.asarray(deviation)
    push_variance = variance[push_steps]
    correlation = float(spearmanr(push_variance, deviation).statistic)

    stiffness = -np.diagonal(gain[:, :, :n], axis1=1, axis2=2)
    damping = -np.diagonal(gain[:, :, n:], axis1=1, axis2=2)
    x = robot.fk(states[:, :n])
    tracking = float(np.sqrt(np.mean((states[:, :n] - reference[:, :n]) ** 2)))
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "reference": Data(reference, "rad | rad/s"),
            "states": Data(states, "rad | rad/s"),
            "commands": Data(commands, "rad/s^2"),
            "gains": Data(gain, "1/s^2 | 1/s"),
            "stiffness": Data(stiffness, "1/s^2"),
            "damping": Data(damping, "1/s"),
            "x": Data(x, "m"),
            "variance": Data(variance, "rad^2"),
            "pushes/time": Data(np.asarray(spec.push_times, dtype=float), "s"),
            "pushes/deviation": Data(deviation, "rad"),
            "pushes/variance": Data(push_variance, "rad^2"),
        },
        attrs={"reference_source": source, "tracking_rmse": tracking, "push_spearman": correlation},
        summary=(
            f"tracks {source} with RMSE {tracking:.2e} rad; stiffness {stiffness.min():.3g}-{stiffness.max():.3g} 1/s^2; "
            f"push deviation against demonstration variance: Spearman {correlation:+.2f} over {len(push_steps)} pushes"
        ),
    )
