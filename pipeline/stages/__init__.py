"""The stages, in pipeline order. Each module reads its inputs, calls core/ and returns its output."""

from pipeline.stages.base import Stage, StageResult

STAGES: dict[str, Stage] = {
    s.name: s
    for s in (
        Stage(
            name="demos",
            output="demos.h5",
            sections=("robot", "demos"),
            inputs=(),
            stochastic=True,
            module="demos",
            reads="the robot and demos sections",
            writes="runs/<run>/demos.h5: t, q, qd, x, xd of every demonstration",
        ),
        Stage(
            name="train-cdmp",
            output="cdmp.h5",
            sections=("robot", "obstacle", "train_cdmp"),
            inputs=("demos",),
            stochastic=False,
            module="train_cdmp",
            reads="demos.h5 and the robot, obstacle and train_cdmp sections",
            writes="runs/<run>/cdmp.h5: the DMP and one rollout without obstacle and one per field",
        ),
        Stage(
            name="evaluate",
            output="metrics.h5",
            sections=("obstacle", "evaluate"),
            inputs=("demos", "train-cdmp"),
            stochastic=False,
            module="evaluate",
            reads="demos.h5, cdmp.h5 and the obstacle and evaluate sections",
            writes="runs/<run>/metrics.h5 and reports/<run>/metrics.json",
        ),
        Stage(
            name="report",
            output="report.h5",
            sections=("report",),
            inputs=("demos", "train-cdmp", "evaluate"),
            stochastic=False,
            module="report",
            reads="demos.h5, cdmp.h5, metrics.h5 and the report section",
            writes="reports/<run>/table1.csv, table1.md, fig4_toy.png (listed in runs/<run>/report.h5)",
        ),
    )
}

__all__ = ["STAGES", "Stage", "StageResult"]
