"""The stage cache (issue 16): a stage computed once for every run under one folder, checked before
it is reused, bypassed by --force, never for a report, and collected by `lamic gc`."""

from __future__ import annotations

import json
import shutil

import h5py
import pytest

from pipeline.experiments import cache
from pipeline.store import Artifact
from tests.conftest import REPO, TOY_CONFIGS, lamic

TOY = ["-c", "configs/toy.yaml", "--set", "report.setups=[]"]
OUTPUTS = {"demos": "demos.h5", "train-cdmp": "cdmp.h5", "evaluate": "metrics.h5", "scan": "scan.h5", "report": "report.h5"}


@pytest.fixture
def work(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    for name in TOY_CONFIGS:
        shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run(*args: str):
    result = lamic("run", *TOY, *args)
    assert result.exit_code == 0, result.stderr
    return result.stdout


def reused(stdout: str) -> list[str]:
    """The stages a `lamic run` output says came from the cache."""
    lines = stdout.splitlines()
    return [lines[i].split()[1] for i in range(len(lines) - 1) if "reused from the stage cache" in lines[i + 1]]


def test_a_second_run_with_equal_inputs_reuses_every_shared_stage_but_the_report(work):
    run()
    stdout = run("--set", "run.name=again")
    assert reused(stdout) == ["demos", "train-cdmp", "evaluate", "scan"]
    assert "(computed by run toy)" in stdout
    for stage, name in OUTPUTS.items():
        mine, theirs = Artifact(work / "runs" / "again" / name, stage), Artifact(work / "runs" / "toy" / name, stage)
        assert mine.run == "again" and theirs.run == "toy"
        if stage != "report":  # the report names its run, so it is never shared
            assert mine.content_hash() == theirs.content_hash()
    metrics = [json.loads((work / "reports" / r / "metrics.json").read_text()) for r in ("toy", "again")]
    assert metrics[0] == metrics[1]
    status = lamic("status", *TOY, "--set", "run.name=again").stdout
    assert all(line.split()[1] == "fresh" for line in status.splitlines() if line.split()[0] in OUTPUTS)


def test_a_changed_input_is_a_new_key(work):
    run()
    stdout = run("--set", "run.name=moved", "--set", "obstacle.position=[0.35,0.0]")
    assert reused(stdout) == ["demos"]  # demos does not read the obstacle; the rest does


def test_force_computes_again(work):
    run()
    stdout = run("--set", "run.name=forced", "--force")
    assert reused(stdout) == []


def test_a_damaged_entry_is_removed_and_the_stage_computed(work):
    run()
    store = cache.Cache(work)
    key, record = next((k, r) for k, r in store.entries().items() if r["stage"] == "train-cdmp")
    entry = store.path(key) / "artifact.h5"
    entry.unlink()  # the entry's own link, not the run's file
    shutil.copy(work / "runs" / "toy" / "cdmp.h5", entry)
    with h5py.File(entry, "r+") as f:  # its bytes are no longer those lamic wrote
        f.attrs["note"] = "edited"
    stdout = run("--set", "run.name=other")
    assert "train-cdmp" not in reused(stdout) and "demos" in reused(stdout)
    assert Artifact(work / "runs" / "other" / "cdmp.h5", "train-cdmp").content_hash() == record["content"]
    assert cache.Cache(work).entries()[key]["content"] == record["content"]  # entered again, whole


def test_gc_removes_the_entries_no_run_holds(work):
    run()
    run("--set", "run.name=moved", "--set", "obstacle.position=[0.35,0.0]")
    before = cache.Cache(work).entries()
    assert lamic("clean", "moved").exit_code == 0
    dry = lamic("gc", "--dry-run")
    assert dry.exit_code == 0 and dry.stdout.startswith("would remove 3 of 7 cache entries")
    assert cache.Cache(work).entries() == before
    result = lamic("gc")
    assert result.exit_code == 0 and result.stdout.startswith("removed 3 of 7 cache entries")
    left = cache.Cache(work).entries()
    assert sorted(r["stage"] for r in left.values()) == ["demos", "evaluate", "scan", "train-cdmp"]
    assert reused(run("--set", "run.name=third")) == ["demos", "train-cdmp", "evaluate", "scan"]
