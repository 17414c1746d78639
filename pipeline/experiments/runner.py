"""Running a stage: run it if stale, and publish its artifact, report files and the run's records.

The run's other concerns live in modules of their own, and this one gives their names to its
callers too (``runner.Paths``, ``runner.locked``, ``runner.statuses`` ...), so that
``from pipeline.experiments import runner`` is the whole of it:

* pipeline.experiments.layout: Paths, pipeline_for (a run's stages and folders);
* pipeline.experiments.imports: load (a command's config with the run's import), the import record;
* pipeline.experiments.freshness: Status, statuses, stage_status, code_attrs (why a stage is fresh);
* pipeline.experiments.inputs: external_files, input_files, model_file (files outside runs/);
* pipeline.experiments.companions: companions, seed_variant;
* pipeline.experiments.locks: the run lock, which ``locked`` takes once the run's name is found
  not to collide with a sweep's (pipeline.names.conflict).

numpy (and through pipeline.store, h5py) is imported where it is used: `lamic status` loads
no stage module and `lamic --help` not even this one (issue 13, a fast start).
"""

from __future__ import annotations

import json
import os
from contextlib import nullcontext
from pathlib import Path

from pipeline import codehash, store
from pipeline.config import Config, section_dump
from pipeline.errors import LamicError, StageOrderError
from pipeline.experiments import cache
from pipeline.experiments.companions import companions, seed_variant
from pipeline.experiments.freshness import Status, code_attrs, companion_statuses, stage_status, statuses
from pipeline.experiments.imports import IMPORT, forget_import, imported_overrides, load, remember_import
from pipeline.experiments.inputs import external_files, file_hash, input_files, model_file
from pipeline.experiments.layout import Paths, pipeline_for
from pipeline.experiments.locks import locked
from pipeline.stages import Stage, StageResult
from pipeline.stages.base import COMPANION
from pipeline.store import Artifact

__all__ = [
    "IMPORT", "Paths", "Status", "code_attrs", "companions", "execute", "external_files", "forget_import",
    "imported_overrides", "input_files", "load", "locked", "model_file", "pipeline_for", "remember_import",
    "run_if_stale", "seed_variant", "stage_status", "statuses",
]


def run_if_stale(stage: Stage, config: Config, paths: Paths, config_file: str, *, force: bool = False
                 ) -> tuple[Path | None, StageResult | None]:
    """Run one stage unless it is fresh (and not ``force``); call under ``locked``. Returns its
    artifact's path and result, or (None, None) for a fresh stage. Only this stage and those
    upstream of it are checked: what follows it says nothing about it."""
    current = statuses(config, paths, until=stage.name)
    if current[stage.name].fresh and not force:
        return None, None
    return execute(stage, config, paths, config_file, upstream=current, force=force)


def _check_writable(paths: Paths) -> None:
    for folder in (paths.runs, paths.reports):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise LamicError(f"{folder}: cannot create the folder: {err.strerror}") from None
        if not os.access(folder, os.W_OK):
            raise LamicError(f"{folder}: not writable; lamic writes its outputs there")


def execute(
    stage: Stage, config: Config, paths: Paths, config_file: str, upstream: dict[str, Status] | None = None,
    *, force: bool = False, use_cache: bool = True,
) -> tuple[Path, StageResult]:
    """Run one stage whose inputs are fresh and publish its artifact. Call under ``locked``.

    ``upstream`` is the caller's ``statuses`` of this very moment, if it has them. A shared stage
    whose key (pipeline.experiments.cache) is in the stage cache is not computed: its cached result is
    published into this run; ``force`` computes it anyway, ``use_cache`` False bypasses the cache.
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
    for key, path in input_files(stage, config).items():
        digest = file_hash(path)
        if digest is None:
            state = "cannot be read" if path.exists() else "does not exist"
            raise LamicError(f"{config.source}: {key}: {path} {state}")
        recorded[str(path)] = digest
    for name, status in companion_statuses(stage, config, paths).items():
        if not status.fresh:
            raise StageOrderError(
                f"stage {stage.name} needs companion run {name}, whose {status.stage} is {status.state} "
                f"({status.reason}); run `lamic run --config {config_file}` first, which runs it"
            )
        other = paths.output(pipeline_for(config)[status.stage]).name
        inputs[COMPANION + name] = Artifact(Paths(paths.root, name).runs / other, status.stage)
        recorded[COMPANION + name] = status.content
    store = cache.Cache(paths.root) if stage.shared and use_cache else None
    k = None
    if store is not None:
        seed = config.run.seed if stage.stochastic else None
        k = cache.key(stage, section_dump(config, stage.sections), seed, recorded, codehash.stage_code(stage.module))
    with store.computing(k) if store is not None else nullcontext():
        hit = store.lookup(k, stage.name) if store is not None and not force else None
        if hit is not None:
            result = store.materialized(hit, stage.name)
        else:
            rng = np.random.default_rng([config.run.seed, _stage_key(stage.name)])
            result = stage.run(config, inputs, rng, paths.reports)
        out = _publish(stage, config, paths, recorded, result)
        if store is not None and hit is None:
            store.store(k, stage.name, out, {rel: paths.reports / rel for rel in result.files}, paths.name)
    return out, result


def _publish(stage: Stage, config: Config, paths: Paths, recorded: dict[str, str], result: StageResult) -> Path:
    """Publish a stage's result as its artifact, its report files and the run's records."""
    # The stage's outputs become visible together, and only once its artifact is accepted: the
    # artifact is built and checked first (a refused one writes nothing), then it and the report
    # files it lists are written as temp files, and the commit moves them all into place. Any
    # failure or interruption before the commit removes every temp file (store.Publication).
    out = paths.output(stage)
    files = {rel: store.sha256_bytes(data) for rel, data in result.files.items()}
    with store.Publication() as publication:
        publication.artifact(
            out,
            stage=stage.name,
            config=section_dump(config, stage.sections),
            inputs=recorded,
            seed=config.run.seed,
            datasets=result.datasets,
            attrs={**result.attrs, **code_attrs(stage)},
            files=files,  # relative to reports/<run>/: they belong to the run, not to its name
            run=paths.name,
        )
        for rel, data in result.files.items():
            publication.file(paths.reports / rel, data)
        for name, data in _run_records(config).items():
            publication.file(paths.runs / name, data)
        publication.commit()
    return out


def _run_records(config: Config) -> dict[str, bytes]:
    """runs/<run>/provenance.json and config.yaml as of this command (pipeline.provenance): the
    config, overrides and every external file the run's stages read, with its sha256."""
    import yaml

    from pipeline import provenance

    files = {}
    for stage in pipeline_for(config).values():
        for key, path in input_files(stage, config).items():
            files[key] = {"path": str(path), "sha256": file_hash(path)}
    record = provenance.run_record(config, files)
    # report.setups name config files relative to the run's config file; config.yaml, in runs/<run>/,
    # names them absolutely so that it remakes the run from there. (The config keeps them as given:
    # a working folder moved whole keeps its reports fresh.)
    if config.kind == "toy":
        report = record["resolved"]["report"]
        report["setups"] = [str((Path(config.source).parent / name).resolve()) for name in report["setups"]]
    header = f"# The resolved config of run {config.run.name}, from {config.source}"
    header += "".join(f"\n#   --set {item}" for item in config.overrides) + "\n"
    return {
        "provenance.json": (json.dumps(record, indent=2, sort_keys=True) + "\n").encode(),
        "config.yaml": (header + yaml.safe_dump(record["resolved"], sort_keys=False)).encode(),
    }


def _stage_key(name: str) -> int:
    """A stable integer per stage name, so each stage draws its own random stream from the seed."""
    return int(store.sha256_text(name)[:8], 16)
