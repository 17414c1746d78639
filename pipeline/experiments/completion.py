"""The runs a RUN argument names (`lamic show`, `export`, `clean`): shell completion, the check
of a name given, and the list of runs a refusal shows. Light: the CLI imports this at start,
for its completion callbacks."""

from __future__ import annotations

from pathlib import Path

from pipeline.errors import LamicError
from pipeline.names import RULE, RUN_NAME, folders, run_names


def complete(incomplete: str, root: Path = Path(".")) -> list[str]:
    """Shell completion of a RUN argument: the runs under runs/ (and reports/) starting with
    ``incomplete``."""
    names = set(run_names(root / "runs")) | set(run_names(root / "reports")) - {"baseline"}
    return [name for name in sorted(names) if name.startswith(incomplete)]


def checked(name: str, root: Path = Path(".")) -> str:
    """A RUN argument: a run's name (a sweep's variant as <sweep>/<variant>), never a path."""
    if not RUN_NAME.fullmatch(name):
        raise LamicError(f"run {name!r}: not a run name ({RULE}); {held(run_names(root / 'runs'), 'runs/')}")
    return name


def held(names: list[str], what: str) -> str:
    """``what`` (runs/) and the runs it holds, at most 12 named, for a refusal."""
    shown = ", ".join(names[:12]) + (f" and {len(names) - 12} more" if len(names) > 12 else "")
    return f"{what} holds {shown}" if names else f"{what} holds no runs"


def top_names(base: Path) -> list[str]:
    """The folders directly under ``base`` that are runs or sweeps, by name."""
    return [p.name for p in folders(base)]
