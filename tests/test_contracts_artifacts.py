"""Contracts of the artifact store (pipeline/store.py), issue 12 class 3.

* ``complete`` is written after the data: a temp file caught at the writer's hold point is refused;
* the content hash covers every dataset's name, dtype, shape, bytes and units, and every attribute
  but created_utc, lamic_version and seed;
* no non-finite value is written or read;
* a refused or interrupted write leaves the previous artifact as it was and no temp file.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline import __version__, store
from pipeline.store import publish as publishing
from pipeline.store import HOLD_ENV, SCHEMA, TMP_MARK, Artifact, Data, artifact_configs, write_artifact, write_file_atomic
from pipeline.errors import LamicError, StageOrderError
from tests.conftest import wait_for

REPO = Path(__file__).resolve().parents[1]


def datasets(**over):
    base = {"t": Data(np.linspace(0.0, 1.0, 4), "s"), "group/x": Data(np.arange(8.0).reshape(4, 2), "m")}
    base.update(over)
    return base


def publish(path, *, data=None, **kw):
    args = dict(stage="demos", config={"demos": {"dt": 0.001}}, inputs={"up.h5": "abc"}, seed=3, datasets=data or datasets())
    args.update(kw)
    return write_artifact(path, **args)


# --- complete is written last ------------------------------------------------------------------


def test_the_temp_file_at_the_hold_point_is_refused_even_once_flushed(tmp_path, monkeypatch):
    """At the hold point (the first dataset written) the temp file, flushed so that a reader sees
    all that was written, has no `complete` and is refused as an Artifact; the artifact published
    after the hold is accepted."""
    path = tmp_path / "demos.h5"
    marker = tmp_path / "held"
    monkeypatch.setenv(HOLD_ENV, str(marker))
    seen = {}

    def at_hold(seconds):
        # the writer's own open file: flush it so the bytes on disk are all it wrote so far
        (fid,) = h5py.h5f.get_obj_ids(types=h5py.h5f.OBJ_FILE)
        writer = h5py.File(fid)
        writer.flush()
        seen["tmp"] = Path(writer.filename)
        seen["attrs"] = set(writer.attrs)
        seen["datasets"] = sorted(writer)
        snapshot = tmp_path / "snapshot.h5"
        shutil.copy(writer.filename, snapshot)
        with pytest.raises(StageOrderError) as err:
            Artifact(snapshot, "demos")
        seen["error"] = str(err.value)
        seen["published"] = path.exists()

    monkeypatch.setattr(publishing.time, "sleep", at_hold)
    digest = publish(path)
    assert marker.exists()  # the hook ran
    assert seen["tmp"] == tmp_path / f"demos.h5{TMP_MARK}{os.getpid()}"  # beside the artifact
    assert seen["datasets"] == ["group"]  # half-way: the first dataset (sorted) only, "t" still to come
    assert "complete" not in seen["attrs"] and "content_sha256" not in seen["attrs"]
    assert seen["error"] == f"{tmp_path / 'snapshot.h5'}: incomplete (the writer was interrupted); rerun stage demos"
    assert seen["published"] is False  # the final name appears only after the data
    art = Artifact(path, "demos")
    assert art.attrs["complete"] is True and art.content_hash() == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.h5", "held", "snapshot.h5"]


def test_a_writer_killed_at_the_hold_point_leaves_only_a_refused_temp_file(tmp_path):
    """Another process holds half-way through its write (LAMIC_TEST_HOLD_WRITE); its temp file is
    refused as an Artifact and the final name does not exist; after SIGKILL the temp file stays,
    still refused, until a lock holder removes it."""
    marker = tmp_path / "held"
    code = (
        "import numpy as np\nfrom pathlib import Path\nfrom pipeline.store import Data, write_artifact\n"
        f"write_artifact(Path({str(tmp_path / 'demos.h5')!r}), stage='demos', config={{}}, inputs={{}}, seed=0,"
        " datasets={'a': Data(np.arange(3.0), 'm'), 'b': Data(np.arange(1000.0), 's')})\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env={**os.environ, HOLD_ENV: str(marker)}, stderr=subprocess.PIPE)
    try:
        wait_for(marker, proc)
        tmp = tmp_path / f"demos.h5{TMP_MARK}{proc.pid}"
        assert tmp.exists() and not (tmp_path / "demos.h5").exists()
        with pytest.raises(StageOrderError, match="rerun stage demos"):
            Artifact(tmp, "demos")
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert tmp.exists() and not (tmp_path / "demos.h5").exists()
    with pytest.raises(StageOrderError, match="rerun stage demos"):
        Artifact(tmp, "demos")


def test_an_interrupted_write_keeps_the_previous_artifact_and_leaves_no_temp_file(tmp_path, monkeypatch):
    path = tmp_path / "demos.h5"
    old = publish(path)
    before = path.read_bytes()

    def interrupt(seconds):
        raise KeyboardInterrupt

    monkeypatch.setenv(HOLD_ENV, str(tmp_path / "held"))
    monkeypatch.setattr(publishing.time, "sleep", interrupt)
    with pytest.raises(KeyboardInterrupt):
        publish(path, data=datasets(t=Data(np.zeros(4), "s")))
    assert path.read_bytes() == before and Artifact(path, "demos").content_hash() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.h5", "held"]


def test_without_the_hook_variable_a_writer_never_pauses(tmp_path, monkeypatch):
    monkeypatch.delenv(HOLD_ENV, raising=False)
    monkeypatch.setattr(publishing.time, "sleep", lambda s: pytest.fail("the writer paused"))
    publish(tmp_path / "demos.h5")


# --- the content hash --------------------------------------------------------------------------


def test_units_are_part_of_the_content_hash(tmp_path):
    a = publish(tmp_path / "a.h5", data=datasets(t=Data(np.linspace(0.0, 1.0, 4), "s")))
    b = publish(tmp_path / "b.h5", data=datasets(t=Data(np.linspace(0.0, 1.0, 4), "ms")))
    assert a != b
    assert Artifact(tmp_path / "b.h5", "demos").units("t") == "ms"


def test_a_units_edit_in_the_file_changes_the_recomputed_hash(tmp_path):
    path = tmp_path / "demos.h5"
    digest = publish(path)
    with h5py.File(path, "r+") as f:
        f["group/x"].attrs["units"] = "rad"
    art = Artifact(path, "demos")
    assert art.units("group/x") == "rad"
    assert art.content_hash() != digest
    with h5py.File(path, "r+") as f:
        f["group/x"].attrs["units"] = "m"
    assert Artifact(path, "demos").content_hash() == digest  # the edit undone, the hash is back
    with h5py.File(path, "r+") as f:
        del f["group/x"].attrs["units"]
    assert Artifact(path, "demos").content_hash() != digest


@pytest.mark.parametrize(
    "other",
    [
        pytest.param({"data": datasets(t=Data(np.linspace(0.0, 1.0, 4).astype(np.float32), "s"))}, id="dtype"),
        pytest.param({"data": datasets(n=Data(np.array([1, 2, -3], dtype=np.int32).view(np.uint32), "1"))}, id="dtype-same-bytes"),
        pytest.param({"data": datasets(**{"group/x": Data(np.arange(8.0).reshape(2, 4), "m")})}, id="shape-same-bytes"),
        pytest.param({"data": {"t": Data(np.linspace(0.0, 1.0, 4), "s"), "group/y": Data(np.arange(8.0).reshape(4, 2), "m")}}, id="name"),
        pytest.param({"data": datasets(extra=Data(np.zeros(1), "1"))}, id="one-more-dataset"),
        pytest.param({"data": {"t": Data(np.linspace(0.0, 1.0, 4), "s")}}, id="one-dataset-fewer"),
        pytest.param({"config": {"demos": {"dt": 0.002}}}, id="config"),
        pytest.param({"inputs": {"up.h5": "abd"}}, id="inputs"),
        pytest.param({"files": {"reports/r/metrics.json": "00"}}, id="files"),
        pytest.param({"attrs": {"tau": 0.2}}, id="extra-attr"),
        pytest.param({"stage": "train-cdmp"}, id="stage"),
    ],
)
def test_what_was_computed_is_part_of_the_content_hash(tmp_path, other):
    reference = {"data": datasets(n=Data(np.array([1, 2, -3], dtype=np.int32), "1"))} if "n" in other.get("data", {}) else {}
    assert publish(tmp_path / "a.h5", **other) != publish(tmp_path / "b.h5", **reference)


def test_seed_timestamps_and_version_are_not_content(tmp_path):
    a = publish(tmp_path / "a.h5", seed=3)
    b = publish(tmp_path / "b.h5", seed=4)
    assert a == b
    path = tmp_path / "a.h5"
    with h5py.File(path, "r+") as f:
        f.attrs["created_utc"] = "1999-01-01T00:00:00+00:00"
        f.attrs["lamic_version"] = "0.0.0-other"
        f.attrs["seed"] = 99
    assert Artifact(path, "demos").content_hash() == a


@pytest.mark.parametrize(
    ("key", "value"),
    [("config", '{"demos":{"dt":0.002}}'), ("config_sha256", "0" * 64), ("inputs", "{}"), ("files", '{"x":"y"}'),
     ("tau", 0.25), ("schema_note", "new attr")],
)
def test_an_attribute_edit_in_the_file_changes_the_recomputed_hash(tmp_path, key, value):
    path = tmp_path / "a.h5"
    digest = publish(path, attrs={"tau": 0.2})
    assert Artifact(path, "demos").content_hash() == digest
    with h5py.File(path, "r+") as f:
        f.attrs[key] = value
    assert Artifact(path, "demos").content_hash() != digest


def test_an_extra_attribute_round_trips_to_the_same_hash(tmp_path):
    """Ints, floats, bools and strings as extra attributes hash the same written and read back."""
    path = tmp_path / "a.h5"
    digest = publish(path, attrs={"n": 3, "tau": 0.2, "flag": True, "name": "fajen", "f32": np.float32(0.1)})
    assert Artifact(path, "demos").content_hash() == digest == Artifact(path, "demos").attrs["content_sha256"]


@pytest.mark.parametrize("edit", ["add", "remove", "rename", "reshape", "retype", "reinterpret"])
def test_a_dataset_added_removed_or_changed_in_the_file_changes_the_hash(tmp_path, edit):
    path = tmp_path / "a.h5"
    digest = publish(path, data=datasets(n=Data(np.array([1, 2, -3], dtype=np.int32), "1")))
    with h5py.File(path, "r+") as f:
        if edit == "add":
            f.create_dataset("group/z", data=np.zeros(2)).attrs["units"] = "m"
        elif edit == "remove":
            del f["t"]
        elif edit == "rename":
            f.move("t", "t2")
        elif edit == "reinterpret":  # the same bytes read as another type
            values = f["n"][()]
            del f["n"]
            f.create_dataset("n", data=values.view(np.uint32)).attrs["units"] = "1"
        elif edit == "reshape":
            values = f["group/x"][()]
            del f["group/x"]
            f.create_dataset("group/x", data=values.reshape(2, 4)).attrs["units"] = "m"
        else:
            values = f["t"][()]
            del f["t"]
            f.create_dataset("t", data=values.astype(np.float32)).attrs["units"] = "s"
    assert Artifact(path, "demos").content_hash() != digest


# --- finite values only ------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.float16])
def test_non_finite_values_are_refused_at_write_and_nothing_is_left(tmp_path, bad, dtype):
    path = tmp_path / "demos.h5"
    old = publish(path)
    before = path.read_bytes()
    values = np.arange(8.0).reshape(4, 2).astype(dtype)
    values[2, 1] = bad
    with pytest.raises(LamicError) as err:
        publish(path, data=datasets(**{"group/x": Data(values, "m")}))
    assert str(err.value) == "demos: refusing to write demos.h5: dataset group/x is not finite"
    assert path.read_bytes() == before and Artifact(path, "demos").content_hash() == old
    assert [p.name for p in tmp_path.iterdir()] == ["demos.h5"]


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_a_non_finite_scalar_is_refused_at_write(tmp_path, bad):
    with pytest.raises(LamicError, match="dataset metrics/rmse is not finite"):
        publish(tmp_path / "m.h5", data={"metrics/rmse": Data(np.float64(bad), "m")})
    assert list(tmp_path.iterdir()) == []


def test_finite_integer_and_boolean_datasets_are_written(tmp_path):
    path = tmp_path / "a.h5"
    publish(path, data={"n": Data(np.arange(3), "1"), "ok": Data(np.array([True, False]), "1"), "big": Data(np.array([1e308, -1e308]), "m")})
    art = Artifact(path, "demos")
    assert art.array("n", (3,)).tolist() == [0, 1, 2]
    assert art.array("ok", (2,)).tolist() == [True, False]
    assert art.array("big", (2,)).tolist() == [1e308, -1e308]


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_non_finite_values_edited_into_a_file_are_refused_at_read(tmp_path, bad):
    path = tmp_path / "a.h5"
    publish(path)
    with h5py.File(path, "r+") as f:
        f["group/x"][1, 0] = bad
    art = Artifact(path, "demos")
    assert art.array("t", (4,)).shape == (4,)  # the other dataset still reads
    with pytest.raises(LamicError) as err:
        art.array("group/x", (4, 2))
    assert str(err.value) == f"{path}: dataset 'group/x' holds non-finite values"


# --- readers -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda f: f.attrs.__setitem__("complete", False), "incomplete (the writer was interrupted); rerun stage demos"),
        (lambda f: f.attrs.__delitem__("complete"), "incomplete (the writer was interrupted); rerun stage demos"),
        (lambda f: f.attrs.__delitem__("schema"), f"schema None, this lamic reads schema {SCHEMA}; rerun stage demos"),
        (lambda f: f.attrs.__setitem__("schema", SCHEMA - 1), f"schema {SCHEMA - 1}, this lamic reads schema {SCHEMA}; rerun stage demos"),
        (lambda f: f.attrs.__delitem__("stage"), "written by stage None, expected 'demos'"),
    ],
)
def test_a_reader_refuses_with_the_exact_reason(tmp_path, edit, message):
    path = tmp_path / "demos.h5"
    publish(path)
    with h5py.File(path, "r+") as f:
        edit(f)
    with pytest.raises(StageOrderError) as err:
        Artifact(path, "demos")
    assert str(err.value) == f"{path}: {message}"


def test_a_missing_or_non_hdf5_file_names_the_stage_to_run(tmp_path):
    with pytest.raises(StageOrderError) as err:
        Artifact(tmp_path / "cdmp.h5", "train-cdmp")
    assert str(err.value) == f"{tmp_path / 'cdmp.h5'}: missing; run stage train-cdmp first"
    (tmp_path / "cdmp.h5").write_text("not hdf5")
    with pytest.raises(StageOrderError) as err:
        Artifact(tmp_path / "cdmp.h5", "train-cdmp")
    assert str(err.value) == f"{tmp_path / 'cdmp.h5'}: not a readable HDF5 file (truncated?); rerun stage train-cdmp"


def test_provenance_reads_back_as_written(tmp_path):
    path = tmp_path / "demos.h5"
    publish(path, files={"reports/r/metrics.json": "ab" * 32})
    art = Artifact(path, "demos")
    assert art.config == {"demos": {"dt": 0.001}}
    assert art.inputs == {"up.h5": "abc"}
    assert art.files == {"reports/r/metrics.json": "ab" * 32}
    assert art.attrs["config"] == '{"demos":{"dt":0.001}}'  # canonical JSON
    assert art.attrs["config_sha256"] == store.sha256_text('{"demos":{"dt":0.001}}')
    assert art.attrs["lamic_version"] == __version__ and art.attrs["seed"] == 3 and art.attrs["schema"] == SCHEMA
    assert art.dataset_names() == ["group/x", "t"]
    assert art.units("t") == "s" and art.units("group/x") == "m"
    with pytest.raises(LamicError, match="dataset 'nope' is missing; rerun stage demos"):
        art.units("nope")
    publish(path)
    assert Artifact(path, "demos").files == {}
    with h5py.File(path, "r+") as f:
        del f.attrs["files"]  # an artifact that names no report files at all
    assert Artifact(path, "demos").files == {}


@pytest.mark.parametrize(
    ("shape", "ok"),
    [((4, 2), True), ((None, 2), True), ((4, None), True), ((None, None), True), ((4,), False), ((4, 2, 1), False),
     ((2, 4), False), ((None, 3), False), ((5, None), False), ((3, 2), False), ((4, 1), False), ((None, 1), False)],
)
def test_a_shape_check_matches_every_given_length_and_the_dimension(tmp_path, shape, ok):
    path = tmp_path / "a.h5"
    publish(path)
    art = Artifact(path, "demos")
    if ok:
        assert art.array("group/x", shape).tolist() == np.arange(8.0).reshape(4, 2).tolist()
    else:
        with pytest.raises(LamicError, match=r"dataset 'group/x' has shape \(4, 2\), expected"):
            art.array("group/x", shape)


def test_a_group_is_not_a_dataset(tmp_path):
    path = tmp_path / "a.h5"
    publish(path)
    with pytest.raises(LamicError, match="dataset 'group' is missing; rerun stage demos"):
        Artifact(path, "demos").array("group", (None,))


def test_canonical_json_is_key_order_free_and_refuses_nan():
    assert store.canonical_json({"b": 1, "a": [1.5, {"d": 2, "c": 3}]}) == '{"a":[1.5,{"c":3,"d":2}],"b":1}'
    with pytest.raises(ValueError):
        store.canonical_json({"a": float("nan")})


# --- report files and the params of a run ------------------------------------------------------


def test_write_file_atomic_publishes_the_bytes_and_returns_their_hash(tmp_path):
    target = tmp_path / "sub" / "metrics.json"
    digest = write_file_atomic(target, b'{"rmse": 1}')
    assert target.read_bytes() == b'{"rmse": 1}'
    assert digest == store.sha256_bytes(b'{"rmse": 1}')
    assert [p.name for p in target.parent.iterdir()] == ["metrics.json"]


def test_an_interrupted_file_write_keeps_the_old_file_and_no_temp(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    write_file_atomic(target, b"old")

    def boom(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(publishing.os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        write_file_atomic(target, b"new")
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_artifact_configs_merges_only_complete_artifacts(tmp_path):
    publish(tmp_path / "a.h5", config={"demos": {"dt": 0.001}, "robot": {"dim": 2}})
    publish(tmp_path / "b.h5", stage="train-cdmp", config={"train_cdmp": {"kp": 400.0}, "robot": {"dim": 2}})
    publish(tmp_path / "c.h5", config={"evaluate": {"n_samples": 7}})
    with h5py.File(tmp_path / "c.h5", "r+") as f:
        del f.attrs["complete"]
    (tmp_path / "d.h5").write_text("damaged")
    publish(tmp_path / "e.h5", config={"scan": {"bumps": [0.0]}})
    with h5py.File(tmp_path / "e.h5", "r+") as f:
        del f.attrs["config"]
    (tmp_path / "notes.txt").write_text(json.dumps({"x": 1}))
    assert artifact_configs(tmp_path) == {"demos": {"dt": 0.001}, "robot": {"dim": 2}, "train_cdmp": {"kp": 400.0}}


@pytest.mark.parametrize("value", [[1, 2], b"bytes"], ids=["list", "bytes"])
def test_an_extra_attribute_either_round_trips_or_is_refused(tmp_path, value):
    path = tmp_path / "a.h5"
    try:
        digest = publish(path, attrs={"v": value})
    except (LamicError, TypeError, ValueError):
        return
    assert Artifact(path, "demos").content_hash() == digest
