"""One demonstration (issue 26, class 12): it trains a DMP, but nothing varies across demonstrations,
so the GMMs' covariances and MIC's precisions cannot come from a spread. Kept, with one warning that
names it at the stage that reads it; several demonstrations give none."""

from __future__ import annotations

import csv
import json
import shutil

import h5py
import pytest

from tests.conftest import REPO, lamic

ICUB = "configs/icub_transport.yaml"


@pytest.fixture
def icub(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / ICUB, tmp_path / ICUB)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def warnings_of(result) -> list[str]:
    assert result.exit_code == 0, result.stderr
    return [line for line in result.stderr.splitlines() if line.startswith("lamic: warning:")]


def test_one_recorded_demonstration_gets_one_warning_naming_it(icub):
    assert warnings_of(lamic("demos", "-c", ICUB, "--quiet")) == []  # five synthetic: a spread, no warning
    with h5py.File(icub / "runs/icub_transport/demos.h5") as f:
        t, q, names = f["t"][()], f["q"][()], json.loads(f.attrs["joint_names"])
    with open(icub / "one.csv", "w", newline="") as fh:
        rows = csv.writer(fh)
        rows.writerow(["demo", "t", *names])
        rows.writerows(["reach 3", repr(float(t[k])), *map(repr, q[0, k].tolist())] for k in range(t.size))
    found = warnings_of(lamic("demos", "-c", ICUB, "--from", "one.csv"))
    assert len(found) == 1, found
    assert "one.csv" in found[0] and "one demonstration ('reach 3')" in found[0] and "MIC" in found[0]


def test_one_synthetic_demonstration_is_warned_of_too(icub):
    found = warnings_of(lamic("demos", "-c", ICUB, "--set", "demos.count=1", "--quiet"))
    assert len(found) == 1 and "one demonstration ('0')" in found[0], found
