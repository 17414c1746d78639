"""Stage report for the arm: report.md and a self-contained report.html in reports/<run>/, with
the metrics beside the paper's values, a sentence on each of the paper's claims, and the figures
fig5_gmm.png, fused_joints.png, fig7_cartesian.png, fig8_learning.png, fig_landscape.png,
fig_field_maps.png, joints.png, gains_full.png, gains_position.png, mic_sensitivity.png, the scene's
fig_scene.png, fig_clearance.png and fig_filmstrip.png, and the execution under rigid-body dynamics
(stage simulate): fig_sim_pushes.png, fig_sim_torques.png and fig_sim_paths.png. The claims judged
per CrKR weighting get a column pair per weighting; the per-seed tables give both weightings, where
the executed hand passed the obstacle, the field map's numbers and the dynamic execution's beside
the kinematic one's. The section "Execution under rigid-body dynamics" sets each kinematic claim
beside its "under dynamics" counterpart and the three simulated controllers side by side.

runs/<run>/report.h5 records the sha256 of every file written, so that a report file edited or
deleted afterwards makes the stage stale.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import provenance, verdicts
from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.errors import LamicError
from pipeline.report import arm, document, learning, mic, parallel
from pipeline.report import dynamics as figures_dynamics
from pipeline.report import scene as figures_scene
from pipeline.core.chain import Chain, fk_jacobian, joint_origins
from pipeline.core.cdmp import FIELD_MAPS
from pipeline.core.learning import WEIGHTS
from pipeline.paper import ARM, field_parameters
from pipeline.robots import make_robot
from pipeline.stages.arm.evaluate import HAND_LINK
from pipeline.stages.base import COMPANION, StageResult
from pipeline.stages.shared.scene import scene_of


CAPTIONS = {
    "fig5_gmm.png": "Figure 5: GMM of the demonstrations in Cartesian and joint space.",
    "fused_joints.png": "The fused joint trajectory with ±2σ and the joint limits.",
    "fig7_cartesian.png": "Figure 7: the hand's paths in 3-D, and each one's distance to the obstacle against the safety radius r "
                          "(closest approaches in the legend). The learned field is the greedy policy of learn-hyper's median-cost "
                          "run (the one control tracks when control.track is learned, as shipped); its (γ, β) is the learning "
                          "table's median-cost row (the Metrics table's learned_gamma and learned_beta are the means over the runs).",
    "fig8_learning.png": "Figure 8: CrKR learning curves, the greedy policy's cost at the paper's obstacle beside the landscape's optimum.",
    "fig_landscape.png": "The cost over (γ, β) at the paper's obstacle, its optimum and 10 % valley, each run's greedy policy and the paper's values.",
    "fig_field_maps.png": "The closest approach over (γ, β) at the paper's obstacle under each field map, side by side: "
                          "tanh, the field through the tanh coordinates' Jacobian (J D)⁺, and joint, D⁺ J⁺ (README, \"The field map\").",
    "joints.png": "Each joint with its limits, with and without the obstacle.",
    "gains_full.png": "Minimal intervention, full reading (eq. 26 as printed): impedance, closed-loop spectral radius and the push experiment.",
    "gains_position.png": "Minimal intervention, position reading (Calinon et al. 2014): impedance, closed-loop spectral radius and the push experiment.",
    "mic_sensitivity.png": "The minimal-intervention statistics against R, both readings, with their thresholds.",
    "fig_scene.png": "The scene in 3-D: every obstacle (a sphere of its radius, a dot for radius 0) with its safety shell "
                     "(radius + r, light), the executed hand path and the path without a field. A moving obstacle is drawn "
                     "at six instants along its track, coloured by time, the hand marked where it was at each.",
    "fig_clearance.png": "Each obstacle's distance to the executed hand point and to the arm's links (their collision meshes, "
                         "evaluate's clearance) over time, against the safety radius r and 0 (touching; below it a surface "
                         "is inside the obstacle). The nearest link is the one whose mesh comes closest to that obstacle "
                         "over the motion; without collision geometry the hand is drawn alone.",
    "fig_filmstrip.png": "The arm at six instants (one of them its closest approach to an obstacle): its links as a "
                         "polyline through the joint origins from the shoulder to the hand (forward kinematics of the "
                         "executed joints), the earlier poses faint, the hand path so far and the obstacles where they are "
                         "at that instant; one view angle, equal axis scales.",
    "fig_sim_pushes.png": "Pushes under rigid-body dynamics (stage simulate): at each of the control stage's push instants a "
                          "force of simulate.push_force on the hand for simulate.push_duration (shaded), along the largest- "
                          "(red) and the smallest-variance (blue) direction of the demonstrations' Cartesian covariance "
                          "there, each followed from the unpushed state at that instant. Drawn: the hand's deviation from "
                          "its unpushed path over the window, the median over the instants with the inter-quartile band, "
                          "each push thin, on a log axis; dashed, the recovery tolerance simulate.recovery. One panel per "
                          "controller: MIC by computed torque (the paper's reading), MIC as an impedance (beyond the "
                          "paper) and the constant-gain PD of MIC's mean stiffness and damping.",
    "fig_sim_torques.png": "The executed controller's joint torques over the unpushed motion under rigid-body dynamics, "
                           "with the gravity torque g(q) of the same configurations dashed: the effort the "
                           "minimal-intervention rows count is the gap between the two, integral of ||τ − g(q)||² dt.",
    "fig_sim_paths.png": "The executed controller's simulated hand path beside the kinematic one (the control stage's "
                         "discrete rollout, Figure 7's executed path) and the double integrator's (the same held law, "
                         "qdd = u): x, y, z over time and the distances between them. Where the double integrator lies "
                         "on the simulated path (computed torque with the exact model), the gap from the kinematic path "
                         "is the held law evaluated on the state at every simulation step rather than at the control "
                         "steps, not the arm's mass.",
}
PAPER_FIELD = (ARM["learned_gamma"], ARM["learned_beta"])


# The figures in the order they are taken for drawing: the slowest first, so that the processes
# drawing them (pipeline.report.parallel) finish at about the same time.
DRAWING_ORDER = ("fig_filmstrip.png", "gains_full.png", "gains_position.png", "mic_sensitivity.png", "joints.png",
                 "fig_sim_torques.png", "fig_sim_pushes.png", "fused_joints.png", "fig8_learning.png", "fig5_gmm.png",
                 "fig_scene.png", "fig7_cartesian.png", "fig_clearance.png", "fig_sim_paths.png", "fig_landscape.png",
                 "fig_field_maps.png")
# The controllers of stage simulate, as the report names them
CONTROLLER_LABELS = {"computed_torque": "MIC, computed torque (the paper's reading)",
                     "impedance": "MIC, impedance (beyond the paper)",
                     "pd": "constant-gain PD (MIC's mean stiffness and damping)"}
# m: halving simulate.dt may move the executed hand path by less; stages.arm.simulate.CONVERGENCE
# (not imported: that module brings numba's 0.9 s import into the report)
SIM_CONVERGENCE = 1e-4


def _drawing(config: Config, inputs: dict[str, Artifact]) -> parallel.Drawing:
    """The figures, their drawing started; ``.result()`` gives each one's PNG bytes by file name,
    in the order of CAPTIONS."""
    calls = _figure_calls(config, inputs)
    order = [name for name in DRAWING_ORDER if name in calls] + [name for name in calls if name not in DRAWING_ORDER]
    return parallel.Drawing(calls, order)


def _gmm(fit: Artifact, space: str) -> tuple[np.ndarray, np.ndarray]:
    """Means (H, D) and covariances (H, D, D) of one of gmm.h5's GMMs (what the figures draw of
    stages.fuse.load_gmm, without importing the fusion code)."""
    means = fit.array(f"{space}/means", (None, None))
    d = means.shape[1]
    return means, fit.array(f"{space}/covariances", (means.shape[0], d, d))


def median_run(crkr: Artifact) -> int:
    """The learn-hyper run of median greedy cost: the one control tracks (with control.track
    learned, stages.control.reference_trajectory), Figure 7 draws and the learning table names.
    learn-hyper stores it (core.learning.median_run) as crkr.h5's ``median_run``."""
    return int(crkr.attrs["median_run"])


def _cartesian_paths(cdmp: Artifact, crkr: Artifact, tracking: str, executed: np.ndarray) -> dict[str, tuple]:
    """Figure 7's paths (label -> (x (K, 3), style)). Curves that coincide are told apart by
    width and order: a thin dashed or dotted one on top of a wide pale one."""
    k = executed.shape[0]
    field = cdmp.attrs["field"]
    configured = field_parameters(cdmp.config["train_cdmp"]["fields"][field])
    run = median_run(crkr)
    runs = crkr.array("greedy/cost", (None,)).shape[0]
    gamma, beta = (float(crkr.array(f"greedy/{key}", (runs,))[run]) for key in ("gamma", "beta"))
    return {
        "demonstrated (fused mean)": (cdmp.array("reference/x", (k, 3)), dict(color="tab:blue", lw=4.0, alpha=0.45, zorder=1)),
        "CDMP without a field": (cdmp.array("rollouts/none/x", (k, 3)), dict(color="0.25", ls=":", lw=1.6, zorder=4)),
        f"{field.capitalize()} field as configured: {configured}": (
            cdmp.array(f"rollouts/{field}/x", (k, 3)), dict(color="tab:orange", ls="-.", lw=1.5, zorder=3)),
        f"learned (γ, β) = {_pair(gamma, beta)}: the greedy policy of learn-hyper run {run} (median cost of {runs}) at this obstacle": (
            crkr.array("greedy/x", (runs, k, 3))[run], dict(color="tab:green", lw=4.0, alpha=0.5, zorder=2)),
        tracking: (executed, dict(color="tab:red", ls="--", lw=1.3, zorder=5)),
    }


def _pair(gamma: float, beta: float) -> str:
    """A learned (γ, β) as the learning table and Figure 7 both write it."""
    return f"({gamma:.4g}, {beta:.3g})"


def _figure_calls(config: Config, inputs: dict[str, Artifact]) -> dict[str, tuple]:
    """Each figure as a call (function, arguments) by file name: every array is read here."""
    demos, fit, fused, cdmp, crkr, control = (
        inputs[k] for k in ("demos", "fit", "fuse", "train-cdmp", "learn-hyper", "control")
    )
    # The robot's joint limits as train-cdmp stored them (its DMP's bounds are robot.limits, and it
    # is stale whenever the robot section changes): the report needs not build the robot
    # (pinocchio and the URDF, 0.1-0.3 s).
    lower = cdmp.array("dmp/lower", (None,))
    n, dpi = lower.shape[0], config.report.dpi
    upper = cdmp.array("dmp/upper", (n,))
    names = json.loads(demos.attrs["joint_names"])
    t = demos.array("t", (None,))
    x = demos.array("x", (None, t.shape[0], 3))
    q = demos.array("q", (x.shape[0], t.shape[0], n))
    cart, joint = _gmm(fit, "cartesian"), _gmm(fit, "joint")
    mean = fused.array("fused/mean", (t.shape[0], 2 * n))
    cov = fused.array("fused/cov", (t.shape[0], 2 * n, 2 * n))
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2)[:, :n], 0.0))

    t_roll = cdmp.array("rollouts/none/t", (None,))
    k = t_roll.shape[0]
    runs = crkr.array("greedy/cost", (None,)).shape[0]
    field = cdmp.attrs["field"]
    tracking = f"executed by the controller, tracking {control.attrs['reference_source']}"
    joints = {
        "no obstacle": (cdmp.array("rollouts/none/q", (k, n)), dict(color="0.4", lw=1.2)),
        f"{field.capitalize()} field as configured": (cdmp.array(f"rollouts/{field}/q", (k, n)), dict(color="tab:orange", lw=1.4)),
        tracking: (control.array("states", (k, 2 * n))[:, :n], dict(color="tab:red", ls="--", lw=1.2)),
    }
    scene = scene_of(config)
    # Figure 7's obstacle: the scene's first (learn-hyper's anchor), at the start
    obstacle = scene.tracks(t_roll[:1])[0][0, 0]
    return {
        "fig5_gmm.png": (arm.figure5, (t, x, q, cart, joint, names, dpi)),
        "fused_joints.png": (arm.fused_joints, (t, q, mean[:, :n], std, lower, upper, names, dpi)),
        "fig7_cartesian.png": (arm.figure7, (t_roll, _cartesian_paths(cdmp, crkr, tracking, control.array("x", (k, 3))), obstacle,
                                             config.safety_radius, float(crkr.attrs["margin"]), dpi)),
        "fig8_learning.png": (learning.figure8, (
            crkr.array("trials/cost", (runs, None))[:, int(crkr.array("trials/initial", (None,)).sum()) :],
            crkr.array("curves/greedy_trial", (None,)),
            crkr.array("curves/greedy_cost", (runs, None)),
            float(crkr.attrs["optimum_cost"]),
            dpi,
        )),
        "fig_landscape.png": (learning.fig_landscape, (
            *(crkr.array(f"landscape/{key}", (None,)) for key in ("gamma", "beta")),
            *(crkr.array(f"landscape/{key}", (None, None)) for key in ("cost", "valley", "min_distance", "saturated")),
            (float(crkr.attrs["landscape_gamma"]), float(crkr.attrs["landscape_beta"])),
            np.stack([crkr.array("greedy/gamma", (runs,)), crkr.array("greedy/beta", (runs,))], axis=1),
            PAPER_FIELD,
            config.safety_radius,
            float(crkr.attrs["margin"]),
            dpi,
        )),
        "fig_field_maps.png": (learning.fig_field_maps, (
            *(crkr.array(f"landscape/{key}", (None,)) for key in ("gamma", "beta")),
            {m: tuple(crkr.array(f"landscape/maps/{m}/{key}", (None, None)) for key in ("min_distance", "saturated")) for m in FIELD_MAPS},
            crkr.attrs["field_map"],
            config.safety_radius,
            dpi,
        )),
        "joints.png": (arm.joints_figure, (t_roll, joints, lower, upper, names, dpi)),
        **mic.figure_calls(control, names, dpi),
        **scene_calls(config, scene, cdmp, control, inputs["evaluate"], dpi),
        **simulate_calls(inputs["simulate"], control, names, dpi),
    }


def _sim_controllers(sim: Artifact) -> list[str]:
    """The controllers sim.h5 holds, in CONTROLLER_LABELS' order."""
    held = {name.split("/")[0] for name in sim.dataset_names()}
    return [c for c in CONTROLLER_LABELS if c in held]


def simulate_calls(sim: Artifact, control: Artifact, names: list[str], dpi: int) -> dict[str, tuple]:
    """The figures of the execution under rigid-body dynamics (pipeline.report.dynamics): each
    controller's push responses, the executed controller's torques and its hand path beside the
    kinematic one (control.h5's) and the double integrator's."""
    t = sim.array("t", (None,))
    k, n = t.shape[0], len(names)
    window_t = sim.array("pushes/window_t", (None,))
    pushes = sim.array("pushes/variance", (None,)).shape[0]
    spec = sim.config["simulate"]
    controller = str(sim.attrs["controller"])
    responses = {}
    for c in _sim_controllers(sim):
        label = CONTROLLER_LABELS[c] + (", executed" if c == controller else "")
        if c == "pd":
            label += f"\nK = {float(sim.attrs['pd_stiffness']):.3g} 1/s², D = {float(sim.attrs['pd_damping']):.3g} 1/s"
        responses[label] = (sim.array(f"{c}/pushes/gap", (pushes, window_t.shape[0])),
                            sim.array(f"{c}/pushes/recovered", (pushes,)).astype(bool))
    return {
        "fig_sim_pushes.png": (figures_dynamics.push_figure, (
            window_t, responses, float(spec["push_duration"]), float(spec["recovery"]), float(spec["push_force"]), dpi)),
        "fig_sim_torques.png": (figures_dynamics.torque_figure, (
            t, sim.array("torque", (k, n)), sim.array(f"{controller}/gravity_torque", (k, n)), sim.array("effort", (n,)),
            sim.array(f"{controller}/saturated", (n,)), names, controller, dpi, _effort_source(sim))),
        "fig_sim_paths.png": (figures_dynamics.paths_figure, (
            t, sim.array("x", (k, 3)), control.array("x", (k, 3)), sim.array("ideal/x", (k, 3)), controller, dpi)),
    }


def _effort_source(sim: Artifact) -> str:
    """Where simulate's effort limits came from: the config's simulate.effort, else the URDF."""
    return "URDF" if sim.config["simulate"].get("effort") is None else "simulate.effort"


def captions(sim: Artifact) -> dict[str, str]:
    """CAPTIONS, the torques' saying where the effort limits are when the figure leaves them out."""
    controller, source = str(sim.attrs["controller"]), _effort_source(sim)
    torque = sim.array("torque", (None, None))
    k, n = torque.shape
    note = figures_dynamics.limits_note(torque, sim.array(f"{controller}/gravity_torque", (k, n)), sim.array("effort", (n,)), source)
    if not note:
        note = f"Dotted: the {source} effort limits ±τ_max."
    return {**CAPTIONS, "fig_sim_torques.png": f"{CAPTIONS['fig_sim_torques.png']} {note}"}


def arm_polylines(chain: Chain, q: np.ndarray) -> np.ndarray:
    """The arm as the filmstrip draws it, (K, P, 3) m for q (K, n) rad: the origins of the tip
    joint's ancestors and its own, root first, then the hand point if it lies off that origin."""
    path = [chain.tip_joint]
    while chain.parents[path[-1]] >= 0:
        path.append(int(chain.parents[path[-1]]))
    path.reverse()
    offset = bool(np.any(chain.tip_offset))
    out = np.empty((q.shape[0], len(path) + offset, 3))
    for k, row in enumerate(q):
        out[k, : len(path)] = joint_origins(chain, row)[path]
        if offset:
            out[k, -1] = fk_jacobian(chain, row)[0]
    return out


def scene_calls(config: Config, scene, cdmp: Artifact, control: Artifact, evaluated: Artifact, dpi: int) -> dict[str, tuple]:
    """The scene's figures (pipeline.report.scene): the scene in 3-D, each obstacle's distance to
    the hand and the links (evaluate's clearance), and the arm's filmstrip (not for a robot without
    a revolute chain, whose joint origins core.chain cannot place)."""
    t = control.array("t", (None,))
    k, m = t.shape[0], scene.size
    executed = control.array("x", (k, 3))
    bare = cdmp.array("rollouts/none/x", (k, 3))
    centres = scene.tracks(t)[0]
    hand = evaluated.array("clearance/hand", (k, m))
    links = evaluated.array("clearance/links", (k, None, m)) if "clearance/links" in evaluated.dataset_names() else None
    link_names = json.loads(evaluated.attrs.get("link_names", "[]"))
    calls = {
        "fig_scene.png": (figures_scene.scene_figure, (t, executed, bare, centres, scene.radii, scene.safety, dpi)),
        "fig_clearance.png": (figures_scene.clearance_figure, (
            t, hand, scene.distances(cdmp.array("rollouts/none/t", (k,)), bare), links, link_names,
            figures_scene.describe(centres, scene.radii), scene.safety, dpi, HAND_LINK)),
    }
    chain = make_robot(config).chain
    if chain is not None:
        n = chain.n_joints
        if links is not None:
            near, link, obstacle = np.unravel_index(np.argmin(links), links.shape)
            what, distance = link_names[link], links[near, link, obstacle]
        else:
            (near, obstacle), what = np.unravel_index(np.argmin(hand), hand.shape), "the hand point"
            distance = hand[near, obstacle]
        note = f"closest approach: {what}, {1e3 * distance:.1f} mm from obstacle {obstacle}"
        calls["fig_filmstrip.png"] = (figures_scene.filmstrip_figure, (
            t, arm_polylines(chain, control.array("states", (k, 2 * n))[:, :n]), executed, centres, scene.radii,
            scene.safety, dpi, (int(near), note)))
    return calls


# The per-seed tables: (metric name in metrics.h5 or an attr of metrics.h5, header) per table.
WEIGHT_LABELS = {"cost": "cost weights (eq. 25, the paper)", "reward": "reward weights (Kober et al. 2012, beyond the paper)"}
SEED_TABLES = {
    "Avoidance at the paper's obstacle": (
        ("steering_side", "executed hand steered"),
        ("reach_margin", "reach margin at the closest approach (m)"),
        ("min_obstacle_distance_without_field", "path without a field: closest approach (m)"),
        ("landscape_safe_cells", "landscape cells keeping r unsaturated"),
        ("landscape_best_clearance", "farthest unsaturated pass on the grid (m)"),
        ("min_obstacle_distance", "executed closest approach (m)"),
        ("joint_limit_violations", "executed joint-limit violations"),
    ),
    "Learning, by CrKR weighting": tuple(
        (f"crkr_{w}_{key}", f"{w}: {title}")
        for w in WEIGHTS
        for key, title in (("greedy_cost_mean", "greedy cost"), ("regret_median", "regret (median run)"),
                           ("executed_min_distance", "executed closest approach (m)"),
                           ("needy_safe_share", "held-out needy safe share"), ("crkr_minus_fixed", "CrKR − best fixed"))
    ),
    "Minimal intervention control": (
        ("mic_position_ratio", "position: median ratio"),
        ("mic_position_share", "position: share"),
        ("mic_position_spearman", "position: Spearman"),
        ("mic_full_ratio", "full: median ratio"),
        ("mic_full_share", "full: share"),
        ("mic_full_spearman", "full: Spearman"),
    ),
    "Under dynamics (stage simulate, computed torque), beside the kinematic execution": (
        ("min_obstacle_distance", "kinematic: closest approach (m)"),
        ("sim_min_obstacle_distance", "under dynamics: closest approach (m)"),
        ("min_link_distance", "kinematic: closest link (m)"),
        ("sim_min_link_distance", "under dynamics: closest link (m)"),
        ("goal_error", "kinematic: goal error (m)"),
        ("sim_goal_error", "under dynamics: goal error (m)"),
        ("mic_position_ratio", "kinematic, position reading: push ratio high / low"),
        ("sim_computed_torque_ratio", "under dynamics: push ratio high / low"),
        ("sim_computed_torque_unrecovered", "under dynamics: unrecovered pushes"),
        ("sim_kinematic_gap", "simulated hand's largest distance from the kinematic path (m)"),
    ),
}


def control_table(control: Artifact) -> tuple[list[str], list[list[str]]]:
    """Both readings of minimal intervention control side by side: R, its scale, the impedance and
    the loop's stability, the tracking, and the push statistics."""
    a = control.attrs
    steps = control.array("t", (None,)).shape[0]
    rows = {
        "R (× I)": lambda r: f"{a[f'{r}_control_weight']:.4g}",
        "R / (median(Q)·dt²)": lambda r: f"{a[f'{r}_r_ratio']:.3g}",
        "R / median eigenvalue of the first command's tracking Hessian": lambda r: f"{a[f'{r}_r_ratio_exact']:.3g}",
        "stiffness eigenvalues (1/s²)": lambda r: _range(control.array(f"{r}/stiffness_eigenvalues", (steps, None))),
        "damping eigenvalues (1/s)": lambda r: _range(control.array(f"{r}/damping_eigenvalues", (steps, None))),
        "largest closed-loop spectral radius": lambda r: f"{a[f'{r}_spectral_radius_max']:.4f}",
        "steps with spectral radius > 1": lambda r: f"{a[f'{r}_unstable_steps']} of {steps}",
        "tracking RMSE (rad)": lambda r: f"{a[f'{r}_tracking_rmse']:.3g}",
        "joint error at the end (rad)": lambda r: f"{a[f'{r}_final_joint_error']:.3g}",
        "pushes: share where high variance deviates more": lambda r: f"{a[f'{r}_push_share']:.3g}",
        "pushes: median deviation ratio high / low": lambda r: f"{a[f'{r}_push_median_ratio']:.4g}",
        "pushes: Spearman of deviation against variance": lambda r: f"{a[f'{r}_push_spearman']:.3g}",
    }
    executed = a["precision"]
    header = ["", *(f"{r}{' (executed)' if r == executed else ''}" for r in ("full", "position"))]
    return header, [[name, fn("full"), fn("position")] for name, fn in rows.items()]


def _range(values: np.ndarray) -> str:
    return f"{values.min():.3g} … {values.max():.3g}"


def learning_table(crkr: Artifact, safety: float) -> tuple[list[str], list[list[str]]]:
    """What learn-hyper learned, beside what the landscape says it could have."""
    a = crkr.attrs
    regret = crkr.array("greedy/regret", (None,))
    gamma, beta = crkr.array("greedy/gamma", regret.shape), crkr.array("greedy/beta", regret.shape)
    margins = {k: crkr.array(f"landscape/margin/{k}", (None,)) for k in ("margin", "gamma", "beta", "min_distance")}
    tracked = median_run(crkr)
    rows = [
        ["grid optimum at the paper's obstacle (γ, β), cost c*", f"({a['landscape_gamma']:.4g}, {a['landscape_beta']:.3g}), {a['optimum_cost']:.4g}"],
        ["its closest approach", f"{1e3 * a['landscape_min_distance']:.1f} mm"],
        ["valley (cost within 10 % of c*): γ, β", f"{a['valley_gamma_min']:.4g} … {a['valley_gamma_max']:.4g}, {a['valley_beta_min']:.3g} … {a['valley_beta_max']:.3g}"],
        ["grid optimum for a margin of " + ", ".join(f"{1e3 * m:g}" for m in margins["margin"]) + " mm",
         "; ".join(f"({g:.4g}, {b:.3g}) at {1e3 * d:.1f} mm" for g, b, d in zip(margins["gamma"], margins["beta"], margins["min_distance"]))],
        ["each run's greedy (γ, β)", "; ".join(_pair(g, b) for g, b in zip(gamma, beta))],
        [f"greedy (γ, β) of run {tracked}, the median cost, drawn in Figure 7", _pair(gamma[tracked], beta[tracked])],
        ["each run's regret (c − c*) / c*", ", ".join(f"{r:+.2f}" for r in regret)],
        ["the paper's (1260, 3.2) here: cost, closest approach", f"{a['paper_cost']:.4g}, {1e3 * a['paper_min_distance']:.1f} mm"],
        ["held-out obstacles needing avoidance (the path without the field comes within r)", f"{a['heldout_needy']} of {crkr.array('heldout/state', (None, 3)).shape[0]}"],
        ["safe share among them: CrKR policy / best fixed (γ, β) / the paper's values",
         f"{a['heldout_needy_safe_share']:.2f} / {a['fixed_needy_safe_share']:.2f} / {a['paper_needy_safe_share']:.2f}"],
        ["safe share among the others (CrKR)", f"{a['heldout_clear_safe_share']:.2f}"],
        ["mean held-out cost: CrKR / best fixed", f"{a['crkr_mean_cost']:.3g} / {a['fixed_mean_cost']:.3g}"],
        ["saturated trials (rule: " + str(a["saturated_rule"]) + ")", f"{100 * a['saturated_share']:.1f} %"],
    ]
    return ["quantity", "value"], rows


def seed_runs(config: Config, inputs: dict[str, Artifact]) -> dict[int, Artifact]:
    """The evaluate artifact of this run and of each companion seed run, by seed, in seed order."""
    runs = {config.run.seed: inputs["evaluate"]}
    for key, art in inputs.items():
        if key.startswith(COMPANION):
            runs[int(art.attrs["seed"])] = art
    return dict(sorted(runs.items()))


def seed_value(art: Artifact, key: str) -> str:
    """One cell of a per-seed table: a metric of an evaluate artifact, or its attr of that name
    (the steering side), "—" where the run has neither."""
    if key in art.attrs:
        return str(art.attrs[key])
    try:
        return f"{float(art.array(f'metrics/{key}', ())):.4g}"
    except LamicError:
        return "—"


def seed_tables(runs: dict[int, Artifact]) -> tuple[dict[str, tuple[list[str], list[list[str]]]], list[verdicts.Verdict]]:
    """The per-seed tables by title, each (header, rows), and each claim judged over the seeds."""
    tables = {
        title: (["seed", *(head for _, head in columns)], [[str(seed), *(seed_value(art, key) for key, _ in columns)] for seed, art in runs.items()])
        for title, columns in SEED_TABLES.items()
    }  # fmt: skip
    per_claim: dict[tuple[str, str, str], list[verdicts.Verdict]] = {}
    for art in runs.values():
        for data in json.loads(art.attrs.get("verdicts", "[]")):
            row = verdicts.from_json(data)
            per_claim.setdefault((row.claim, row.statistic, row.variant), []).append(row)
    return tables, [verdicts.over_seeds(group) for group in per_claim.values()]


def verdict_blocks(rows: list[verdicts.Verdict], executed: str) -> list[tuple]:
    """The claims judged once as one table, those judged per CrKR weighting as another with a
    column pair per weighting."""
    labels = {w: WEIGHT_LABELS[w] + (", executed" if w == executed else "") for w in WEIGHTS}
    once = [v for v in rows if not v.variant]
    per = [v for v in rows if v.variant]
    blocks: list[tuple] = [("table", verdicts.HEADER, [v.row() for v in once])]
    if per:
        blocks.append(("table", *verdicts.variant_table(per, WEIGHTS, labels)))
    return blocks


def field_map_table(cdmp: Artifact, crkr: Artifact) -> tuple[list[str], list[list[str]]]:
    """The field map and its damping against the tanh coordinates' Jacobian, and what each map
    leaves of the landscape."""
    a, c = cdmp.attrs, crkr.attrs
    stored = json.loads(c["metrics"])  # learn-hyper's counts of each map's landscape
    grid_size = crkr.array("landscape/cost", (None, None)).size
    mu, sigma = float(a["map_damping"]), float(a["jacobian_xi_sv_min"])
    rows = [
        ["executed map, damping μ of its pseudo-inverse", f"{a['field_map']}, μ = {mu:g}"],
        ["smallest singular value of J_ξ = J D along the path without a field: minimum, median",
         f"{sigma:.4g}, {float(a['jacobian_xi_sv_median']):.4g} m per unit ξ"],
        ["share of that direction the damped pseudo-inverse passes at the minimum, σ² / (σ² + μ²)"
         if a["field_map"] == "tanh" else "(the joint map damps J, not J_ξ)",
         f"{sigma**2 / (sigma**2 + mu**2):.3f}" if a["field_map"] == "tanh" else "—"],
        *[[f"{m} map: landscape cells keeping r unsaturated, farthest unsaturated pass",
           f"{int(stored[f'landscape_{m}_safe_cells'][0])} of {grid_size}, {1e3 * stored[f'landscape_{m}_best_clearance'][0]:.1f} mm"]
          for m in FIELD_MAPS],
        ["executed CrKR weighting, temperature T", f"{c['weights']}, T = {float(c['temperature']):g}"],
    ]
    damping = {k: crkr.array(f"landscape/damping/{k}", (None,)) for k in ("mu", "safe_cells", "saturated_cells", "best_clearance")}
    rows += [[f"the executed map at μ = {m:.3g} (a coarser grid of the same box): cells keeping r unsaturated, saturated cells, farthest unsaturated pass",
              f"{int(k)}, {int(n)}, {1e3 * d:.1f} mm"]
             for m, k, n, d in zip(damping["mu"], damping["safe_cells"], damping["saturated_cells"], damping["best_clearance"])]
    return ["quantity", "value"], rows


def counterparts(reading: str, controller: str) -> dict[str, str]:
    """Each "under dynamics" claim (stage simulate's and evaluate's dynamic_scores') by the
    kinematic claim it repeats under rigid-body dynamics (control's executed reading, evaluate's)."""
    dynamic = f"under dynamics ({controller}): "
    return {
        "the field bypasses the obstacle (§4.2)": dynamic + "the hand keeps the safety radius",
        "no joint leaves its limits during avoidance (§4.2)": dynamic + "no joint leaves its limits",
        "no arm link touches an obstacle (issue 23)": dynamic + "no arm link touches an obstacle",
        "the goal is reached (issue 23)": dynamic + "the goal is reached",
        f"minimal intervention ({reading} reading): pushes along high-variance directions deviate more":
            dynamic + "pushes along high-variance directions deviate the hand more",
        f"minimal intervention ({reading} reading): deviation grows with the demonstrations' variance":
            dynamic + "deviation grows with the demonstrations' variance",
        f"the closed loop ({reading} reading) is stable at every step":
            dynamic + "the closed loop is stable, every push's deviation decays",
    }


DYNAMIC_HEADER = ["claim", "statistic", "value", "threshold", "verdict",
                  "under dynamics", "statistic", "value", "threshold", "verdict"]


def dynamic_verdict_table(rows: list[verdicts.Verdict], sim: Artifact) -> tuple[list[str], list[list[str]]]:
    """The kinematic claims beside their counterparts under dynamics, one row per statistic (the
    i-th row of a claim beside the i-th of its counterpart); then the dynamic rows without a
    kinematic counterpart (the effort rows: the kinematic model has no torque)."""
    controller = str(sim.attrs["controller"])
    pairs = counterparts(str(sim.attrs["reading"]), controller)
    own = {json.dumps(row, sort_keys=True) for row in json.loads(sim.attrs.get("verdicts", "[]"))}
    dynamic = [v for v in rows if v.claim.startswith("under dynamics (") or json.dumps(v.to_json(), sort_keys=True) in own]
    by_claim: dict[str, list[verdicts.Verdict]] = {}
    for v in rows:
        by_claim.setdefault(v.claim, []).append(v)
    prefix = f"under dynamics ({controller}): "
    table, used = [], set()
    for kinematic, counterpart in pairs.items():
        mine, theirs = by_claim.get(kinematic, []), [v for v in dynamic if v.claim == counterpart]
        for i in range(max(len(mine), len(theirs))):
            k = mine[i].row() if i < len(mine) else ["—"] * 6
            d = theirs[i].row() if i < len(theirs) else [counterpart, "—", "—", "—", "—", "—"]
            same = i < len(mine) and i < len(theirs) and mine[i].statistic == theirs[i].statistic
            table.append([kinematic if i < len(mine) else "—", *k[1:4], k[5],
                          d[0].removeprefix(prefix), "the same" if same else d[1], *d[2:4], d[5]])
            used.update(id(v) for v in theirs[i : i + 1])
    for v in dynamic:
        if id(v) not in used:
            d = v.row()
            table.append(["— (no kinematic counterpart)", "—", "—", "—", "—", d[0].removeprefix(prefix), d[1], *d[2:4], d[5]])
    return DYNAMIC_HEADER, table


def controllers_table(sim: Artifact) -> tuple[list[str], list[list[str]]]:
    """The simulated controllers side by side: what they spend, how far the pushes move the hand,
    the minimal-intervention statistics of each, the recovery and the saturation (simulate's
    metrics); the effort and the task-direction deviation also as a share of the PD's."""
    metrics = json.loads(sim.attrs["metrics"])
    controllers = _sim_controllers(sim)
    executed = str(sim.attrs["controller"])
    pushes = sim.array("pushes/variance", (None,)).shape[0]

    def value(c: str, key: str) -> float:
        entry = metrics.get(f"sim_{c}_{key}")
        return float("nan") if entry is None or entry[0] is None else float(entry[0])

    def against_pd(key: str, scale: float = 1.0):
        def cell(c: str) -> str:
            v = value(c, key)
            text = f"{scale * v:.4g}"
            if c != "pd" and "pd" in controllers:
                text += f" ({v / value('pd', key):.2f} × PD)"
            return text
        return cell

    rows = {
        "effort over the unpushed motion, ∫‖τ − g(q)‖² dt (N² m² s)": against_pd("effort_motion"),
        "mean effort over a push window (N² m² s)": against_pd("effort_pushes"),
        "task-direction deviation: mean hand deviation under the smallest-variance pushes (mm)": against_pd("task_deviation", 1e3),
        "pushes: median deviation ratio high / low": lambda c: f"{value(c, 'ratio'):.4g}",
        "pushes: share of instants where high variance deviates more": lambda c: f"{value(c, 'share'):.3g}",
        "pushes: Spearman of deviation against the variance along the push": lambda c: f"{value(c, 'spearman'):.3g}",
        "pushes not recovered within the window": lambda c: f"{int(value(c, 'unrecovered'))} of {pushes}",
        "slowest recovery after the push ends, an unrecovered push counted at the window's end (s)":
            lambda c: f"{value(c, 'recovery_max'):.3g}",
        "largest peak deviation (mm)": lambda c: f"{1e3 * value(c, 'peak_max'):.3g}",
        "share of joint-steps at an effort limit": lambda c: f"{100 * value(c, 'saturation_share'):.3g} %",
    }
    labels = {c: CONTROLLER_LABELS[c] + (", executed" if c == executed else "") for c in controllers}
    if "pd" in labels:
        labels["pd"] += f": K = {float(sim.attrs['pd_stiffness']):.3g} 1/s², D = {float(sim.attrs['pd_damping']):.3g} 1/s"
    return ["", *labels.values()], [[name, *(fn(c) for c in controllers)] for name, fn in rows.items()]


def dynamics_blocks(sim: Artifact, rows: list[verdicts.Verdict]) -> list[tuple]:
    """The report's section on the execution under rigid-body dynamics (stage simulate)."""
    a, spec = sim.attrs, sim.config["simulate"]
    controller, convergence = str(a["controller"]), float(a["convergence"])
    metrics = json.loads(a["metrics"])
    gap, model = (1e3 * float(metrics[key][0]) for key in ("sim_kinematic_gap", "sim_model_gap"))
    checked = ("within the check" if convergence < SIM_CONVERGENCE else
               "NOT within the check: lower simulate.dt" + (" or use simulate.integrator: rk4" if a["integrator"] == "euler" else ""))
    return [
        ("h", "Execution under rigid-body dynamics"),
        ("p", f"Stage simulate executes the control stage's {a['reading']} reading on the arm's rigid-body model (the "
              f"URDF's inertias and gravity, the {_effort_source(sim)} effort limits): MIC by computed torque, "
              "τ = M(q) u + h(q, q̇) (the paper's reading, which makes the arm the double integrator the LQT was "
              "designed on), MIC as an impedance, "
              "τ = g(q) + M̄ u (beyond the paper), and a constant-gain PD of MIC's mean stiffness and damping. "
              f"Evaluate scores the {controller} controller's motion as the kinematic one. Pushes: "
              f"{float(spec['push_force']):g} N on the hand for {float(spec['push_duration']):g} s at each push instant, "
              f"followed for {float(spec['push_window']):g} s, recovered once the hand stays within "
              f"{1e3 * float(spec['recovery']):g} mm of its unpushed path."),
        ("p", f"Integrated by {a['integrator']} at simulate.dt = {1e3 * float(a['dt']):g} ms; the convergence check, the "
              f"executed hand path at half the step, moves by at most {1e3 * convergence:.3g} mm "
              f"(the check asks < {1e3 * SIM_CONVERGENCE:g} mm): {checked}. The simulated hand path lies at most "
              f"{gap:.3g} mm from the kinematic one and {model:.3g} mm from the double integrator under the same held law."),
        ("p", "Each kinematic claim beside its counterpart under dynamics:"),
        ("table", *dynamic_verdict_table(rows, sim)),
        ("p", "The simulated controllers side by side:"),
        ("table", *controllers_table(sim)),
    ]


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    # The figures are drawn by other processes while this one reads the tables, then joins in.
    with _drawing(config, inputs) as drawing:
        evaluated = inputs["evaluate"]
        names = [name.removeprefix("metrics/") for name in evaluated.dataset_names() if name.startswith("metrics/")]
        metrics = {key: float(evaluated.array(f"metrics/{key}", ())) for key in names}
        units = {key: evaluated.units(f"metrics/{key}") for key in names}
        own = [verdicts.from_json(v) for v in json.loads(evaluated.attrs["verdicts"])]
        flags = json.loads(evaluated.attrs["flags"])
        rows = [[key, f"{value:.6g}", units[key], f"{ARM[key]:g}" if key in ARM else "—"] for key, value in metrics.items()]
        runs = seed_runs(config, inputs)
        per_seed, over = seed_tables(runs)
        executed = str(inputs["learn-hyper"].attrs["weights"])
        maps_table = field_map_table(inputs["train-cdmp"], inputs["learn-hyper"])
        mic_table = control_table(inputs["control"])
        crkr_table = learning_table(inputs["learn-hyper"], config.safety_radius)
        simulated = dynamics_blocks(inputs["simulate"], own)
        captioned = captions(inputs["simulate"])
        figures = drawing.result()
    blocks = [
        ("h", f"lamic report: {config.run.name}", 1),
        *provenance.report_block(config, provenance.files_read(inputs)),
        *[("p", f"FLAG: {flag}.") for flag in flags],
        ("p", f"Arm experiment (Duan et al. 2020, §4.2) from {config.source}, seed {config.run.seed}."),
        ("h", "The paper's claims on this run"),
        *verdict_blocks(own, executed),
        ("h", f"Over {len(runs)} seed{'s' * (len(runs) > 1)}"),
        ("p", f"Each seed redraws the demonstrations, the GMM initialisation and learning. A claim holds over "
              f"the seeds when it holds on at least {100 * verdicts.SEED_SHARE:.0f} % of them. The farthest "
              "unsaturated pass is the best closest approach any (γ, β) of the landscape's grid gives without "
              "flinging the arm against a joint limit: where it is below the safety radius, no setting of the "
              "field in the box keeps it. The steering side and the reach margin say where the executed hand passed "
              "the obstacle (up or down, away from the shoulder or towards it) and how far it still was from the "
              "arm's full stretch there: a failure next to a small margin is the arm's geometry, not the learning. "
              "Each companion run's own report (reports/<run>-seed<k>/) has its landscape."),
        *[block for title, table in per_seed.items() for block in (("p", f"{title}:"), ("table", *table))],
        *verdict_blocks(over, executed),
        ("h", "The field map"),
        ("table", *maps_table),
        ("h", "Minimal intervention control, both readings"),
        ("table", *mic_table),
        *simulated,
        ("h", "What learn-hyper learned"),
        ("table", *crkr_table),
        ("h", "Metrics"),
        ("table", ["metric", "this run", "unit", "paper"], rows),
        ("h", "Figures"),
        *[("figure", name, captioned[name], data) for name, data in figures.items()],
    ]
    files = {
        **figures,
        "report.md": document.markdown(blocks).encode(),
        "report.html": document.html_page(f"lamic report: {config.run.name}", blocks).encode(),
    }
    over_json = json.dumps([v.to_json() for v in over])
    return StageResult(
        datasets={f"metrics/{k}": Data(np.float64(v), units[k]) for k, v in metrics.items()},
        attrs={"seeds": json.dumps(list(runs)), "verdicts_over_seeds": over_json},
        files=files,
    )
