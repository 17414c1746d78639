"""Stage order, freshness and locking of a run folder.

A stage's output is *fresh* when it exists, is complete, still holds the content it was written
with, belongs to this run (a run folder copied or renamed holds another run's results), was
computed from the config sections the stage reads as they are now (and from the same seed, for a
stochastic stage), from input artifacts whose content is what it recorded and from input files
(robot.urdf, demos.path, and the URDF robot.model resolves to in the icub-models wheel) whose
bytes are those it recorded, every report file it wrote (recorded relative to reports/<run>/) is
unchanged, the code the stage runs is the code it ran (pipeline.experiments.codehash: its module and the lamic
modules that imports, compared as parsed code), and every upstream stage is fresh. Only content
counts: ``touch`` changes nothing, and a comment, blank line or key order in the YAML, or a comment
or docstring in the code, changes nothing either because validated sections and parsed code are
compared.

numpy (and through pipeline.store, h5py) is imported where it is used: `lamic status` loads
no stage module and `lamic --help` not even this one (issue 13, a fast start).
"""

from __future__ import annotations

import fcntl
import json
import os
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path

import pipeline
from pipeline import store
from pipeline.experiments import cache, codehash
from pipeline.store import Artifact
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


IMPORT = "import.json"  # runs/<run>/import.json: the demonstrations `lamic demos --from` imported


def load(config_file: Path, sets: list[str], root: Path = Path(".")) -> tuple[Config, Paths]:
    """The config of a command (the file, then the run's import, then ``sets``) and its paths.

    A run whose demonstrations were imported (`lamic demos --from FILE`, see ``remember_import``)
    keeps them: its runs/<run>/import.json holds the overrides that import applied, and every
    later command on that run applies them before its own ``--set``, so `lamic status` and
    `lamic run` see the import as the run's demos section, not as a change to undo.
    """
    config = load_config(config_file, sets)
    paths = Paths(root=root, name=config.run.name)
    imported = imported_overrides(paths)
    if imported:
        config = load_config(config_file, [*imported, *sets])
    return config, paths


def imported_overrides(paths: Paths) -> list[str]:
    """The overrides of the run's recorded import, or [] if it has none."""
    from pipeline.userfile import read_bounded

    path = paths.runs / IMPORT
    if not path.exists():
        return []
    data = read_bounded(path, 64 * 1024, refusal="cannot read the run's import record", missing="missing")
    try:
        overrides = json.loads(data)["overrides"]
    except (ValueError, KeyError, TypeError):
        overrides = None
    if not (isinstance(overrides, list) and all(isinstance(o, str) and o.startswith("demos.") for o in overrides)):
        raise LamicError(f"{path}: not an import record of lamic (expected {{\"overrides\": [\"demos.kind=file\", ...]}}); "
                         f"remove it, or rerun `lamic demos --from FILE`")
    return overrides


def remember_import(paths: Paths, overrides: list[str], file: Path) -> None:
    """Record that the run's demos are imported from ``file`` by ``overrides`` (under ``locked``)."""
    record = {"overrides": overrides, "file": str(file.resolve()), "sha256": _file_hash(file)}
    store.write_file_atomic(paths.runs / IMPORT, (json.dumps(record, indent=2) + "\n").encode())


def forget_import(paths: Paths) -> bool:
    """Drop the run's import record (under ``locked``); whether there was one."""
    path = paths.runs / IMPORT
    existed = path.exists()
    path.unlink(missing_ok=True)
    return existed


def pipeline_for(config: Config) -> dict[str, Stage]:
    """The stages a config runs, by name, in order. The toy example skips fit and fuse (paper §4.1)."""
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


def input_files(stage: Stage, config: Config) -> dict[str, Path]:
    """Every file outside runs/ a stage reads, by key, each a hashed input of its artifact: the
    paths its config sections name (``external_files``) and, for a stage that reads the robot,
    the URDF that ``robot.model`` resolves to in the installed icub-models wheel (key
    "robot.model"), so that another wheel version, with other limits, makes the stage stale.
    """
    files = external_files(stage, config)
    if "robot" in stage.sections:
        model = model_file(config)
        if model is not None:
            files["robot.model"] = model
    return files


def model_file(config: Config) -> Path | None:
    """The URDF that a config's ``robot.model`` resolves to in the installed icub-models wheel
    (what pipeline.robots.make_robot loads), or None for a robot that names no model."""
    robot = config.robot
    name = getattr(robot, "model", None)
    if getattr(robot, "kind", None) != "urdf" or getattr(robot, "urdf", None) is not None or not name:
        return None
    import icub_models  # light: no numerics, unlike pipeline.robots, which `lamic status` never loads

    if name not in icub_models.get_robot_names():
        from pipeline.robots import icub_model_file

        icub_model_file(name, config.source or "config")  # raises the one-line error naming the valid models
    return Path(icub_models.get_model_file(name))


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
    """sha256 of an input file, or None if it is missing or no readable regular file (a FIFO is
    refused without blocking)."""
    try:
        return store.file_digest(path, "")
    except (OSError, StageOrderError):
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
    left by a killed process never blocks a later run. The lock file is opened without following a
    symlink and without truncating it, and must be a regular file with no other name that holds
    nothing but a pid: lamic writes its own pid there only once it holds the lock, and never
    touches a file that is not its lock. Holding it, any temp file in the run or report folder is
    a leftover of an interrupted writer and is removed.

    A command that leaves the run folder holding nothing but the lock (it was refused before it
    wrote anything) removes the lock and the folders it created, so a refused command leaves
    nothing behind. The lock is removed while held, so a process that locks a lock file checks
    that the file is still the one under that name, and tries again if not.
    """
    created = [*_missing(paths.runs, paths.root), *_missing(paths.reports, paths.root)]
    fd = _acquire(paths)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        for folder in (paths.runs, paths.reports):
            if folder.is_dir():
                for stray in folder.glob(f"*{store.TMP_MARK}*"):
                    if not stray.is_dir() or stray.is_symlink():
                        try:
                            stray.unlink(missing_ok=True)
                        except OSError:
                            pass
        yield
    finally:
        try:
            _tidy(paths, created)
        finally:
            os.close(fd)


def _acquire(paths: Paths) -> int:
    """Open and flock runs/<run>/.lock, creating the folder; the locked descriptor."""
    lock_path = paths.runs / ".lock"
    for _ in range(100):  # another process may remove an empty run's lock in between (_tidy)
        try:
            paths.runs.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise LamicError(f"{paths.runs}: cannot create the run folder: {err.strerror or err}") from None
        try:
            fd = _open_lock(lock_path)
        except FileNotFoundError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise LamicError(f"{paths.runs}: in use by lamic process {holder}; wait for it to finish") from None
        except OSError as err:
            os.close(fd)
            raise LamicError(f"{lock_path}: cannot lock the run: {err.strerror or err}") from None
        try:
            current = os.stat(lock_path, follow_symlinks=False).st_ino
        except FileNotFoundError:
            current = None
        if current != os.fstat(fd).st_ino:  # removed (or replaced) before we locked it
            os.close(fd)
            continue
        held = os.pread(fd, 64, 0).strip()
        if held and not held.isdigit():
            os.close(fd)
            raise LamicError(f"{lock_path}: holds something other than a lamic pid, so it is not lamic's run lock; remove it")
        return fd
    raise LamicError(f"{lock_path}: the run lock keeps being removed by another process; try again")


def _missing(folder: Path, root: Path) -> list[Path]:
    """The folders from ``folder`` up to (not including) ``root`` that do not exist, deepest first:
    those a command creates for its run (runs/, runs/<sweep>/, runs/<run>/)."""
    out = []
    while folder != root and folder.parent != folder and not folder.exists():
        out.append(folder)
        folder = folder.parent
    return out


def _tidy(paths: Paths, created: list[Path]) -> None:
    """Remove the lock of a run folder that holds nothing else, and the empty folders this
    command created (call holding the lock)."""
    try:
        if {p.name for p in paths.runs.iterdir()} != {".lock"}:
            return
        (paths.runs / ".lock").unlink()
    except OSError:
        return
    for folder in created:
        try:
            folder.rmdir()  # only if empty
        except OSError:
            pass


def _open_lock(lock_path: Path) -> int:
    """Open (or create) the run lock file: never through a symlink, never truncating, and only a
    regular file with a single name (a hard link to another file would have lamic overwrite it)."""
    import errno
    import stat

    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except FileNotFoundError:  # the run folder was removed meanwhile: the caller tries again
        raise
    except OSError as err:
        try:
            mode = os.lstat(lock_path).st_mode
        except OSError:
            mode = stat.S_IFREG
        if err.errno == errno.ELOOP or stat.S_ISLNK(mode):
            raise LamicError(f"{lock_path}: a symbolic link where lamic keeps the run lock; remove it") from None
        if not stat.S_ISREG(mode):
            raise LamicError(f"{lock_path}: {store._kind(mode)} where lamic keeps the run lock; remove it") from None
        raise LamicError(f"{lock_path}: cannot open the run lock: {err.strerror or err}") from None
    info = os.fstat(fd)
    problem = None
    if not stat.S_ISREG(info.st_mode):
        problem = f"{store._kind(info.st_mode)} where lamic keeps the run lock"
    elif info.st_nlink != 1:
        problem = f"a file with {info.st_nlink} names (hard links) where lamic keeps the run lock"
    elif info.st_size > 32:
        problem = "a file of more than a pid where lamic keeps the run lock"
    if problem:
        os.close(fd)
        raise LamicError(f"{lock_path}: {problem}; remove it")
    return fd


def _check_writable(paths: Paths) -> None:
    for folder in (paths.runs, paths.reports):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise LamicError(f"{folder}: cannot create the folder: {err.strerror}") from None
        if not os.access(folder, os.W_OK):
            raise LamicError(f"{folder}: not writable; lamic writes its outputs there")


def run_if_stale(stage: Stage, config: Config, paths: Paths, config_file: str, *, force: bool = False
                 ) -> tuple[Path | None, StageResult | None]:
    """Run one stage unless it is fresh (and not ``force``); call under ``locked``. Returns its
    artifact's path and result, or (None, None) for a fresh stage. Only this stage and those
    upstream of it are checked: what follows it says nothing about it."""
    current = statuses(config, paths, until=stage.name)
    if current[stage.name].fresh and not force:
        return None, None
    return execute(stage, config, paths, config_file, upstream=current, force=force)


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
            files[key] = {"path": str(path), "sha256": _file_hash(path)}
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

