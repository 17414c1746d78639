"""Provenance and imports (issue 15): what a run folder and its report say made them, and recorded
demonstrations that stay the run's demonstrations."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil

import pytest

from pipeline.store import load
from pipeline.config import load_config
from tests.conftest import REPO, SMALL, TOY_CONFIGS, lamic

ICUB = "configs/icub_transport.yaml"
TOY = "configs/toy.yaml"
STATES = ("fresh", "stale", "missing", "incomplete")


@pytest.fixture
def work(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    for name in (*TOY_CONFIGS, "icub_transport.yaml"):
        shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def states(*args: str) -> dict[str, str]:
    result = lamic("status", *args)
    assert result.exit_code == 0, result.stderr
    lines = [line.split(None, 1) for line in result.stdout.splitlines()]
    return {words[0]: words[1] for words in lines if len(words) == 2 and words[1].split()[0] in STATES}


def recorded_demos(work, name: str = "rec.csv", count: int = 3, step: int = 5):
    """A CSV of recorded demonstrations in the documented format, cut from a synthetic demos run."""
    assert lamic("demos", "-c", ICUB, "--set", "run.name=source", "-q").exit_code == 0
    data = load(work / "runs" / "source" / "demos.h5")
    t, q = data["t"][0], data["q"][0]
    joints = load_config(ICUB).robot.joints
    with open(work / name, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["demo", "t", *joints])
        for m in range(count):
            for k in range(0, len(t), step):
                writer.writerow([f"d{m}", t[k], *q[m, k]])
    return work / name


def test_a_run_folder_keeps_its_config_overrides_and_files(work):
    sets = ["--set", "report.setups=[]", "--set", "obstacle.position=[0.5,0.1]"]
    assert lamic("run", "-c", TOY, *sets, "-q").exit_code == 0
    record = json.loads((work / "runs" / "toy" / "provenance.json").read_text())
    assert record["config"] == TOY and record["overrides"] == ["report.setups=[]", "obstacle.position=[0.5,0.1]"]
    assert record["resolved"]["obstacle"]["position"] == [0.5, 0.1] and record["files"] == {}
    assert {"cpu", "blas"} <= set(record["machine"]) and record["lamic"] and record["date"]
    # the resolved config remakes the run: from it every stage is fresh
    assert set(states("-c", "runs/toy/config.yaml").values()) == {"fresh"}


def test_every_report_opens_with_its_provenance(work):
    assert lamic("run", "-c", TOY, "--set", "report.setups=[]", "-q").exit_code == 0
    text = (work / "reports" / "toy" / "report.md").read_text()
    head = text.split("\n## ", 2)[1]
    assert head.startswith("Provenance\n")
    for line in ("- Config: `configs/toy.yaml`", "- Overrides: `--set report.setups=[]`", "- Files read: none", "- lamic ",
                 "- Machine: ", "- Made: "):
        assert line in head, line
    assert "<h2>Provenance</h2>" in (work / "reports" / "toy" / "report.html").read_text()


def test_recorded_demonstrations_stick_to_their_run(work):
    path = recorded_demos(work)
    assert lamic("demos", "-c", ICUB, "--from", str(path), "-q").exit_code == 0
    record = json.loads((work / "runs" / "icub_transport" / "import.json").read_text())
    assert record["file"] == str(path) and record["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert record["overrides"][0] == "demos.kind=file"
    got = states("-c", ICUB)
    assert got["demos"] == "fresh"  # the import is the run's demos, not a change to undo
    assert lamic("run", "-c", ICUB, "--until", "fit", "-q").exit_code == 0
    assert load(work / "runs" / "icub_transport" / "demos.h5")["q"][0].shape[0] == 3  # still the three recorded ones
    provenance = json.loads((work / "runs" / "icub_transport" / "provenance.json").read_text())
    assert provenance["files"]["demos.path"] == {"path": str(path), "sha256": record["sha256"]}
    # the config's margin applies to the import
    assert provenance["resolved"]["demos"] == {"kind": "file", "path": str(path), "dt": 0.02, "margin": 0.02}
    status = lamic("status", "-c", ICUB).stdout
    assert "demos imported by `lamic demos --from`" in status and "--no-import" in status
    # forgetting it goes back to the config's synthetic demonstrations
    assert lamic("demos", "-c", ICUB, "--no-import", "-q").exit_code == 0
    assert not (work / "runs" / "icub_transport" / "import.json").exists()
    assert load(work / "runs" / "icub_transport" / "demos.h5")["q"][0].shape[0] == 5
    assert states("-c", ICUB)["fit"].startswith("stale")


def test_set_of_kind_and_path_switches_to_recorded_demonstrations(work):
    path = recorded_demos(work)
    result = lamic("demos", "-c", ICUB, "--set", "demos.kind=file", "--set", f"demos.path={path}", "-q")
    assert result.exit_code == 0, result.stderr
    assert load(work / "runs" / "icub_transport" / "demos.h5")["q"][0].shape[0] == 3
    assert not (work / "runs" / "icub_transport" / "import.json").exists()  # a --set is no import: it is not kept


def test_a_suggested_command_repeats_the_users_flags(work):
    result = lamic("fit", "-c", ICUB, "--set", "run.name=mine", *SMALL[:2])
    assert result.exit_code == 2
    assert "`lamic demos --config configs/icub_transport.yaml --set run.name=mine --set learn_hyper.runs=2`" in result.stderr
