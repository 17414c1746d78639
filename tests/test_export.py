"""`lamic export RUN STAGE --csv DIR` and the one-line loader pipeline.store.load (issue 15,
item 6): every dataset as CSV with its unit in the header, an index, all files or none, and a
damaged artifact refused with one line."""

from __future__ import annotations

import csv
import os

import h5py
import numpy as np
import pytest

from pipeline.names import RULE
from pipeline import store
from pipeline.store import Data, load, write_artifact
from pipeline.errors import StageOrderError
from tests.conftest import lamic, tree_hashes

DATASETS = {
    "t": Data(np.array([0.0, 0.1, 0.2, 1 / 3]), "s"),
    "rollouts/fajen/x": Data(np.arange(8.0).reshape(4, 2) / 10, "m"),
    "rollouts/fajen/min_distance": Data(np.float64(0.0625), "m"),
    "greedy/q": Data(np.arange(12.0).reshape(2, 3, 2), "rad"),
    "count": Data(np.int64(7), "1"),
    "valid": Data(np.array([[1, 0], [0, 1]], dtype=np.uint8), "1"),
}


@pytest.fixture
def run(workdir):
    """runs/mine/cdmp.h5, a small train-cdmp artifact of every rank."""
    write_artifact(workdir / "runs" / "mine" / "cdmp.h5", stage="train-cdmp", config={"train_cdmp": {"kp": 1.0}},
                   inputs={}, seed=0, datasets=DATASETS, run="mine")
    return workdir


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_load_returns_every_dataset_with_its_unit_in_one_line(run):
    data = load("runs/mine/cdmp.h5")
    assert list(data) == sorted(DATASETS)
    for name, given in DATASETS.items():
        values, unit = data[name]
        assert unit == given.units and values.shape == np.shape(given.values)
        assert np.array_equal(values, given.values)
    assert load(run / "runs" / "mine" / "cdmp.h5", "train-cdmp").keys() == data.keys()


def test_load_takes_the_stage_from_the_file_and_refuses_what_it_cannot_read_with_one_line(run):
    os.replace(run / "runs" / "mine" / "cdmp.h5", run / "copy.h5")
    data = load("copy.h5")  # a renamed copy: its stage is the one it records
    assert list(data) == sorted(DATASETS) and np.array_equal(data["t"][0], DATASETS["t"].values)
    assert "t" in load("copy.h5", stage="train-cdmp")
    with pytest.raises(StageOrderError, match="written by stage 'train-cdmp', expected 'demos'"):
        load("copy.h5", stage="demos")
    (run / "demos.h5").write_bytes(b"not hdf5 at all")
    with pytest.raises(StageOrderError, match=r"^\S*demos\.h5: not a readable HDF5 file \(truncated\?\); rerun the stage that wrote it$"):
        load(run / "demos.h5")
    with pytest.raises(StageOrderError, match=r"demos\.h5: .*rerun stage demos$"):
        load(run / "demos.h5", stage="demos")
    with pytest.raises(StageOrderError, match=r"^\S*gone\.h5: missing$"):
        load(run / "gone.h5")
    for stage, shown in (("line\nbreak", "'line\\\\nbreak'"), (7, "7")):
        with h5py.File(run / "copy.h5", "r+") as f:
            f.attrs["stage"] = stage
        with pytest.raises(StageOrderError, match=rf"copy\.h5: damaged \(attribute 'stage' is {shown}\); rerun the stage that wrote it$"):
            load("copy.h5")
    with h5py.File(run / "copy.h5", "r+") as f:
        del f.attrs["stage"]
    with pytest.raises(StageOrderError, match=r"copy\.h5: damaged \(attribute 'stage' is missing\); rerun the stage that wrote it$"):
        load("copy.h5")


def test_export_writes_each_dataset_as_csv_with_units_in_the_header(run):
    result = lamic("export", "mine", "train-cdmp", "--csv", "out")
    assert result.exit_code == 0, result.stderr
    assert result.stdout == "wrote 6 CSV files, index.csv and README.txt to out/ from runs/mine/cdmp.h5\n"
    out = run / "out"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["t.csv", "rollouts.fajen.x.csv", "rollouts.fajen.min_distance.csv", "greedy.q.csv", "count.csv", "valid.csv",
         "index.csv", "README.txt"])
    assert rows(out / "t.csv") == [["t [s]"], ["0.0"], ["0.1"], ["0.2"], ["0.3333333333333333"]]
    assert rows(out / "rollouts.fajen.x.csv")[:2] == [["x_0 [m]", "x_1 [m]"], ["0.0", "0.1"]]
    assert rows(out / "rollouts.fajen.min_distance.csv") == [["min_distance [m]"], ["0.0625"]]
    assert rows(out / "count.csv") == [["count [1]"], ["7"]]
    assert rows(out / "valid.csv") == [["valid_0 [1]", "valid_1 [1]"], ["1", "0"], ["0", "1"]]
    # a 3-D dataset: a row per first index, the others flattened into the column name (q[:, j, k])
    q = rows(out / "greedy.q.csv")
    assert q[0] == ["q_0_0 [rad]", "q_0_1 [rad]", "q_1_0 [rad]", "q_1_1 [rad]", "q_2_0 [rad]", "q_2_1 [rad]"]
    assert [float(v) for v in q[2]] == DATASETS["greedy/q"].values[1].ravel().tolist()
    # the values read back to the very floats
    assert np.array_equal(np.array(rows(out / "rollouts.fajen.x.csv")[1:], dtype=float), DATASETS["rollouts/fajen/x"].values)
    index = rows(out / "index.csv")
    assert index[0] == ["file", "dataset", "shape", "dtype", "unit", "value"]
    assert ["rollouts.fajen.x.csv", "rollouts/fajen/x", "4x2", "float64", "m", ""] in index
    assert ["rollouts.fajen.min_distance.csv", "rollouts/fajen/min_distance", "scalar", "float64", "m", "0.0625"] in index
    readme = (out / "README.txt").read_text()
    assert "runs/mine/cdmp.h5" in readme and "stage train-cdmp, run mine" in readme
    assert not list(out.glob(f"*{store.TMP_MARK}*"))


def test_pandas_reads_an_export(run):
    pd = pytest.importorskip("pandas")
    assert lamic("export", "mine", "train-cdmp", "--csv", "out").exit_code == 0
    frame = pd.read_csv(run / "out" / "rollouts.fajen.x.csv")
    assert list(frame.columns) == ["x_0 [m]", "x_1 [m]"] and frame.shape == (4, 2)


def test_a_real_stage_exports_every_dataset(workdir):
    assert lamic("run", "--config", "configs/toy.yaml", "--until", "train-cdmp", "--quiet").exit_code == 0
    result = lamic("export", "toy", "train-cdmp", "--csv", "csv")
    assert result.exit_code == 0, result.stderr
    names = store.Artifact(workdir / "runs" / "toy" / "cdmp.h5", "train-cdmp").dataset_names()
    assert len(rows(workdir / "csv" / "index.csv")) == len(names) + 1
    assert rows(workdir / "csv" / "rollouts.fajen.q.csv")[0] == ["q_0 [m]", "q_1 [m]"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["../etc", "demos"], f"lamic: error: run '../etc': not a run name ({RULE}); runs/ holds mine\n"),
        (["a/b/c", "demos"], "lamic: error: run 'a/b/c': not a run name"),
        (["a/b", "demos"], "lamic: error: runs/a/b: no such run folder; runs/ holds mine"),
        (["other", "demos"], "lamic: error: runs/other: no such run folder; runs/ holds mine\n"),
        (["mine", "fit"], "lamic: error: runs/mine/gmm.h5: missing, so stage fit has no artifact in run mine to export; its stages with one: train-cdmp\n"),
    ],
)
def test_bad_input_is_one_line_naming_what_would_be_valid(run, args, message):
    before = tree_hashes(run)
    result = lamic("export", *args, "--csv", "out")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.startswith(message) and result.stderr.count("\n") == 1
    assert not (run / "out").exists() and tree_hashes(run) == before


def test_an_unknown_stage_is_refused_naming_the_stages(run):
    result = lamic("export", "mine", "nope", "--csv", "out")
    assert result.exit_code == 2 and "'nope' is not one of 'demos', 'fit', 'fuse', 'train-cdmp'" in result.stderr
    assert not (run / "out").exists()


def test_a_damaged_artifact_is_refused_with_one_line_and_nothing_is_written(run):
    path = run / "runs" / "mine" / "cdmp.h5"
    path.write_bytes(path.read_bytes()[:3000])
    result = lamic("export", "mine", "train-cdmp", "--csv", "out")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.startswith("lamic: error: runs/mine/cdmp.h5: ") and result.stderr.count("\n") == 1
    assert "rerun stage train-cdmp" in result.stderr
    assert not (run / "out").exists()


def test_a_modified_artifact_is_exported_with_a_warning(run):
    with h5py.File(run / "runs" / "mine" / "cdmp.h5", "r+") as f:
        f["t"][0] = 5.0
    result = lamic("export", "mine", "train-cdmp", "--csv", "out")
    assert result.exit_code == 0
    assert "lamic: warning: runs/mine/cdmp.h5 was modified after it was written" in result.stderr
    assert rows(run / "out" / "t.csv")[1] == ["5.0"]


def _failing_renames(monkeypatch) -> set:
    """Make the publication's rename onto each name in the returned set fail, as a full disk
    would (the set starts empty)."""
    from pipeline.store import publish

    real, failing = os.replace, set()

    def replace(src, dst, *args, **kwargs):
        if os.path.basename(dst) in failing and "old-" not in os.path.basename(src):
            raise OSError(28, "No space left on device")
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(publish.os, "replace", replace)
    return failing


def test_an_export_that_cannot_be_written_leaves_nothing_half_written(run, monkeypatch):
    failing = _failing_renames(monkeypatch)
    # into a new folder: the failure leaves no folder at all, nor its parent
    failing.add("greedy.q.csv")
    result = lamic("export", "mine", "train-cdmp", "--csv", "new/out")
    assert result.exit_code == 2 and result.stderr.startswith("lamic: error: new/out/greedy.q.csv: cannot ")
    assert result.stderr.count("\n") == 1
    assert not (run / "new").exists()
    # over an earlier export (--force): every file stays as it was, nothing new
    failing.clear()
    assert lamic("export", "mine", "train-cdmp", "--csv", "out").exit_code == 0
    before = {p.name: p.read_bytes() for p in (run / "out").iterdir()}
    write_artifact(run / "runs" / "mine" / "cdmp.h5", stage="train-cdmp", config={"train_cdmp": {"kp": 2.0}},
                   inputs={}, seed=0, datasets={"t": Data(np.array([9.0]), "s")}, run="mine")
    failing.add("index.csv")
    result = lamic("export", "mine", "train-cdmp", "--csv", "out", "--force")
    assert result.exit_code == 2 and result.stderr.startswith("lamic: error: out/index.csv: cannot ")
    assert {p.name: p.read_bytes() for p in (run / "out").iterdir()} == before
