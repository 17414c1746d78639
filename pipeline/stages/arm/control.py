"""Stage control: minimal intervention control of the arm along its avoidance trajectory, in two
readings of the precision.

The reference mu_t = [q, qd] is the CDMP avoidance trajectory (control.track), and core.mic
computes the receding-horizon LQT gains (26)-(31) of the joint double integrator (27) on it, in
two readings of Q_t, each with its own R = control_weight I:

* ``full``: eq. (26) as printed, Q_t = (Sigma_t + regularisation I)^-1 of the fused [q, qd]
  covariance (11), interpolated to the reference's instants;
* ``position``: the form of Calinon et al. (2014), Q_t = blockdiag(Sigma_qq^-1, velocity_weight I).

Both are simulated from the reference's first state. The reading control.precision names is the
executed motion evaluate scores; it is also written under the top-level names.

**The end of the motion, and the fix: the reference is made a trajectory of (27).** Issue 10 saw
the executed hand end 22 mm from the goal and the joint error grow to 0.065 rad at rest. The CDMP
integrates its own system in tanh space, so its (q, qd) samples are not a trajectory of the double
integrator: its qd differs from the forward difference (q_{t+1} - q_t)/dt that (27) needs by up to
0.079 rad/s on the shipped run (of 0.45 rad/s at most), and it is 0.021 rad/s, not 0, at t = T,
while the windows past the end repeat that last sample as if the arm could stay at q_T and move.
Asked for positions and velocities that no motion has, the full reading, which weighs velocity
errors as heavily as position ones (median eigenvalues of its blocks 3.4e4 s^2/rad^2 and 1.6e4
1/rad^2), settles on a compromise that drifts: on the shipped run (R = 1e-2, the CDMP's qd) the
joint error stays near 1e-3 rad for 1.6 s, then grows to 0.042 rad at t = T, and the hand stops
10.8 mm from the demonstrated goal (issue 10's 22 mm and 0.065 rad were on an earlier learned
rollout). The q-qd cross-covariance makes it worse (without the cross-terms: 0.013 rad and 3.3
mm). Ruled out: the reference's own end (its hand is 0.5 mm from the demonstrated goal although
the phase ends at exp(-alpha)), and the padding alone (holding q_T at rest past the end still
leaves 0.042 rad). The fix touches only the velocities: the reference keeps the CDMP's positions
and takes qd_t = (q_{t+1} - q_t)/dt, with qd_T = 0 (core.mic.consistent_reference). With it the
full reading tracks to 5e-6 rad at the end and its hand ends where the reference's does, 0.5 mm
from the demonstrated goal. The largest change of the velocities is stored as
``reference_velocity_change``.

**Why the full reading is unstable.** Its q-qd cross-covariance (correlations up to 0.91 in the
fused model) lets the cost accept a position error dq that comes with the "expected" velocity
error Sigma_vq Sigma_qq^-1 dq (the conditional mean of dqd given dq), a mode that grows at the
rate of that regression's largest eigenvalue (0.6-2.4 1/s): the per-step spectral radius of
A + B K_t follows 1 + dt times it (correlation 0.94 over the steps), is 1.054 at its largest and
above 1 at every step of the shipped run, and |Phi(T, 0)| = 30 over the
movement, so a 0.2 rad/s push at t = 0 still leaves 0.19 rad at t = T (the position reading: 3e-14
rad). The pushes' 0.6 s window sees only the start of it.

The impedance is read off the gains, u_t = K_t tau_t + k_t: stiffness -K_t[:, q] and damping
-K_t[:, qd], as diagonals and as the eigenvalues of their symmetric parts; and the closed loop's
spectral radius of A + B K_t per step, a step above 1 flagged.

The push experiment (control.pushes instants evenly over [0, T - push_window]): at each, a
joint-velocity impulse of push_speed along the largest- and one along the smallest-variance
eigenvector of Sigma_qq(t); the deviation is the mean joint-position deviation norm over the
push_window s that follow. The loop is affine, so the deviations come from the closed-loop
matrices alone (core.mic.push_response), all pushes at once. Statistics (core.stats): direction =
the share of instants where the high-variance push deviates more, and the median ratio high/low;
time = Spearman of deviation against the variance along the push over all 2 x pushes pushes. The
three statistics and the largest spectral radius are recomputed for each R of control.sensitivity.

The scale of R: for each reading, ``<reading>_r_ratio`` = R / (median(Q) dt^2), the median over
the positive eigenvalues of every Q_t (issue 10's scale; for position rows it carries s^2, see
core.mic.control_scale), and ``<reading>_r_ratio_exact`` = R / the median eigenvalue of the first
command's block of S_u^T Qbar S_u, the term R competes with in (31), dimensionless.

Artifact (T steps, n joints, P = control.pushes, S = len(control.sensitivity)):

* t (T,) s; reference (T, 2n) the [q, qd] tracked; reference_cdmp_qd (T, n) the CDMP's own qd;
  variance (T,) the trace of Sigma_qq, rad^2;
* for <r> in full, position: <r>/states (T, 2n), <r>/commands (T-1, n) rad/s^2, <r>/gains
  (T, n, 2n), <r>/feedforward (T, n), <r>/stiffness, <r>/damping (T, n) the diagonals,
  <r>/stiffness_eigenvalues, <r>/damping_eigenvalues (T, n), <r>/spectral_radius (T,),
  <r>/x (T, 3) the executed hand path, <r>/pushes/deviation_high, <r>/pushes/deviation_low (P,)
  rad, <r>/pushes/deviation (2P,) (high then low);
* pushes/time, pushes/step (P,), pushes/variance_high, pushes/variance_low (P,) rad^2,
  pushes/direction_high, pushes/direction_low (P, n), pushes/variance (2P,);
* sensitivity/R (S,); sensitivity/<r>/{ratio, share, spearman, spectral_radius, r_ratio} (S,);
* the executed reading at the top level: states, commands, gains, stiffness, damping, x,
  pushes/deviation;
* attrs: precision, reference_source, reference_velocity_change, tracking_rmse, push_spearman
  (of the executed reading), per reading <r>_control_weight, <r>_median_precision_dt2,
  <r>_r_ratio, <r>_r_ratio_exact, <r>_tracking_rmse, <r>_final_joint_error,
  <r>_final_hand_error, <r>_spectral_radius_max, <r>_unstable_steps, <r>_final_transition_norm,
  <r>_push_share,
  <r>_push_median_ratio, <r>_push_spearman; ``verdicts`` (JSON list of Verdict.to_json()) and
  ``metrics`` (JSON {name: [value, unit]}, for evaluate).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import verdicts
from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core import mic, stats
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult
from pipeline.stages.shared.scene import scene_of

READINGS = ("full", "position")


def reference_trajectory(config: Config, cdmp: Artifact, crkr: Artifact, n: int) -> tuple[np.ndarray, np.ndarray, str]:
    """The times (T,), the CDMP's [q, qd] (T, 2n) and a description of where it came from."""
    t = cdmp.array("rollouts/none/t", (None,))
    steps = t.shape[0]
    if config.control.track == "configured":
        field = cdmp.attrs["field"]
        q = cdmp.array(f"rollouts/{field}/q", (steps, n))
        qd = cdmp.array(f"rollouts/{field}/qd", (steps, n))
        return t, np.concatenate([q, qd], axis=1), f"train-cdmp's {field} rollout"
    runs = crkr.array("greedy/cost", (None,)).shape[0]
    run = int(crkr.attrs["median_run"])  # learn-hyper's, stored once
    q = crkr.array("greedy/q", (runs, steps, n))[run]
    qd = crkr.array("greedy/qd", (runs, steps, n))[run]
    return t, np.concatenate([q, qd], axis=1), f"the learned field's rollout (learn-hyper run {run}, the median)"


def weighting_references(crkr: Artifact, steps: int, n: int) -> dict[str, np.ndarray]:
    """Each CrKR weighting's learned rollout (the greedy policy of its median-cost run), [q, qd]
    (T, 2n), by weighting (learn-hyper learns under both, core.learning.WEIGHTS)."""
    by_weights = json.loads(crkr.attrs["by_weights"])
    out = {}
    for w, summary in by_weights.items():
        runs = crkr.array(f"weights/{w}/greedy/cost", (None,)).shape[0]
        run = int(summary["median_run"])
        q = crkr.array(f"weights/{w}/greedy/q", (runs, steps, n))[run]
        qd = crkr.array(f"weights/{w}/greedy/qd", (runs, steps, n))[run]
        out[w] = np.concatenate([q, qd], axis=1)
    return out


def precisions(spec, cov: np.ndarray) -> dict[str, tuple[np.ndarray, float]]:
    """Q_t (T, 2n, 2n) and the scalar R of each reading."""
    return {
        "full": (mic.full_precision(cov, spec.regularisation), spec.full.control_weight),
        "position": (
            mic.position_precision(cov, spec.regularisation, spec.position.velocity_weight),
            spec.position.control_weight,
        ),
    }


def push_plan(t: np.ndarray, cov_qq: np.ndarray, spec) -> dict[str, np.ndarray]:
    """The push instants and directions: ``spec.pushes`` instants evenly over [0, T - window]."""
    dt = float(t[1] - t[0])
    window = max(1, int(round(spec.push_window / dt)))
    last = t.shape[0] - 1 - window
    if last < 0:
        raise LamicError(f"control.push_window: {spec.push_window:g} s is longer than the movement ({t[-1]:g} s)")
    steps = np.round(np.linspace(0, last, spec.pushes)).astype(int)
    values, vectors = np.linalg.eigh(cov_qq[steps])
    return {
        "window": window,
        "step": steps,
        "time": t[steps],
        "variance_high": values[:, -1],
        "variance_low": values[:, 0],
        "direction_high": vectors[:, :, -1],
        "direction_low": vectors[:, :, 0],
    }


def push_statistics(gain: np.ndarray, a: np.ndarray, b: np.ndarray, plan: dict, speed: float) -> dict:
    """Deviations of both pushes at every instant, and the direction and time statistics."""
    n = b.shape[1]
    count = plan["step"].shape[0]
    directions = np.concatenate([plan["direction_high"], plan["direction_low"]])
    jumps = np.concatenate([np.zeros_like(directions), speed * directions], axis=1)
    gap = mic.push_response(gain, a, b, np.r_[plan["step"], plan["step"]], jumps, plan["window"])
    deviation = np.linalg.norm(gap[:, :, :n], axis=2).mean(axis=1)
    high, low = deviation[:count], deviation[count:]
    share, pairs = stats.paired_share(high, low)
    variance = np.r_[plan["variance_high"], plan["variance_low"]]
    return {
        "deviation": deviation,
        "high": high,
        "low": low,
        "share": share,
        "pairs": pairs,
        "ratio": stats.median_ratio(high, low),
        "spearman": stats.spearman(deviation, variance),
    }


def verdict_rows(reading: str, pushes: dict, radius: np.ndarray) -> list[verdicts.Verdict]:
    """The minimal-intervention claims and the stability of one reading, as verdict rows."""
    claim = f"minimal intervention ({reading} reading): pushes along high-variance directions deviate more"
    count = pushes["pairs"]
    return [
        verdicts.judge(claim, "share of instants where the high-variance push deviates more",
                       pushes["share"], ">=", verdicts.MIC_SHARE, count, min_n=verdicts.MIC_MIN_INSTANTS),
        verdicts.judge(claim, "median over instants of deviation (high) / deviation (low)",
                       pushes["ratio"], ">=", verdicts.MIC_RATIO, count, min_n=verdicts.MIC_MIN_INSTANTS),
        verdicts.judge(f"minimal intervention ({reading} reading): deviation grows with the demonstrations' variance",
                       "Spearman of deviation against the variance along the push, all pushes",
                       pushes["spearman"], ">=", verdicts.MIC_SPEARMAN, 2 * count, min_n=verdicts.MIC_MIN_PUSHES),
        verdicts.judge(f"the closed loop ({reading} reading) is stable at every step",
                       "largest per-step spectral radius of A + B K_t",
                       float(radius.max()), "<=", verdicts.SPECTRAL_RADIUS, radius.shape[0]),
    ]


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.control
    robot = make_robot(config)
    n = robot.n_joints
    fused = inputs["fuse"]
    t, cdmp_reference, source = reference_trajectory(config, inputs["train-cdmp"], inputs["learn-hyper"], n)
    dt = float(t[1] - t[0])
    reference = mic.consistent_reference(cdmp_reference[:, :n], dt)
    velocity_change = float(np.max(np.abs(reference[:, n:] - cdmp_reference[:, n:])))
    t_fused = fused.array("t", (None,))
    cov = fused.array("fused/cov", (t_fused.shape[0], 2 * n, 2 * n))
    # Entrywise linear interpolation: a convex combination of covariances is a covariance.
    flat = cov.reshape(t_fused.shape[0], -1)
    cov_t = np.stack([np.interp(t, t_fused, flat[:, j]) for j in range(flat.shape[1])], axis=1).reshape(-1, 2 * n, 2 * n)
    variance = np.trace(cov_t[:, :n, :n], axis1=1, axis2=2)
    a, b = mic.double_integrator(n, dt)
    plan = push_plan(t, cov_t[:, :n, :n], spec)
    hand_reference = robot.fk(reference[-1:, :n])[0]

    datasets: dict[str, Data] = {
        "t": Data(t, "s"),
        "reference": Data(reference, "rad | rad/s"),
        "reference_cdmp_qd": Data(cdmp_reference[:, n:], "rad/s"),
        "variance": Data(variance, "rad^2"),
        "pushes/time": Data(plan["time"], "s"),
        "pushes/step": Data(plan["step"], "1"),
        "pushes/variance_high": Data(plan["variance_high"], "rad^2"),
        "pushes/variance_low": Data(plan["variance_low"], "rad^2"),
        "pushes/direction_high": Data(plan["direction_high"], "1"),
        "pushes/direction_low": Data(plan["direction_low"], "1"),
        "pushes/variance": Data(np.r_[plan["variance_high"], plan["variance_low"]], "rad^2"),
        "sensitivity/R": Data(np.asarray(spec.sensitivity, dtype=float), "s^4/rad^2"),
    }
    attrs: dict = {"precision": spec.precision, "reference_source": source, "reference_velocity_change": velocity_change}
    metrics: dict[str, list] = {}
    rows: list[verdicts.Verdict] = []
    parts = []
    for reading, (precision, weight) in precisions(spec, cov_t).items():
        gain, feedforward = mic.lqt_gains(reference, precision, a, b, horizon=spec.horizon, control_weight=weight * np.eye(n))
        states, commands = mic.simulate(reference[0], gain, feedforward, a, b)
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(commands))):
            raise LamicError(f"control: the {reading} reading's closed loop diverged; raise control.regularisation (now {spec.regularisation:g})")
        impedance = mic.impedance(gain)
        radius = mic.spectral_radius(gain, a, b)
        growth = mic.transition_norm(gain, a, b)
        pushes = push_statistics(gain, a, b, plan, spec.push_speed)
        simple, exact = mic.control_scale(precision, a, b, spec.horizon)
        x = robot.fk(states[:, :n])
        scale = float(np.median(simple))
        summary = {
            "control_weight": weight,
            "median_precision_dt2": scale,
            "r_ratio": weight / scale,
            "r_ratio_exact": weight / float(np.median(exact)),
            "tracking_rmse": float(np.sqrt(np.mean((states[:, :n] - reference[:, :n]) ** 2))),
            "final_joint_error": float(np.linalg.norm(states[-1, :n] - reference[-1, :n])),
            "final_hand_error": float(np.linalg.norm(x[-1] - hand_reference)),
            "spectral_radius_max": float(radius.max()),
            "unstable_steps": int(np.sum(radius > verdicts.SPECTRAL_RADIUS)),
            "final_transition_norm": float(growth[-1]),
            "push_share": pushes["share"],
            "push_median_ratio": pushes["ratio"],
            "push_spearman": pushes["spearman"],
        }
        attrs.update({f"{reading}_{key}": value for key, value in summary.items()})
        units = {"r_ratio": "1", "spectral_radius_max": "1", "unstable_steps": "1", "tracking_rmse": "rad"}
        metrics.update({f"mic_{reading}_{key}": [summary[key], unit] for key, unit in units.items()})
        metrics.update({f"mic_{reading}_ratio": [pushes["ratio"], "1"], f"mic_{reading}_share": [pushes["share"], "1"],
                        f"mic_{reading}_spearman": [pushes["spearman"], "1"]})
        rows += verdict_rows(reading, pushes, radius)
        own = {
            "states": Data(states, "rad | rad/s"),
            "commands": Data(commands, "rad/s^2"),
            "gains": Data(gain, "1/s^2 | 1/s"),
            "feedforward": Data(feedforward, "rad/s^2"),
            "stiffness": Data(impedance["stiffness"], "1/s^2"),
            "damping": Data(impedance["damping"], "1/s"),
            "stiffness_eigenvalues": Data(impedance["stiffness_eigenvalues"], "1/s^2"),
            "damping_eigenvalues": Data(impedance["damping_eigenvalues"], "1/s"),
            "spectral_radius": Data(radius, "1"),
            "transition_norm": Data(growth, "1"),
            "x": Data(x, "m"),
            "pushes/deviation_high": Data(pushes["high"], "rad"),
            "pushes/deviation_low": Data(pushes["low"], "rad"),
            "pushes/deviation": Data(pushes["deviation"], "rad"),
        }
        datasets.update({f"{reading}/{name}": data for name, data in own.items()})
        if reading == spec.precision:
            for name in ("states", "commands", "gains", "stiffness", "damping", "x", "pushes/deviation"):
                datasets[name] = own[name]
            attrs["tracking_rmse"] = summary["tracking_rmse"]
            attrs["push_spearman"] = pushes["spearman"]

        sweep = {key: [] for key in ("ratio", "share", "spearman", "spectral_radius", "r_ratio")}
        for r in spec.sensitivity:
            g, _ = mic.lqt_gains(reference, precision, a, b, horizon=spec.horizon, control_weight=r * np.eye(n))
            p = push_statistics(g, a, b, plan, spec.push_speed)
            sweep["ratio"].append(p["ratio"])
            sweep["share"].append(p["share"])
            sweep["spearman"].append(p["spearman"])
            sweep["spectral_radius"].append(float(mic.spectral_radius(g, a, b).max()))
            sweep["r_ratio"].append(r / scale)
        datasets.update({f"sensitivity/{reading}/{key}": Data(np.asarray(v, dtype=float), "1") for key, v in sweep.items()})
        held = sum(row.verdict == verdicts.HOLDS for row in rows[-4:])
        parts.append(
            f"{reading}: R/(median Q dt²) {summary['r_ratio']:.2g}, radius ≤ {summary['spectral_radius_max']:.3f}, "
            f"pushes high/low {pushes['ratio']:.2f}x, Spearman {pushes['spearman']:+.2f}, {held}/4 hold"
        )
    # Each CrKR weighting's learned policy executed by the executed reading, to compare them where
    # it matters: the hand's closest approach (the executed weighting's is the motion above when it
    # is the one tracked).
    crkr = inputs["learn-hyper"]
    executed_weights = crkr.attrs["weights"]
    scene = scene_of(config)
    precision, weight = precisions(spec, cov_t)[spec.precision]
    for w, cdmp_path in weighting_references(crkr, t.shape[0], n).items():
        if w == executed_weights and spec.track == "learned":
            x = datasets["x"].values
        else:
            path = mic.consistent_reference(cdmp_path[:, :n], dt)
            gain, feedforward = mic.lqt_gains(path, precision, a, b, horizon=spec.horizon, control_weight=weight * np.eye(n))
            x = robot.fk(mic.simulate(path[0], gain, feedforward, a, b)[0][:, :n])
        closest = float(scene.distances(t, x).min())
        datasets[f"weights/{w}/x"] = Data(x, "m")
        metrics[f"crkr_{w}_executed_min_distance"] = [closest, "m"]
        rows.append(verdicts.judge("the hand executing the learned policy keeps the safety radius at the paper's obstacle",
                                   f"closest approach of the {spec.precision} reading tracking the median run",
                                   closest, ">=", config.safety_radius, t.shape[0], unit="m", variant=w))
    attrs["verdicts"] = json.dumps([row.to_json() for row in rows])
    attrs["metrics"] = json.dumps(metrics)
    warnings = [
        f"the {reading} reading's closed loop has a spectral radius above 1 at {attrs[f'{reading}_unstable_steps']} of {t.shape[0]} steps "
        f"(largest {attrs[f'{reading}_spectral_radius_max']:.4f}); a disturbance at the start is amplified up to "
        f"{attrs[f'{reading}_final_transition_norm']:.3g}x by the end"
        for reading in READINGS
        if attrs[f"{reading}_unstable_steps"]
    ]
    return StageResult(
        datasets=datasets,
        attrs=attrs,
        warnings=warnings,
        summary=f"executes the {spec.precision} reading (tracking RMSE {attrs['tracking_rmse']:.1e} rad); " + "; ".join(parts),
    )
