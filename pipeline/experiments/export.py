"""`lamic export RUN STAGE --csv DIR`: every dataset of a stage's artifact as a CSV file.

One file per dataset, named after it with '.' for '/' (``rollouts/fajen/x`` -> ``rollouts.fajen.x.csv``),
each with a header row whose column names carry the dataset's unit in brackets:

* a scalar: one column and one row (``min_distance [m]``);
* a 1-D dataset: one column, a row per element (``t [s]``);
* a 2-D dataset: a row per element of its first axis, a column per element of its second (``x_0 [m]``,
  ``x_1 [m]``...);
* a higher-dimensional one: a row per element of its first axis, the other axes flattened into
  columns in C order, their indices in the name (``q_0_0 [rad]``, ``q_0_1 [rad]``...: ``q[:, 0, 1]``).

A unit names the dataset's, as the artifact records it: "rad | rad/s" is the unit of a state whose
first half is in rad and second in rad/s. Beside the CSV files, ``index.csv`` lists every file with its
dataset, shape, dtype and unit (and the value of a scalar), and ``README.txt`` names the artifact
they came from. Numbers are written as Python writes them: the shortest text that reads back to the
same float.

The artifact is read through ``pipeline.store.load`` (``Artifact``), so a missing, incomplete or
damaged file is refused with one line before anything is written. Every file is built in memory
first and then published together through ``store.Publication``: an export either writes all
its files or none (files of an earlier export under the same names are replaced; others in DIR are
left alone).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

from pipeline import store
from pipeline.errors import LamicError
from pipeline.experiments.completion import checked, held
from pipeline.experiments.layout import stage_order
from pipeline.names import run_names
from pipeline.stages import PIPELINES

INDEX = "index.csv"
README = "README.txt"
# A dataset name's parts become a file name: plain letters, digits, '_', '-' and '.', not starting with '.'
_SAFE_PART = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]*")


def artifact_names() -> dict[str, str]:
    """Stage name -> its artifact's file name, over both pipelines (a stage in both writes the same file)."""
    out: dict[str, str] = {}
    for stages in PIPELINES.values():
        for stage in stages:
            out.setdefault(stage.name, stage.output)
    return out


def file_name(dataset: str) -> str:
    """The CSV file of a dataset: its name with '.' for '/', refused if a part is no plain file name."""
    parts = dataset.split("/")
    if not all(_SAFE_PART.fullmatch(part) for part in parts):
        raise LamicError(f"dataset {dataset!r}: its name cannot be a file name (letters, digits, '_', '-' and '.' only)")
    return ".".join(parts) + ".csv"


def columns(dataset: str, shape: tuple[int, ...], unit: str) -> list[str]:
    """The column names of a dataset of ``shape``: its last name part, the index of each column
    after the first axis, and the unit in brackets."""
    base = dataset.rsplit("/", 1)[-1]
    tail = f" [{unit}]" if unit else ""
    if len(shape) <= 1:
        return [base + tail]
    import itertools

    return [base + "".join(f"_{i}" for i in index) + tail for index in itertools.product(*(range(n) for n in shape[1:]))]


def _cell(value) -> object:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return value


def _csv(header: list[str], rows) -> bytes:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue().encode("utf-8")


def table(dataset: str, values, unit: str) -> bytes:
    """One dataset as CSV text (see the module docstring)."""
    import numpy as np

    values = np.asarray(values)
    shape = tuple(values.shape)
    header = columns(dataset, shape, unit)
    if not shape:
        rows = [[_cell(values.item())]]
    else:
        width = len(header)
        rows = ([_cell(v) for v in row] for row in values.reshape(shape[0], width).tolist())
    return _csv(header, rows)


def export(run_folder: Path, stage: str, folder: Path) -> tuple[list[Path], list[str]]:
    """Write the CSV files of ``stage``'s artifact in ``run_folder`` to ``folder``; return the files
    written (index.csv and README.txt last) and any warnings."""
    names = artifact_names()
    if stage not in names:
        raise LamicError(f"stage {stage!r}: not a stage; the stages are {', '.join(names)}")
    path = Path(run_folder) / names[stage]
    data = store.load(path, stage)
    art = store.Artifact(path, stage)
    warnings = []
    if art.content_hash() != art.attrs.get("content_sha256"):
        warnings.append(f"{path} was modified after it was written (`lamic status` calls it stale); exported as it is now")
    files: dict[str, bytes] = {}
    index_rows = []
    for dataset, (values, unit) in data.items():
        try:
            name = file_name(dataset)
        except LamicError as err:
            raise LamicError(f"{path}: {err}") from None
        if name in files or name in (INDEX, README):
            raise LamicError(f"{path}: datasets {dataset!r} and another would both be written to {name}")
        files[name] = table(dataset, values, unit)
        scalar = values.ndim == 0
        index_rows.append([name, dataset, "x".join(map(str, values.shape)) or "scalar", str(values.dtype), unit,
                           _cell(values.item()) if scalar else ""])
    files[INDEX] = _csv(["file", "dataset", "shape", "dtype", "unit", "value"], index_rows)
    files[README] = _readme(path, stage, art, len(data)).encode("utf-8")
    written = []
    with store.Publication() as publication:
        for name, content in files.items():
            target = Path(folder) / name
            publication.file(target, content)
            written.append(target)
        publication.commit()
    return written, warnings


def export_run(run: str, stage: str, folder: Path, root: Path = Path(".")) -> tuple[list[Path], list[str], Path]:
    """Export the artifact of ``stage`` in run ``run`` to ``folder`` (``export``):
    the files written (index.csv and README.txt last), its warnings and the artifact's path.
    Refuses a run name that is none, a run without a folder, a stage without an artifact."""
    runs = root / "runs"
    run_folder = runs / checked(run, root)
    if not run_folder.is_dir():
        raise LamicError(f"{run_folder}: no such run folder; {held(run_names(runs), 'runs/')}")
    names = artifact_names()
    if not (run_folder / names[stage]).exists():
        present = [name for name in stage_order() if (run_folder / names[name]).exists()]
        raise LamicError(f"{run_folder / names[stage]}: missing, so stage {stage} has no artifact in run {run} to export; "
                         f"its stages with one: {', '.join(present) or 'none'}")
    written, warnings = export(run_folder, stage, folder)
    return written, warnings, run_folder / names[stage]


def _readme(path: Path, stage: str, art: store.Artifact, count: int) -> str:
    attrs = art.attrs
    return (
        f"CSV export of {path} by `lamic export`: {count} datasets of stage {stage}, run {art.run or '(unnamed)'}.\n"
        f"Artifact content sha256: {attrs.get('content_sha256')}; written {attrs.get('created_utc')} "
        f"by lamic {attrs.get('lamic_version')}, seed {attrs.get('seed')}.\n"
        f"Config sections it was computed with (JSON): {attrs.get('config')}\n"
        "\n"
        f"{INDEX} lists every file: the dataset it holds, its shape, dtype and unit, and a scalar's value.\n"
        "Each CSV has one header row; a column is named after the dataset, the index of the column past the\n"
        "first axis (x_0, x_1; q_0_1 is q[:, 0, 1]) and the dataset's unit in brackets. Rows run along the\n"
        "first axis; a scalar is one row. In Python: pandas.read_csv(file).\n"
    )
