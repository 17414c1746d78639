"""What made a run: its config and overrides, the files it read, the code and the machine.

Two records (issue 15):

* runs/<run>/provenance.json, rewritten each time a stage of the run is published: the config
  file, the ``--set`` overrides in order, the resolved config (every section, defaults filled),
  every external file a stage read with its sha256, lamic's version and git commit, the machine
  and the date. Beside it runs/<run>/config.yaml holds the resolved config alone, so the run can
  be made again with ``lamic run --config runs/<run>/config.yaml``.
* the provenance block that opens every report: the config and overrides the report was made
  with, the files its artifacts were made from as they recorded them (path and sha256), lamic's
  version and commit, the machine and the date of the report.
"""

from __future__ import annotations

import functools
import platform
import subprocess
from datetime import datetime, timezone
from pathlib import Path

# The folder that holds the pipeline package: its git commit is the code's commit.
SOURCE = Path(__file__).resolve().parent.parent


def machine() -> dict[str, str]:
    """The CPU model and the BLAS library and kernel in use, the Python and numpy versions."""
    return dict(_machine())


@functools.lru_cache(maxsize=1)
def _machine() -> dict[str, str]:
    """machine(), found once per process: every publication records it."""
    import numpy as np

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(sorted(
            f"{i.get('internal_api')} {i.get('version')} ({i.get('architecture', '?')} kernel)"
            for i in threadpool_info()
            if i.get("user_api") == "blas"
        ))
    except ImportError:
        blas = "unknown (threadpoolctl not installed)"
    return {"cpu": cpu, "blas": blas or "none found", "python": platform.python_version(), "numpy": np.__version__}


@functools.lru_cache(maxsize=4)
def commit(folder: Path = SOURCE) -> str:
    """The git commit of lamic's source tree, with '+dirty' if tracked files have changes; '' when
    the code is not in a git checkout (an installed wheel) or git is missing. Asked of git once per
    process (two git calls, some 20 ms, that every publication would repeat)."""
    try:
        git = ["git", "-C", str(folder)]
        head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""
    return head + ("+dirty" if dirty else "")


def now() -> str:
    """The date and time in UTC, to the second (ISO 8601)."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def run_record(config, files: dict[str, dict[str, str]]) -> dict:
    """runs/<run>/provenance.json's content. ``files`` is {config key: {path, sha256}} of every
    external file the run's stages read."""
    import pipeline

    return {
        "config": config.source,
        "overrides": list(config.overrides),
        "files": files,
        "lamic": pipeline.__version__,
        "commit": commit(),
        "machine": machine(),
        "date": now(),
        "resolved": config.model_dump(mode="json"),
    }


def report_block(config, files: dict[str, str]) -> list[tuple]:
    """The provenance block that opens a report (pipeline.report.document blocks): config path,
    overrides, imported files with their sha256, lamic version and commit, machine and date.
    ``files`` is {path: sha256} of the external files the report's artifacts were made from."""
    import pipeline

    info = machine()
    overrides = ", ".join(f"`--set {item}`" for item in config.overrides) or "none"
    imported = [f"`{path}` (sha256 {digest[:16]}…)" for path, digest in sorted(files.items())] or ["none"]
    made = commit()
    return [
        ("h", "Provenance", 2),
        ("list", [
            f"Config: `{config.source}`",
            f"Overrides: {overrides}",
            "Files read: " + "; ".join(imported),
            f"lamic {pipeline.__version__}" + (f", git commit {made}" if made else ", not from a git checkout"),
            f"Machine: {info['cpu']}; BLAS {info['blas']}; Python {info['python']}, numpy {info['numpy']}",
            f"Made: {now()}",
        ]),
    ]


def files_read(inputs: dict) -> dict[str, str]:
    """{path: sha256} of every external file the given artifacts were made from, as each recorded
    it (an artifact's ``inputs`` name artifacts by file name, files by their absolute path)."""
    from pipeline.names import COMPANION

    return {
        key: digest
        for art in inputs.values()
        for key, digest in art.inputs.items()
        if not key.startswith(COMPANION) and Path(key).is_absolute()
    }
