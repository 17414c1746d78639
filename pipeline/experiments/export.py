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
its files or none, and a folder it created for them is removed again if it writes none.

Nothing of the user's is touched (``destination``): DIR must be new, empty, or, with ``force``,
an earlier export of lamic's. An earlier export is recognised by its mark (``earlier_export``):
its index.csv has the header lamic writes, its README.txt opens with lamic's line ("CSV export
of ... by `lamic export`"), and every entry of DIR is a regular file that the index lists, or
the index or README itself. A DIR holding anything else is refused, --force or not. So is a DIR
inside runs/ or reports/ (lamic's own folders), its path resolved, symbolic links included.
Replacing an earlier export removes its files that the new one does not write.
"""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path

from pipeline import store
from pipeline.errors import LamicError
from pipeline.experiments.completion import checked, held
from pipeline.experiments.layout import stage_order
from pipeline.experiments.marks import regular_bytes
from pipeline.names import run_names
from pipeline.stages import PIPELINES

INDEX = "index.csv"
README = "README.txt"
INDEX_HEADER = ["file", "dataset", "shape", "dtype", "unit", "value"]
README_MARK = ("CSV export of ", " by `lamic export`: ")  # how README.txt's first line starts, and what it holds
MAX_INDEX = 1 << 24  # bytes of an earlier index.csv read (one row per dataset: a few kB)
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


def export(run_folder: Path, stage: str, folder: Path, *, force: bool = False, root: Path = Path(".")
           ) -> tuple[list[Path], list[str]]:
    """Write the CSV files of ``stage``'s artifact in ``run_folder`` to ``folder`` (``destination``
    decides whether it may: ``force`` replaces an earlier export); return the files written
    (index.csv and README.txt last) and any warnings."""
    earlier = destination(folder, root, force)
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
    files[INDEX] = _csv(INDEX_HEADER, index_rows)
    files[README] = _readme(path, stage, art, len(data)).encode("utf-8")
    written = [Path(folder) / name for name in files]
    created = _make_folder(Path(folder))
    try:
        with store.Publication() as publication:
            for target, content in zip(written, files.values()):
                publication.file(target, content)
            publication.commit()
    except BaseException:
        for made in created:  # deepest first; only if empty, as the publication left it
            try:
                made.rmdir()
            except OSError:
                pass
        raise
    for name in earlier - set(files):  # the earlier export's files this one does not replace
        try:
            (Path(folder) / name).unlink()
        except FileNotFoundError:
            pass
        except OSError as err:
            warnings.append(f"{Path(folder) / name}: of the earlier export, could not be removed: {err.strerror or err}")
    return written, warnings


def destination(folder: Path, root: Path, force: bool) -> set[str]:
    """Refuse an export to ``folder`` that would touch what is not lamic's export: a folder
    inside runs/ or reports/ (resolved, symbolic links included), something else than a folder,
    a folder holding anything but an earlier export (``earlier_export``), or, without ``force``,
    an earlier export. Returns the earlier export's file names (empty if there is none)."""
    folder = Path(folder)
    target = folder.resolve()
    for base in (root / "runs", root / "reports"):
        own = base.resolve()
        if target == own or own in target.parents:
            raise LamicError(f"--csv {folder}: inside {base}/, where lamic keeps its runs and reports; "
                             f"export to a folder of your own (nothing was written)")
    if not os.path.lexists(folder):
        return set()
    if not folder.is_dir():
        raise LamicError(f"--csv {folder}: not a folder; give a new or empty folder (nothing was written)")
    try:
        entries = sorted(p.name for p in folder.iterdir())
    except OSError as err:
        raise LamicError(f"--csv {folder}: cannot read the folder: {err.strerror or err}") from None
    if not entries:
        return set()
    listed, foreign = earlier_export(folder, entries)
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise LamicError(f"--csv {folder}: holds what lamic export did not write ({shown}); "
                         f"give a new or empty folder (nothing was written)")
    if not force:
        raise LamicError(f"--csv {folder}: holds an earlier lamic export; give --force to replace it, "
                         f"or another folder (nothing was written)")
    return listed


def earlier_export(folder: Path, entries: list[str]) -> tuple[set[str], list[str]]:
    """The files of the earlier export in ``folder`` (by name), and the ``entries`` of ``folder``
    that are not lamic's export: all of them if its index.csv or README.txt does not carry
    lamic's mark, else every entry that is no regular file the index lists."""
    index = regular_bytes(folder / INDEX, MAX_INDEX)
    readme = regular_bytes(folder / README, 4096, first=4096)
    first = readme.decode("utf-8", "replace").split("\n", 1)[0] if readme is not None else ""
    rows = None
    if index is not None and first.startswith(README_MARK[0]) and README_MARK[1] in first:
        try:
            rows = list(csv.reader(io.StringIO(index.decode("utf-8"))))
        except (UnicodeDecodeError, csv.Error):
            rows = None
    if not rows or rows[0] != INDEX_HEADER:
        return set(), entries
    listed = {row[0] for row in rows[1:] if row and _is_export_name(row[0])}
    mine = listed | {INDEX, README}
    foreign = [name for name in entries if name not in mine or regular_bytes(folder / name, None, first=0) is None]
    return listed, foreign


def _is_export_name(name: str) -> bool:
    """Whether ``name`` is a file name ``file_name`` could have made (no path, a .csv file)."""
    return name.endswith(".csv") and name not in (INDEX, README) and all(_SAFE_PART.fullmatch(p) for p in name[:-4].split("."))


def _make_folder(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the folders created, deepest first."""
    missing = []
    probe = folder
    while not os.path.lexists(probe) and probe.parent != probe:
        missing.append(probe)
        probe = probe.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        for made in missing:
            try:
                made.rmdir()
            except OSError:
                pass
        raise LamicError(f"--csv {folder}: cannot create the folder: {err.strerror or err}") from None
    return missing


def export_run(run: str, stage: str, folder: Path, root: Path = Path("."), *, force: bool = False
               ) -> tuple[list[Path], list[str], Path]:
    """Export the artifact of ``stage`` in run ``run`` to ``folder`` (``export``; ``force``
    replaces an earlier export there): the files written (index.csv and README.txt last), its
    warnings and the artifact's path. Refuses a run name that is none, a run without a folder, a
    stage without an artifact, and a folder ``destination`` refuses."""
    runs = root / "runs"
    run_folder = runs / checked(run, root)
    if not run_folder.is_dir():
        raise LamicError(f"{run_folder}: no such run folder; {held(run_names(runs), 'runs/')}")
    names = artifact_names()
    if not (run_folder / names[stage]).exists():
        present = [name for name in stage_order() if (run_folder / names[name]).exists()]
        raise LamicError(f"{run_folder / names[stage]}: missing, so stage {stage} has no artifact in run {run} to export; "
                         f"its stages with one: {', '.join(present) or 'none'}")
    written, warnings = export(run_folder, stage, folder, force=force, root=root)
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
