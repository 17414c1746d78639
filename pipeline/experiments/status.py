"""`lamic status`: each stage of a config's run as fresh, stale, missing or incomplete with the
reason, the files outside runs/ its stages read, and the run's import. Reads; writes nothing."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from pipeline.experiments import runner
from pipeline.experiments.messages import again


def lines(config_file: Path, sets: list[str], root: Path = Path(".")) -> list[str]:
    """The lines of `lamic status`: a stage per line, then each config path as resolved with the
    stages that read it, then how to return from an import to the config's demos."""
    config, paths = runner.load(config_file, sets, root)
    _numpy_without_blas_threads()
    out = [f"{s.stage:<12} {s.state:<10} {s.reason}".rstrip() for s in runner.statuses(config, paths).values()]
    readers: dict[tuple[str, Path], list[str]] = {}
    for stage in runner.pipeline_for(config).values():
        for key, path in runner.external_files(stage, config).items():
            readers.setdefault((key, path), []).append(stage.name)
    out += [f"{key} = {path} (read by {', '.join(names)})" for (key, path), names in readers.items()]
    if runner.imported_overrides(paths):
        out.append(f"demos imported by `lamic demos --from` ({paths.runs / runner.IMPORT}); "
                   f"`lamic demos --config {again(config_file, sets)} --no-import` returns to the config's demos")
    return out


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
