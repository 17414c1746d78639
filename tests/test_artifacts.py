"""HDF5 artifacts: atomic publication, provenance, content hashes and what a reader refuses."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.store import SCHEMA, Artifact, Data, write_artifact
from pipeline.errors import LamicError, StageOrderError


def publish(path, values=None, **kw):
    values = np.arange(6.0).reshape(3, 2) if values is None else values
    return write_artifact(
        path,
        stage="demos",
        config={"demos": {"dt": 0.001}},
        inputs={},
        seed=3,
        datasets={"t": Data(np.linspace(0, 1, 3), "s"), "group/x": Data(values, "m")},
        **kw,
    )


def test_a_published_artifact_carries_its_provenance_and_a_stable_content_hash(tmp_path):
    path = tmp_path / "demos.h5"
    digest = publish(path)
    art = Artifact(path, "demos")
    assert art.attrs["schema"] == SCHEMA and art.attrs["seed"] == 3 and art.attrs["complete"]
    assert art.config == {"demos": {"dt": 0.001}}
    assert art.content_hash() == digest == art.attrs["content_sha256"]
    with h5py.File(path) as f:
        assert f["group/x"].attrs["units"] == "m"
    # Rewriting the same content gives the same hash although the file's bytes differ (timestamps).
    assert publish(path) == digest
    assert publish(path, values=np.ones((3, 2))) != digest
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind


def test_an_edit_to_a_dataset_changes_the_recomputed_hash(tmp_path):
    path = tmp_path / "demos.h5"
    digest = publish(path)
    with h5py.File(path, "r+") as f:
        f["group/x"][0, 0] = 42.0
    assert Artifact(path, "demos").content_hash() != digest


def test_readers_refuse_missing_incomplete_foreign_and_truncated_files(tmp_path):
    path = tmp_path / "demos.h5"
    with pytest.raises(StageOrderError, match="missing"):
        Artifact(path, "demos")
    publish(path)
    with pytest.raises(StageOrderError, match="written by stage 'demos'"):
        Artifact(path, "train-cdmp")
    with h5py.File(path, "r+") as f:
        f.attrs["schema"] = SCHEMA + 1
    with pytest.raises(StageOrderError, match=f"schema {SCHEMA + 1}"):
        Artifact(path, "demos")
    with h5py.File(path, "r+") as f:
        f.attrs["schema"] = SCHEMA
        del f.attrs["complete"]
    with pytest.raises(StageOrderError, match="incomplete"):
        Artifact(path, "demos")
    publish(path)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(StageOrderError, match="not a readable HDF5 file"):
        Artifact(path, "demos")


def test_datasets_are_read_by_name_with_their_shape_checked(tmp_path):
    path = tmp_path / "demos.h5"
    publish(path)
    art = Artifact(path, "demos")
    assert art.array("group/x", (3, None)).shape == (3, 2)
    with pytest.raises(LamicError, match=r"has shape \(3, 2\), expected \(3, 3\)"):
        art.array("group/x", (3, 3))
    with pytest.raises(LamicError, match="dataset 'nope' is missing"):
        art.array("nope", (None,))


def test_non_finite_results_are_never_written(tmp_path):
    path = tmp_path / "demos.h5"
    with pytest.raises(LamicError, match="not finite"):
        publish(path, values=np.array([[np.nan, 0.0]] * 3))
    assert not path.exists() and list(tmp_path.iterdir()) == []
