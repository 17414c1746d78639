"""Running a config's stages as the commands do: one stage (`lamic <stage>`), or every stale stage
in order with the companion runs before the stage that reads them (`lamic run`, `lamic baseline`).

What happens is reported as it happens, as events through the caller's ``report`` callback (the
CLI prints them): a stage done or found fresh (StageDone), a companion run starting
(CompanionStart) and the run going on after its companions (RunResumes), a companion run that
another lamic process is using, waited for (Waiting), a baseline's seed run starting (SeedStart).

A companion run is shared by design (several runs' reports show toy_straight), so two runs at once
may both want it: the second waits for it, up to ``companion_wait`` seconds (COMPANION_WAIT by
default), and then refuses. The run a command is named for is still refused at once when it is
busy (pipeline.experiments.locks says why).

``again`` is the user's config and overrides (messages.again), for the commands a refusal suggests.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pipeline import progress
from pipeline.config import Config
from pipeline.errors import LamicError
from pipeline.experiments import runner
from pipeline.experiments.messages import again as again_text
from pipeline.stages import Stage


@dataclass(frozen=True)
class StageDone:
    """A stage brought up to date, ``out`` its artifact, or found fresh (``out`` None). ``number``
    of ``total`` counts it in its run ([3/8]; None for a single stage command); ``depth`` is 1 for
    a stage of a companion run."""

    stage: str
    out: Path | None = None
    seconds: float = 0.0
    summary: str = ""
    warnings: tuple[str, ...] = ()
    number: int | None = None
    total: int | None = None
    depth: int = 0


@dataclass(frozen=True)
class CompanionStart:
    """Companion run ``run``, the ``k``-th of ``n``, starts: ``reader`` is the stage that reads it."""

    run: str
    k: int
    n: int
    reader: str
    depth: int = 0


@dataclass(frozen=True)
class RunResumes:
    """Run ``run`` goes on after its companion runs."""

    run: str
    depth: int = 0


@dataclass(frozen=True)
class Waiting:
    """A companion run's lock is held by another lamic process: ``text`` says whose and how long
    this one waits for it."""

    text: str
    depth: int = 0


@dataclass(frozen=True)
class SeedStart:
    """`lamic baseline` starts run ``run``, its config under ``seed``."""

    run: str
    seed: int


Event = StageDone | CompanionStart | RunResumes | Waiting | SeedStart
Report = Callable[[Event], None]

COMPANION_WAIT = 600.0  # s a run waits for a companion run another lamic process is using


def run_stage(stage: Stage, config: Config, paths: runner.Paths, again: str, *, force: bool, quiet: bool, report: Report,
              number: int | None = None, total: int | None = None, depth: int = 0) -> None:
    """Run a stage unless it is fresh (and not forced), under the run's lock; report which.
    ``quiet``: no progress bars."""
    start = time.perf_counter()
    progress.enabled = not quiet
    out, result = runner.run_if_stale(stage, config, paths, again, force=force)
    if result is None:
        report(StageDone(stage.name, number=number, total=total, depth=depth))
        return
    report(StageDone(stage.name, out, time.perf_counter() - start, result.summary, tuple(result.warnings), number, total, depth))


def run_pipeline(config: Config, paths: runner.Paths, again: str, *, force: bool, quiet: bool, report: Report,
                 until: str | None = None, depth: int = 0, companion_wait: float = COMPANION_WAIT,
                 wait: float | None = None) -> None:
    """Run a config's stale stages in order (up to ``until``), holding its lock, its companion runs
    before the stage that reads them. ``wait``: how long to wait for this run's lock if another
    process holds it (None: refuse at once); each companion run's is waited for ``companion_wait``."""
    stages = runner.pipeline_for(config)
    if until is not None and until not in stages:
        raise LamicError(f"--until {until}: not a stage of the {config.kind} pipeline; its stages are {', '.join(stages)}")
    names = list(stages)
    total = names.index(until) + 1 if until is not None else len(names)

    def waiting(text: str) -> None:
        report(Waiting(text, depth))

    with runner.locked(paths, wait, waiting):
        for number, stage in enumerate(stages.values(), 1):
            if stage.companion_input is not None:
                others = runner.companions(config)
                for k, other in enumerate(others, 1):
                    report(CompanionStart(other.run.name, k, len(others), stage.name, depth))
                    run_pipeline(other, runner.Paths(paths.root, other.run.name), again_text(other.source, other.overrides),
                                 force=force, quiet=quiet, report=report, depth=depth + 1, wait=companion_wait,
                                 companion_wait=companion_wait)
                if others:
                    report(RunResumes(config.run.name, depth))
            run_stage(stage, config, paths, again, force=force, quiet=quiet, report=report, number=number, total=total, depth=depth)
            if stage.name == until:
                break


def run(config_file: Path, sets: list[str], *, force: bool, quiet: bool, report: Report, until: str | None = None,
        root: Path = Path("."), companion_wait: float = COMPANION_WAIT) -> tuple[runner.Paths, bool]:
    """`lamic run`: the config's run (with its recorded import) brought up to date up to
    ``until``. Returns its paths and whether it ran to the end of its pipeline."""
    config, paths = runner.load(config_file, sets, root)
    run_pipeline(config, paths, again_text(config_file, sets), force=force, quiet=quiet, report=report, until=until,
                 companion_wait=companion_wait)
    return paths, until in (None, list(runner.pipeline_for(config))[-1])


def run_named_stage(name: str, config_file: Path, sets: list[str], *, force: bool, quiet: bool, report: Report,
                    imported: list[str] | None = None, source: Path | None = None, root: Path = Path(".")) -> None:
    """`lamic <stage>`: run one stage of the config's run if stale. ``imported`` (with its
    ``source`` file) are the overrides of `lamic demos --from`: applied before ``sets`` and, once
    the stage has run, recorded as the run's import (runner.remember_import), so later commands
    keep them."""
    config, paths = runner.load(config_file, [*(imported or []), *sets], root)
    stages = runner.pipeline_for(config)
    if name not in stages:
        raise LamicError(
            f"{config_file}: stage {name} is not part of the {config.kind} pipeline; its stages are {', '.join(stages)}"
        )
    with runner.locked(paths):
        run_stage(stages[name], config, paths, again_text(config_file, sets), force=force, quiet=quiet, report=report)
        if imported:
            runner.remember_import(paths, imported, source)
