"""Stage order, freshness and locking of a run folder.

A stage's output is *fresh* when it exists, is complete, still holds the content it was written
with, was computed from the config sections the stage reads as they are now (and from the same
seed, for a stochastic stage) and from input artifacts whose content is what it recorded, every
report file it wrote is unchanged, and every upstream stage is fresh. Only content counts: ``touch`` changes nothing, and a comment, blank line or key
order in the YAML changes nothing either because the validated sections are compared.

numpy (and through pipeline.artifacts, h5py) is imported where it is used: `lamic status` loads
no stage module and `lamic --help` not even this one (issue 13, a fast start).
"""

from __future__ import annotations

import fcntl
import json
import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pipeline
from pipeline import artifacts
from pipeline.artifacts import Artifact
from pipeline.config import PATH_KEYS, Config, load_config, section_dump
from pipeline.errors import LamicError, StageOrderError
from pipeline.stages import PIPELINES, Stage, StageResult
from pipeline.stages.base import COMPANION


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


def pipeline_for(config: Config) -> dict[str, Stage]:
    """The stages a config runs, by name, in order. The toy example skips fit and fuse (DESIGN.md)."""
    return {stage.name: stage for stage in PIPELINES[config.kind]}


def external_files(stage: Stage, config: Config) -> dict[str, Path]:
    """Files outside runs/ that a stage reads because its config sections name them, by key."""
    files = {}
    for section, key in PATH_KEYS:
        if section in stage.sections:
            value = getattr(getattr(config, section), key, None)
            if value:
                files[f"{section}.{key}"] = Path(value)
    return files


def companions(config: Config) -> list[Config]:
    """The runs whose results this run's report shows beside its own, as loaded configs.

    * An arm config's ``report.seeds``: every seed k other than run.seed is the same config and
      overrides with run.seed = k, run.name = <name>-seed<k>.
    * A toy config's ``report.setups``: each named config file (relative to this one's folder).

    A companion has no companions of its own.
    """
    if config.kind == "arm":
        return [seed_variant(config, k) for k in config.report.seeds if k != config.run.seed]
    folder = Path(config.source).parent
    return [load_config(folder / name, ["report.setups=[]"]) for name in config.report.setups]


def seed_variant(config: Config, seed: int) -> Config:
    """The same experiment under another seed, as run <name>-seed<k>, without companions; the
    config itself for its own seed."""
    if seed == config.run.seed:
        return config
    alone = "report.seeds=[]" if config.kind == "arm" else "report.setups=[]"
    return load_config(config.source, [*config.overrides, f"run.seed={seed}", f"run.name={config.run.name}-seed{seed}", alone])


def _companion_statuses(stage: Stage, config: Config, paths: Paths) -> dict[str, Status]:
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


def _file_hash(path: Path) -> str | None:
    try:
        return artifacts.sha256_bytes(path.read_bytes())
    except OSError:
        return None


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
    if not path.exists():
        return Status(stage.name, "missing", f"{path} does not exist")
    try:
        art = Artifact(path, stage.name)
    except StageOrderError as err:
        return Status(stage.name, "incomplete", str(err).removeprefix(f"{path}: "))
    content = art.content_hash()
    if content != art.attrs.get("content_sha256"):
        return Status(stage.name, "stale", f"{path.name} was modified after it was written")

    def stale(reason: str) -> Status:
        return Status(stage.name, "stale", reason, content)

    version = pipeline.__version__
    if art.attrs.get("lamic_version") != version:
        return stale(f"written by lamic {art.attrs.get('lamic_version')}, this is {version}")
    changed = _diff(art.config, section_dump(config, stage.sections))
    if changed:
        return stale("config changed: " + ", ".join(changed))
    if stage.stochastic and art.attrs.get("seed") != config.run.seed:
        return stale(f"run.seed changed ({art.attrs.get('seed')} -> {config.run.seed})")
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
    for path in external_files(stage, config).values():
        if recorded.get(str(path)) != _file_hash(path):
            return stale(f"input file {path} changed or is missing")
    companion = _companion_statuses(stage, config, paths)
    for name, status in companion.items():
        if not status.fresh:
            return stale(f"companion run {name}: {status.stage} is {status.state}")
        if recorded.get(COMPANION + name) != status.content:
            return stale(f"companion run {name}: {status.stage} changed since this stage ran")
    if any(key.startswith(COMPANION) and key.removeprefix(COMPANION) not in companion for key in recorded):
        return stale("its companion runs changed")
    for rel, digest in art.files.items():
        target = paths.root / rel
        if not target.exists():
            return stale(f"{rel} is missing")
        if artifacts.sha256_bytes(target.read_bytes()) != digest:
            return stale(f"{rel} was changed after it was written")
    return Status(stage.name, "fresh", content=content)


def statuses(config: Config, paths: Paths, until: str | None = None) -> dict[str, Status]:
    """Status of every stage of the config's pipeline, by name, in pipeline order; with ``until``,
    of the stages up to and including that one only."""
    out: dict[str, Status] = {}
    for stage in pipeline_for(config).values():
        out[stage.name] = stage_status(stage, config, paths, out)
        if stage.name == until:
            break
    return out


@contextmanager
def locked(paths: Paths):
    """Hold the run folder's lock, or refuse at once if another lamic process holds it.

    The lock is an flock on runs/<run>/.lock: the kernel drops it when its holder dies, so a lock
    left by a killed process never blocks a later run. Holding it, any temp file in the run or
    report folder is a leftover of an interrupted writer and is removed.
    """
    try:
        paths.runs.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LamicError(f"{paths.runs}: cannot create the run folder: {err.strerror or err}") from None
    lock_path = paths.runs / ".lock"
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise LamicError(f"{lock_path}: cannot create the run lock: {err.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise LamicError(
                f"{paths.runs}: in use by lamic process {holder}; wait for it to finish"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        for folder in (paths.runs, paths.reports):
            if folder.is_dir():
                for stray in folder.glob(f"*{artifacts.TMP_MARK}*"):
                    stray.unlink(missing_ok=True)
        yield
    finally:
        os.close(fd)


def _check_writable(paths: Paths) -> None:
    for folder in (paths.runs, paths.reports):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise LamicError(f"{folder}: cannot create the folder: {err.strerror}") from None
        if not os.access(folder, os.W_OK):
            raise LamicError(f"{folder}: not writable; lamic writes its outputs there")


def execute(
    stage: Stage, config: Config, paths: Paths, config_file: str, upstream: dict[str, Status] | None = None
) -> tuple[Path, StageResult]:
    """Run one stage whose inputs are fresh and publish its artifact. Call under ``locked``.

    ``upstream`` is the caller's ``statuses`` of this very moment, if it has them.
    Returns the artifact's path and the stage's result (for its summary and warnings).
    """
    import numpy as np

    upstream = upstream if upstream is not None else statuses(config, paths)
    for name in stage.inputs:
        up = upstream[name]
        if not up.fresh:
            raise StageOrderError(
                f"stage {stage.name} needs {name}, which is {up.state} ({up.reason}); "
                f"run `lamic {name} --config {config_file}` or `lamic run --config {config_file}` first"
            )
    _check_writable(paths)
    stages = pipeline_for(config)
    inputs = {name: Artifact(paths.output(stages[name]), name) for name in stage.inputs}
    recorded = {inputs[n].path.name: upstream[n].content for n in stage.inputs}
    for key, path in external_files(stage, config).items():
        digest = _file_hash(path)
        if digest is None:
            state = "cannot be read" if path.exists() else "does not exist"
            raise LamicError(f"{config.source}: {key}: {path} {state}")
        recorded[str(path)] = digest
    for name, status in _companion_statuses(stage, config, paths).items():
        if not status.fresh:
            raise StageOrderError(
                f"stage {stage.name} needs companion run {name}, whose {status.stage} is {status.state} "
                f"({status.reason}); run `lamic run --config {config_file}` first, which runs it"
            )
        other = paths.output(pipeline_for(config)[status.stage]).name
        inputs[COMPANION + name] = Artifact(Paths(paths.root, name).runs / other, status.stage)
        recorded[COMPANION + name] = status.content
    rng = np.random.default_rng([config.run.seed, _stage_key(stage.name)])
    result: StageResult = stage.run(config, inputs, rng, paths.reports)
    # The report files become visible together, and only once the artifact that lists them is
    # published: written as temp files first, moved into place after it.
    staged, files = [], {}
    try:
        for rel, data in result.files.items():
            target = paths.reports / rel
            tmp, files[str(target.relative_to(paths.root))] = artifacts.stage_file(target, data)
            staged.append((tmp, target))
        out = paths.output(stage)
        artifacts.write_artifact(
            out,
            stage=stage.name,
            config=section_dump(config, stage.sections),
            inputs=recorded,
            seed=config.run.seed,
            datasets=result.datasets,
            attrs=result.attrs,
            files=files,
        )
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, target in staged:
        artifacts.publish_file(tmp, target)
    return out, result


def _stage_key(name: str) -> int:
    """A stable integer per stage name, so each stage draws its own random stream from the seed."""
    return int(artifacts.sha256_text(name)[:8], 16)

