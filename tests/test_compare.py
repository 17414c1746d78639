"""`lamic compare` and the baseline rule: verdicts by direction and tolerance, exit codes, params."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.stats

from pipeline.experiments import baseline
from pipeline.experiments.compare import Reference, judge
from tests.conftest import lamic


def _entry(mean, std, tolerance, better, gated=True, n=5):
    return {"mean": mean, "std": std, "n": n, "better": better, "tolerance": tolerance, "gated": gated}


@pytest.fixture
def files(tmp_path):
    base = {
        "made": {"configs": ["x.yaml"], "seeds": [0, 1, 2, 3, 4]},
        "metrics": {
            "rmse": _entry(0.5, 0.01, 0.05, "lower"),
            "min_obstacle_distance": _entry(0.06, 0.002, 0.01, "higher"),
            "learned_gamma": _entry(1000.0, 100.0, 500.0, "none"),
            "final_cost_std": _entry(0.2, 0.05, 0.1, "lower", gated=False),
        },
        "params": {"control": {"horizon": 10}},
    }
    (tmp_path / "baseline.json").write_text(json.dumps(base))
    metrics = {"rmse": 0.5, "min_obstacle_distance": 0.06, "learned_gamma": 1000.0, "final_cost_std": 0.2}

    def new(**changes):
        path = tmp_path / "new.json"
        path.write_text(json.dumps({"metrics": {**metrics, **changes}, "verdicts": [], "flags": []}))
        return str(path)

    return new, str(tmp_path / "baseline.json")


def _verdicts(stdout: str) -> dict[str, str]:
    return {line.split()[0]: line.split(None, 6)[6] for line in stdout.splitlines()[1:] if not line.startswith("params")}


def test_identical_metrics_are_within_and_columns_follow_the_arguments(files):
    new, base = files
    result = lamic("compare", new(), base)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.splitlines()[0].split() == ["metric", "new", "baseline", "Δ", "Δ", "%", "tolerance", "verdict"]
    assert set(_verdicts(result.stdout).values()) == {"within"}


@pytest.mark.parametrize(
    "change, verdict, code",
    [
        ({"rmse": 0.56}, "worse", 1),  # lower is better, up beyond 0.05
        ({"rmse": 0.44}, "better", 0),  # an improvement never fails
        ({"rmse": 0.549}, "within", 0),
        ({"min_obstacle_distance": 0.049}, "worse", 1),  # higher is better, down beyond 0.01
        ({"min_obstacle_distance": 0.071}, "better", 0),
        ({"learned_gamma": 1600.0}, "changed", 0),  # no direction: reported, never failing
        ({"final_cost_std": 0.5}, "worse (not gated)", 0),
    ],
)
def test_a_verdict_follows_direction_and_tolerance(files, change, verdict, code):
    new, base = files
    result = lamic("compare", new(**change), base)
    assert result.exit_code == code
    assert _verdicts(result.stdout)[next(iter(change))] == verdict
    if code:
        assert next(iter(change)) in result.stderr


def test_a_tolerance_of_zero_accepts_only_equality():
    ref = Reference(1.0, 0.0, 5, "lower", 0.0, True)
    assert judge(1.0, ref) == "within"
    assert judge(math.nextafter(1.0, 2.0), ref) == "worse"
    assert judge(math.nextafter(1.0, 0.0), ref) == "better"


def test_a_missing_metric_fails_and_a_new_one_does_not(files, tmp_path):
    new, base = files
    path = tmp_path / "partial.json"
    path.write_text(json.dumps({"rmse": 0.5, "min_obstacle_distance": 0.06, "final_cost_std": 0.2, "extra": 1.0}))
    result = lamic("compare", str(path), base)
    assert result.exit_code == 1 and "learned_gamma" in result.stderr
    verdicts = _verdicts(result.stdout)
    assert verdicts["learned_gamma"] == "missing" and verdicts["extra"] == "new"


def test_several_runs_side_by_side_with_their_params(tmp_path):
    paths = []
    for i, horizon in enumerate((10, 10, 20)):
        path = tmp_path / f"m{i}.json"
        path.write_text(json.dumps({"metrics": {"rmse": 0.1 * (i + 1)}, "params": {"control": {"horizon": horizon, "pushes": 25}}}))
        paths.append(str(path))
    result = lamic("compare", *paths)
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["metric", *paths, "change"]
    assert lines[1].split() == ["rmse", "0.1", "0.2", "0.3", "+0.2"]
    params = lines[lines.index(next(line for line in lines if line.startswith("param"))) :]
    assert params[1].split() == ["control.horizon", "10", "10", "20"]  # only the key that differs
    assert not any("pushes" in line for line in params)


@pytest.mark.parametrize(
    "content",
    ["{not json", "[1, 2]", '{"rmse": "high"}', '{"rmse": NaN}', '{"rmse": true}', '{"rmse": 1' + "0" * 400 + "}"],
)
def test_unreadable_input_exits_2_with_one_line(files, tmp_path, content):
    _, base = files
    path = tmp_path / "bad.json"
    path.write_text(content)
    result = lamic("compare", str(path), base)
    assert result.exit_code == 2 and len(result.stderr.strip().splitlines()) == 1
    assert result.stderr.startswith(f"lamic: error: {path}")
    missing = lamic("compare", str(tmp_path / "nope.json"), base)
    assert missing.exit_code == 2 and "file not found" in missing.stderr


@pytest.mark.parametrize(
    "entry",
    [5, {"mean": 1.0}, {**_entry(1.0, 0.1, 0.2, "up")}, {**_entry(1.0, 0.1, -0.2, "lower")}, {**_entry(1.0, 0.1, 0.2, "lower"), "gated": 1}],
)
def test_a_malformed_baseline_exits_2_naming_the_metric(files, tmp_path, entry):
    new, _ = files
    path = tmp_path / "bad_baseline.json"
    path.write_text(json.dumps({"made": {}, "metrics": {"rmse": entry}}))
    result = lamic("compare", new(), str(path))
    assert result.exit_code == 2 and "metrics.rmse" in result.stderr and len(result.stderr.strip().splitlines()) == 1


# --- the baseline rule ----------------------------------------------------------------------------


def test_a_metric_that_does_not_move_with_the_seed_gets_a_tight_tolerance():
    built = baseline.build({s: {"procrustes_fajen": 0.644770123} for s in range(5)})["procrustes_fajen"]
    assert built["deterministic"] and built["std"] == 0.0 and built["n"] == 5
    assert built["tolerance"] < 1e-4 * 0.644770123 / 10  # a change in the 4th significant digit fails
    assert judge(0.6448, Reference(built["mean"], 0.0, 5, "lower", built["tolerance"], True)) == "worse"


def test_a_stochastic_metric_gets_a_prediction_interval_from_its_spread():
    costs = [1.0, 1.2, 0.9, 1.1, 1.3]  # an error (lower is better) with positive samples: log scale
    distances = [0.05, 0.05, 0.05, 0.05, 0.05]  # constant over the seeds, but its config is not
    samples = {s: {"final_cost_mean": c, "min_obstacle_distance": d} for s, (c, d) in enumerate(zip(costs, distances))}
    built = baseline.build(samples)
    k = float(scipy.stats.t.ppf(1 - baseline.ALPHA / 2, 4))  # 2 gated metrics, 5 seeds
    cost = built["final_cost_mean"]
    assert cost["scale"] == "log" and not cost["deterministic"] and cost["better"] == "lower"
    assert cost["mean"] == pytest.approx(np.mean(np.log(costs)), rel=1e-12)
    assert cost["tolerance"] == pytest.approx(k * np.std(np.log(costs), ddof=1) * math.sqrt(1.2), rel=1e-5)
    distance = built["min_obstacle_distance"]
    # no spread over five seeds is not trusted: the floor, 5 % of the mean, stands in for it
    assert distance["scale"] == "linear" and not distance["deterministic"]
    assert distance["tolerance"] == pytest.approx(k * baseline.FLOOR * 0.05 * math.sqrt(1.2), rel=1e-5)


def test_a_log_scale_metric_is_judged_by_factors():
    ref = Reference(math.log(0.01), 0.3, 5, "lower", math.log(2.0), True, "log")
    assert judge(0.019, ref) == "within" and judge(0.021, ref) == "worse"
    assert judge(0.0051, ref) == "within" and judge(0.0049, ref) == "better" and judge(0.0, ref) == "better"


@pytest.mark.parametrize(
    "metric, better",
    [("rmse", "lower"), ("procrustes_khatib", "lower"), ("min_obstacle_distance", "higher"), ("executed_clearance", "higher"),
     ("heldout_needy_safe_share", "higher"), ("saturated_share", "lower"), ("learned_gamma", "none"), ("mic_full_r_ratio", "none"),
     ("goal_error", "lower"), ("joint_limit_violations", "lower"), ("min_joint_limit_margin", "higher")],
)
def test_directions_by_name(metric, better):
    assert baseline.direction(metric) == better
