"""The lamic command line: parse, call one function of pipeline.experiments, print. No numerics,
no HDF5 here: what a command does (running stages with their companions, a baseline's seeds,
what clean removes, export's checks, a sweep) is in pipeline.experiments, which hands back what to
print, or reports its progress through a callback (_printer).

Every user-fixable problem arrives as a LamicError (or as an exception of reading the input, such
as an OSError naming a file) and leaves as one line on stderr with exit status 2, with the
numerical warnings that preceded it appended to that line rather than printed before it; an
interrupted command says so and exits 130 (cli.guard). The help's layout is cli.help.

Importing this module loads typer, the stage table and pipeline.experiments' light modules
(completion, layout, messages) only: the runner, the config models (pydantic), numpy and h5py are
imported by the commands that use them, so that `lamic --help` and `lamic <command> --help` start
fast (issue 13). tests/test_startup.py holds that line.

Every suggested command repeats the user's own --config and --set flags (messages.again).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated, Literal

import typer

from cli.guard import guarded
from cli.help import LABELS, STAGE_NAMES, Group, arrange, pipelines_text, stage_help
from pipeline.errors import LamicError
from pipeline.experiments import completion
from pipeline.experiments.messages import again, one_line
from pipeline.stages import PIPELINES

# Help is plain text (rich_markup_mode=None): rich markup would swallow "[t, x, xd]" and the like,
# and click's formatter needs no rich at all. Completion: `lamic --install-completion`.
app = typer.Typer(
    name="lamic",
    help=(
        "Learning to avoid obstacles with minimal intervention control (Duan et al. 2020), as a "
        "batch experiment runner. Each stage reads its sections of a YAML config and the HDF5 "
        "artifacts of earlier stages in runs/<run>/, and writes its own; reports go to "
        "reports/<run>/. `lamic run` runs every stale stage in order.\n\n"
        + pipelines_text()
        + "\n\nShell completion: `lamic --install-completion` (bash, zsh, fish), then open a new shell."
    ),
    no_args_is_help=True,
    add_completion=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    cls=Group,
)

ConfigOption = Annotated[Path, typer.Option("--config", "-c", metavar="FILE", help="Experiment config (YAML).")]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY=VALUE",
        help="Override a config value before validation, the value read as YAML: --set run.name=mine, "
        "--set obstacle.position=[0.3,0.01], or one element of a list, --set obstacle.position.0=0.35 "
        "(repeatable, applied in order).",
    ),
]
ForceOption = Annotated[bool, typer.Option("--force", help="Rerun even if the output is fresh, computing it again rather than taking it from the stage cache.")]
QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors (no progress bar either).")]
StageName = Literal[STAGE_NAMES]  # type: ignore[valid-type]  (the choices typer checks --until and STAGE against)


def _printer(quiet: bool, skip: str, brief: bool = False):
    """The report callback of pipeline.experiments.pipeline_run: prints each event as it comes.
    A stage done is ``[k/N] stage wrote <artifact> (<time>)`` and its summary; a fresh one,
    ``stage`` and ``skip``; a companion run's lines are indented. Its warnings, and a companion run
    waited for, go to stderr, also when ``quiet``, which prints nothing else.

    ``brief`` (`lamic run --brief`): a fresh stage is listed only if it is the run's last (its
    --until stage, [N/N]), and a companion run's heading only if one of its stages is listed; so
    that the Makefile's recipes, one `lamic run --until STAGE` per stage, list each stage once."""
    from pipeline.experiments import pipeline_run as events

    pending: list[str] = []  # a companion run's heading, printed before its first listed stage
    shown = {"companion": False}  # whether a companion's heading was printed since the run's last heading

    def say(line: str) -> None:
        for heading in pending:
            typer.echo(heading)
            shown["companion"] = True
        pending.clear()
        typer.echo(line)

    def show(event) -> None:
        indent = "   " * getattr(event, "depth", 0)
        if isinstance(event, events.StageDone):
            for warning in event.warnings:
                typer.echo(f"lamic: warning: {warning}", err=True)
            if quiet:
                return
            step = f"[{event.number}/{event.total}] " if event.number is not None else ""
            if event.out is None:
                if not brief or (event.depth == 0 and event.number == event.total):
                    say(f"{indent}{step}{event.stage:<12} {skip}")
                return
            say(f"{indent}{step}{event.stage:<12} wrote {event.out} ({event.seconds:.2f} s)")
            if event.summary:
                typer.echo(f"{indent}{'':<{len(step) + 12}} {event.summary}")
        elif isinstance(event, events.Waiting):
            typer.echo(f"lamic: {event.text}", err=True)
        elif quiet:
            return
        elif isinstance(event, events.CompanionStart):
            heading = f"{indent}-- companion run {event.run} ({event.k} of {event.n}), read by {event.reader}"
            if not brief:
                say(heading)
            else:
                pending[:] = [heading]  # the previous companion listed nothing: its heading goes
        elif isinstance(event, events.RunResumes):
            pending.clear()
            if not brief or shown["companion"]:
                say(f"{indent}-- run {event.run}")
            shown["companion"] = False
        elif isinstance(event, events.SeedStart):
            say(f"-- {event.run} (seed {event.seed})")

    return show


def _run_stage_command(name: str, config: Path, sets: list[str] | None, force: bool, quiet: bool,
                       imported: list[str] | None = None, source: Path | None = None) -> None:
    """Run one stage of the config's run if stale (pipeline_run.run_named_stage); ``imported``
    and ``source`` are those of `lamic demos --from`."""
    from pipeline.experiments import pipeline_run

    skip = f"fresh, nothing to do (`lamic {name} --config {again(config, sets)} --force` reruns it)"
    pipeline_run.run_named_stage(name, config, list(sets or []), force=force, quiet=quiet, report=_printer(quiet, skip),
                                 imported=imported, source=source)


def _stage_command(name: str):
    def command(config: ConfigOption, set_: SetOption = None, force: ForceOption = False, quiet: QuietOption = False):
        _run_stage_command(name, config, set_, force, quiet)

    command.__name__ = command.__qualname__ = f"{name.replace('-', '_')}_command"  # names the command in a refusal
    command.__doc__ = stage_help(name)
    return guarded(command)


FROM_HELP = (
    "Import recorded demonstrations (CSV or demos.h5; the arm's in its joints, the toy's in x, y(, z) in m) "
    "instead of the config's: the same as "
    "--set demos.kind=file --set demos.path=FILE (but FILE is relative to the working folder, where "
    "demos.path is relative to the config's), which keeps the config's demos.dt and demos.margin. --from "
    "applies first, then each --set in order; a --set of demos, demos.kind or demos.path would undo "
    "--from and is refused. The import sticks: it is recorded in runs/<run>/import.json, and every "
    "later command on the run uses it, so `lamic run` goes on with these demonstrations."
)
NO_IMPORT_HELP = "Forget the run's import (runs/<run>/import.json) and use the config's demos section again."


@app.command("demos", help=stage_help("demos") + "\n\n--from FILE imports recorded demonstrations into the run (see --from).")
@guarded
def demos_command(
    config: ConfigOption,
    set_: SetOption = None,
    force: ForceOption = False,
    quiet: QuietOption = False,
    from_: Annotated[Path | None, typer.Option("--from", metavar="FILE", help=FROM_HELP)] = None,
    no_import: Annotated[bool, typer.Option("--no-import", help=NO_IMPORT_HELP)] = False,
):
    from pipeline.experiments import imports

    sets = list(set_ or [])
    if from_ is not None and no_import:
        raise LamicError("--from and --no-import: give one or the other")
    if no_import:
        paths = imports.drop_import(config, sets)
        if paths is not None and not quiet:
            typer.echo(f"forgot the import of {paths.runs}; demos come from {config} again")
    imported = imports.from_overrides(config, from_, sets) if from_ is not None else None
    _run_stage_command("demos", config, sets, force, quiet, imported, from_)


for _name in dict.fromkeys(stage.name for stages in PIPELINES.values() for stage in stages):
    if _name != "demos":
        app.command(name=_name)(_stage_command(_name))


UNTIL_HELP = "Stop after STAGE. " + " ".join(f"{LABELS[kind]}: {', '.join(s.name for s in stages)}." for kind, stages in PIPELINES.items())


WAIT_HELP = (
    "How long to wait for a companion run (report.setups, report.seeds) that another lamic process is "
    "using, in seconds, saying so on stderr; then the run is refused. The run the config names itself "
    "is refused at once if another lamic process is using it."
)
BRIEF_HELP = (
    "List only the stages that run, and the --until stage: fresh stages before it (and companion runs "
    "with nothing to do) are not listed, nor the closing line. The Makefile's per-stage recipes use it, "
    "so that `make reproduce` lists each stage once."
)


@app.command("run")
@guarded
def run_command(
    config: ConfigOption,
    set_: SetOption = None,
    force: ForceOption = False,
    quiet: QuietOption = False,
    until: Annotated[StageName | None, typer.Option("--until", metavar="STAGE", help=UNTIL_HELP)] = None,
    # 600 is pipeline_run.COMPANION_WAIT, not imported here (a fast `lamic --help`)
    wait: Annotated[float, typer.Option("--wait", metavar="SECONDS", min=0, max=86400, help=WAIT_HELP)] = 600.0,
    brief: Annotated[bool, typer.Option("--brief", help=BRIEF_HELP)] = False,
):
    """Run the config's stages in order, skipping those that are fresh, each line numbered [k/N]
    with the time it took; companion runs (report.setups, report.seeds) are run, indented and
    numbered on their own, before the stage that reads them. Reads the config; writes every
    stage's artifact in runs/<run>/ and the reports in reports/<run>/."""
    from pipeline.experiments import pipeline_run

    start = time.perf_counter()
    paths, whole = pipeline_run.run(config, list(set_ or []), force=force, quiet=quiet, until=until, companion_wait=wait,
                                    report=_printer(quiet, "fresh, skipped", brief))
    if not quiet and not brief:
        took = f"({time.perf_counter() - start:.1f} s)"
        typer.echo(f"reports in {paths.reports}/ {took}" if whole else f"done up to {until} {took}")


@app.command("baseline")
@guarded
def baseline_command(
    configs: Annotated[list[Path], typer.Option("--config", "-c", metavar="FILE", help="A config to baseline; repeat for several.")],
    seeds: Annotated[str, typer.Option("--seeds", metavar="SEEDS", help="The seeds, e.g. 0-9 or 0,2,7.")] = "0-9",
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Folder of the baseline files.")] = Path("reports/baseline"),
    set_: SetOption = None,
    quiet: QuietOption = False,
):
    """Run each config under every seed (runs <name>-seed<k>, the config's own seed as <name>)
    and write <out>/<name>.json: per metric the mean, std and n over the seeds, the better
    direction and the tolerance `lamic compare` judges by (the rule is in pipeline.experiments.baseline)."""
    from pipeline.experiments import baseline

    chosen = baseline.seed_list(seeds)
    made_at = baseline.commit()  # before the runs: the files this command writes make the tree dirty
    for config in configs:
        target, document = baseline.write(config, list(set_ or []), chosen, out, made_at, quiet=quiet,
                                          report=_printer(quiet, "fresh, skipped"))
        typer.echo(f"wrote {target}: {len(document['metrics'])} metrics over seeds {seeds}")


@app.command("compare")
@guarded
def compare_command(
    files: Annotated[
        list[Path],
        typer.Argument(metavar="FILE...", help="NEW BASELINE (a run's metrics.json and a baseline from `make baseline`), or three or more metrics files."),
    ],
):
    """Compare a run's metrics with a baseline: metric, new, baseline, Δ, Δ %, tolerance and a
    verdict of better, worse, within or changed; exits 1 if a gated metric is worse beyond its
    tolerance or missing. With three or more files, show them side by side. Both list the config
    keys that differ. Reads the files (and their runs' artifacts for the params); writes nothing."""
    from pipeline.experiments import compare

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
@guarded
def status_command(config: ConfigOption, set_: SetOption = None):
    """Print each stage as fresh, stale, missing or incomplete, with the reason. Reads the config
    and runs/<run>/; writes nothing."""
    from pipeline.experiments import status

    for line in status.lines(config, list(set_ or [])):
        typer.echo(line)


def _complete_run(incomplete: str) -> list[str]:
    """Shell completion of a RUN argument (typer passes ``incomplete`` alone, by its name)."""
    return completion.complete(incomplete)


@app.command("export")
@guarded
def export_command(
    run: Annotated[str, typer.Argument(metavar="RUN", help="The run, whose artifacts are in runs/RUN/.", autocompletion=_complete_run)],
    stage: Annotated[StageName, typer.Argument(metavar="STAGE", help="The stage whose artifact to export: " + ", ".join(STAGE_NAMES) + ".")],
    csv: Annotated[Path, typer.Option("--csv", metavar="DIR", help="Folder of the CSV files: new or empty (created if missing), outside runs/ and reports/.")],
    force: Annotated[bool, typer.Option("--force", help="Replace an earlier export in DIR (recognised by its index.csv and README.txt); a DIR holding any other file is refused all the same.")] = False,
):
    """Write every dataset of a stage's artifact, runs/RUN/<artifact>.h5, as a CSV file in DIR
    with its unit in the column names (q_0 [rad]): 1-D and 2-D datasets as columns,
    higher-dimensional ones flattened with the index in the column name (q_0_1 is q[:, 0, 1]),
    a scalar as one row. DIR/index.csv lists the files (dataset, shape, dtype, unit, a scalar's
    value) and DIR/README.txt names the artifact. All the files are written or none. DIR must be
    new or empty, or with --force hold an earlier export and nothing else; a DIR inside runs/ or
    reports/ is refused. Reads runs/RUN/; writes DIR. From Python, pipeline.store.load reads an
    artifact directly."""
    from pipeline.experiments import export

    written, warnings_, source = export.export_run(run, stage, csv, force=force)
    for warning in warnings_:
        typer.echo(f"lamic: warning: {warning}", err=True)
    typer.echo(f"wrote {len(written) - 2} CSV files, {export.INDEX} and {export.README} to {csv}/ from {source}")


@app.command("clean")
@guarded
def clean_command(
    names: Annotated[list[str] | None, typer.Argument(metavar="[RUN]...", help="The runs to remove.", autocompletion=_complete_run)] = None,
    all_: Annotated[bool, typer.Option("--all", help="Remove every run under runs/ and reports/ (never reports/baseline/).")] = False,
    dry_run: Annotated[bool, typer.Option("--dry-run", "-n", help="Say what would be removed; remove nothing.")] = False,
):
    """Remove runs: for each RUN its artifacts, runs/RUN/, and its reports, reports/RUN/; with
    --all every run folder under runs/ and reports/. reports/baseline/ holds the committed CI
    baselines (`make baseline`) and is never removed; neither is a file directly in runs/ or
    reports/ (such as reports/sensitivity.md). Companion runs (RUN-seed<k>, the runs of
    report.setups) are runs of their own: name them too. A run another lamic process is using is
    refused, and then nothing is removed."""
    from pipeline.experiments import clean

    clean.clean(list(names or []), all_, dry_run=dry_run, say=typer.echo)


SWEEP_HELP = (
    "A sweep file (configs/sweeps/*.yaml): base (a config), set (overrides for every variant), grid "
    "(key: [values], every combination), zip (keys whose value lists vary together), seeds, until. "
    "Or give --config with --grid, --zip and --seeds instead."
)


@app.command("sweep")
@guarded
def sweep_command(
    file: Annotated[Path | None, typer.Argument(metavar="[SWEEP]", help=SWEEP_HELP)] = None,
    config: Annotated[Path | None, typer.Option("--config", "-c", metavar="FILE", help="The base config of a sweep given on the command line.")] = None,
    grid: Annotated[list[str] | None, typer.Option("--grid", metavar="KEY=V1,V2", help="Sweep KEY over the values (repeatable; every combination). A list value: KEY=[0.3, 0.1],[0.4, 0.1].")] = None,
    zip_: Annotated[list[str] | None, typer.Option("--zip", metavar="KEY=V1,V2", help="Keys whose values vary together (repeatable; equal lengths).")] = None,
    seeds: Annotated[str | None, typer.Option("--seeds", metavar="SEEDS", help="The seeds of every variant, e.g. 0-4 or 0,2,7.")] = None,
    name: Annotated[str | None, typer.Option("--name", metavar="NAME", help="The sweep's name: runs/NAME/<variant>/ (default: the sweep file's name, or the config's run.name-sweep).")] = None,
    set_: SetOption = None,
    until: Annotated[StageName | None, typer.Option("--until", metavar="STAGE", help="The last stage of every variant (default: the sweep file's until, or the whole pipeline).")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", metavar="ADDRESS", help="An existing Dask scheduler, tcp://HOST:PORT or tls://HOST:PORT (with your certificates from dask's config, e.g. DASK_DISTRIBUTED__COMM__TLS__CA_FILE, ..._CLIENT__CERT and ..._CLIENT__KEY), whose workers have lamic installed and see this runs/ folder; refused if it does not answer within 10 s.")] = None,
    workers: Annotated[int | None, typer.Option("--workers", metavar="N", min=1, help="Worker processes of the local cluster (default: one per core).")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", "-n", help="List the variants and what each would compute; run nothing.")] = False,
    quiet: QuietOption = False,
):
    """Run every variant of a sweep on Dask: a LocalCluster of single-threaded worker processes,
    or --scheduler's cluster. Each variant is a run, runs/<sweep>/<variant>/ and
    reports/<sweep>/<variant>/, named by its swept values; a rerun computes only what is stale or
    missing, and stages equal across variants (demos, fit, fuse over obstacle positions) are
    computed once, through the stage cache in runs/.cache/. A failing variant is reported and
    the others go on; the sweep exits 1 if any failed. Writes reports/<sweep>/summary.csv and
    summary.html: one row per variant, its swept values and its metrics."""
    from pipeline.experiments import sweep_command as command

    plan = command.plan_for(file, config, grid or [], zip_ or [], seeds, name, list(set_ or []), until)
    root = Path(".")
    if dry_run:
        for line in command.dry_run(plan, root):
            typer.echo(line)
        return
    failed, total = command.run(plan, root, scheduler=scheduler, workers=workers, say=None if quiet else typer.echo)
    for variant, record in failed:
        typer.echo(f"lamic: variant {variant.run} failed: {one_line(record['error'])}", err=True)
    if failed:
        typer.echo(f"lamic: {len(failed)} of {total} variants failed", err=True)
        raise typer.Exit(1)


WHERE_HELP = (
    "Only the runs that match EXPR, e.g. \"min_obstacle_distance < 0.05 and learn_hyper.weights == 'reward'\": "
    "comparisons (< <= > >= == !=) of metrics (as --csv lists them), parameters (as `lamic show RUN` lists "
    "them: section.key) and the columns run, pipeline, config, overrides, states with numbers, 'strings', "
    "true, false, null or [lists], joined by and, or, not and parentheses. Parsed, never evaluated as "
    "Python. A name no run has is refused; a run that lacks a name does not match."
)


@app.command("runs")
@guarded
def runs_command(
    csv: Annotated[bool, typer.Option("--csv", help="Print CSV with every metric (pandas.read_csv reads it) instead of a table.")] = False,
    where: Annotated[str | None, typer.Option("--where", metavar="EXPR", help=WHERE_HELP)] = None,
):
    """List every run under runs/ (a sweep's variants as <sweep>/<variant>): its config and
    overrides, the state of its stages and key metrics. Reads runs/ and reports/; writes nothing."""
    from pipeline.experiments import catalog

    frame = catalog.runs(Path("."), every_metric=csv, where=where)
    if where is not None and frame.empty and not csv:
        typer.echo(f"no run matches --where {where}")
        return
    typer.echo(frame.to_csv(index=False) if csv else catalog.format_table(frame), nl=not csv)


@app.command("show")
@guarded
def show_command(
    run: Annotated[str, typer.Argument(metavar="RUN", help="The run (a sweep's variant as <sweep>/<variant>).", autocompletion=_complete_run)],
):
    """Print one run's parameters (config, overrides, the resolved sections it reads), its stages
    with their state and reason, and its metrics. Reads runs/RUN/ and reports/RUN/; writes nothing."""
    from pipeline.experiments import catalog

    typer.echo(catalog.show(Path("."), completion.checked(run)))


@app.command("gc")
@guarded
def gc_command(
    dry_run: Annotated[bool, typer.Option("--dry-run", "-n", help="Say what would be removed; remove nothing.")] = False,
):
    """Remove the stage cache's entries (runs/.cache/) that no run's artifact holds any more: a
    run removed by `lamic clean`, or recomputed after an edit, leaves its old results there.
    Each entry goes holding its key's lock, so an entry a running sweep or run is using is
    kept (a later gc removes it)."""
    from pipeline.experiments import cache

    store = cache.Cache(Path("."))
    if dry_run:
        unused = store.unused()
        typer.echo(f"would remove {len(unused)} of {len(store.entries())} cache entries")
        return
    before = len(store.entries())
    removed, busy = store.collect()
    kept = f"; kept {len(busy)} in use by another lamic process (a later gc removes them)" if busy else ""
    typer.echo(f"removed {len(removed)} of {before} cache entries: no run holds their results{kept}")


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


arrange(app)


def main() -> None:  # console-script entry point
    sys.exit(app())
