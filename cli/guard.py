"""How a command's failure leaves: one line on stderr and exit status 2, never a traceback.

``guarded`` wraps every command. A LamicError, or an exception that comes of the input rather than
of a bug (INPUT_ERRORS: a file that cannot be read, text that is not UTF-8, ...), becomes
``lamic: error: <one line>``; the numerical warnings that preceded it are appended to that line
(Warnings) instead of printed before it; Ctrl-C exits 130. Any other exception is a bug and keeps
its traceback.

``OneLineUsage``: click's usage errors (an unknown option, a value outside its choices such as
``--until evaluat``) as the same one line and exit 2, in place of click's usage block.
"""

from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path

import typer
# typer (0.29, the floor in pyproject.toml) parses with its own copy of click: its usage errors are these classes, not click's
from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError

from pipeline.errors import Interrupted, LamicError
from pipeline.experiments.messages import MAX_ERROR, one_line  # noqa: F401  (MAX_ERROR: tests read the limit here)

# Exceptions other than LamicError that come of the input, not of a bug: a file that cannot be read
# or written, text that is not UTF-8, input nested too deeply to walk, more memory than there is,
# a number beyond the float range. Each leaves as one line too. Any other exception is a bug and
# keeps its traceback.
INPUT_ERRORS = (OSError, UnicodeError, RecursionError, MemoryError, OverflowError, FloatingPointError)


# What a Ctrl-C leaves, by command (None: a command that runs stages)
INTERRUPTED = {
    None: "the stage in progress wrote nothing",
    "sweep": "the sweep's workers were stopped and their unfinished writes removed; run it again to go on",  # a local cluster
}


class Warnings:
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


def guarded(fn):
    """Run a command so that a refusal is one stderr line with exit status 2, never a traceback.

    * LamicError: ``lamic: error: <message>``, exit 2.
    * INPUT_ERRORS (an OSError naming a file, text not UTF-8, RecursionError, MemoryError,
      OverflowError, FloatingPointError): one line naming the file, or the command's input files,
      and what failed, exit 2. Any other exception is a bug and keeps its traceback.
    * Ctrl-C: one line, exit 130.

    Warnings the command's code shows (numpy's RuntimeWarnings for an overflow or an invalid value)
    are held back meanwhile (Warnings). A refused command prints only its error line, with the
    numerical warnings behind it appended in brackets: ``lamic: error: ... (numpy: overflow
    encountered in exp)``. A command that completes (exit 0, or compare's exit 1) shows them
    afterwards, as Python would have shown them. The line itself is made one printable line of at
    most MAX_ERROR characters (messages.one_line). LAMIC_TRACEBACK=1 lets an INPUT_ERRORS exception show
    its traceback instead, for debugging.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with warnings.catch_warnings():
            held = Warnings()
            warnings.showwarning = held.show
            try:
                result = fn(*args, **kwargs)
            except LamicError as err:
                typer.echo(f"lamic: error: {one_line(str(err))}{held.suffix()}", err=True)
                raise typer.Exit(2) from None
            except KeyboardInterrupt as err:
                command = fn.__name__.removesuffix("_command")
                left = str(err) if isinstance(err, Interrupted) else INTERRUPTED.get(command, INTERRUPTED[None])
                typer.echo(f"lamic: interrupted; {one_line(left)}", err=True)
                raise typer.Exit(130) from None
            except typer.Exit as stop:
                if stop.exit_code not in (0, 1):  # refused, its line printed: the warnings go
                    raise
                result = stop
            except INPUT_ERRORS as err:
                if os.environ.get("LAMIC_TRACEBACK"):
                    raise
                line = _input_error(err, fn.__name__.removesuffix("_command").replace("_", "-"), kwargs)
                typer.echo(f"lamic: error: {one_line(line)}{held.suffix()}", err=True)
                raise typer.Exit(2) from None
        held.replay()
        if isinstance(result, typer.Exit):
            raise result
        return result

    return wrapper


class OneLineUsage(ClickException):
    """A usage error of click's, shown as lamic's one line (exit 2) naming the command and its --help.
    ``lamic`` alone (NoArgsIsHelpError) still prints the help."""

    exit_code = 2

    def __init__(self, err: UsageError):
        ctx = err.ctx
        command = "lamic" if ctx is None or ctx.parent is None else f"lamic {ctx.info_name}"
        super().__init__(one_line(f"{command}: {err.format_message()} (see {command} --help)"))

    def show(self, file=None) -> None:
        typer.echo(f"lamic: error: {self.message}", err=True)


def one_line_usage(err: UsageError) -> ClickException:
    """The error to raise for a usage error: help asked for by giving no arguments stays as it is."""
    return err if isinstance(err, NoArgsIsHelpError) else OneLineUsage(err)
