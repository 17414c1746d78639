"""The help text's layout: the command list in pipeline order with one summary line each, a
stage labelled with the pipelines that have it ("Toy and arm:", "Arm only:") and the artifact it
writes, arguments shown by their metavar alone, and lines never broken inside a hyphenated name.

Help is click's plain text (rich_markup_mode=None), so a bracket such as "[t, x, xd]" shows as
written.
"""

from __future__ import annotations

import typer

from cli.guard import UsageError, one_line_usage
from pipeline.experiments.layout import stage_order
from pipeline.stages import PIPELINES

LABELS = {"toy": "Toy example", "arm": "Arm"}  # the pipelines as the help names them
STAGE_NAMES = stage_order()  # every stage once, in pipeline order: the command list, the STAGE choices


def kinds(name: str) -> list[str]:
    """The pipelines that have stage ``name``."""
    return [kind for kind, stages in PIPELINES.items() if any(s.name == name for s in stages)]


def stage_help(name: str) -> str:
    """What a stage command reads and writes, for every pipeline that has the stage, each labelled
    (Toy example: ... / Arm: ...) in its own paragraph when they differ."""
    texts = {}
    for kind, stages in PIPELINES.items():
        for number, stage in enumerate(stages, 1):
            if stage.name == name:
                texts[kind] = (number, len(stages), f"Reads {stage.reads}. Writes {stage.writes}.")
    where = "; ".join(f"{LABELS[kind].lower()} stage {k} of {n}" for kind, (k, n, _) in texts.items())
    bodies = {text for _, _, text in texts.values()}
    if len(bodies) == 1:
        return f"Run stage {name} ({where}). {bodies.pop()}"
    return f"Run stage {name} ({where}).\n\n" + "\n\n".join(f"{LABELS[kind]}: {text}" for kind, (_, _, text) in texts.items())


def pipelines_text() -> str:
    return "\n\n".join(f"{LABELS[kind]}: {' -> '.join(s.name for s in stages)}." for kind, stages in PIPELINES.items())


def _unbroken_hyphens() -> None:
    """Have click's help wrapping (typer's vendored click) break lines at spaces only, never after
    the hyphen of a name such as train-cdmp or learn-hyper. Called as help is formatted; a typer
    without that module keeps its own wrapping."""
    try:
        from typer._click import _textwrap
    except ImportError:
        return
    wrapper = _textwrap.TextWrapper
    if not getattr(wrapper, "lamic_unbroken", False):
        class Unbroken(wrapper):
            lamic_unbroken = True

            def __init__(self, *args, **kwargs):
                kwargs.setdefault("break_on_hyphens", False)
                super().__init__(*args, **kwargs)

        _textwrap.TextWrapper = Unbroken


class Group(typer.core.TyperGroup):
    """lamic's command group: its help unbroken at hyphens, its usage errors one line (cli.guard)."""

    def format_help(self, ctx, formatter) -> None:
        _unbroken_hyphens()
        super().format_help(ctx, formatter)

    def make_context(self, *args, **kwargs):
        try:
            return super().make_context(*args, **kwargs)
        except UsageError as err:
            raise one_line_usage(err) from None

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except UsageError as err:  # a subcommand's options, or no such command
            raise one_line_usage(err) from None


# The command list of `lamic --help`: a one-line summary per command, a stage's after the
# pipelines that have it and before the artifact it writes; the commands in pipeline order.
SUMMARIES = {
    "demos": "the toy's path; the arm's synthetic or recorded demonstrations",
    "fit": "GMMs over [t, x, xd] and [t, q, qd]",
    "fuse": "GMR in both spaces, fused by null-space IK",
    "train-cdmp": "the (constrained) DMP and its rollouts",
    "learn-hyper": "CrKR learns the field's (γ, β)",
    "control": "minimal intervention control, push test",
    "simulate": "the control under rigid-body dynamics, pushes as forces",
    "evaluate": "the metrics, verdicts, metrics.json",
    "scan": "both claims over bump x duration",
    "report": "report.md, report.html, the figures",
    "run": "Every stale stage in order, [k/N] and its time (--until STAGE)",
    "status": "Each stage fresh, stale, missing or incomplete, and why",
    "compare": "A run's metrics against a baseline (exit 1 if worse)",
    "baseline": "Each config under several seeds -> reports/baseline/",
    "export": "A stage's artifact as CSV files, units in the headers",
    "clean": "Remove runs and their reports (never reports/baseline/)",
    "sweep": "Many variants of a config on Dask, with a summary",
    "runs": "Every run: config, overrides, stage states, metrics",
    "show": "One run's parameters, stages and metrics",
    "gc": "Remove stage-cache entries no run holds",
}
COMMAND_ORDER = (*STAGE_NAMES, "run", "status", "sweep", "runs", "show", "compare", "baseline", "export", "clean", "gc")


class Command(typer.core.TyperCommand):
    """A command whose arguments show as their metavar alone, in the usage line and in the list
    of arguments (RUN, FILE..., [RUN]...), not typer's {RUN} and RUN <str>, and whose help never
    breaks a line inside a hyphenated name (train-cdmp)."""

    def format_help(self, ctx, formatter) -> None:
        _unbroken_hyphens()
        super().format_help(ctx, formatter)

    def collect_usage_pieces(self, ctx) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            pieces += [param.display_name_raw] if param.param_type_name == "argument" else param.get_usage_pieces(ctx)
        return pieces

    def format_options(self, ctx, formatter) -> None:
        args, opts = [], []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is not None:
                if param.param_type_name == "argument":
                    args.append((param.display_name_raw, record[1]))
                else:
                    opts.append(record)
        for title, rows in (("Arguments", args), ("Options", opts)):
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)


def arrange(app: typer.Typer) -> None:
    """Give each command its summary in the list and our help layout (Command), and put the
    commands in COMMAND_ORDER."""
    for info in app.registered_commands:
        info.cls = Command
        summary = SUMMARIES[info.name]
        if info.name in STAGE_NAMES:
            having = kinds(info.name)
            label = "Toy and arm" if len(having) == 2 else f"{LABELS[having[0]].split()[0]} only"
            output = next(s.output for stages in PIPELINES.values() for s in stages if s.name == info.name)
            summary = f"{label}: {summary} ({output})"
        info.short_help = summary
    app.registered_commands.sort(key=lambda info: COMMAND_ORDER.index(info.name))
