"""The toy pipeline's config (paper §4.1): a point robot, one 2-D demonstration, a DMP per field,
the scan of Table 1's ratios and the report."""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

from pydantic import Field, model_validator

from pipeline.config.limits import MAX_SAMPLES, MAX_TOTAL_SAMPLES, MIN_PATH, check_size, steps_bound
from pipeline.config.sections import (
    Coordinate,
    DmpSection,
    Duration,
    Experiment,
    Fields,
    Length,
    Margin,
    Obstacle,
    ends_clear,
    SceneList,
    PathText,
    Point,
    ReportSection,
    RunSection,
    Section,
)


class PointRobot(Section):
    """The toy's point robot: identity kinematics, its coordinates are the Cartesian position (m).

    With ``lower`` and ``upper`` the DMP is a constrained DMP in tanh space (21)-(22); without
    them it is a plain DMP, as in the paper's toy example.
    """

    kind: Literal["point"]
    dim: Literal[2, 3] = 2
    lower: list[Coordinate] | None = None
    upper: list[Coordinate] | None = None

    @model_validator(mode="after")
    def _limits(self):
        if (self.lower is None) != (self.upper is None):
            raise ValueError("give both lower and upper, or neither")
        if self.lower is not None:
            if len(self.lower) != self.dim or len(self.upper) != self.dim:
                raise ValueError(f"lower and upper need {self.dim} values each")
            bad = [i for i, (lo, hi) in enumerate(zip(self.lower, self.upper)) if not lo < hi]
            if bad:
                raise ValueError(f"limits inverted or empty in coordinate {bad[0]}: need lower < upper")
        return self


class ToyDemos(Section):
    """One synthetic demonstration for the toy example (paper §4.1).

    The paper gives only the start (0, 0) and the goal (1, 0). The path is a minimum-jerk motion
    from start to goal with a lateral sine bump of height ``bump`` (m) at mid-path,
    y = bump sin(pi s), s the minimum-jerk progress. A straight line aimed at the obstacle would get
    no Fajen steering at all (r = 0 in (14)), so the bump, or an obstacle moved off the straight
    path (configs/toy_straight.yaml), is what lets the two fields be compared.
    """

    kind: Literal["toy"]
    start: Point = [0.0, 0.0]
    goal: Point = [1.0, 0.0]
    bump: Coordinate = 0.05
    duration: Duration = 0.2
    dt: Length = 1e-3

    @model_validator(mode="after")
    def _grid(self):
        if len(self.start) != len(self.goal):
            raise ValueError("start and goal need the same number of coordinates")
        gap = math.dist(self.start, self.goal)
        if not gap >= MIN_PATH:
            raise ValueError(
                f"goal lies {gap:.3g} m from start; at least {MIN_PATH:g} m needed: a path of no length has no shape to compare"
            )
        if self.duration / self.dt < 2.0:
            raise ValueError(f"duration / dt must give at least 2 time steps, got {self.duration / self.dt:.3g}")
        check_size("duration / dt + 1", self.duration / self.dt + 1, MAX_SAMPLES, "samples", "raise demos.dt or shorten demos.duration")
        return self

    @property
    def n_samples(self) -> int:
        return int(round(self.duration / self.dt)) + 1


class ToyScan(Section):
    """The toy's sweep (stage scan): Table 1's two ratios for every demonstration of ``bumps`` (m)
    x ``durations`` (s), each the toy path of ToyDemos with everything else as configured. Both
    lists strictly increasing."""

    bumps: Annotated[list[Margin], Field(min_length=1, max_length=100)] = [round(0.01 * i, 2) for i in range(12)]
    durations: Annotated[list[Duration], Field(min_length=1, max_length=100)] = [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]

    @model_validator(mode="after")
    def _increasing(self):
        for key in ("bumps", "durations"):
            values = getattr(self, key)
            if any(b <= a for a, b in zip(values, values[1:])):
                raise ValueError(f"scan.{key} must be strictly increasing")
        return self


class TrainCdmp(DmpSection):
    """The toy's DMP, fitted to the demonstration and reproduced without and with each field."""

    divergence_margin: Length = 1.0
    fields: Fields


class Evaluate(Section):
    """Metrics on the time-indexed paths, resampled to ``n_samples`` points each."""

    n_samples: Annotated[int, Field(ge=3, le=100_000)] = 101


class ToyReport(ReportSection):
    """``setups``: other toy configs (paths relative to this config's folder) whose Table 1 this
    report shows beside its own. Each is a companion run that `lamic run` brings up to date first."""

    setups: Annotated[list[PathText], Field(max_length=20)] = []


class ToyConfig(Experiment):
    """The toy example (paper §4.1): one 2-D demonstration, a DMP per field, Table 1."""

    kind: ClassVar[str] = "toy"

    run: RunSection
    robot: PointRobot
    obstacle: Obstacle | None = None
    obstacles: SceneList | None = None
    demos: ToyDemos
    train_cdmp: TrainCdmp
    evaluate: Evaluate = Evaluate()
    scan: ToyScan = ToyScan()
    report: ToyReport = ToyReport()

    @model_validator(mode="after")
    def _dimensions(self):
        dim = self.robot.dim
        if self.scan.durations[0] / self.demos.dt < 2.0:
            raise ValueError(f"scan.durations: {self.scan.durations[0]:g} s is less than 2 steps of demos.dt")
        # a path must cover the scan's longest motion too
        self.check_scene(dim, max(self.demos.duration, self.scan.durations[-1]), " (robot.dim)")
        for key, value in (("demos.start", self.demos.start), ("demos.goal", self.demos.goal)):
            if len(value) != dim:
                raise ValueError(f"{key} needs {dim} coordinates (robot.dim), got {len(value)}")
        ends = [(self.demos.start, 0.0, "demos.start", "start"), (self.demos.goal, self.demos.duration, "demos.goal", "end")]
        collision = ends_clear(self.scene, self.scene_key, ends)
        if collision:
            raise ValueError(collision)
        return self

    @model_validator(mode="after")
    def _sizes(self):
        demos, longest = self.demos, self.scan.durations[-1]  # strictly increasing
        steps_bound(demos.duration, self.train_cdmp.dt)
        hint = "raise demos.dt or shorten scan.durations"
        check_size(f"scan.durations: {longest:g} s / demos.dt + 1", longest / demos.dt + 1, MAX_SAMPLES, "samples", hint)
        check_size(f"scan.bumps: {len(self.scan.bumps)} bumps x ({longest:g} s / demos.dt + 1)",
                   len(self.scan.bumps) * (longest / demos.dt + 1), MAX_TOTAL_SAMPLES, "samples", f"{hint}, or give fewer scan.bumps")
        steps_bound(longest, self.train_cdmp.dt, "train_cdmp.dt (scan.durations)")
        return self
