"""`lamic runs` and `lamic show RUN` (issue 16, item 3): pipeline.experiments.catalog over real toy runs, a
sweep's variant among them, a run made before lamic recorded its provenance and one whose config
this lamic refuses."""

from __future__ import annotations

import io
import json
import re
import shutil

import pandas as pd
import pytest

from pipeline.experiments import catalog
from pipeline.errors import LamicError
from pipeline.stages import TOY
from tests.conftest import run_shipped

SMALL_SCAN = ("--set", "scan.bumps=[0.0,0.05]", "--set", "scan.durations=[0.1,0.2]")


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """runs/x (the shipped toy, with its report's companion runs/toy_straight), runs/sw/a (a
    sweep's variant), runs/old (no provenance.json or config.yaml) and runs/bad (a config.yaml
    this lamic refuses)."""
    root = tmp_path_factory.mktemp("catalog")
    run_shipped(root, "configs/toy.yaml", "--set", "run.name=x", *SMALL_SCAN)
    run_shipped(root, "configs/toy.yaml", "--set", "run.name=sw/a", "--set", "report.setups=[]",
                "--set", "obstacle.position=[0.35,0.0]", *SMALL_SCAN)
    for name in ("old", "bad"):
        shutil.copytree(root / "runs" / "sw" / "a", root / "runs" / name)
        shutil.copytree(root / "reports" / "sw" / "a", root / "reports" / name)
    for record in catalog.RECORDS:
        (root / "runs" / "old" / record).unlink()
    (root / "runs" / "bad" / "config.yaml").write_text("run: {name: bad}\nrobot: {kind: wheel}\n")
    (root / "runs" / ".hidden").mkdir()
    shutil.copy(root / "runs" / "x" / "demos.h5", root / "runs" / ".hidden" / "demos.h5")
    return root


def by_run(frame: pd.DataFrame) -> dict[str, dict]:
    return {row["run"]: row for row in frame.to_dict("records")}


def test_runs_lists_every_run_with_config_overrides_states_and_key_metrics(root):
    frame = catalog.runs(root)
    assert (root / "runs" / ".cache").is_dir()  # the stage cache is there, and is no run
    assert list(frame["run"]) == ["bad", "old", "sw/a", "toy_straight", "x"]
    assert list(frame.columns) == ["run", "pipeline", "config", "overrides", "states",
                                   "ratio_rmse", "ratio_procrustes", "final_cost_mean", "executed_clearance",
                                   "learned_gamma", "learned_beta"]
    rows = by_run(frame)
    metrics = json.loads((root / "reports" / "x" / "metrics.json").read_text())["metrics"]
    assert rows["x"]["pipeline"] == "toy" and rows["x"]["config"] == "configs/toy.yaml"
    assert rows["x"]["overrides"] == "run.name=x; scan.bumps=[0.0,0.05]; scan.durations=[0.1,0.2]"
    assert rows["x"]["states"] == "fresh 5/5"  # the report's companion resolved from configs/, as the run did
    assert rows["x"]["ratio_rmse"] == metrics["ratio_rmse"]
    assert rows["sw/a"]["states"] == "fresh 5/5" and "obstacle.position=[0.35,0.0]" in rows["sw/a"]["overrides"]
    assert (rows["old"]["config"], rows["old"]["overrides"], rows["old"]["states"], rows["old"]["pipeline"]) == ("?",) * 4
    assert rows["old"]["ratio_rmse"] == rows["sw/a"]["ratio_rmse"]  # its metrics are still there
    assert rows["bad"]["states"].startswith("config unreadable: ") and "robot.kind" in rows["bad"]["states"]
    assert pd.isna(rows["x"]["final_cost_mean"])  # an arm metric: no toy run has it


def test_runs_csv_loads_in_pandas_with_one_row_per_run_and_every_metric(root):
    frame = catalog.runs(root, every_metric=True)
    loaded = pd.read_csv(io.StringIO(frame.to_csv(index=False)))
    assert len(loaded) == 5 and list(loaded.columns) == list(frame.columns)
    metrics = json.loads((root / "reports" / "x" / "metrics.json").read_text())["metrics"]
    assert set(metrics) <= set(loaded.columns)
    row = loaded[loaded["run"] == "x"].iloc[0]
    assert all(row[name] == pytest.approx(value, rel=1e-15) for name, value in metrics.items())


def test_a_stage_that_is_not_fresh_is_named(root):
    table = root / "reports" / "x" / "table1.md"
    kept = table.read_bytes()
    try:
        table.write_bytes(kept + b"edited\n")
        assert by_run(catalog.runs(root))["x"]["states"] == "fresh 4/5; stale: report"
        assert "report      stale      reports/x/table1.md was changed after it was written" in catalog.show(root, "x")
    finally:
        table.write_bytes(kept)


def test_format_table_is_plain_text_with_one_line_per_run(root):
    text = catalog.format_table(catalog.runs(root))
    lines = text.splitlines()
    assert len(lines) == 6 and lines[0].split()[:5] == ["run", "pipeline", "config", "overrides", "states"]
    assert "\x1b" not in text and "[bold" not in text
    assert "final_cost_mean" not in lines[0]  # no listed run has it
    assert lines[-1].startswith("x ") and "fresh 5/5" in lines[-1]


def test_show_prints_parameters_stages_and_metrics(root):
    text = catalog.show(root, "x")
    assert "config     configs/toy.yaml" in text
    assert "parameters (runs/x/config.yaml)" in text
    assert "obstacle.position" in text and "scan.bumps" in text and "\n  fit." not in text
    for stage in TOY:
        assert f"\n  {stage.name:<10}  fresh" in text
    metrics = json.loads((root / "reports" / "x" / "metrics.json").read_text())["metrics"]
    assert re.search(rf"\n  ratio_rmse +{metrics['ratio_rmse']:.6g}\n", text)  # one line per metric
    assert all(f"\n  {name} " in text for name in metrics)


def test_show_of_a_run_without_records_still_shows_what_its_files_tell(root):
    text = catalog.show(root, "old")
    assert "made before lamic recorded its provenance" in text
    assert "parameters (as recorded by runs/old/*.h5)" in text and "obstacle.position" in text
    assert "unknown: no config recorded in runs/old/" in text and "artifacts: cdmp.h5, demos.h5" in text
    assert "ratio_rmse" in text
    assert "sw/a" in catalog.show(root, "sw/a").splitlines()[0]


def test_show_of_an_unknown_run_names_it_and_the_runs_that_exist(root):
    with pytest.raises(LamicError, match=r"run 'nope': no such run under .*; the runs are bad, old, sw/a, toy_straight, x"):
        catalog.show(root, "nope")
    for name in ("../x", "sw", ".cache", ".hidden"):  # no path outside the runs, no sweep folder, no dot-folder
        with pytest.raises(LamicError, match="no such run"):
            catalog.show(root, name)
