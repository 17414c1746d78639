"""End to end: the paper's toy example regenerates Table 1 for both set-ups, their verdict rows,
the scan and Figure 4, in a temporary folder, through the CLI."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pandas as pd
import pytest

from pipeline.experiments.compare import read_metrics
from pipeline.paper import TABLE1
from pipeline.verdicts.table1 import together_sentence
from pipeline.verdicts import HEADER, from_json

SETUPS = ("toy", "toy_straight")


@pytest.fixture(scope="module")
def root(toy_done):
    """The shipped toy config (and its companion toy_straight), run once for the session."""
    return toy_done


@pytest.fixture(scope="module")
def toy(root):
    return root / "reports" / "toy"


def _json(root, run):
    return json.loads((root / "reports" / run / "metrics.json").read_text())


def test_table1_csv_has_the_paper_layout_for_both_setups(toy):
    table = pd.read_csv(toy / "table1.csv")
    assert list(table.columns) == ["setup", "metric", "khatib", "fajen", "paper_khatib", "paper_fajen"]
    assert list(table["setup"]) == ["toy", "toy", "toy_straight", "toy_straight"]
    assert list(table["metric"]) == ["rmse", "procrustes"] * 2
    assert (table.loc[table.metric == "procrustes", "paper_khatib"] == TABLE1["procrustes"]["khatib"]).all()


def test_table1_agrees_with_each_setups_metrics_json(root, toy):
    table = pd.read_csv(toy / "table1.csv").set_index(["setup", "metric"])
    for run in SETUPS:
        metrics = _json(root, run)["metrics"]
        for metric in ("rmse", "procrustes"):
            for field in ("khatib", "fajen"):
                assert table.loc[(run, metric), field] == pytest.approx(metrics[f"{metric}_{field}"], rel=1e-5)


def test_metrics_json_keeps_numbers_for_compare_and_the_verdict_rows(root):
    data = _json(root, "toy")
    assert read_metrics(root / "reports" / "toy" / "metrics.json") == data["metrics"]
    rows = [from_json(v) for v in data["verdicts"]]
    m = data["metrics"]
    by = {r.claim: r for r in rows}
    a = by["(a) the Procrustes distance prefers Fajen"]
    assert a.value == pytest.approx(m["procrustes_khatib"] / m["procrustes_fajen"], rel=1e-12)
    assert a.verdict == ("holds" if m["procrustes_khatib"] > m["procrustes_fajen"] else "fails")
    b = by["(b) RMSE prefers Khatib"]
    assert b.verdict == ("holds" if m["rmse_fajen"] > m["rmse_khatib"] else "fails")
    safe = by["the Fajen path keeps the safety radius"]
    assert safe.verdict == ("holds" if m["min_obstacle_distance_fajen"] >= 0.05 else "fails")
    with h5py.File(root / "runs" / "toy" / "metrics.h5", "r") as f:
        assert json.loads(f.attrs["verdicts"]) == data["verdicts"]


def test_table1_md_shows_every_verdict_row_and_words_that_follow_them(root, toy):
    text = (toy / "table1.md").read_text()
    assert "| " + " | ".join(HEADER) + " |" in text
    for run in SETUPS:
        rows = [from_json(v) for v in _json(root, run)["verdicts"]]
        assert f"## {run}: " in text
        for r in rows:
            assert "| " + " | ".join(r.row()) + " |" in text
        assert together_sentence(rows) in text
    both = {run: next(v["verdict"] for v in _json(root, run)["verdicts"] if v["claim"] == "(a) and (b) together") for run in SETUPS}
    holding = [run for run in SETUPS if both[run] == "holds"]
    assert f"Of the 2 set-ups shown, both claims hold together in {len(holding)}" in text
    report = (toy / "report.md").read_text()
    assert "Table 1, toy_straight" in report and "fig_scan.png" in report


def test_the_scan_agrees_with_evaluate_at_the_shipped_point(root):
    with h5py.File(root / "runs" / "toy" / "scan.h5", "r") as scan, h5py.File(root / "runs" / "toy" / "metrics.h5", "r") as ev:
        i = list(scan["bumps"][()]).index(0.05)
        j = list(scan["durations"][()]).index(0.2)
        assert scan["valid"][i, j] == 1
        for key in ("rmse", "procrustes", "min_obstacle_distance"):
            for field in ("khatib", "fajen"):
                assert scan[f"grids/{key}_{field}"][i, j] == pytest.approx(ev[f"metrics/{key}_{field}"][()], rel=1e-9)
        for key in ("procrustes", "rmse"):
            assert scan[f"grids/ratio_{key}"][i, j] == pytest.approx(ev[f"metrics/ratio_{key}"][()], rel=1e-9)
        assert np.all(scan["valid"][()] == 1)


def test_the_avoidance_paths_really_avoid_and_the_plain_dmp_imitates(root):
    metrics = _json(root, "toy")["metrics"]
    assert metrics["rmse_none"] < 0.01  # the DMP alone reproduces the demonstration
    for field in ("khatib", "fajen"):
        assert metrics[f"min_obstacle_distance_{field}"] > metrics["min_obstacle_distance_none"]
        assert metrics[f"goal_error_{field}"] < 0.02


@pytest.mark.parametrize("name", ["fig4_toy.png", "fig_scan.png"])
def test_figures_are_pngs(toy, name):
    data = (toy / name).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
