"""Store contracts the campaign found unchecked (pipeline/store.py): a damaged artifact
hides nothing that sorts after it from the run's parameters, a report file can be staged into a
report folder that does not exist yet, and a staging the disk refuses raises the disk's error."""

from __future__ import annotations

import pytest

from pipeline.store import TMP_MARK, artifact_configs, stage_file
from tests.test_contracts_artifacts import publish


def test_a_damaged_artifact_does_not_hide_the_parameters_of_those_after_it(tmp_path):
    # "control.h5" sorts before "demos.h5" and "fit.h5": compare's params table must still show
    # what the intact stages were computed with.
    (tmp_path / "control.h5").write_text("damaged by a crash")
    publish(tmp_path / "demos.h5", config={"demos": {"dt": 0.001}})
    publish(tmp_path / "fit.h5", stage="fit", config={"fit": {"components": 5}})
    assert artifact_configs(tmp_path) == {"demos": {"dt": 0.001}, "fit": {"components": 5}}


def test_a_report_file_can_be_staged_into_folders_that_do_not_exist_yet(tmp_path):
    target = tmp_path / "reports" / "toy-seed3" / "figures" / "landscape.png"
    tmp, digest = stage_file(target, b"png bytes")
    assert tmp.parent == target.parent and TMP_MARK in tmp.name and tmp.read_bytes() == b"png bytes"
    assert not target.exists()  # staged, not published
    assert len(digest) == 64


def test_a_staging_that_fails_before_its_temp_file_exists_raises_its_own_error(tmp_path, monkeypatch):
    # The disk refuses the temp file (ENOSPC at open): that error must reach the user, not a
    # FileNotFoundError from cleaning up a temp file that was never made.
    import errno

    from pipeline.store import publish

    def no_space(*_args, **_kw):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(publish, "open", no_space, raising=False)
    with pytest.raises(OSError) as err:
        stage_file(tmp_path / "reports" / "report.html", b"<html/>")
    assert err.value.errno == errno.ENOSPC
    assert list((tmp_path / "reports").iterdir()) == []
