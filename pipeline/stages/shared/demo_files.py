"""Recorded demonstrations from a file: a CSV, or the demos.h5 artifact of another run.

* A CSV (read_csv) has one row per sample and the columns ``demo`` (any label, rows of one
  demonstration together), ``t`` (s), one column per joint named as in ``robot.joints`` (rad), and
  optionally ``<joint>_vel`` (rad/s) for every joint; without them the velocities are second-order
  finite differences of the positions (demos.check_demos).
* A demos.h5 (read_h5) gives its datasets t, q and qd.

The toy's point robot reads the same formats with its coordinates x, y(, z) as the joints, in m and
m/s (``unit="m"``).

The import loses nothing: every label is kept verbatim (``NA``, ``null`` or ``nan`` are labels like
any other), every cell is read, and whatever cannot be used (a blank label, a cell that is not a
finite number, a column the format does not have, a dataset of complex numbers or strings) is a
LamicError naming the file and the row, column or dataset, never a sample dropped or a value
coerced. Sizes are bounded before anything of that size is allocated: at most MAX_DEMOS
demonstrations and MAX_SAMPLES samples (before a CSV's rows are converted; a demos.h5 once its
datasets are read, see read_h5).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from pipeline.errors import LamicError, StageOrderError
from pipeline.store import Artifact

# Bounds on what an input may ask for, checked before anything of that size is allocated.
MAX_DEMOS = 1000  # demonstrations, as synthetic demos.count
MAX_SAMPLES = 1_000_000  # samples of all demonstrations together: read, drawn or on the common grid
MAX_CSV_BYTES = 1 << 30  # size of a CSV file
MAX_LINE = 1 << 20  # characters of one CSV line
_CHUNK = 4096  # CSV rows converted to numbers at once

# (label, t (K,), q (K, n), qd (K, n) or None, CSV row of each sample (K,) or None)
Demo = tuple[str, np.ndarray, np.ndarray, "np.ndarray | None", "np.ndarray | None"]


# --- CSV ----------------------------------------------------------------------------------------


def show_label(label: str) -> str:
    """A label as messages print it: as it is, or quoted when it has surrounding blanks or
    characters that would not print on one line."""
    return label if label.isprintable() and label == label.strip() else repr(label)


def _columns_hint(joints: tuple[str, ...]) -> str:
    return f"expected demo, t, then one column per joint ({', '.join(joints)}), optionally <joint>_vel for every joint"


def _lines(fh, path: Path, count: list[int]):
    """The lines of an open text file, refusing one longer than MAX_LINE characters before it is
    read whole; ``count[0]`` is the number of lines handed out."""
    while True:
        line = fh.readline(MAX_LINE + 1)
        if not line:
            return
        count[0] += 1
        if len(line) > MAX_LINE:
            raise LamicError(f"{path}: row {count[0]} is longer than {MAX_LINE} characters; not a demonstrations CSV")
        yield line


def read_csv(path: Path, joints: tuple[str, ...], unit: str = "rad") -> list[Demo]:
    """Demonstrations of a CSV file as (label, t, q, qd or None, row of each sample).

    Rows are numbered as the file's lines, the header being row 1. Labels are kept verbatim;
    blank lines are skipped (they hold nothing); every other row must have one field per column,
    a label that is not blank and a finite number in every numeric column. ``unit``: the joints'
    (rad; m for the toy's point), which messages name.
    """
    try:
        size = path.stat().st_size
    except OSError as err:
        raise LamicError(f"{path}: cannot be read: {err.strerror}") from None
    if size > MAX_CSV_BYTES:
        raise LamicError(f"{path}: {size} bytes; a demonstrations CSV has at most {MAX_CSV_BYTES} bytes ({MAX_SAMPLES} samples)")
    count = [0]
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            return _parse_csv(csv.reader(_lines(fh, path, count), strict=True), path, joints, count, unit)
    except UnicodeDecodeError as err:
        raise LamicError(f"{path}: not a readable CSV: not UTF-8 text near row {count[0]} ({err.reason}); save it as UTF-8") from None
    except csv.Error as err:
        raise LamicError(f"{path}: not a readable CSV: row {count[0]}: {' '.join(str(err).split())}") from None
    except OSError as err:
        raise LamicError(f"{path}: cannot be read: {err.strerror}") from None


def _blank(row: list[str]) -> bool:
    return not row or (len(row) == 1 and not row[0].strip())


def _parse_csv(reader, path: Path, joints: tuple[str, ...], count: list[int], unit: str = "rad") -> list[Demo]:
    end = 0
    header = next(reader, None)
    while header is not None and _blank(header):  # blank lines hold nothing, above the header too
        end = count[0]
        header = next(reader, None)
    if header is None:
        raise LamicError(f"{path}: the file is empty; expected a header demo,t,{','.join(joints)}")
    header_row = end + 1
    velocities = [f"{j}_vel" for j in joints]
    column: dict[str, int] = {}
    for i, name in enumerate(header):
        if name in column:
            raise LamicError(f"{path}: row {header_row}: column {name!r} appears twice (columns {column[name] + 1} and {i + 1}); name every column once")
        column[name] = i
    missing = [c for c in ("demo", "t", *joints) if c not in column]
    unknown = [repr(c) for c in header if c not in ("demo", "t", *joints, *velocities)]
    if missing or unknown:
        parts = [f"missing column(s) {', '.join(missing)}"] if missing else []
        parts += [f"unknown column(s) {', '.join(unknown)}"] if unknown else []
        hint = " (are the columns separated by commas?)" if len(header) == 1 and (";" in header[0] or "\t" in header[0]) else ""
        raise LamicError(f"{path}: {'; '.join(parts)}{hint}; {_columns_hint(joints)}")
    has_vel = [c in column for c in velocities]
    if any(has_vel) and not all(has_vel):
        absent = [c for c, ok in zip(velocities, has_vel) if not ok]
        raise LamicError(f"{path}: velocity columns are all or none; missing {', '.join(absent)}")
    numeric = ["t", *joints, *(velocities if all(has_vel) else [])]
    units = ["s", *([unit] * len(joints)), *([f"{unit}/s"] * len(joints) if all(has_vel) else [])]
    at_label, at_numbers, width = column["demo"], [column[c] for c in numeric], len(header)

    starts: list[tuple[str, int]] = []  # (label, index of its first sample)
    first_row: dict[str, int] = {}  # label -> row of its first sample
    rows: list[int] = []  # row of each sample
    blocks: list[np.ndarray] = []  # the numbers of every sample, _CHUNK samples at a time
    pending: list[list[str]] = []  # the numeric cells of samples not yet converted

    def where(sample: int) -> str:
        m = max(i for i, (_, first) in enumerate(starts) if first <= sample)
        label, first = starts[m]
        return f"{path}: demo {show_label(label)}, sample {sample - first} (row {rows[sample]})"

    def convert() -> None:
        """Turn the pending cells into numbers; the first cell that is not a finite number, in the
        order of the file, is an error."""
        if not pending:
            return
        offset = len(blocks) * _CHUNK
        try:
            values = np.array(pending, dtype=np.float64)
        except ValueError:  # some cell is no number at all
            values = np.array([[_number(cell) for cell in cells] for cells in pending], dtype=np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            r, c = (int(i) for i in np.argwhere(bad)[0])
            cell = pending[r][c].strip()
            if not cell:
                what = "the cell is empty"
            elif np.isnan(_number(cell)) and cell.lower().lstrip("+-") != "nan":
                what = f"{cell!r} is not a number"
            else:
                what = f"{cell!r} reads as {float(cell)}"
            raise LamicError(f"{where(offset + r)}: {numeric[c]} is not a finite number ({what}); expected a finite number in {units[c]}")
        blocks.append(values)
        pending.clear()

    def fail(message: str):
        convert()  # a bad number above this row is the first problem of the file
        raise LamicError(message)

    current, end = None, count[0]
    for row in reader:
        # the row a record starts on (a quoted cell may hold line breaks, so it may end further on)
        line, end = end + 1, count[0]
        if _blank(row):
            continue
        if len(row) != width:
            fail(f"{path}: row {line} has {len(row)} field(s), the header has {width}; every row needs one value per column")
        label = row[at_label]
        if not label.strip():
            fail(f"{path}: row {line}: the demo label is blank; every sample needs the label of its demonstration")
        if label != current:
            if label in first_row:
                fail(
                    f"{path}: row {line}: demo {show_label(label)} again, after another demonstration (it started at row "
                    f"{first_row[label]}); the rows of one demonstration must be together"
                )
            if len(starts) == MAX_DEMOS:
                fail(f"{path}: row {line} starts demonstration {MAX_DEMOS + 1}; at most {MAX_DEMOS} demonstrations")
            first_row[label] = line
            starts.append((label, len(rows)))
            current = label
        if len(rows) == MAX_SAMPLES:
            fail(f"{path}: row {line}: more than {MAX_SAMPLES} samples; at most {MAX_SAMPLES} in all demonstrations")
        cells = [row[i] for i in at_numbers]
        rows.append(line)
        pending.append(cells)
        if len(pending) == _CHUNK:
            convert()
    convert()
    if not rows:
        raise LamicError(f"{path}: no samples below the header; expected one row per sample, the demo label and t, then the joint values")
    values = np.concatenate(blocks)
    lines = np.array(rows, dtype=np.int64)
    n = len(joints)
    out = []
    for m, (label, first) in enumerate(starts):
        end = starts[m + 1][1] if m + 1 < len(starts) else len(rows)
        block = values[first:end]
        qd = block[:, 1 + n :] if all(has_vel) else None
        out.append((label, block[:, 0], block[:, 1 : 1 + n], qd, lines[first:end]))
    return out


def _number(cell: str) -> float:
    """The number a cell holds, NaN if it holds none."""
    try:
        return float(cell)
    except ValueError:
        return float("nan")


# --- HDF5 ---------------------------------------------------------------------------------------

def _h5_units(unit: str) -> dict[str, str]:
    return {"t": "s", "q": unit, "qd": f"{unit}/s"}


def _h5_format(unit: str) -> str:
    return f"a demos.h5 holds t (K,) in s, and q and qd (M, K, n) in {unit} and {unit}/s"


def _not_real(dtype) -> str | None:
    """What a dataset of this dtype holds if it is not real numbers (floating point or integer),
    else None. Booleans and enumerations are refused: a time or an angle is never true or false."""
    import h5py

    if dtype.names is not None:
        return "compound records"
    if dtype.subdtype is not None:
        return "an array in every element"
    if dtype.kind == "b":
        return "booleans"
    if h5py.check_enum_dtype(dtype) is not None:
        return "enumeration values"
    if dtype.kind in "fiu":
        return None
    if dtype.kind == "c":
        return "complex numbers"
    if dtype.kind == "S":
        return "byte strings"
    if dtype.kind == "U" or h5py.check_string_dtype(dtype) is not None:
        return "strings"
    if h5py.check_ref_dtype(dtype) is not None:
        return "object references"
    if h5py.check_vlen_dtype(dtype) is not None:
        return "variable-length sequences"
    if dtype.kind == "O":
        return "objects"
    return "opaque bytes" if dtype.kind == "V" else f"values of dtype {dtype}"


def _h5_values(art: Artifact, name: str, shape: tuple[int | None, ...], unit: str = "rad") -> np.ndarray:
    """Dataset ``name`` of an imported demos.h5 as float64, its presence, shape (Artifact.array),
    dtype and units (``unit`` for q) checked."""
    units = _h5_units(unit)
    if name not in art.dataset_names():
        raise LamicError(f"{art.path}: dataset {name!r} is missing; {_h5_format(unit)}")
    values = art.array(name, shape)
    what = _not_real(values.dtype)
    if what:
        raise LamicError(
            f"{art.path}: dataset {name!r} holds {what} (dtype {values.dtype}); expected real numbers, floating point "
            f"or integer, in {units[name]}"
        )
    given = art.units(name)
    if given and given != units[name]:
        raise LamicError(f"{art.path}: dataset {name!r} is in {given!r}, expected {units[name]!r}")
    return values.astype(np.float64)


def read_h5(path: Path, joints: tuple[str, ...], unit: str = "rad") -> list[Demo]:
    """Demonstrations of another run's demos.h5 as (label, t, q, qd, None).

    Its datasets must hold real numbers (integers become float64), t of shape (K,), q and qd of
    shape (M, K, n) with n the joints of ``robot.joints``, in s, ``unit`` and ``unit``/s (rad, or m
    for the toy's point); at least one and at
    most MAX_DEMOS demonstrations and MAX_SAMPLES samples in all; finite values; and, when the
    file names its joints, the joints of ``robot.joints`` in the same order.

    HDF5 is read through pipeline.store only, whose Artifact.array reads a dataset before it
    checks its shape: the bound on M and K holds once t and q are read.
    """
    try:
        art = Artifact(path, "demos")
    except StageOrderError as err:
        # an imported file is the user's, not a stage's output: drop the advice to rerun a stage
        raise LamicError(re.sub(r"; rerun stage demos", "", str(err))) from None
    n = len(joints)
    t = _h5_values(art, "t", (None,), unit)
    k = t.shape[0]
    q = _h5_values(art, "q", (None, k, n), unit)
    m = q.shape[0]
    if m == 0:
        raise LamicError(f"{path}: dataset 'q' holds no demonstrations (shape {q.shape}); expected at least one")
    if m > MAX_DEMOS or m * k > MAX_SAMPLES:
        raise LamicError(
            f"{path}: dataset 'q' holds {m} demonstrations of {k} samples; at most {MAX_DEMOS} demonstrations "
            f"and {MAX_SAMPLES} samples in all"
        )
    qd = _h5_values(art, "qd", (m, k, n), unit)
    units = _h5_units(unit)
    for name, array in (("t", t), ("q", q), ("qd", qd)):
        bad = ~np.isfinite(array)
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            at = f"sample {index[0]}" if name == "t" else f"demo {index[0]}, sample {index[1]}, joint {joints[index[2]]}"
            raise LamicError(f"{path}: dataset {name!r} holds {array[index]} at {at}; expected finite numbers in {units[name]}")
    names = _json_attr(art, "joint_names")
    if names is not None and names != list(joints):
        raise LamicError(
            f"{path}: attribute joint_names is {names}, robot.joints is {list(joints)}; import demonstrations of the "
            f"same joints in the same order"
        )
    labels = _json_attr(art, "demo_labels")
    if labels is None:
        labels = [str(i) for i in range(m)]
    elif len(labels) != m or not all(isinstance(label, str) and label.strip() for label in labels):
        raise LamicError(f"{path}: attribute demo_labels is not a list of {m} labels, one per demonstration of dataset 'q'")
    return [(labels[i], t, q[i], qd[i], None) for i in range(m)]


def _json_attr(art: Artifact, name: str):
    """Attribute ``name`` of an artifact, a JSON list; None when there is none."""
    if name not in art.attrs:
        return None
    try:
        value = json.loads(art.attrs[name])
    except (TypeError, ValueError):
        value = None
    if not isinstance(value, list):
        raise LamicError(f"{art.path}: attribute {name} is not a JSON list")
    return value
