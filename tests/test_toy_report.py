"""The toy report stage on an inputs dict built by hand: its own Table 1, and one per companion
("companion:<run name>" -> that run's evaluate artifact), in the order given."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pipeline.store import Artifact
from pipeline.config import load_config
from pipeline.stages.toy import report
from tests.conftest import REPO, lamic

RUNS = {"own": [], "bumpy": ["demos.bump=0.08"], "slow": ["demos.duration=0.6"]}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy_report")
    (root / "configs").mkdir()
    (root / "configs" / "toy.yaml").write_text((REPO / "configs" / "toy.yaml").read_text())
    import os

    cwd = os.getcwd()
    os.chdir(root)
    try:
        for name, sets in RUNS.items():
            args = ["--set", f"run.name={name}", "--set", "report.setups=[]", *(x for s in sets for x in ("--set", s))]
            result = lamic("run", "-q", "-c", "configs/toy.yaml", *args)
            assert result.exit_code == 0, result.stderr
    finally:
        os.chdir(cwd)
    return root


def _inputs(work, companions):
    runs = work / "runs" / "own"
    inputs = {
        "demos": Artifact(runs / "demos.h5", "demos"),
        "train-cdmp": Artifact(runs / "cdmp.h5", "train-cdmp"),
        "evaluate": Artifact(runs / "metrics.h5", "evaluate"),
        "scan": Artifact(runs / "scan.h5", "scan"),
    }
    for name in companions:
        inputs[f"companion:{name}"] = Artifact(work / "runs" / name / "metrics.h5", "evaluate")
    return inputs


def _run(work, companions):
    config = load_config(work / "configs" / "toy.yaml", ["run.name=own", "report.setups=[]"])
    return report.run(config, _inputs(work, companions), np.random.default_rng(0), work / "reports" / "own")


def _verdicts(work, run):
    return json.loads((work / "reports" / run / "metrics.json").read_text())["verdicts"]


def test_without_companions_the_report_shows_its_own_table_only(work):
    files = _run(work, []).files
    table = pd.read_csv(pd.io.common.BytesIO(files["table1.csv"]))
    assert list(table["setup"].unique()) == ["own"]
    text = files["table1.md"].decode()
    assert "## own: a minimum-jerk path with a 0.05 m sine bump" in text and "## bumpy" not in text
    holds = next(v["verdict"] for v in _verdicts(work, "own") if v["claim"] == "(a) and (b) together") == "holds"
    assert f"Of the 1 set-up shown, both claims hold together in {'1 (own)' if holds else '0'}," in text


def test_each_companion_gets_its_table_and_verdict_rows_in_the_order_given(work):
    result = _run(work, ["slow", "bumpy"])
    table = pd.read_csv(pd.io.common.BytesIO(result.files["table1.csv"]))
    assert list(table["setup"].unique()) == ["own", "slow", "bumpy"]
    text = result.files["table1.md"].decode()
    assert text.index("## own:") < text.index("## slow:") < text.index("## bumpy:")
    assert "## bumpy: a minimum-jerk path with a 0.08 m sine bump from (0, 0) to (1, 0) in 0.2 s" in text
    assert "## slow: a minimum-jerk path with a 0.05 m sine bump from (0, 0) to (1, 0) in 0.6 s" in text
    for run in RUNS:
        metrics = json.loads((work / "reports" / run / "metrics.json").read_text())["metrics"]
        row = table[(table.setup == run) & (table.metric == "procrustes")].iloc[0]
        assert row["khatib"] == pytest.approx(metrics["procrustes_khatib"], rel=1e-5)
    # the words of the "Together" section count what the rows say
    both = [run for run in RUNS if next(v["verdict"] for v in _verdicts(work, run) if v["claim"] == "(a) and (b) together") == "holds"]
    assert f"Of the 3 set-ups shown, both claims hold together in {len(both)}" in text
    html = result.files["report.html"].decode()
    assert "Table 1, slow" in html and "Table 1, bumpy" in html
    assert json.loads(result.attrs["verdicts"]).keys() == {"own", "slow", "bumpy"}


def test_a_companion_from_before_the_verdict_rows_is_refused(work, tmp_path):
    import shutil

    import h5py

    from pipeline.errors import LamicError

    old = tmp_path / "metrics.h5"
    shutil.copy(work / "runs" / "bumpy" / "metrics.h5", old)
    with h5py.File(old, "r+") as f:
        del f.attrs["verdicts"]
    inputs = _inputs(work, [])
    inputs["companion:old"] = Artifact(old, "evaluate")
    config = load_config(work / "configs" / "toy.yaml", ["run.name=own", "report.setups=[]"])
    with pytest.raises(LamicError, match="rerun its evaluate stage"):
        report.run(config, inputs, np.random.default_rng(0), tmp_path)
