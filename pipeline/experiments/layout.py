"""A run's layout: its stages, in order, and where its files live (runs/<run>/, reports/<run>/).

Light: no numerics and no HDF5, so every module of the runner can build on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.stages import PIPELINES, Stage

if TYPE_CHECKING:
    from pipeline.config import Config


@dataclass(frozen=True)
class Paths:
    """Where one experiment's files live: runs/<name>/ and reports/<name>/ under ``root``."""

    root: Path
    name: str

    @property
    def runs(self) -> Path:
        return self.root / "runs" / self.name

    @property
    def reports(self) -> Path:
        return self.root / "reports" / self.name

    def output(self, stage: Stage) -> Path:
        return self.runs / stage.output


def pipeline_for(config: Config) -> dict[str, Stage]:
    """The stages a config runs, by name, in order. The toy example skips fit and fuse (paper §4.1)."""
    return {stage.name: stage for stage in PIPELINES[config.kind]}


def stage_order() -> tuple[str, ...]:
    """Every stage name once, in pipeline order: the arm's, with each toy-only stage after the
    stage it follows in the toy (demos, fit, fuse, train-cdmp, learn-hyper, control, evaluate,
    scan, report)."""
    order = [s.name for s in PIPELINES["arm"]]
    toy = [s.name for s in PIPELINES["toy"]]
    for k, name in enumerate(toy):
        if name not in order:
            order.insert(order.index(toy[k - 1]) + 1 if k else 0, name)
    return tuple(order)
