"""Recorded demonstrations (issue 14, "input that loses nothing"): an import keeps every label and
every sample as it is, or refuses the file in one line naming it and the row, column or dataset;
it never drops, merges or coerces anything, and its sizes are bounded.

Each case runs in a copy of a folder holding a good synthetic demos run, whose demonstrations
(5 of 401 samples, 7 joints) are written back out as the CSV or demos.h5 under test. A refused
import exits with 2, prints one line and no traceback, and leaves runs/ and reports/ as they were.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from pipeline.errors import LamicError
from pipeline.stages.shared import demo_files
from pipeline.stages.shared import demos as demos_stage
from tests.conftest import REPO, lamic, tree_hashes

ICUB = "configs/icub_transport.yaml"
TOY = "configs/toy.yaml"
DEMOS = Path("runs/icub_transport/demos.h5")
M, K = 5, 401  # the good run's demonstrations and samples
LABELS = [f"d{m}" for m in range(M)]
# every spelling pandas reads as missing by default (pandas._libs.parsers.STR_NA_VALUES, less the
# blank ''), and other labels a parser could take for something else than text
NA_SPELLINGS = ["#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND", "1.#QNAN", "<NA>",
                "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null"]
OTHER_LABELS = ["TRUE", "False", "0", "inf", " padded ", "with,comma", 'with "quotes"', "ünïcode", "two\nlines"]


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A folder with the iCub and toy configs and a good demos run of each."""
    root = tmp_path_factory.mktemp("demos")
    (root / "configs").mkdir()
    for name in (ICUB, TOY, "configs/toy_straight.yaml"):
        shutil.copy(REPO / name, root / name)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        results = [lamic("demos", "--config", config, "--quiet") for config in (ICUB, TOY)]
    finally:
        os.chdir(cwd)
    assert all(result.exit_code == 0 for result in results), [result.stderr for result in results]
    return root


@pytest.fixture
def work(good, tmp_path, monkeypatch) -> Path:
    work = tmp_path / "work"
    shutil.copytree(good, work)
    monkeypatch.chdir(work)
    return work


def source(work: Path):
    with h5py.File(work / DEMOS) as f:
        return f["t"][()], f["q"][()], f["qd"][()], json.loads(f.attrs["joint_names"])


def table(work: Path, labels=LABELS, velocities=False) -> tuple[list[str], list[list[str]]]:
    """The good run's demonstrations as the documented CSV: header and rows of cells (text)."""
    t, q, qd, names = source(work)
    header = ["demo", "t", *names, *([f"{n}_vel" for n in names] if velocities else [])]
    rows = []
    for m, label in enumerate(labels):
        for k in range(K):
            rows.append([label, repr(float(t[k])), *map(repr, q[m, k].tolist()), *(map(repr, qd[m, k].tolist()) if velocities else [])])
    return header, rows


def write_csv(path: Path, header, rows) -> Path:
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows([header, *rows])
    return path


def row_of(m: int, k: int) -> int:
    """The CSV row (the file's line, the header being row 1) of sample k of demonstration m."""
    return 2 + m * K + k


def import_(path) -> object:
    return lamic("demos", "--config", ICUB, "--from", str(path))


def refused(work: Path, args, *fragments: str) -> str:
    """Run ``lamic *args``; assert the one-line error holding every fragment and an unchanged
    working directory; return the line."""
    before = tree_hashes(work)
    result = lamic(*[str(a) for a in args])
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lamic: error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert tree_hashes(work) == before
    return lines[0]


def imported(work: Path, path) -> h5py.File:
    result = import_(path)
    assert result.exit_code == 0, result.stderr
    return h5py.File(work / DEMOS)


# --- labels: kept verbatim, never read as missing ---------------------------------------------


@pytest.mark.parametrize("label", NA_SPELLINGS + OTHER_LABELS)
def test_every_label_is_kept_verbatim(work, label):
    labels = ["d0", "d1", label, "d3", "d4"]
    with imported(work, write_csv(work / "d.csv", *table(work, labels))) as f:
        assert f["q"].shape == (M, K, 7)
        assert json.loads(f.attrs["demo_labels"]) == labels
        np.testing.assert_allclose(f["q"][()], source(work)[1], atol=1e-12)


def test_labels_that_read_as_the_same_number_are_distinct_demonstrations(work):
    labels = ["1", "1.0", "01", "1e0", "+1"]
    with imported(work, write_csv(work / "d.csv", *table(work, labels))) as f:
        assert json.loads(f.attrs["demo_labels"]) == labels and f["q"].shape[0] == M


def test_all_labels_na_spellings_give_every_demonstration(work):
    labels = ["NA", "None", "null", "nan", "#N/A"]
    with imported(work, write_csv(work / "d.csv", *table(work, labels))) as f:
        assert json.loads(f.attrs["demo_labels"]) == labels and f["q"].shape[0] == M


def test_the_labels_of_an_imported_demos_h5_are_carried_over(work):
    labels = ["NA", "x", "null", "y", "None"]
    with imported(work, write_csv(work / "d.csv", *table(work, labels))):
        pass
    shutil.copy(work / DEMOS, work / "again.h5")
    with imported(work, work / "again.h5") as f:
        assert json.loads(f.attrs["demo_labels"]) == labels


# --- blank labels, zero demonstrations ---------------------------------------------------------


def blank_rows(rows, which, blank):
    for i in which:
        rows[i][0] = blank
    return rows


BLANK_LABELS = {
    # case: (rows whose label is blanked, the blank, the row the error names)
    "one empty label": ([row_of(1, 7) - 2], "", row_of(1, 7)),
    "one whitespace label": ([row_of(3, 0) - 2], "   ", row_of(3, 0)),
    "one tab label": ([row_of(4, K - 1) - 2], "\t", row_of(4, K - 1)),
    "a whole demonstration": (range(row_of(2, 0) - 2, row_of(3, 0) - 2), "", row_of(2, 0)),
    "every row": (range(M * K), "", 2),
}


@pytest.mark.parametrize("case", list(BLANK_LABELS))
def test_a_blank_label_is_refused_naming_its_row(work, case):
    which, blank, row = BLANK_LABELS[case]
    header, rows = table(work)
    write_csv(work / "d.csv", header, blank_rows(rows, which, blank))
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], "d.csv: ", f"row {row}: the demo label is blank")


ZERO = {
    "header only": "demo,t,{joints}\n",
    "header and blank lines": "demo,t,{joints}\n\n  \n\n",
}


@pytest.mark.parametrize("case", list(ZERO))
def test_a_csv_without_demonstrations_is_refused(work, case):
    names = source(work)[3]
    (work / "d.csv").write_text(ZERO[case].format(joints=",".join(names)))
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], "d.csv: no samples below the header")


def test_a_demos_h5_without_demonstrations_is_refused(work):
    def empty(f):
        for name in ("q", "qd"):
            replace(f, name, np.zeros((0, K, 7)))

    demos_h5(work, empty)
    refused(work, ["demos", "-c", ICUB, "--from", "d.h5"], "d.h5: dataset 'q' holds no demonstrations")


# --- numeric cells ---------------------------------------------------------------------------

CELLS = {
    # case: (column, cell text, what the message says of it)
    "text in t": ("t", "abc", "'abc' is not a number"),
    "empty joint": ("r_elbow", "", "the cell is empty"),
    "blank joint": ("r_elbow", "  ", "the cell is empty"),
    "NA in a joint": ("r_shoulder_roll", "NA", "'NA' is not a number"),
    "None in a joint": ("r_wrist_yaw", "None", "'None' is not a number"),
    "hex in a joint": ("r_elbow", "0x10", "'0x10' is not a number"),
    "decimal comma": ("r_elbow", "0,5", "'0,5' is not a number"),
    "nan in t": ("t", "nan", "'nan' reads as nan"),
    "NaN in a joint": ("r_elbow", "NaN", "'NaN' reads as nan"),
    "inf in t": ("t", "inf", "'inf' reads as inf"),
    "-inf in a joint": ("r_shoulder_pitch", "-inf", "'-inf' reads as -inf"),
    "overflow to inf": ("r_elbow", "1e400", "'1e400' reads as inf"),
    "text in a velocity": ("r_elbow_vel", "fast", "'fast' is not a number"),
    "nan in a velocity": ("r_wrist_pitch_vel", "nan", "'nan' reads as nan"),
}


@pytest.mark.parametrize("case", list(CELLS))
def test_a_cell_that_is_not_a_finite_number_is_refused_naming_column_and_row(work, case):
    column, cell, what = CELLS[case]
    header, rows = table(work, velocities=True)
    rows[row_of(1, 7) - 2][header.index(column)] = cell
    write_csv(work / "d.csv", header, rows)
    unit = "rad/s" if column.endswith("_vel") else "s" if column == "t" else "rad"
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"],
            f"d.csv: demo d1, sample 7 (row {row_of(1, 7)}): {column} is not a finite number ({what}); expected a finite number in {unit}")


def test_the_first_bad_cell_of_the_file_is_the_one_named(work):
    header, rows = table(work)
    rows[row_of(0, 300) - 2][3] = "x"  # converted in a later chunk than ...
    rows[row_of(0, 20) - 2][5] = "y"  # ... this one, which comes first
    rows[row_of(0, 10) - 2][0] = ""  # and a blank label, first of all
    write_csv(work / "d.csv", header, rows)
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], f"d.csv: row {row_of(0, 10)}: the demo label is blank")
    rows[row_of(0, 10) - 2][0] = "d0"
    write_csv(work / "d.csv", header, rows)
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], f"d.csv: demo d0, sample 20 (row {row_of(0, 20)}): {header[5]} is not")


def test_rows_are_the_lines_of_the_file_across_blank_lines_and_multi_line_labels(work):
    header, rows = table(work, ["d0", "two\nlines", "d2", "d3", "d4"])
    rows[row_of(2, 5) - 2][1] = "late"
    text = write_csv(work / "d.csv", header, rows).read_text().splitlines(keepends=True)
    text.insert(4, "\n")  # a blank line after row 4, and one of blanks
    text.insert(5, "   \n")
    (work / "d.csv").write_text("".join(text))
    # demonstration 1 takes two lines a row, and two blank lines come before
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], f"d.csv: demo d2, sample 5 (row {row_of(2, 5) + K + 2}): t is not")


def test_blank_lines_are_skipped_and_lose_nothing(work):
    header, rows = table(work)
    text = write_csv(work / "d.csv", header, rows).read_text().splitlines(keepends=True)
    (work / "d.csv").write_text("\n" + "".join(text[:100]) + "\n\n" + "".join(text[100:]) + "\n")
    with imported(work, work / "d.csv") as f:
        np.testing.assert_allclose(f["q"][()], source(work)[1], atol=1e-12)


# --- CSV structure -------------------------------------------------------------------------------


def edit_header(fn):
    def edit(header, rows):
        return fn(header), rows
    return edit


def each_row(fn):
    def edit(header, rows):
        return header, [fn(i, row) for i, row in enumerate(rows)]
    return edit


STRUCTURE = {
    # case: (edit of (header, rows), fragments of the message)
    "unknown column": (lambda h, r: ([*h, "notes"], [[*row, "x"] for row in r]), ["d.csv: unknown column(s) 'notes'", "expected demo, t"]),
    "a column twice": (lambda h, r: ([*h[:-1], "r_elbow"], r), ["d.csv: row 1: column 'r_elbow' appears twice (columns 6 and 9)"]),
    "a column name with a blank": (lambda h, r: ([h[0], " t", *h[2:]], r), ["d.csv: missing column(s) t; unknown column(s) ' t'"]),
    "semicolons": (lambda h, r: ([";".join(h)], r), ["d.csv: missing column(s) demo", "(are the columns separated by commas?)"]),
    "one row with a field more": (each_row(lambda i, row: [*row, "1"] if i == 8 else row), ["d.csv: row 10 has 10 field(s), the header has 9"]),
    "every row with a field more": (each_row(lambda i, row: [*row, ""]), ["d.csv: row 2 has 10 field(s), the header has 9"]),
    "one row with a field less": (each_row(lambda i, row: row[:-1] if i == 500 else row), ["d.csv: row 502 has 8 field(s), the header has 9"]),
    "a demonstration split in two": (each_row(lambda i, row: ["d0", *row[1:]] if i == row_of(2, 0) - 2 else row),
                                     [f"d.csv: row {row_of(2, 0)}: demo d0 again, after another demonstration (it started at row 2)"]),
    "a label back after another": (each_row(lambda i, row: ["d1", *row[1:]] if i >= row_of(3, 0) - 2 else row),
                                   [f"d.csv: row {row_of(3, 0)}: demo d1 again", f"(it started at row {row_of(1, 0)})"]),
    "half the velocity columns": (lambda h, r: (h + ["r_elbow_vel"], [[*row, "0"] for row in r]), ["d.csv: velocity columns are all or none"]),
}


@pytest.mark.parametrize("case", list(STRUCTURE))
def test_a_malformed_csv_is_refused_naming_column_or_row(work, case):
    edit, fragments = STRUCTURE[case]
    write_csv(work / "d.csv", *edit(*table(work)))
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], *fragments)


def test_a_csv_that_is_not_utf8_is_refused(work):
    header, rows = table(work)
    write_csv(work / "d.csv", header, rows)
    (work / "d.csv").write_bytes((work / "d.csv").read_bytes().replace(b"d3", b"d\xff"))
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], "d.csv: not a readable CSV: not UTF-8 text")


# --- HDF5: dtypes, shapes, units, joints --------------------------------------------------------


def replace(f: h5py.File, name: str, data=None, **kw) -> None:
    units = f[name].attrs.get("units")
    del f[name]
    dset = f.create_dataset(name, data=data, **kw)
    if units is not None:
        dset.attrs["units"] = units


def demos_h5(work: Path, edit) -> Path:
    path = work / "d.h5"
    shutil.copy(work / DEMOS, path)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def _strings(a, kind):
    text = np.array([repr(v) for v in a.ravel().tolist()]).reshape(a.shape)
    return text.astype("S") if kind == "bytes" else text.astype(object)


DTYPES = {
    # kind: (data from the good array, or (shape, dtype) to create empty, what the message says)
    "complex": (lambda a: a.astype(complex), "complex numbers"),
    "bytes": (lambda a: _strings(a, "bytes"), "byte strings"),
    "strings": (lambda a: {"data": _strings(a, "str"), "dtype": h5py.string_dtype()}, "strings"),
    "object references": (lambda a: {"shape": a.shape, "dtype": h5py.ref_dtype}, "object references"),
    "booleans": (lambda a: a > 0, "booleans"),
    "compound": (lambda a: np.rec.fromarrays([a, a], names="value,copy"), "compound records"),
    "enumeration": (lambda a: {"data": np.zeros(a.shape, "i1"), "dtype": h5py.enum_dtype({"OFF": 0, "ON": 1}, basetype="i1")}, "enumeration values"),
    "sequences": (lambda a: {"shape": a.shape, "dtype": h5py.vlen_dtype("f8")}, "variable-length sequences"),
    "opaque": (lambda a: np.zeros(a.shape, "V8"), "opaque bytes"),
}
UNITS = {"t": "s", "q": "rad", "qd": "rad/s"}


@pytest.mark.parametrize("dataset", ["t", "q", "qd"])
@pytest.mark.parametrize("kind", list(DTYPES))
def test_a_dataset_that_does_not_hold_real_numbers_is_refused(work, kind, dataset):
    make, what = DTYPES[kind]

    def edit(f):
        made = make(f[dataset][()])
        replace(f, dataset, **(made if isinstance(made, dict) else {"data": made}))

    demos_h5(work, edit)
    refused(work, ["demos", "-c", ICUB, "--from", "d.h5"],
            f"d.h5: dataset {dataset!r} holds {what} (dtype ", f"expected real numbers, floating point or integer, in {UNITS[dataset]}")


def test_integer_and_single_precision_datasets_are_read_as_float64(work):
    t, q, qd, _ = source(work)

    def edit(f):
        replace(f, "t", np.arange(K, dtype=np.int32))  # whole seconds: 400 s
        replace(f, "q", q.astype(np.float32))
        replace(f, "qd", qd.astype(np.float32))

    with imported(work, demos_h5(work, edit)) as f:
        assert f["q"].dtype == np.float64 and f["t"][-1] == 400.0
        assert f["q"].shape == (M, round(400 / 0.02) + 1, 7)
        np.testing.assert_allclose(f["q"][:, 0], q[:, 0].astype(np.float32), rtol=0, atol=0)


SHAPES = {
    # case: (edit, fragment)
    "t of two dimensions": (lambda f: replace(f, "t", f["t"][()][:, None]), "dataset 't' has shape (401, 1), expected ("),
    "t a scalar": (lambda f: replace(f, "t", 1.0), "dataset 't' has shape (), expected ("),
    "t without a dataspace": (lambda f: replace(f, "t", h5py.Empty("f8")), "dataset 't' has shape (), expected ("),
    "t a group": (lambda f: (f.__delitem__("t"), f.create_group("t")), "dataset 't' is missing"),
    "q of two dimensions": (lambda f: replace(f, "q", f["q"][0]), "dataset 'q' has shape (401, 7), expected ("),
    "q shorter than t": (lambda f: replace(f, "q", f["q"][:, :-1]), "dataset 'q' has shape (5, 400, 7), expected ("),
    "q of other joints": (lambda f: replace(f, "q", f["q"][:, :, :6]), "dataset 'q' has shape (5, 401, 6), expected ("),
    "qd of fewer demonstrations": (lambda f: replace(f, "qd", f["qd"][:3]), "dataset 'qd' has shape (3, 401, 7), expected (5, 401, 7)"),
    "q declared too large": (lambda f: replace(f, "q", shape=(2000, K, 7), dtype="f8", chunks=(1, K, 7)),
                             "dataset 'q' holds 2000 demonstrations of 401 samples; at most 1000 demonstrations"),
    "NaN in q": (lambda f: f["q"].__setitem__((2, 7, 3), np.nan), "dataset 'q' holds "),
    "inf in t": (lambda f: f["t"].__setitem__(9, np.inf), "dataset 't' holds "),
    "-inf in qd": (lambda f: f["qd"].__setitem__((4, 0, 0), -np.inf), "dataset 'qd' holds "),
    "t in ms": (lambda f: f["t"].attrs.__setitem__("units", "ms"), "dataset 't' is in 'ms', expected 's'"),
    "q in degrees": (lambda f: f["q"].attrs.__setitem__("units", "deg"), "dataset 'q' is in 'deg', expected 'rad'"),
    "joints in another order": (lambda f: f.attrs.__setitem__("joint_names", json.dumps(json.loads(f.attrs["joint_names"])[::-1])),
                                "attribute joint_names is ['r_wrist_yaw'"),
    "labels not one per demonstration": (lambda f: f.attrs.__setitem__("demo_labels", '["a", "b"]'), "attribute demo_labels is not a list of 5 labels"),
    "time not increasing": (lambda f: f["t"].__setitem__(4, 0.0), "demo 0, sample 4 (dataset 't'): time 0 s is not after"),
}


@pytest.mark.parametrize("case", list(SHAPES))
def test_a_demos_h5_of_the_wrong_shape_values_units_or_joints_is_refused(work, case):
    edit, fragment = SHAPES[case]
    demos_h5(work, edit)
    refused(work, ["demos", "-c", ICUB, "--from", "d.h5"], f"d.h5: {fragment}")


# --- sizes: bounded before they are allocated --------------------------------------------------


@pytest.mark.parametrize("unit, scale", [("ms", 1e3), ("us", 1e6), ("ns", 1e9)])
def test_times_not_in_seconds_are_refused_before_the_common_grid_is_allocated(work, unit, scale):
    header, rows = table(work)
    for row in rows:
        row[1] = repr(float(row[1]) * scale)
    write_csv(work / "d.csv", header, rows)
    refused(work, ["demos", "-c", ICUB, "--from", "d.csv"], "d.csv: the common grid would hold 5 x ", "demos.dt = 0.02 s",
            "at most 100000 a demonstration and 1000000 in all: are the times in s?")


# The config's validators may refuse these first (pipeline.config's bounds); the stage refuses them
# too, before drawing anything. Either way: one line naming the config and the demos section.
@pytest.mark.parametrize("config, sets", [
    (ICUB, ["--set", "demos.duration=1e9"]),
    (ICUB, ["--set", "demos.dt=1e-300"]),
    (ICUB, ["--set", "demos.count=1000", "--set", "demos.dt=0.0001"]),
    (TOY, ["--set", "demos.dt=1e-12"]),
])
def test_synthetic_demonstrations_too_long_for_their_step_are_refused_before_they_are_drawn(work, config, sets):
    line = refused(work, ["demos", "-c", config, *sets], f"{config}: demos")
    assert any(key in line for key in ("dt", "duration", "count")), line


def test_the_stage_bounds_synthetic_and_toy_demonstrations_itself():
    """The stage's own check, past the config's validators (model_construct skips them)."""
    from pipeline.config import SyntheticDemos, ToyDemos

    long = SyntheticDemos.model_construct(kind="synthetic", count=5, duration=8.0, dt=1e-6, duration_spread=0.08)
    with pytest.raises(LamicError, match=r"^c.yaml: demos: count x duration / dt = 5 x 8 / 1e-06 allows up to 5 x 9.28e\+06 samples; at most 100000"):
        demos_stage.check_synthetic(long, "c.yaml")
    many = SyntheticDemos.model_construct(kind="synthetic", count=1000, duration=20.0, dt=0.01, duration_spread=0.0)
    with pytest.raises(LamicError, match="and 1000000 in all"):
        demos_stage.check_synthetic(many, "c.yaml")
    demos_stage.check_synthetic(SyntheticDemos.model_construct(kind="synthetic", count=5, duration=8.0, dt=0.02, duration_spread=0.08), "c.yaml")
    toy = SimpleNamespace(demos=ToyDemos.model_construct(kind="toy", start=[0.0, 0.0], goal=[1.0, 0.0], bump=0.05, duration=1.0, dt=1e-9), source="t.yaml")
    with pytest.raises(LamicError, match=r"^t.yaml: demos: duration / dt = 1 / 1e-09 gives 1e\+09 samples; at most 100000"):
        demos_stage._toy(toy)


BOUNDS = {
    # case: (bound lowered, source, fragments)
    "CSV samples": ("MAX_SAMPLES", 1000, "csv", [f"d.csv: row {2 + 1000}: more than 1000 samples"]),
    "CSV demonstrations": ("MAX_DEMOS", 3, "csv", [f"d.csv: row {row_of(3, 0)} starts demonstration 4; at most 3 demonstrations"]),
    "CSV bytes": ("MAX_CSV_BYTES", 1000, "csv", ["d.csv: ", "bytes; a demonstrations CSV has at most 1000 bytes"]),
    "CSV line": ("MAX_LINE", 50, "csv", ["d.csv: row 1 is longer than 50 characters"]),
    "HDF5 samples": ("MAX_SAMPLES", 2000, "h5", ["d.h5: dataset 'q' holds 5 demonstrations of 401 samples; at most 1000 demonstrations and 2000 samples"]),
    "HDF5 demonstrations": ("MAX_DEMOS", 4, "h5", ["d.h5: dataset 'q' holds 5 demonstrations of 401 samples; at most 4 demonstrations"]),
    "common grid": ("MAX_SAMPLES", 2005, "grid", ["d.csv: the common grid would hold 5 x 1e+03 samples", "and 2005 in all"]),
    "common grid of one demonstration": ("MAX_GRID", 1000, "grid", ["d.csv: the common grid would hold 5 x 1e+03 samples", "at most 1000 a demonstration"]),
}


@pytest.mark.parametrize("case", list(BOUNDS))
def test_every_size_is_bounded(work, monkeypatch, case):
    name, bound, kind, fragments = BOUNDS[case]
    monkeypatch.setattr(demo_files if hasattr(demo_files, name) else demos_stage, name, bound)  # the module that owns it
    if kind == "h5":
        demos_h5(work, lambda f: None)
        path = "d.h5"
    else:
        header, rows = table(work)
        if kind == "grid":  # 2005 samples are read, but twice as slow times ask for 5 x 1001 on the grid
            for row in rows:
                row[1] = repr(float(row[1]) * 2.5)
        write_csv(work / "d.csv", header, rows)
        path = "d.csv"
    refused(work, ["demos", "-c", ICUB, "--from", path], *fragments)


def test_the_bounds_are_the_documented_sizes():
    assert (demo_files.MAX_DEMOS, demo_files.MAX_SAMPLES, demos_stage.MAX_GRID) == (1000, 1_000_000, 100_000)


def test_a_dataset_declared_huge_is_refused_before_it_is_read(work):
    """A chunked dataset of 5,000 x 10^6 x 7 doubles (280 GB) in a file of a few kB: no data is
    stored, so only the header's shape can stop the allocation."""

    def huge(f):
        replace(f, "q", shape=(5000, 10**6, 7), dtype="f8", chunks=(1, 1000, 7))

    demos_h5(work, huge)
    refused(work, ["demos", "-c", ICUB, "--from", "d.h5"], "d.h5", "'q'")
