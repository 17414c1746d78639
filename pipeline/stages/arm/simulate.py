"""simulate: the control stage's minimal intervention control executed under rigid-body dynamics
(issue 24), with pushes as forces on the hand.

The arm is robot.*'s reduced model with the URDF's inertias, gravity and effort limits
(core.dynamics); the rest of the body stays locked at robot.locked. Three controllers run the same
MIC and are simulated alike, each unpushed over the whole motion and then pushed:

* ``computed_torque``, the paper's reading: tau = M(q) u + h(q, qd), with u the LQT's commanded
  acceleration u_t = K_t [q; qd] + k_t (eq. 31). With the exact model the arm becomes the double
  integrator (27) the LQT was designed on, so this is what the paper's controller means on a body
  with mass;
* ``impedance``: tau = g(q) + M_bar u, M_bar the mass matrix at the reference's mean posture: the
  same gains as a stiffness and damping, K~ = M_bar K_t, without the model's dependence on the
  configuration, as a torque-controlled robot would run them (beyond the paper);
* ``pd``: computed torque with constant gains, MIC's mean stiffness and damping (core.forces),
  tracking MIC's unpushed motion: the baseline MIC's variable impedance is compared with.

The gains and feedforward update at the LQT's step (train_cdmp.dt) and are held; the torque law
and the plant run at simulate.dt. The pushes (core.forces): at each of the control stage's push
instants, simulate.push_force N on the hand along the largest- and the smallest-variance direction
of the hand's Cartesian covariance there (the Cartesian GMR), for push_duration s, followed for
push_window s from the unpushed state at that instant. Windows and torques are recorded every
RECORD s; the unpushed motion at every control step.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import verdicts
from pipeline.config import Config
from pipeline.config.limits import refuse_size, simulation_bound
from pipeline.core import dynamics, forces, stats
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult
from pipeline.store import Artifact, Data

CONTROLLERS = ("computed_torque", "impedance", "pd")
RECORD = 0.01  # s: how often a push window and the torques are recorded
CONVERGENCE = 1e-4  # m: halving simulate.dt may move the executed hand path by less (issue 24)
# A stable loop shrinks a push's deviation: by the window's end it is below this share of its
# peak. An unstable or undamped loop keeps or grows it; a slow but stable one passes this row and
# may still fail the recovery row, which asks for simulate.recovery within the window.
DECAY = 0.5


def interpolate(t_from: np.ndarray, values: np.ndarray, t_to: np.ndarray) -> np.ndarray:
    """Entrywise linear interpolation of ``values`` (T, ...) from ``t_from`` to ``t_to``: a convex
    combination of covariances is a covariance."""
    flat = values.reshape(values.shape[0], -1)
    out = np.stack([np.interp(t_to, t_from, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((t_to.shape[0], *values.shape[1:]))


def laws(control: Artifact, model: dynamics.Dynamics, n: int, nominal: tuple | None = None) -> dict:
    """Each controller's (gain (T, n, 2n), feedforward (T, n), model_based, fixed_mass); the PD's
    needs MIC's unpushed computed-torque motion ``nominal`` (its states (T, 2n) and commands (T, n)
    at the control steps), so it is left out without one."""
    t = control.array("t", (None,))
    k = t.shape[0]
    reading = str(control.attrs["precision"])
    gain = control.array(f"{reading}/gains", (k, n, 2 * n))
    feedforward = control.array(f"{reading}/feedforward", (k, n))
    posture = control.array("reference", (k, 2 * n))[:, :n].mean(axis=0)
    out = {"computed_torque": (gain, feedforward, True, None),
           "impedance": (gain, feedforward, False, model.mass_matrix(posture))}
    if nominal is not None:
        stiffness, damping = forces.constant_gains(-gain[:, :, :n], -gain[:, :, n:])
        pd_gain, pd_feedforward = forces.pd_law(*nominal, stiffness, damping)
        out["pd"] = (pd_gain, pd_feedforward, True, None)
    return out


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.simulate
    robot = make_robot(config)
    if robot.chain is None:
        raise LamicError(f"{config.source}: simulate: the robot's active joints are not all revolute; "
                         "core.dynamics simulates a revolute chain")
    n = robot.n_joints
    inertias, effort = robot.dynamics()
    if spec.effort is not None:  # the config's limits in place of the URDF's
        effort = np.asarray(spec.effort, dtype=float)
    model = dynamics.Dynamics(robot.chain, inertias)
    control, fused = inputs["control"], inputs["fuse"]
    t = control.array("t", (None,))
    k = t.shape[0]
    control_dt = float(t[1] - t[0])
    start = control.array("reference", (k, 2 * n))[0]
    # known at validation for synthetic demonstrations; a recording tells its duration only now
    refuse_size(config.source, simulation_bound, float(t[-1]), spec.push_window, config.control.pushes, spec.dt, n)
    substeps = int(round(control_dt / spec.dt))
    record = max(1, int(round(RECORD / spec.dt)))

    # the push plan: the control stage's instants, the Cartesian GMR's directions there
    push_steps = control.array("pushes/step", (None,)).astype(int)
    instants = t[push_steps]
    t_fused = fused.array("t", (None,))
    cov = fused.array("gmr/cartesian/cov", (t_fused.shape[0], 6, 6))[:, :3, :3]
    plan = forces.push_directions(interpolate(t_fused, cov, instants))
    count = instants.shape[0]
    window = int(round(spec.push_window / spec.dt)) // record * record
    on = int(round(spec.push_duration / spec.dt))
    # the unpushed run covers the motion and every window (past the end, the last command is held)
    free_steps = max(k - 1, int(push_steps.max()) + window // substeps + 1) * substeps
    directions = np.concatenate([plan["high"], plan["low"]]) * spec.push_force
    begin = np.r_[push_steps, push_steps] * substeps  # each window's first step on the unpushed run

    def simulate(gain, feedforward, model_based, fixed_mass, **kw):
        return dynamics.simulate(robot.chain, inertias, gain=gain, feedforward=feedforward, control_dt=control_dt,
                                 sim_dt=spec.dt, model_based=model_based, fixed_mass=fixed_mass, effort=effort,
                                 integrator=spec.integrator, **kw)

    def checked(result: dynamics.Simulation, what: str) -> dynamics.Simulation:
        if (result.diverged >= 0).any():
            raise LamicError(f"simulate: the {what} diverged at t = {spec.dt * int(result.diverged.max()):.3f} s; "
                             f"lower simulate.dt (now {spec.dt:g} s) or use simulate.integrator: rk4")
        return result

    datasets: dict[str, Data] = {
        "t": Data(t, "s"),
        "pushes/time": Data(instants, "s"),
        "pushes/direction_high": Data(plan["high"], "1"),
        "pushes/direction_low": Data(plan["low"], "1"),
        "pushes/variance": Data(np.r_[plan["variance_high"], plan["variance_low"]], "m^2"),
        "pushes/window_t": Data(np.arange(window // record + 1) * record * spec.dt, "s"),
        "effort": Data(effort, "N m"),
    }
    results: dict[str, dict] = {}
    nominal = None
    for name in CONTROLLERS:  # computed torque first: its unpushed motion is the PD's nominal one
        gain, feedforward, model_based, fixed_mass = laws(control, model, n, nominal)[name]
        free = checked(simulate(gain, feedforward, model_based, fixed_mass, q0=start[:n], qd0=start[n:], steps=free_steps,
                                record_every=1), f"{name} controller's unpushed motion")
        grid = np.arange(k) * substeps  # the control steps on the unpushed run
        if name == "computed_torque":
            nominal = (np.concatenate([free.q[0, grid], free.qd[0, grid]], axis=1), free.command[0, grid])
        pushed = checked(simulate(gain, feedforward, model_based, fixed_mass, q0=free.q[0, begin], qd0=free.qd[0, begin],
                                  t0=begin * spec.dt, steps=window, force=directions, start=begin * spec.dt,
                                  duration=on * spec.dt, record_every=record), f"{name} controller's pushes")
        own = np.arange(0, window + 1, record)
        unpushed = np.stack([free.hand[0, b + own] for b in begin])
        response = forces.responses(pushed.hand, unpushed, record * spec.dt, on // record, spec.recovery)
        gravity = np.stack([model.gravity_torque(q) for q in free.q[0, grid]])
        pushed_gravity = np.stack([[model.gravity_torque(q) for q in run] for run in pushed.q])
        extra = pushed.torque - np.stack([free.torque[0, b + own] for b in begin])
        results[name] = {
            "q": free.q[0, grid], "qd": free.qd[0, grid], "x": free.hand[0, grid], "torque": free.torque[0, grid],
            "gravity_torque": gravity, "saturated": free.saturated[0] + pushed.saturated.sum(axis=0),
            "steps": free_steps + 2 * count * window, "response": response,
            "effort_motion": float(forces.effort(free.torque[0, grid], gravity, control_dt)),
            "effort_pushes": forces.effort(pushed.torque, pushed_gravity, record * spec.dt),
            "push_torque_peak": np.abs(extra).max(axis=(1, 2)),
        }
        if name == spec.controller:
            executed = (free, gain, feedforward, model_based, fixed_mass)

    # the convergence check: the executed controller's unpushed motion at half the step
    free, gain, feedforward, model_based, fixed_mass = executed
    half = checked(dynamics.simulate(robot.chain, inertias, q0=start[:n], qd0=start[n:], gain=gain, feedforward=feedforward,
                                     control_dt=control_dt, sim_dt=spec.dt / 2, steps=2 * (k - 1) * substeps,
                                     model_based=model_based, fixed_mass=fixed_mass, effort=effort,
                                     integrator=spec.integrator, record_every=2 * substeps), "half-step check")
    convergence = float(np.linalg.norm(half.hand[0] - results[spec.controller]["x"], axis=1).max())
    ideal = dynamics.reference(robot.chain, start[:n], start[n:], gain, feedforward, control_dt=control_dt, sim_dt=spec.dt,
                               steps=(k - 1) * substeps, integrator=spec.integrator, record_every=substeps)

    metrics: dict[str, list] = {}
    rows: list[verdicts.Verdict] = []
    variance = datasets["pushes/variance"].values
    stiffness, damping = forces.constant_gains(-gain[:, :, :n], -gain[:, :, n:])
    for name, result in results.items():
        response = result["response"]
        high, low = response["mean"][:count], response["mean"][count:]
        share, pairs = stats.paired_share(high, low)
        summary = {
            "ratio": stats.median_ratio(high, low), "share": share, "spearman": stats.spearman(response["mean"], variance),
            # an unrecovered push counts as the window's end (censored there), so the slowest is always defined
            "recovery_max": float(np.nan_to_num(response["recovery"], nan=spec.push_window - spec.push_duration).max()),
            "unrecovered": int(np.isnan(response["recovery"]).sum()),
            "growing": int(np.sum(response["gap"][:, -1] >= DECAY * response["peak"])),
            "peak_max": float(response["peak"].max()),
            "task_deviation": float(low.mean()),
            "effort_motion": result["effort_motion"],
            "effort_pushes": float(result["effort_pushes"].mean()),
            "saturation_share": float(result["saturated"].sum() / (result["steps"] * n)),
        }
        result["summary"] = summary
        for key in ("q", "qd", "x", "torque", "gravity_torque"):
            unit = {"q": "rad", "qd": "rad/s", "x": "m"}.get(key, "N m")
            datasets[f"{name}/{key}"] = Data(result[key], unit)
        datasets[f"{name}/saturated"] = Data(result["saturated"], "1")
        for key in ("gap", "mean", "peak"):
            datasets[f"{name}/pushes/{key}"] = Data(response[key], "m")
        # a push not recovered by the window's end is censored there (the store holds finite values)
        recovered = np.isfinite(response["recovery"])
        datasets[f"{name}/pushes/recovered"] = Data(recovered.astype(np.int64), "1")
        datasets[f"{name}/pushes/recovery"] = Data(np.where(recovered, response["recovery"], spec.push_window - spec.push_duration), "s")
        datasets[f"{name}/pushes/effort"] = Data(result["effort_pushes"], "N^2 m^2 s")
        datasets[f"{name}/pushes/torque_peak"] = Data(result["push_torque_peak"], "N m")
        units = {"ratio": "1", "share": "1", "spearman": "1", "recovery_max": "s", "unrecovered": "1", "growing": "1", "peak_max": "m",
                 "task_deviation": "m", "effort_motion": "N^2 m^2 s", "effort_pushes": "N^2 m^2 s", "saturation_share": "1"}
        metrics.update({f"sim_{name}_{key}": [summary[key], units[key]] for key in units})
        if name == spec.controller:
            rows += push_rows(name, summary, pairs, 2 * count, spec.push_window - spec.push_duration)
    executed_x = results[spec.controller]["x"]
    kinematic_x = control.array("x", (k, 3))
    gap = float(np.linalg.norm(executed_x - kinematic_x, axis=1).max())
    metrics.update({
        "sim_convergence": [convergence, "m"],
        "sim_kinematic_gap": [gap, "m"],
        "sim_model_gap": [float(np.linalg.norm(ideal.hand[0] - executed_x, axis=1).max()), "m"],
        "sim_saturation_share": [results[spec.controller]["summary"]["saturation_share"], "1"],
    })
    if "pd" in results:
        rows += effort_rows(results[spec.controller]["summary"], results["pd"]["summary"], spec.controller, count)
    datasets.update({
        "q": Data(results[spec.controller]["q"], "rad"),
        "qd": Data(results[spec.controller]["qd"], "rad/s"),
        "x": Data(executed_x, "m"),
        "torque": Data(results[spec.controller]["torque"], "N m"),
        "ideal/x": Data(ideal.hand[0], "m"),
    })
    attrs = {
        "controller": spec.controller, "integrator": spec.integrator, "dt": spec.dt, "reading": str(control.attrs["precision"]),
        "effort_source": "simulate.effort" if spec.effort is not None else "the URDF",
        "convergence": convergence, "pd_stiffness": stiffness, "pd_damping": damping,
        "verdicts": json.dumps([row.to_json() for row in rows]), "metrics": json.dumps(metrics),
    }
    warnings = []
    if convergence >= CONVERGENCE:
        warnings.append(f"halving simulate.dt moves the executed hand path by {1e3 * convergence:.3f} mm "
                        f"(more than {1e3 * CONVERGENCE:g} mm): lower simulate.dt or use rk4")
    share = results[spec.controller]["summary"]["saturation_share"]
    if share > 0:
        warnings.append(f"the {spec.controller} torques hit their effort limits at {100 * share:.2f} % of joint-steps "
                        f"(limits from {attrs['effort_source']})")
    s = results[spec.controller]["summary"]
    return StageResult(
        datasets=datasets, attrs=attrs, warnings=warnings,
        summary=(f"{spec.controller} under dynamics: hand {1e3 * gap:.1f} mm from the kinematic path at most, pushes "
                 f"high/low {s['ratio']:.2f}x, Spearman {s['spearman']:+.2f}, {s['unrecovered']} of {2 * count} unrecovered; "
                 f"half-step change {1e3 * convergence:.3f} mm"),
    )


def push_rows(controller: str, summary: dict, pairs: int, pushes: int, after: float) -> list[verdicts.Verdict]:
    """The minimal-intervention rows of the kinematic push experiment (control), under dynamics."""
    claim = f"under dynamics ({controller}): pushes along high-variance directions deviate the hand more"
    return [
        verdicts.judge(claim, "share of instants where the high-variance push deviates more",
                       summary["share"], ">=", verdicts.MIC_SHARE, pairs, min_n=verdicts.MIC_MIN_INSTANTS),
        verdicts.judge(claim, "median over instants of deviation (high) / deviation (low)",
                       summary["ratio"], ">=", verdicts.MIC_RATIO, pairs, min_n=verdicts.MIC_MIN_INSTANTS),
        verdicts.judge(f"under dynamics ({controller}): deviation grows with the demonstrations' variance",
                       "Spearman of the hand's deviation against the Cartesian variance along the push",
                       summary["spearman"], ">=", verdicts.MIC_SPEARMAN, pushes, min_n=verdicts.MIC_MIN_PUSHES),
        verdicts.judge(f"under dynamics ({controller}): the closed loop is stable, every push's deviation decays",
                       f"pushes whose deviation at the window's end is not below {DECAY:g} of its peak",
                       summary["growing"], "==", 0, pushes),
        verdicts.judge(f"under dynamics ({controller}): every push recovers within the window",
                       f"pushes not back within simulate.recovery of the unpushed path {after:g} s after they end",
                       summary["unrecovered"], "==", 0, pushes),
    ]


def effort_rows(mic_summary: dict, pd: dict, controller: str, count: int) -> list[verdicts.Verdict]:
    """Minimal intervention as effort (issue 24): MIC against the constant-gain PD of its mean
    stiffness, on the torque spent beyond gravity and on the deviation along the task-relevant
    (smallest-variance) directions. Each row says which is better; neither is the paper's claim."""
    return [
        verdicts.judge(f"minimal intervention as effort: {controller} spends less torque than the constant-gain PD",
                       "effort ratio MIC / PD, the integral over the unpushed motion of the squared norm of tau - g(q)",
                       mic_summary["effort_motion"] / pd["effort_motion"], "<", 1.0, 1),
        verdicts.judge(f"minimal intervention as effort: {controller} spends less torque against pushes than the PD",
                       "ratio MIC / PD of the mean effort over the push windows",
                       mic_summary["effort_pushes"] / pd["effort_pushes"], "<", 1.0, 2 * count),
        verdicts.judge(f"minimal intervention as effort: {controller} deviates less along task-relevant directions than the PD",
                       "ratio MIC / PD of the mean hand deviation under smallest-variance pushes",
                       mic_summary["task_deviation"] / pd["task_deviation"], "<", 1.0, count),
    ]
