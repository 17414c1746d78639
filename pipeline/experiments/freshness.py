"""Whether a stage's output is fresh, and why not.

A stage's output is *fresh* when it exists, is complete, still holds the content it was written
with, belongs to this run (a run folder copied or renamed holds another run's results), was
computed from the config sections the stage reads as they are now (and from the same seed, for a
stochastic stage), from input artifacts whose content is what it recorded and from input files
(robot.urdf, demos.path, and the URDF robot.model resolves to in the icub-models wheel) whose
bytes are those it recorded, every report file it wrote (recorded relative to reports/<run>/) is
unchanged, the code the stage runs is the code it ran (pipeline.codehash: its module and the lamic
modules that imports, compared as parsed code), and every upstream stage is fresh. Only content
counts: ``touch`` changes nothing, and a comment, blank line or key order in the YAML, or a comment
or docstring in the code, changes nothing either because validated sections and parsed code are
compared.

numpy (and through pipeline.store, h5py) is imported where it is used: `lamic status` loads
no stage module (issue 13, a fast start).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pipeline
from pipeline import store
from pipeline.config import Config, section_dump
from pipeline.errors import LamicError, StageOrderError
from pipeline import codehash
from pipeline.experiments.companions import companions
from pipeline.experiments.inputs import file_hash, input_files
from pipeline.experiments.layout import Paths, pipeline_for
from pipeline.stages import Stage
from pipeline.stages.base import COMPANION
from pipeline.store import Artifact


@dataclass(frozen=True)
class Status:
    """A stage's state: 'fresh', 'stale', 'missing' or 'incomplete', with the reason, and the
    content hash of its artifact when that is intact (so its consumers need not hash it again)."""

    stage: str
    state: str
    reason: str = ""
    content: str = ""

    @property
    def fresh(self) -> bool:
        return self.state == "fresh"


def statuses(config: Config, paths: Paths, until: str | None = None) -> dict[str, Status]:
    """Status of every stage of the config's pipeline, by name, in pipeline order; with ``until``,
    of the stages up to and including that one only."""
    out: dict[str, Status] = {}
    for stage in pipeline_for(config).values():
        out[stage.name] = stage_status(stage, config, paths, out)
        if stage.name == until:
            break
    return out


def companion_statuses(stage: Stage, config: Config, paths: Paths) -> dict[str, Status]:
    """The status of each companion's ``stage.companion_input``, by companion run name."""
    if stage.companion_input is None:
        return {}
    out = {}
    for other in companions(config):
        if other.run.name == config.run.name:
            raise LamicError(f"{config.source}: report.setups: {other.source} has this run's name {other.run.name!r}")
        # Only that stage and its upstream: the companion's later stages (its report) say nothing here.
        out[other.run.name] = statuses(other, Paths(paths.root, other.run.name), until=stage.companion_input)[stage.companion_input]
    return out


def _diff(old, new, prefix: str = "") -> list[str]:
    """Dotted key paths where two JSON-like values differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += _diff(old.get(key), new.get(key), f"{prefix}.{key}" if prefix else key)
        return out
    return [] if old == new else [f"{prefix} ({json.dumps(old)} -> {json.dumps(new)})"]


def stage_status(stage: Stage, config: Config, paths: Paths, upstream: dict[str, Status]) -> Status:
    """Why a stage's output is or is not fresh (see the module docstring)."""
    path = paths.output(stage)
    if not path.exists() and not path.is_symlink():
        return Status(stage.name, "missing", f"{path} does not exist")
    try:
        art = Artifact(path, stage.name)
        content = art.content_hash()
    except store.Damaged as err:  # not a file, not HDF5, damaged attributes or objects
        return Status(stage.name, "incomplete", f"{path.name}: {err.message}")
    except StageOrderError as err:
        return Status(stage.name, "incomplete", str(err).removeprefix(f"{path}: "))
    if content != art.attrs.get("content_sha256"):
        return Status(stage.name, "stale", f"{path.name} was modified after it was written")

    def stale(reason: str) -> Status:
        return Status(stage.name, "stale", reason, content)

    version = pipeline.__version__
    if art.attrs.get("lamic_version") != version:
        return stale(f"written by lamic {art.attrs.get('lamic_version')}, this is {version}")
    # A run folder copied or moved under another name holds the other run's results.
    if art.run is None:
        return stale("artifact names no run (written before artifacts did); rerun it")
    if art.run != paths.name:
        return stale(f"artifact {path.name} belongs to run {art.run}, not {paths.name}: a run folder copied or renamed")
    changed = _diff(art.config, section_dump(config, stage.sections))
    if changed:
        return stale("config changed: " + ", ".join(changed))
    if stage.stochastic and art.attrs.get("seed") != config.run.seed:
        return stale(f"run.seed changed ({art.attrs.get('seed')} -> {config.run.seed})")
    edited = _code_changes(art, stage)
    if edited is None:
        return stale("artifact records no code hashes (written before lamic recorded its code); rerun it")
    if edited:
        return stale("code changed: " + ", ".join(edited))
    for name in stage.inputs:
        up = upstream[name]
        if not up.fresh:
            return stale(f"upstream {name} is {up.state}")
    recorded = art.inputs
    stages = pipeline_for(config)
    for name in stage.inputs:
        source = paths.output(stages[name])
        if recorded.get(source.name) != upstream[name].content:
            return stale(f"input {source.name} changed since this stage ran")
    for path in input_files(stage, config).values():
        if recorded.get(str(path)) != file_hash(path):
            return stale(f"input file {path} changed or is missing")
    companion = companion_statuses(stage, config, paths)
    for name, status in companion.items():
        if not status.fresh:
            return stale(f"companion run {name}: {status.stage} is {status.state}")
        if recorded.get(COMPANION + name) != status.content:
            return stale(f"companion run {name}: {status.stage} changed since this stage ran")
    if any(key.startswith(COMPANION) and key.removeprefix(COMPANION) not in companion for key in recorded):
        return stale("its companion runs changed")
    for rel, digest in art.files.items():  # named relative to the run's report folder
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            return stale(f"its list of report files names {rel!r}, outside {paths.reports}")
        target = paths.reports / rel
        shown = _shown(target, paths)
        try:
            got = store.file_digest(target, stage.name)
        except FileNotFoundError:
            return stale(f"{shown} is missing")
        except store.Damaged as err:
            return stale(f"{shown}: {err.message}")
        if got != digest:
            return stale(f"{shown} was changed after it was written")
    return Status(stage.name, "fresh", content=content)


def code_attrs(stage: Stage) -> dict[str, str]:
    """The artifact attribute that records the code a stage runs: {"code": JSON {file: hash}}."""
    return {"code": store.canonical_json(codehash.stage_code(stage.module))}


def _code_changes(art: Artifact, stage: Stage) -> list[str] | None:
    """The lamic files whose code differs from what the stage ran when it wrote ``art``, or None
    if the artifact recorded none."""
    try:
        recorded = json.loads(art.attrs.get("code", ""))
    except (TypeError, ValueError):
        recorded = None
    if not isinstance(recorded, dict):
        return None
    return codehash.changed(recorded, codehash.stage_code(stage.module))


def _shown(path: Path, paths: Paths) -> Path:
    """A path as the user knows it: relative to the working root, e.g. reports/toy/metrics.json."""
    try:
        return path.relative_to(paths.root)
    except ValueError:
        return path
