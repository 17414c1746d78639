"""`lamic export RUN STAGE`: the checks of its RUN and STAGE, with one line naming what there is,
before pipeline.experiments.export writes the CSV files."""

from __future__ import annotations

from pathlib import Path

from pipeline.errors import LamicError
from pipeline.experiments import export
from pipeline.experiments.completion import checked, held
from pipeline.experiments.layout import stage_order
from pipeline.names import run_names


def export_run(run: str, stage: str, folder: Path, root: Path = Path(".")) -> tuple[list[Path], list[str], Path]:
    """Export the artifact of ``stage`` in run ``run`` to ``folder`` (pipeline.experiments.export.export):
    the files written (index.csv and README.txt last), its warnings and the artifact's path.
    Refuses a run name that is none, a run without a folder, a stage without an artifact."""
    runs = root / "runs"
    run_folder = runs / checked(run, root)
    if not run_folder.is_dir():
        raise LamicError(f"{run_folder}: no such run folder; {held(run_names(runs), 'runs/')}")
    names = export.artifact_names()
    if not (run_folder / names[stage]).exists():
        present = [name for name in stage_order() if (run_folder / names[name]).exists()]
        raise LamicError(f"{run_folder / names[stage]}: missing, so stage {stage} has no artifact in run {run} to export; "
                         f"its stages with one: {', '.join(present) or 'none'}")
    written, warnings = export.export(run_folder, stage, folder)
    return written, warnings, run_folder / names[stage]
