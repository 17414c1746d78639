"""The stages and the two pipelines they form. Each stage module reads its inputs, calls core/ and
returns its output; its module is imported only when it runs."""

from pipeline.stages.base import Stage, StageResult

DEMOS = Stage(
    name="demos",
    output="demos.h5",
    sections=("robot", "demos"),
    inputs=(),
    stochastic=True,
    module="shared.demos",
    reads="the robot and demos sections (and demos.path for recorded data)",
    writes="runs/<run>/demos.h5: t, q, qd, x, xd of every demonstration on one time grid",
)

# The toy example (paper §4.1): one demonstration feeds train-cdmp directly, once per field.
TOY = (
    DEMOS,
    Stage(
        name="train-cdmp",
        output="cdmp.h5",
        sections=("robot", "obstacle", "obstacles", "train_cdmp"),
        inputs=("demos",),
        stochastic=False,
        module="toy.train_cdmp",
        reads="demos.h5 and the robot, obstacle and train_cdmp sections",
        writes="runs/<run>/cdmp.h5: the DMP and one rollout without obstacle and one per field; with several "
        "demonstrations their GMR (gmr/*), with LASA or recorded ones the scene placed on its path (scene/*)",
    ),
    Stage(
        name="evaluate",
        output="metrics.h5",
        sections=("obstacle", "obstacles", "demos", "evaluate"),
        inputs=("demos", "train-cdmp"),
        stochastic=False,
        module="toy.evaluate",
        reads="demos.h5, cdmp.h5 and the obstacle, demos and evaluate sections",
        writes="runs/<run>/metrics.h5 (metrics and verdict rows) and reports/<run>/metrics.json",
    ),
    Stage(
        name="scan",
        output="scan.h5",
        sections=("robot", "obstacle", "obstacles", "demos", "train_cdmp", "evaluate", "scan"),
        inputs=(),
        stochastic=False,
        module="toy.scan",
        reads="the robot, obstacle, demos, train_cdmp, evaluate and scan sections",
        writes="runs/<run>/scan.h5: Table 1's metrics and the claims' ratios over the scan's bumps x durations "
        "(not applicable to LASA or recorded demonstrations)",
    ),
    Stage(
        name="report",
        output="report.h5",
        sections=("report",),
        inputs=("demos", "train-cdmp", "evaluate", "scan"),
        stochastic=False,
        module="toy.report",
        reads="demos.h5, cdmp.h5, metrics.h5, scan.h5, the report section and the metrics.h5 of each report.setups run",
        writes="reports/<run>/report.md, report.html, table1.csv, table1.md, fig4_toy.png, fig_scan.png",
        companion_input="evaluate",
        shared=False,
    ),
)

# The arm experiment (paper §4.2).
ARM = (
    DEMOS,
    Stage(
        name="fit",
        output="gmm.h5",
        sections=("fit",),
        inputs=("demos",),
        stochastic=True,
        module="arm.fit",
        reads="demos.h5 and the fit section",
        writes="runs/<run>/gmm.h5: GMMs over [t, x, xd] and [t, q, qd] with their log-likelihood traces",
    ),
    Stage(
        name="fuse",
        output="fused.h5",
        sections=("robot", "fuse"),
        inputs=("demos", "fit"),
        stochastic=False,
        module="arm.fuse",
        reads="demos.h5, gmm.h5 and the robot and fuse sections",
        writes="runs/<run>/fused.h5: GMR in both spaces, the null-space IK and the fused joint trajectory",
    ),
    Stage(
        name="train-cdmp",
        output="cdmp.h5",
        sections=("robot", "obstacle", "obstacles", "train_cdmp"),
        inputs=("fuse",),
        stochastic=False,
        module="arm.train_cdmp",
        reads="fused.h5 and the robot, obstacle and train_cdmp sections",
        writes="runs/<run>/cdmp.h5: the constrained DMP, a rollout without obstacle and one with the field",
    ),
    Stage(
        name="learn-hyper",
        output="crkr.h5",
        sections=("robot", "obstacle", "obstacles", "train_cdmp", "learn_hyper"),
        inputs=("train-cdmp",),
        stochastic=True,
        module="arm.learn_hyper",
        reads="cdmp.h5 and the robot, obstacle, train_cdmp and learn_hyper sections",
        writes="runs/<run>/crkr.h5: every trial, the learning curves, the greedy policies' results",
    ),
    Stage(
        name="control",
        output="control.h5",
        sections=("robot", "control"),
        inputs=("fuse", "train-cdmp", "learn-hyper"),
        stochastic=False,
        module="arm.control",
        reads="fused.h5, cdmp.h5, crkr.h5 and the robot and control sections",
        writes="runs/<run>/control.h5: states, commands, time-varying stiffness and damping, the push experiment",
    ),
    Stage(
        name="simulate",
        output="sim.h5",
        sections=("robot", "simulate"),
        inputs=("fuse", "control"),
        stochastic=False,
        module="arm.simulate",
        reads="fused.h5, control.h5 and the robot and simulate sections",
        writes="runs/<run>/sim.h5: the executed motion under rigid-body dynamics, its torques and the pushes as forces",
    ),
    Stage(
        name="evaluate",
        output="metrics.h5",
        sections=("robot", "obstacle", "obstacles", "evaluate"),
        inputs=("fuse", "train-cdmp", "learn-hyper", "control", "simulate"),
        stochastic=False,
        module="arm.evaluate",
        reads="fused.h5, cdmp.h5, crkr.h5, control.h5, sim.h5 and the robot, obstacle and evaluate sections",
        writes="runs/<run>/metrics.h5 and reports/<run>/metrics.json",
    ),
    Stage(
        name="report",
        output="report.h5",
        sections=("robot", "report", "obstacle", "obstacles"),
        inputs=("demos", "fit", "fuse", "train-cdmp", "learn-hyper", "control", "simulate", "evaluate"),
        stochastic=False,
        module="arm.report",
        reads="every artifact, the robot, report and obstacle sections and the metrics.h5 of each report.seeds run",
        writes="reports/<run>/report.md, report.html, fig5_gmm.png, fused_joints.png, fig7_cartesian.png, "
        "fig8_learning.png, fig_landscape.png, fig_field_maps.png, joints.png, gains_full.png, gains_position.png, mic_sensitivity.png, "
        "fig_scene.png, fig_clearance.png, fig_filmstrip.png, fig_sim_pushes.png, fig_sim_torques.png, fig_sim_paths.png",
        companion_input="evaluate",
        shared=False,
    ),
)

PIPELINES: dict[str, tuple[Stage, ...]] = {"toy": TOY, "arm": ARM}

__all__ = ["PIPELINES", "Stage", "StageResult"]
