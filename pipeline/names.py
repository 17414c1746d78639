"""Run names and the run folders under runs/ or reports/ (light: no numerics, no pydantic).

A run is named ``name`` or, for a sweep's variant, ``<sweep>/<variant>`` (pipeline.sweep): its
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
SWEEP_FILES = {"summary.csv", "summary.html"}


def run_names(base: Path) -> list[str]:
    """The runs whose folders are under ``base`` (runs/ or reports/): each folder that holds a
    file of its own, and each variant folder of a sweep (a folder under a folder), by name."""
    out = []
    for folder in _folders(base):
        if any(p.is_file() and p.name not in SWEEP_FILES for p in folder.iterdir()):
            out.append(folder.name)
        out += [f"{folder.name}/{sub.name}" for sub in _folders(folder)]
    return sorted(out)


def _folders(base: Path) -> list[Path]:
    if not base.is_dir() or base.is_symlink():
        return []
    return sorted(p for p in base.iterdir() if p.is_dir() and not p.is_symlink() and re.fullmatch(PART, p.name))
