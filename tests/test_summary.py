"""A sweep's summary (issue 16, item 3): reports/<sweep>/summary.csv and summary.html from real toy
runs on a 2 x 2 grid of obstacle positions, with a failed variant and one without metrics."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest

from pipeline.experiments import summary
from tests.conftest import run_shipped

GRID = {"a": [0.35, 0.0], "b": [0.35, 0.02], "c": [0.4, 0.0], "d": [0.4, 0.02]}
SMALL = ("--set", "report.setups=[]", "--set", "scan.bumps=[0.0,0.05]", "--set", "scan.durations=[0.1,0.2]")


def variant(name: str, position: list[float], error: str | None = None, seed: int = 0) -> dict:
    return {"name": name, "run": f"sw/{name}", "values": {"obstacle.position": position}, "seed": seed, "error": error}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """runs/sw/a..d: the toy at the four obstacle positions of GRID."""
    root = tmp_path_factory.mktemp("summary")
    for name, position in GRID.items():
        run_shipped(root, "configs/toy.yaml", "--set", f"run.name=sw/{name}",
                    "--set", f"obstacle.position=[{position[0]},{position[1]}]", *SMALL)
    return root


@pytest.fixture(scope="module")
def variants():
    """The grid, a variant that failed and one that left no metrics."""
    return [*(variant(n, p) for n, p in GRID.items()),
            variant("e", [0.5, 0.0], error="LamicError: obstacle.position: the motion would start in collision"),
            variant("f", [0.5, 0.02])]


@pytest.fixture(scope="module")
def written(root, variants):
    """summary.write's two paths, written once for the tests that read them."""
    return summary.write(root, "sw", variants)


def metrics_of(root, name: str) -> dict[str, float]:
    return json.loads((root / "reports" / "sw" / name / "metrics.json").read_text())["metrics"]


def test_table_has_a_row_per_variant_its_split_values_status_and_metrics(root, variants):
    frame = summary.table(root, variants)
    verdicts = json.loads((root / "reports" / "sw" / "a" / "metrics.json").read_text())["verdicts"]
    claims = [f"holds: {v['claim']}" for v in verdicts]
    metrics = [*metrics_of(root, "a"), *claims]
    assert list(frame.columns) == ["variant", "run", "seed", "obstacle.position[0]", "obstacle.position[1]",
                                   "status", "error", *metrics]
    expected = {"holds": 1.0, "fails": 0.0}
    assert all(frame.loc[0, f"holds: {v['claim']}"] == expected[v["verdict"]] for v in verdicts if v["verdict"] in expected)
    assert list(frame["status"]) == ["ok"] * 4 + ["failed", "missing metrics"]
    assert frame["obstacle.position[0]"].dtype == float and list(frame["obstacle.position[1]"]) == [0.0, 0.02] * 3
    assert frame.loc[3, "ratio_rmse"] == metrics_of(root, "d")["ratio_rmse"]
    assert frame.loc[4, "error"].endswith("would start in collision") and frame.loc[4, metrics].isna().all()
    assert frame.loc[5, "error"] == "no reports/sw/f/metrics.json"
    assert summary.parts(frame) == (["obstacle.position[0]", "obstacle.position[1]"], metrics)


def test_csv_loads_in_pandas_with_one_row_per_variant(root, variants, written):
    csv, page = written
    assert (csv, page) == (root / "reports" / "sw" / "summary.csv", root / "reports" / "sw" / "summary.html")
    loaded = pd.read_csv(csv)
    assert len(loaded) == len(variants) and list(loaded.columns) == list(summary.table(root, variants).columns)
    assert list(loaded["variant"]) == ["a", "b", "c", "d", "e", "f"]
    failed = loaded[loaded["variant"] == "e"].iloc[0]
    assert failed["status"] == "failed" and "would start in collision" in failed["error"]
    for name, value in metrics_of(root, "b").items():  # every metric, at full precision
        assert loaded.loc[1, name] == pytest.approx(value, rel=1e-15)
    assert not list((root / "reports" / "sw").glob("*.tmp*"))


def test_html_is_self_contained_with_a_figure_per_parameter_and_heat_maps(written):
    _, path = written
    page = path.read_text()
    links = re.findall(r"""(?:src|href)\s*=\s*["']?([^"'\s>]*)""", page)
    assert links and all(link.startswith("data:image/png;base64,") for link in links)
    assert "<link" not in page and "url(" not in page and "http" not in page
    assert re.findall(r"<script[^>]*>", page) == ["<script>"]  # the table's sorting, inline
    assert page.count("<img") == 3
    assert "Against obstacle.position[0]" in page and "Against obstacle.position[1]" in page
    assert "Heat maps over obstacle.position[0] and obstacle.position[1]" in page
    assert "would start in collision" in page  # the failed variant in the table, with its error
    assert "4 ok, 1 failed, 1 missing metrics" in page
    assert "The same in every variant that succeeded: goal_error_none" in page  # the obstacle-free rollout


def test_one_swept_parameter_has_no_heat_map_and_no_figure_for_a_constant_one(root):
    page = summary.html("sw", summary.table(root, [variant("a", GRID["a"]), variant("c", GRID["c"])]))
    assert "Against obstacle.position[0]" in page and "Against obstacle.position[1]" not in page
    assert "Heat map" not in page and page.count("<img") == 1


def test_seeds_of_one_point_are_averaged_not_swept(root):
    seeds = [variant("a", GRID["a"], seed=0), variant("a", GRID["a"], seed=1), variant("c", GRID["c"], seed=0)]
    frame = summary.table(root, seeds)
    assert list(frame["seed"]) == [0, 1, 0]
    assert summary.varying(frame, summary.parts(frame)[0]) == ["obstacle.position[0]"]
    assert summary.html("sw", frame).count("<img") == 1


def test_scalar_string_and_list_values_each_get_columns(tmp_path):
    variants = [
        {"name": "p", "run": "s/p", "seed": 0, "error": None,
         "values": {"train_cdmp.kp": 400.0, "control.track": "learned", "obstacle.position": [0.3, -0.1, 0.2]}},
        {"name": "q", "run": "s/q", "seed": 1, "error": None,
         "values": {"train_cdmp.kp": 800.0, "control.track": "demonstrated", "obstacle.position.0": 0.4}},
    ]
    frame = summary.table(tmp_path, variants)
    assert summary.parts(frame)[0] == ["train_cdmp.kp", "control.track", "obstacle.position[0]",
                                       "obstacle.position[1]", "obstacle.position[2]", "obstacle.position.0"]
    assert frame.loc[1, "obstacle.position[2]"] != frame.loc[1, "obstacle.position[2]"]  # NaN: q gives no list
    assert list(frame["status"]) == ["missing metrics"] * 2
    assert "No figures: no variant succeeded" in summary.html("s", frame)


def test_a_sweep_whose_variants_all_failed_still_has_its_table(root):
    frame = summary.table(root, [variant("x", [0.3, 0.0], error="boom"), variant("y", [0.4, 0.0], error="bang")])
    page = summary.html("sw", frame)
    assert list(frame.columns)[-2:] == ["status", "error"]  # no metric columns at all
    assert "boom" in page and "bang" in page and "<img" not in page
