"""End to end: the paper's toy example regenerates Table 1 and Figure 4 in a temporary folder."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from pipeline.report.paper import TABLE1
from tests.conftest import run_shipped


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """Run the shipped toy config once, in its own folder, for every test of this module."""
    return run_shipped(tmp_path_factory.mktemp("toy"), "configs/toy.yaml") / "reports" / "toy"


def test_table1_csv_has_the_paper_layout(toy):
    table = pd.read_csv(toy / "table1.csv")
    assert list(table.columns) == ["metric", "khatib", "fajen", "paper_khatib", "paper_fajen"]
    assert list(table["metric"]) == ["rmse", "procrustes"]
    assert table.set_index("metric").loc["procrustes", "paper_khatib"] == TABLE1["procrustes"]["khatib"]


def test_table1_agrees_with_metrics_json(toy):
    metrics = json.loads((toy / "metrics.json").read_text())
    table = pd.read_csv(toy / "table1.csv").set_index("metric")
    for metric in ("rmse", "procrustes"):
        for field in ("khatib", "fajen"):
            assert table.loc[metric, field] == pytest.approx(metrics[f"{metric}_{field}"], rel=1e-5)


def test_table1_md_judges_both_claims_from_the_numbers(toy):
    metrics = json.loads((toy / "metrics.json").read_text())
    text = (toy / "table1.md").read_text()
    a = metrics["procrustes_fajen"] < metrics["procrustes_khatib"]
    b = metrics["rmse_khatib"] < metrics["rmse_fajen"]
    assert f"prefers Fajen, {'holds' if a else 'does not hold'} on this run" in text
    assert f"misjudges), {'holds' if b else 'does not hold'} on this run" in text


def test_the_avoidance_paths_really_avoid_and_the_plain_dmp_imitates(toy):
    metrics = json.loads((toy / "metrics.json").read_text())
    assert metrics["rmse_none"] < 0.01  # the DMP alone reproduces the demonstration
    for field in ("khatib", "fajen"):
        assert metrics[f"min_obstacle_distance_{field}"] > metrics["min_obstacle_distance_none"]
        assert metrics[f"goal_error_{field}"] < 0.02


def test_figure4_is_a_png(toy):
    data = (toy / "fig4_toy.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
