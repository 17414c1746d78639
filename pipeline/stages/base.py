"""What a stage is, and what it hands back to the runner."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.names import COMPANION  # noqa: F401  (re-exported: the stages name companions' inputs with it)

if TYPE_CHECKING:  # only for the annotations: `lamic --help` must not load numpy, h5py or pydantic
    import numpy as np

    from pipeline.config import Config
    from pipeline.store import Artifact, Data


@dataclass
class StageResult:
    """A stage's output: datasets and attributes for its artifact, report files by name, and for
    the person who ran it a one-line summary of what it found and any warnings."""

    datasets: dict[str, Data]
    attrs: dict = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    summary: str = ""
    warnings: list[str] = field(default_factory=list)
    reused_from: str = ""  # the run that computed it, when it came from the stage cache


# run(config, inputs by stage name, the stage's random generator, reports folder) -> StageResult
StageFn = Callable[["Config", "dict[str, Artifact]", "np.random.Generator", Path], StageResult]


@dataclass(frozen=True)
class Stage:
    """One step of the pipeline.

    Attributes
    ----------
    name : str
        CLI name, e.g. "train-cdmp".
    output : str
        Artifact file name in runs/<run>/.
    sections : tuple of str
        Config sections the stage reads; a change in any marks it stale.
    inputs : tuple of str
        Upstream stages whose artifacts it reads.
    stochastic : bool
        Whether it draws random numbers, so that run.seed is part of its freshness.
    module : str
        The module under pipeline.stages whose ``run`` (a StageFn) is the stage. It is imported
        only when the stage runs, so that `lamic status` need not load matplotlib.
    reads, writes : str
        One line each for the help text.
    companion_input : str or None
        For a stage that also reads companion runs (runner.companions: other seeds or set-ups of
        the same experiment), the stage of theirs whose artifact it reads. It gets them in its
        inputs as ``"companion:<run name>"``.
    shared : bool
        Whether runs may share its result through the stage cache (pipeline.experiments.cache): False for a
        stage whose output names its run (a report), so equal inputs do not make equal outputs.
    """

    name: str
    output: str
    sections: tuple[str, ...]
    inputs: tuple[str, ...]
    stochastic: bool
    module: str
    reads: str
    writes: str
    companion_input: str | None = None
    shared: bool = True

    def run(self, config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
        fn: StageFn = importlib.import_module(f"pipeline.stages.{self.module}").run
        return fn(config, inputs, rng, reports)
