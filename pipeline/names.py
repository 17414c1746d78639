"""Run names and the run folders under runs/ or reports/ (light: no numerics, no pydantic).

A run is named ``name`` or, for a sweep's variant, ``<sweep>/<variant>`` (pipeline.experiments.sweep): its
folders are runs/<name>/ and reports/<name>/. A sweep's folder holds its variants' folders and,
under reports/, the sweep's summary.csv and summary.html.

A folder is one or the other, never both: a run named like a sweep would hide its variants (and
`lamic clean` of it would remove them), so ``conflict`` names the folder a run's name collides
with, for the runner and `lamic sweep` to refuse before they write anything.
"""

from __future__ import annotations

import re
from pathlib import Path

PART = r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}"
RUN_NAME = re.compile(rf"{PART}(/{PART})?")
RULE = ("1-64 letters, digits, '_' or '-', starting with a letter or digit, or a sweep's "
        "<sweep>/<variant>, two such names (no other '/', no '..')")
# The files lamic writes for a run, besides its artifacts (*.h5, ``_run_file``):
# runs/<run>/'s records (pipeline.experiments.runner._run_records, imports) and reports/<run>/'s
# metrics and report (the evaluate and report stages).
RECORDS = ("provenance.json", "config.yaml", "import.json")
REPORTS = ("metrics.json", "report.md", "report.html")
SUMMARIES = ("summary.csv", "summary.html")  # reports/<sweep>/ (pipeline.experiments.summary)
# What a refusal of a run named like a sweep (or the reverse) asks for (``conflict``)
RUN_NOT_SWEEP = "a run cannot take a sweep's name: give run.name another name"
SWEEP_NOT_RUN = "a sweep cannot take a run's name: give the sweep another name (name: in the sweep file, or --name)"
# Prefix of a companion run's artifact among a stage's inputs: "companion:<run name>"
# (stages.base.Stage.companion_input; the runner hands them over, reports read them).
COMPANION = "companion:"


def run_names(base: Path) -> list[str]:
    """The runs whose folders are under ``base`` (runs/ or reports/), sorted: each folder that
    holds a file lamic writes for a run (``_run_file``: an artifact, the run's records, a report),
    and each of its subfolders that does (a sweep's variants), as <sweep>/<variant>.
    runs/.cache/, other dot-folders and names that are no run names are skipped."""
    out = []
    for folder in folders(base):
        if _holds_run(folder):
            out.append(folder.name)
        # variants too beside a run's own files: a tree from before runs and sweeps were kept
        # apart (``conflict``) lists all it holds
        out += [f"{folder.name}/{name}" for name in variants(folder)]
    return out


def _run_file(name: str) -> bool:
    """Whether ``name`` is that of a file lamic writes directly in a run's folders: an artifact
    (<stage output>.h5), the run's records or its reports."""
    return name.endswith(".h5") or name in RECORDS or name in REPORTS


def _holds_run(folder: Path) -> bool:
    """Whether ``folder`` holds a file lamic writes for a run (by name; a user's own files, a
    lock alone or a sweep's summary make no run)."""
    try:
        return any(_run_file(p.name) and p.is_file() and not p.is_symlink() for p in folder.iterdir())
    except OSError:
        return False


def variants(folder: Path) -> list[str]:
    """The names of the subfolders of ``folder`` that hold a run: a sweep's variants."""
    return [sub.name for sub in folders(folder) if _holds_run(sub)]


def conflict(root: Path, run: str) -> str | None:
    """Why run ``run``'s folders would collide with a sweep's or a run's under ``root`` (a
    refusal's text), or None.

    A plain run ``name`` collides with a sweep ``name``: runs/<name>/ or reports/<name>/ holds
    variants (subfolders holding a run), or reports/<name>/ a sweep's summary. A variant
    ``<sweep>/<variant>`` collides with a plain run ``<sweep>`` (``plain_run``)."""
    top = run.split("/", 1)[0]
    if "/" in run:
        folder = plain_run(root, top)
        return None if folder is None else f"{folder}: the folder of run {top}; {SWEEP_NOT_RUN}"
    runs, reports = Path(root) / "runs", Path(root) / "reports"
    for folder in (runs / top, reports / top):
        held = variants(folder)
        if held:
            shown = ", ".join(f"{top}/{name}" for name in held[:3]) + (" ..." if len(held) > 3 else "")
            return f"{folder}: the folder of sweep {top} (its variants {shown}); {RUN_NOT_SWEEP}"
    summary = [name for name in SUMMARIES if (reports / top / name).is_file()]
    if summary:
        return f"{reports / top}: the folder of sweep {top} (its {summary[0]}); {RUN_NOT_SWEEP}"
    return None


def plain_run(root: Path, name: str) -> Path | None:
    """The folder, runs/<name>/ or reports/<name>/, that holds the files of a run ``name`` itself
    (not a sweep's variants), or None."""
    for folder in (Path(root) / "runs" / name, Path(root) / "reports" / name):
        if not folder.is_symlink() and _holds_run(folder):
            return folder
    return None


def folders(base: Path) -> list[Path]:
    """The subfolders whose names are run names (no dot-folder), not symbolic links, by name."""
    try:
        entries = list(base.iterdir()) if base.is_dir() and not base.is_symlink() else []
    except OSError:
        return []
    return sorted(p for p in entries if p.is_dir() and not p.is_symlink() and re.fullmatch(PART, p.name))
