"""Stage demos: the demonstrations every later stage learns from.

Three sources:

* ``kind: toy``: the toy example's single synthetic path (config.ToyDemos);
* ``kind: synthetic``: M kinesthetic-style joint demonstrations of an arm (config.SyntheticDemos);
* ``kind: file`` (or ``lamic demos --from FILE``): recorded demonstrations, as
  - a CSV (read_csv) with one row per sample and the columns ``demo`` (any label, rows of one
    demonstration together), ``t`` (s), one column per joint named as in ``robot.joints`` (rad),
    and optionally ``<joint>_vel`` (rad/s) for every joint; without them the velocities are
    second-order finite differences of the positions;
  - or the demos.h5 artifact of another run (read_h5: datasets t, q and qd).

The import loses nothing: every label is kept verbatim (``NA``, ``null`` or ``nan`` are labels like
any other), every cell is read, and whatever cannot be used (a blank label, a cell that is not a
finite number, a column the format does not have, a dataset of complex numbers or strings) is a
LamicError naming the file and the row, column or dataset, never a sample dropped or a value
coerced. Sizes are bounded: at most MAX_DEMOS demonstrations and MAX_SAMPLES samples, read, drawn or
on the common grid, checked before the grid or the drawn demonstrations are allocated (and before
a CSV's rows are converted; a demos.h5 once its datasets are read, see read_h5).

Every demonstration must have at least 3 samples, strictly increasing time, finite values and
every joint strictly inside its limits by ``demos.margin``; a violation names the demonstration
and the sample. The demonstrations are brought onto one time grid (core.demos.to_common_grid) and
x, xd of the end effector follow by forward kinematics.

Artifact: t (K,) s; q, qd (M, K, n) rad, rad/s; x, xd (M, K, d) m, m/s; durations (M,) s; for
recorded demonstrations the attribute ``demo_labels``, their labels in order (a JSON list).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config, SyntheticDemos, ToyConfig
from pipeline.core import demos as demos_core
from pipeline.errors import LamicError, StageOrderError
from pipeline.robots import Robot, make_robot
from pipeline.stages.base import StageResult

MIN_SAMPLES = 3
# Bounds on what an input may ask for, checked before anything of that size is allocated.
MAX_DEMOS = 1000  # demonstrations, as synthetic demos.count
MAX_SAMPLES = 1_000_000  # samples of all demonstrations together: read, drawn or on the common grid
MAX_GRID = 100_000  # samples of one demonstration on the common grid (as config.MAX_SAMPLES)
MAX_CSV_BYTES = 1 << 30  # size of a CSV file
MAX_LINE = 1 << 20  # characters of one CSV line
_CHUNK = 4096  # CSV rows converted to numbers at once

# (label, t (K,), q (K, n), qd (K, n) or None, CSV row of each sample (K,) or None)
Demo = tuple[str, np.ndarray, np.ndarray, "np.ndarray | None", "np.ndarray | None"]


def _toy(config: ToyConfig) -> StageResult:
    spec = config.demos
    if not spec.duration / spec.dt + 1.0 <= MAX_GRID:  # as the synthetic demonstrations; the config may refuse it first
        raise LamicError(
            f"{config.source}: demos: duration / dt = {spec.duration:g} / {spec.dt:g} gives {spec.duration / spec.dt + 1:.3g} "
            f"samples; at most {MAX_GRID}: raise demos.dt or shorten demos.duration"
        )
    t, x = demos_core.toy_path(spec.start, spec.goal, spec.bump, spec.duration, spec.n_samples)
    xd = np.gradient(x, t, axis=0, edge_order=2)
    x, xd = x[None], xd[None]
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "q": Data(x, "m"),
            "qd": Data(xd, "m/s"),
            "x": Data(x, "m"),
            "xd": Data(xd, "m/s"),
            "durations": Data(np.array([spec.duration]), "s"),
        },
        attrs={"source": "toy", "joint_names": json.dumps(list("xyz"[: config.robot.dim]))},
    )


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


def read_csv(path: Path, joints: tuple[str, ...]) -> list[Demo]:
    """Demonstrations of a CSV file as (label, t, q, qd or None, row of each sample).

    Rows are numbered as the file's lines, the header being row 1. Labels are kept verbatim;
    blank lines are skipped (they hold nothing); every other row must have one field per column,
    a label that is not blank and a finite number in every numeric column.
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
            return _parse_csv(csv.reader(_lines(fh, path, count), strict=True), path, joints, count)
    except UnicodeDecodeError as err:
        raise LamicError(f"{path}: not a readable CSV: not UTF-8 text near row {count[0]} ({err.reason}); save it as UTF-8") from None
    except csv.Error as err:
        raise LamicError(f"{path}: not a readable CSV: row {count[0]}: {' '.join(str(err).split())}") from None
    except OSError as err:
        raise LamicError(f"{path}: cannot be read: {err.strerror}") from None


def _blank(row: list[str]) -> bool:
    return not row or (len(row) == 1 and not row[0].strip())


def _parse_csv(reader, path: Path, joints: tuple[str, ...], count: list[int]) -> list[Demo]:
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
    units = ["s", *(["rad"] * len(joints)), *(["rad/s"] * len(joints) if all(has_vel) else [])]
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

_H5_FORMAT = "a demos.h5 holds t (K,) in s, and q and qd (M, K, n) in rad and rad/s"
_H5_UNITS = {"t": "s", "q": "rad", "qd": "rad/s"}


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


def _h5_values(art: Artifact, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """Dataset ``name`` of an imported demos.h5 as float64, its presence, shape (Artifact.array),
    dtype and units checked."""
    if name not in art.dataset_names():
        raise LamicError(f"{art.path}: dataset {name!r} is missing; {_H5_FORMAT}")
    values = art.array(name, shape)
    what = _not_real(values.dtype)
    if what:
        raise LamicError(
            f"{art.path}: dataset {name!r} holds {what} (dtype {values.dtype}); expected real numbers, floating point "
            f"or integer, in {_H5_UNITS[name]}"
        )
    units = art.units(name)
    if units and units != _H5_UNITS[name]:
        raise LamicError(f"{art.path}: dataset {name!r} is in {units!r}, expected {_H5_UNITS[name]!r}")
    return values.astype(np.float64)


def read_h5(path: Path, joints: tuple[str, ...]) -> list[Demo]:
    """Demonstrations of another run's demos.h5 as (label, t, q, qd, None).

    Its datasets must hold real numbers (integers become float64), t of shape (K,), q and qd of
    shape (M, K, n) with n the joints of ``robot.joints``, in s, rad and rad/s; at least one and at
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
    t = _h5_values(art, "t", (None,))
    k = t.shape[0]
    q = _h5_values(art, "q", (None, k, n))
    m = q.shape[0]
    if m == 0:
        raise LamicError(f"{path}: dataset 'q' holds no demonstrations (shape {q.shape}); expected at least one")
    if m > MAX_DEMOS or m * k > MAX_SAMPLES:
        raise LamicError(
            f"{path}: dataset 'q' holds {m} demonstrations of {k} samples; at most {MAX_DEMOS} demonstrations "
            f"and {MAX_SAMPLES} samples in all"
        )
    qd = _h5_values(art, "qd", (m, k, n))
    for name, array in (("t", t), ("q", q), ("qd", qd)):
        bad = ~np.isfinite(array)
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            at = f"sample {index[0]}" if name == "t" else f"demo {index[0]}, sample {index[1]}, joint {joints[index[2]]}"
            raise LamicError(f"{path}: dataset {name!r} holds {array[index]} at {at}; expected finite numbers in {_H5_UNITS[name]}")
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


# --- checks and the common grid -----------------------------------------------------------------


def check_demos(demos: list[Demo], robot: Robot, margin: float, source: str, datasets: bool = False) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Validate demonstrations and fill in missing velocities; every error names demo and sample,
    and the CSV row, or with ``datasets`` the dataset of the HDF5 file."""
    lower = robot.limits.lower + margin
    upper = robot.limits.upper - margin
    checked = []
    for label, t, q, qd, rows in demos:
        where = f"{source}: demo {show_label(label)}"

        def at(k: int, dataset: str) -> str:
            if rows is not None:
                return f"{where}, sample {k} (row {rows[k]})"
            return f"{where}, sample {k}" + (f" (dataset {dataset!r})" if datasets else "")

        if t.shape[0] < MIN_SAMPLES:
            raise LamicError(f"{where} has {t.shape[0]} sample(s); a demonstration needs at least {MIN_SAMPLES}")
        if q.shape[1] != robot.n_joints or (qd is not None and qd.shape != q.shape):
            raise LamicError(f"{where} has {q.shape[1]} joint values per sample; robot.joints has {robot.n_joints}")
        for name, block in (("t", t[:, None]), ("q", q), ("qd", qd)):
            if block is not None and not np.all(np.isfinite(block)):
                k, j = (int(i) for i in np.argwhere(~np.isfinite(block))[0])
                column = "t" if name == "t" else (robot.joint_names[j] + ("_vel" if name == "qd" else ""))
                raise LamicError(f"{at(k, name)}: {column} is not a finite number")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0)) + 1
            raise LamicError(f"{at(k, 't')}: time {t[k]:g} s is not after the previous sample's {t[k - 1]:g} s")
        outside = (q <= lower) | (q >= upper)
        if np.any(outside):
            k, j = (int(i) for i in np.argwhere(outside)[0])
            raise LamicError(
                f"{at(k, 'q')}: joint {robot.joint_names[j]} = {q[k, j]:.4g} rad is not inside its limits "
                f"[{robot.limits.lower[j]:.4g}, {robot.limits.upper[j]:.4g}] by demos.margin = {margin:g} rad"
            )
        if qd is None:
            qd = np.gradient(q, t, axis=0, edge_order=2)
        checked.append((t, q, qd))
    return checked


def check_grid(checked: list[tuple[np.ndarray, np.ndarray, np.ndarray]], dt: float, source: str) -> None:
    """Refuse a common grid (core.demos.to_common_grid: mean duration / dt + 1 samples for each
    demonstration) of more than MAX_GRID samples a demonstration or MAX_SAMPLES in all, before it
    is allocated."""
    mean = float(np.mean([t[-1] - t[0] for t, _, _ in checked]))
    per_demo = mean / dt + 1.0  # to_common_grid rounds it; a bound needs no more
    if not (per_demo <= MAX_GRID and per_demo * len(checked) <= MAX_SAMPLES):
        raise LamicError(
            f"{source}: the common grid would hold {len(checked)} x {per_demo:.3g} samples (mean duration {mean:.6g} s "
            f"/ demos.dt = {dt:g} s); at most {MAX_GRID} a demonstration and {MAX_SAMPLES} in all: are the times in s? "
            f"Otherwise raise demos.dt"
        )


def check_synthetic(spec: SyntheticDemos, source: str) -> None:
    """Refuse synthetic demonstrations of more than MAX_GRID samples each or MAX_SAMPLES in all,
    before they are drawn (the config's validators may refuse them first)."""
    longest = spec.duration * (1.0 + 2.0 * spec.duration_spread) / spec.dt + 1.0  # durations are clipped to +-2 spreads
    if not (longest <= MAX_GRID and spec.count * longest <= MAX_SAMPLES):
        raise LamicError(
            f"{source}: demos: count x duration / dt = {spec.count} x {spec.duration:g} / {spec.dt:g} allows up to "
            f"{spec.count} x {longest:.3g} samples; at most {MAX_GRID} a demonstration and {MAX_SAMPLES} in all: raise "
            f"demos.dt, or lower demos.count or demos.duration"
        )


def _arm(config: Config, rng: np.random.Generator) -> StageResult:
    spec = config.demos
    if isinstance(spec, SyntheticDemos):
        check_synthetic(spec, config.source)
    robot = make_robot(config)
    labels, is_h5 = None, False
    if isinstance(spec, SyntheticDemos):
        try:
            raw = demos_core.synthetic_joint_demos(
                spec.start,
                spec.via,
                spec.end,
                via_at=spec.via_at,
                count=spec.count,
                duration=spec.duration,
                dt=spec.dt,
                deviation=spec.deviation,
                duration_spread=spec.duration_spread,
                warp=spec.warp,
                noise=spec.noise,
                velocity_noise=spec.velocity_noise,
                rng=rng,
                lower=robot.limits.lower + spec.margin,
                upper=robot.limits.upper - spec.margin,
            )
        except ValueError as err:
            raise LamicError(
                f"{config.source}: demos: {err} by demos.margin = {spec.margin:g} rad; lower demos.deviation "
                f"(now {spec.deviation:g}) or move demos.start, via and end away from the limits"
            ) from None
        labelled = [(str(m), t, q, qd, None) for m, (t, q, qd) in enumerate(raw)]
        source = f"{config.source}: demos (synthetic)"
    else:
        path = Path(spec.path)
        if not path.is_file():
            raise LamicError(f"{config.source}: demos.path: {path} does not exist")
        is_h5 = path.suffix.lower() in (".h5", ".hdf5")
        labelled = read_h5(path, robot.joint_names) if is_h5 else read_csv(path, robot.joint_names)
        labels = [label for label, *_ in labelled]
        source = str(path)
    checked = check_demos(labelled, robot, spec.margin, source, datasets=is_h5)
    check_grid(checked, spec.dt, source)
    t, q, qd, durations = demos_core.to_common_grid(checked, spec.dt)
    x, xd = robot.cartesian(q, qd)
    margin = float(np.min(np.minimum(q - robot.limits.lower, robot.limits.upper - q)))
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "q": Data(q, "rad"),
            "qd": Data(qd, "rad/s"),
            "x": Data(x, "m"),
            "xd": Data(xd, "m/s"),
            "durations": Data(durations, "s"),
        },
        attrs={
            "source": "synthetic" if isinstance(spec, SyntheticDemos) else str(spec.path),
            "joint_names": json.dumps(list(robot.joint_names)),
            "min_limit_margin": margin,
            **({"demo_labels": json.dumps(labels, ensure_ascii=False)} if labels is not None else {}),
        },
        summary=(
            f"{q.shape[0]} demonstrations, {t.shape[0]} samples each on the common grid "
            f"(durations {durations.min():.3g}-{durations.max():.3g} s); "
            f"smallest margin to a joint limit {margin:.4f} rad"
        ),
    )


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    if isinstance(config, ToyConfig):
        return _toy(config)
    return _arm(config, rng)

