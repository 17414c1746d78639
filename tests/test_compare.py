"""`lamic compare`: identical files pass, a shifted metric fails, tolerances are honoured."""

from __future__ import annotations

import json

import pytest

from tests.conftest import lamic


@pytest.fixture
def files(tmp_path):
    metrics = {"rmse": 0.5, "procrustes": 2.0, "learned_gamma": 1000.0}
    baseline = {"metrics": metrics, "tolerances": {"default": {"abs": 0.0, "rel": 1e-6}, "learned_gamma": {"abs": 0.0, "rel": 0.1}}}
    (tmp_path / "baseline.json").write_text(json.dumps(baseline))

    def new(**changes):
        path = tmp_path / "new.json"
        path.write_text(json.dumps({**metrics, **changes}))
        return str(path)

    return new, str(tmp_path / "baseline.json")


def test_identical_metrics_pass(files):
    new, baseline = files
    result = lamic("compare", new(), baseline)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.splitlines()[0].split() == ["metric", "baseline", "new", "delta", "verdict"]
    assert result.stdout.count(" ok") == 3


def test_a_shifted_metric_fails_with_exit_1(files):
    new, baseline = files
    result = lamic("compare", new(rmse=0.5001), baseline)
    assert result.exit_code == 1
    assert "rmse" in result.stderr and "REGRESSION" in result.stdout


def test_per_metric_tolerances_are_honoured(files):
    new, baseline = files
    assert lamic("compare", new(learned_gamma=1090.0), baseline).exit_code == 0  # within 10 %
    assert lamic("compare", new(learned_gamma=1110.0), baseline).exit_code == 1
    assert lamic("compare", new(rmse=0.5 * (1 + 5e-7)), baseline).exit_code == 0  # within the default


def test_missing_and_new_metrics(files, tmp_path):
    new, baseline = files
    path = tmp_path / "partial.json"
    path.write_text(json.dumps({"rmse": 0.5, "procrustes": 2.0, "extra": 1.0}))
    result = lamic("compare", str(path), baseline)
    assert result.exit_code == 1 and "learned_gamma" in result.stderr
    assert "new" in result.stdout and "missing" in result.stdout


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", '{"rmse": "high"}', '{"rmse": NaN}'])
def test_unreadable_input_exits_2_with_one_line(files, tmp_path, content):
    _, baseline = files
    path = tmp_path / "bad.json"
    path.write_text(content)
    result = lamic("compare", str(path), baseline)
    assert result.exit_code == 2 and len(result.stderr.strip().splitlines()) == 1
    assert result.stderr.startswith(f"lamic: error: {path}")
    missing = lamic("compare", str(tmp_path / "nope.json"), baseline)
    assert missing.exit_code == 2 and "file not found" in missing.stderr
