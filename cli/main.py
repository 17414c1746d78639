"""The lamic command line: parse, load the config, call the runner. No numerics, no HDF5 here.

Every user-fixable problem arrives as a LamicError (or as an exception of reading the input, such
as an OSError naming a file: INPUT_ERRORS) and leaves as one line on stderr with exit status 2,
with the numerical warnings that preceded it appended to that line rather than printed before it;
an interrupted command says so and exits 130. See _guarded.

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
import warnings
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


MAX_ERROR = 10_000  # characters of an error line (before the warnings appended to it): a backstop against a
# message quoting a huge input; a list of valid choices (the frames of a URDF) stays whole
# Exceptions other than LamicError that come of the input, not of a bug: a file that cannot be read
# or written, text that is not UTF-8, input nested too deeply to walk, more memory than there is,
# a number beyond the float range. Each leaves as one line too. Any other exception is a bug and
# keeps its traceback.
INPUT_ERRORS = (OSError, UnicodeError, RecursionError, MemoryError, OverflowError, FloatingPointError)


class _Warnings:
    """The warnings a command's code shows, held back until it is known whether it is refused.

    The filters are the caller's, untouched: what Python would have printed is held here (numpy's
    floating-point errors are RuntimeWarnings under its default np.errstate, shown once per line of
    code), what the filters ignore stays ignored, and what they turn into an exception (``-W
    error``, the tests' ``error::RuntimeWarning``) still raises where it arises."""

    def __init__(self):
        self.held: list[warnings.WarningMessage] = []
        self.pid = os.getpid()
        self.outer = warnings.showwarning

    def show(self, message, category, filename, lineno, file=None, line=None):
        if os.getpid() != self.pid:  # a forked copy (report figures, the HDF5 sandbox) never replays: show it now
            self.outer(message, category, filename, lineno, file, line)
        elif len(self.held) < 100:
            self.held.append(warnings.WarningMessage(message, category, filename, lineno, file, line))

    def replay(self) -> None:
        """Show the held warnings as they would have been shown, through the caller's hook."""
        show = getattr(warnings, "_showwarnmsg", None)
        for msg in self.held:
            if show is not None:
                show(msg)
            else:
                warnings.showwarning(msg.message, msg.category, msg.filename, msg.lineno, msg.file, msg.line)

    def suffix(self) -> str:
        """The warnings that matter to a refusal (numerical ones and user warnings), distinct, at
        most two, shortened: ' (numpy: overflow encountered in exp; +1 more)', or ''."""
        texts = list(dict.fromkeys(
            " ".join(str(m.message).split())[:80] for m in self.held
            if issubclass(m.category, (RuntimeWarning, UserWarning)) and not issubclass(m.category, (DeprecationWarning, FutureWarning))
        ))
        if not texts:
            return ""
        label = "numpy" if all(" encountered in " in t for t in texts[:2]) else "warnings"
        more = f"; +{len(texts) - 2} more" if len(texts) > 2 else ""
        return f" ({label}: {'; '.join(texts[:2])}{more})"


def _one_line(text: str, limit: int = MAX_ERROR) -> str:
    """A message as one printable line of at most ``limit`` characters: a line break or other
    unprintable character in it (a key or a value quoted from an input) is escaped."""
    text = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _inputs(kwargs: dict) -> str:
    """The files a command was given (its Path options and arguments), for a message."""
    paths = [str(v) for value in kwargs.values() for v in (value if isinstance(value, list) else [value]) if isinstance(v, Path)]
    return ", ".join(paths) or "the command's input"


def _input_error(err: BaseException, command: str, kwargs: dict) -> str:
    """One line for an INPUT_ERRORS exception: what was being read (or written), and what failed."""
    if isinstance(err, OSError):
        names = [str(n) for n in (err.filename, err.filename2) if n is not None]
        what = err.strerror or str(err) or type(err).__name__
        return f"{' -> '.join(names)}: {what}" if names else f"{command}: {_inputs(kwargs)}: {type(err).__name__}: {what}"
    where = ""
    tb = err.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is not None:
        where = f" at {Path(tb.tb_frame.f_code.co_filename).name}:{tb.tb_lineno}"
    if isinstance(err, UnicodeDecodeError):
        return f"{command}: {_inputs(kwargs)}: not UTF-8 text (byte {err.start}: {err.reason}){where}"
    if isinstance(err, UnicodeError):
        return f"{command}: {_inputs(kwargs)}: {type(err).__name__}: {err}{where}"
    if isinstance(err, RecursionError):
        return f"{command}: {_inputs(kwargs)}: an input is nested too deeply to read{where}"
    if isinstance(err, MemoryError):
        return f"{command}: {_inputs(kwargs)}: out of memory: an input asks for more than this machine has{where}"
    return (f"{command}: the computation left the floating-point range ({type(err).__name__}: {err}){where}; "
            f"a value in {_inputs(kwargs)} is too large or too small")


def _guarded(fn):
    """Run a command so that a refusal is one stderr line with exit status 2, never a traceback.

    * LamicError: ``lamic: error: <message>``, exit 2.
    * INPUT_ERRORS (an OSError naming a file, text not UTF-8, RecursionError, MemoryError,
      OverflowError, FloatingPointError): one line naming the file, or the command's input files,
      and what failed, exit 2. Any other exception is a bug and keeps its traceback.
    * Ctrl-C: one line, exit 130.

    Warnings the command's code shows (numpy's RuntimeWarnings for an overflow or an invalid value)
    are held back meanwhile (_Warnings). A refused command prints only its error line, with the
    numerical warnings behind it appended in brackets: ``lamic: error: ... (numpy: overflow
    encountered in exp)``. A command that completes (exit 0, or compare's exit 1) shows them
    afterwards, as Python would have shown them. The line itself is made one printable line of at
    most MAX_ERROR characters (_one_line). LAMIC_TRACEBACK=1 lets an INPUT_ERRORS exception show
    its traceback instead, for debugging.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with warnings.catch_warnings():
            held = _Warnings()
            warnings.showwarning = held.show
            try:
                result = fn(*args, **kwargs)
            except LamicError as err:
                typer.echo(f"lamic: error: {_one_line(str(err))}{held.suffix()}", err=True)
                raise typer.Exit(2) from None
            except KeyboardInterrupt:
                typer.echo("lamic: interrupted; the stage in progress wrote nothing", err=True)
                raise typer.Exit(130) from None
            except typer.Exit as stop:
                if stop.exit_code not in (0, 1):  # refused, its line printed: the warnings go
                    raise
                result = stop
            except INPUT_ERRORS as err:
                if os.environ.get("LAMIC_TRACEBACK"):
                    raise
                line = _input_error(err, fn.__name__.removesuffix("_command").replace("_", "-"), kwargs)
                typer.echo(f"lamic: error: {_one_line(line)}{held.suffix()}", err=True)
                raise typer.Exit(2) from None
        held.replay()
        if isinstance(result, typer.Exit):
            raise result
        return result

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
    def command(config: ConfigOption, set_: SetOption = None, force: ForceOption = False, quiet: QuietOption = False):
        _run_named_stage(name, config, set_, force, quiet)

    command.__name__ = command.__qualname__ = f"{name.replace('-', '_')}_command"  # names the command in a refusal
    command.__doc__ = _stage_help(name)
    return _guarded(command)


FROM_HELP = (
    "Import recorded demonstrations (CSV or demos.h5) instead of the config's source: the demos "
    "section becomes {kind: file, path: FILE}. --from applies first, then each --set in order, so "
    "--set demos.dt=... and --set demos.margin=... set the import's grid step and joint-limit margin; "
    "a --set of demos, demos.kind or demos.path would undo --from and is refused."
)


def _from_overrides(from_: Path, sets: list[str]) -> list[str]:
    """The overrides of `lamic demos --from FILE --set ...`: the demos section {kind: file, path:
    FILE} first, then the --set overrides in their order, each applied on top of it. A --set that
    replaces what --from sets (demos, demos.kind, demos.path) is a conflict, refused."""
    for item in sets:
        key = [part.strip() for part in item.partition("=")[0].split(".")]
        if key[0] == "demos" and (len(key) == 1 or key[1] in ("kind", "path")):
            raise LamicError(
                f"--set {item!r} conflicts with --from {from_}: --from sets demos.kind=file and demos.path; "
                f"give one or the other (other demos keys, e.g. demos.dt or demos.margin, may be set with --from)"
            )
    # The same as a demos section {kind: file, path: FILE}; the artifact records it as config.
    return ["demos=" + json.dumps({"kind": "file", "path": str(from_.resolve())}), *sets]


@app.command(
    "demos",
    help=_stage_help("demos") + " --from FILE imports recorded demonstrations: it applies first, then each --set in order (see --from).",
)
@_guarded
def demos_command(
    config: ConfigOption,
    set_: SetOption = None,
    force: ForceOption = False,
    quiet: QuietOption = False,
    from_: Annotated[Path | None, typer.Option("--from", help=FROM_HELP)] = None,
):
    sets = list(set_ or [])
    if from_ is not None:
        sets = _from_overrides(from_, sets)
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
