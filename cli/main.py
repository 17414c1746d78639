"""The lamic command line: parse, load the config, call the runner. No numerics, no HDF5 here.

Every user-fixable problem arrives as a LamicError and leaves as one line on stderr with exit
status 2; an interrupted command says so and exits 130.

Importing this module loads typer and the stage table only: the runner, the config models
(pydantic), numpy and h5py are imported by the commands that use them, so that `lamic --help` and
`lamic <command> --help` start fast (issue 13). tests/test_startup.py holds that line.
"""

from __future__ import annotations

import functools
import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from pipeline.errors import LamicError
from pipeline.stages import PIPELINES, Stage

if TYPE_CHECKING:
    from pipeline import runner
    from pipeline.config import Config

app = typer.Typer(
    name="lamic",
    help=(
        "Learning to avoid obstacles with minimal intervention control (Duan et al. 2020), as a "
        "batch experiment runner. Each stage reads its sections of a YAML config and the HDF5 "
        "artifacts of earlier stages in runs/<run>/, and writes its own; reports go to "
        "reports/<run>/. `lamic run` runs every stale stage in order."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

ConfigOption = Annotated[Path, typer.Option("--config", "-c", help="Experiment config (YAML).")]
SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config value before validation: section.key=value (repeatable)."),
]
ForceOption = Annotated[bool, typer.Option("--force", help="Rerun even if the output is fresh.")]
QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]


def _guarded(fn):
    """Turn LamicError into one stderr line + exit 2, and Ctrl-C into one line + exit 130."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except LamicError as err:
            typer.echo(f"lamic: error: {err}", err=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            typer.echo("lamic: interrupted; the stage in progress wrote nothing", err=True)
            raise typer.Exit(130) from None

    return wrapper


def _setup(config: Path, sets: list[str] | None) -> tuple[Config, runner.Paths]:
    from pipeline import runner
    from pipeline.config import load_config

    cfg = load_config(config, sets or [])
    return cfg, runner.Paths(root=Path("."), name=cfg.run.name)


def _run_stale(stage: Stage, cfg: Config, paths: runner.Paths, config: Path, force: bool, quiet: bool, skip: str):
    """Run a stage unless it is fresh (and not forced); say which, unless quiet."""
    from pipeline import progress, runner

    current = runner.statuses(cfg, paths)
    if current[stage.name].fresh and not force:
        if not quiet:
            typer.echo(f"{stage.name:<12} {skip}")
        return
    start = time.perf_counter()
    progress.enabled = not quiet
    out, result = runner.execute(stage, cfg, paths, str(config), upstream=current)
    for warning in result.warnings:
        typer.echo(f"lamic: warning: {warning}", err=True)
    if not quiet:
        typer.echo(f"{stage.name:<12} wrote {out} ({time.perf_counter() - start:.2f} s)")
        if result.summary:
            typer.echo(f"{'':<12} {result.summary}")


def _stage_help(name: str) -> str:
    """What a stage command reads and writes, for every pipeline that has the stage."""
    parts = []
    for kind, stages in PIPELINES.items():
        for stage in stages:
            if stage.name == name:
                parts.append(f"[{kind}] Reads {stage.reads}. Writes {stage.writes}.")
    if len({p.split("] ", 1)[1] for p in parts}) == 1:
        parts = [parts[0].split("] ", 1)[1]]
    return f"Run stage {name}. " + " ".join(parts)


def _run_named_stage(name: str, config: Path, sets: list[str] | None, force: bool, quiet: bool) -> None:
    from pipeline import runner

    cfg, paths = _setup(config, sets)
    stages = runner.pipeline_for(cfg)
    if name not in stages:
        raise LamicError(
            f"{config}: stage {name} is not part of the {cfg.kind} pipeline; its stages are {', '.join(stages)}"
        )
    with runner.locked(paths):
        _run_stale(stages[name], cfg, paths, config, force, quiet, "fresh, nothing to do (--force reruns it)")


def _stage_command(name: str):
    @_guarded
    def command(config: ConfigOption, set_: SetOption = None, force: ForceOption = False, quiet: QuietOption = False):
        _run_named_stage(name, config, set_, force, quiet)

    command.__doc__ = _stage_help(name)
    return command


@app.command("demos", help=_stage_help("demos"))
@_guarded
def demos_command(
    config: ConfigOption,
    set_: SetOption = None,
    force: ForceOption = False,
    quiet: QuietOption = False,
    from_: Annotated[
        Path | None,
        typer.Option("--from", help="Import recorded demonstrations (CSV or demos.h5) instead of the config's source."),
    ] = None,
):
    sets = list(set_ or [])
    if from_ is not None:
        # The same as a demos section {kind: file, path: FILE}; the artifact records it as config.
        sets.append("demos=" + json.dumps({"kind": "file", "path": str(from_.resolve())}))
    _run_named_stage("demos", config, sets, force, quiet)


for _name in dict.fromkeys(stage.name for stages in PIPELINES.values() for stage in stages):
    if _name != "demos":
        app.command(name=_name)(_stage_command(_name))


@app.command("run")
@_guarded
def run_command(
    config: ConfigOption,
    set_: SetOption = None,
    force: ForceOption = False,
    quiet: QuietOption = False,
    until: Annotated[str | None, typer.Option("--until", help="Stop after this stage.")] = None,
):
    """Run the config's stages in order, skipping those that are fresh. Reads the config; writes
    every stage's artifact in runs/<run>/ and the reports in reports/<run>/."""
    cfg, paths = _setup(config, set_)
    _run_pipeline(cfg, paths, config, force, quiet, until)
    if not quiet:
        typer.echo(f"reports in {paths.reports}/")


def _run_pipeline(cfg: Config, paths: runner.Paths, config: Path, force: bool, quiet: bool, until: str | None = None) -> None:
    """Run a config's stale stages in order (up to ``until``), its companion runs before the stage
    that reads them."""
    from pipeline import runner

    stages = runner.pipeline_for(cfg)
    if until is not None and until not in stages:
        raise LamicError(f"--until {until}: not a stage of the {cfg.kind} pipeline; its stages are {', '.join(stages)}")
    with runner.locked(paths):
        for stage in stages.values():
            if stage.companion_input is not None:
                others = runner.companions(cfg)
                for other in others:
                    if not quiet:
                        typer.echo(f"-- companion run {other.run.name}")
                    _run_pipeline(other, runner.Paths(paths.root, other.run.name), Path(other.source), force, quiet)
                if others and not quiet:
                    typer.echo(f"-- run {cfg.run.name}")
            _run_stale(stage, cfg, paths, config, force, quiet, "fresh, skipped")
            if stage.name == until:
                break


def _seed_list(text: str) -> list[int]:
    """'0-4' or '0,2,7' (or a mix) -> seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        low, dash, high = part.strip().partition("-")
        if not low.isdigit() or (dash and not high.isdigit()):
            raise LamicError(f"--seeds {text!r}: expected seeds such as 0-4 or 0,2,7")
        seeds += list(range(int(low), int(high) + 1)) if dash else [int(low)]
    if len(set(seeds)) != len(seeds) or not 2 <= len(seeds) <= 100:
        raise LamicError(f"--seeds {text!r}: expected 2 to 100 distinct seeds")
    return seeds


@app.command("baseline")
@_guarded
def baseline_command(
    configs: Annotated[list[Path], typer.Option("--config", "-c", help="A config to baseline; repeat for several.")],
    seeds: Annotated[str, typer.Option("--seeds", help="The seeds, e.g. 0-9 or 0,2,7.")] = "0-9",
    out: Annotated[Path, typer.Option("--out", help="Folder of the baseline files.")] = Path("reports/baseline"),
    set_: SetOption = None,
    quiet: QuietOption = False,
):
    """Run each config under every seed (runs <name>-seed<k>, the config's own seed as <name>)
    and write <out>/<name>.json: per metric the mean, std and n over the seeds, the better
    direction and the tolerance `lamic compare` judges by (the rule is in pipeline.baseline)."""
    from pipeline import artifacts, baseline, compare, runner

    chosen = _seed_list(seeds)
    made_at = baseline.commit()  # before the runs: the files this command writes make the tree dirty
    for config in configs:
        base, _ = _setup(config, set_)
        samples = {}
        for seed in chosen:
            cfg = runner.seed_variant(base, seed)
            paths = runner.Paths(Path("."), cfg.run.name)
            if not quiet:
                typer.echo(f"-- {cfg.run.name} (seed {seed})")
            _run_pipeline(cfg, paths, Path(cfg.source), False, quiet)
            samples[seed] = compare.read_metrics(paths.reports / "metrics.json")
        params = artifacts.artifact_configs(runner.Paths(Path("."), base.run.name).runs)
        document = baseline.document(samples, [str(config)], params, made_at)
        target = out / f"{base.run.name}.json"
        artifacts.write_file_atomic(target, (json.dumps(document, indent=2, sort_keys=True) + "\n").encode())
        typer.echo(f"wrote {target}: {len(document['metrics'])} metrics over seeds {seeds}")


@app.command("compare")
@_guarded
def compare_command(
    files: Annotated[
        list[Path],
        typer.Argument(help="NEW BASELINE (a run's metrics.json and a baseline from `make baseline`), or three or more metrics files."),
    ],
):
    """Compare a run's metrics with a baseline: metric, new, baseline, Δ, Δ %, tolerance and a
    verdict of better, worse, within or changed; exits 1 if a gated metric is worse beyond its
    tolerance or missing. With three or more files, show them side by side. Both list the config
    keys that differ. Reads the files (and their runs' artifacts for the params); writes nothing."""
    from pipeline import compare

    if len(files) < 2:
        raise LamicError("compare needs NEW BASELINE, or three or more metrics files")
    if len(files) > 2:
        typer.echo(compare.side_by_side(files))
        typer.echo(compare.params_diff(files))
        return
    rows = compare.compare(*files)
    typer.echo(compare.format_rows(rows))
    typer.echo(compare.params_diff(files))
    failed = [r.metric for r in rows if r.failed]
    if failed:
        typer.echo(f"lamic: {len(failed)} metric(s) worse than the baseline allows or missing: {', '.join(failed)}", err=True)
        raise typer.Exit(1)


@app.command("status")
@_guarded
def status_command(config: ConfigOption, set_: SetOption = None):
    """Print each stage as fresh, stale, missing or incomplete, with the reason. Reads the config
    and runs/<run>/; writes nothing."""
    from pipeline import runner

    cfg, paths = _setup(config, set_)
    _numpy_without_blas_threads()
    for s in runner.statuses(cfg, paths).values():
        typer.echo(f"{s.stage:<12} {s.state:<10} {s.reason}".rstrip())
    readers: dict[tuple[str, Path], list[str]] = {}
    for stage in runner.pipeline_for(cfg).values():
        for key, path in runner.external_files(stage, cfg).items():
            readers.setdefault((key, path), []).append(stage.name)
    for (key, path), names in readers.items():  # config paths, as resolved
        typer.echo(f"{key} = {path} (read by {', '.join(names)})")


def _numpy_without_blas_threads() -> None:
    """Load numpy with a single OpenBLAS thread, for a command that does no linear algebra
    (status reads artifacts and hashes them): OpenBLAS starts a thread per core and sets up its
    buffers as numpy loads, some 50 ms of a command's start on a 2-core machine. Nothing else
    changes: a process that has numpy already (a test calling the CLI in-process) or whose user
    chose the thread count is left alone, and the variable is gone again once numpy is loaded, so
    no later import or child process sees it."""
    if "numpy" in sys.modules or any(v in os.environ for v in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")):
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        import numpy  # noqa: F401
    finally:
        del os.environ["OPENBLAS_NUM_THREADS"]


def _version(value: bool):
    if value:
        from pipeline import __version__

        typer.echo(f"lamic {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
):
    pass


def main() -> None:  # console-script entry point
    sys.exit(app())
