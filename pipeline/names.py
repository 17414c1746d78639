"""Run names and the run folders under runs/ or reports/ (light: no numerics, no pydantic).

A run is named ``name`` or, for a sweep's variant, ``<sweep>/<variant>`` (pipeline.experiments.sweep): its
folders are runs/<name>/ and reports/<name>/. A sweep's folder holds its variants' folders and,
under reports/, the sweep's summary.csv and summary.html.
"""

from __future__ import annotations

import re
from pathlib import Path

PART = r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}"
RUN_NAME = re.compile(rf"{PART}(/{PART})?")
RULE = ("1-64 letters, digits, '_' or '-', starting with a letter or digit, or a sweep's "
        "<sweep>/<variant>, two such names (no other '/', no '..')")
NOT_RUN_FILES = {".lock", "summary.csv", "summary.html"}  # a run's lock alone, or a sweep's summary
# Prefix of a companion run's artifact among a stage's inputs: "companion:<run name>"
# (stages.base.Stage.companion_input; the runner hands them over, reports read them).
COMPANION = "companion:"


def run_names(base: Path) -> list[str]:
    """The runs whose folders are under ``base`` (runs/ or reports/), sorted: each folder that
    holds a file lamic wrote for a run (an artifact, the run's records, a report), and inside a
    folder holding no such file (a sweep), each subfolder that does, as <sweep>/<variant>.
    runs/.cache/, other dot-folders and names that are no run names are skipped."""
    out = []
    for folder in folders(base):
        if _holds_run(folder):
            out.append(folder.name)
        else:
            out += [f"{folder.name}/{sub.name}" for sub in folders(folder) if _holds_run(sub)]
    return out


def _holds_run(folder: Path) -> bool:
    try:
        return any(p.is_file() and p.name not in NOT_RUN_FILES for p in folder.iterdir())
    except OSError:
        return False


def folders(base: Path) -> list[Path]:
    """The subfolders whose names are run names (no dot-folder), not symbolic links, by name."""
    try:
        entries = list(base.iterdir()) if base.is_dir() and not base.is_symlink() else []
    except OSError:
        return []
    return sorted(p for p in entries if p.is_dir() and not p.is_symlink() and re.fullmatch(PART, p.name))
