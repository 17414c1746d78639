"""Contracts of `lamic compare` and of the baseline rule (pipeline/experiments/compare.py, pipeline/experiments/baseline.py),
issue 12 class 4: verdicts at their exact tolerance boundary in every direction, which metrics fail,
booleans and other malformed values refused with exit 2 and one line, the direction patterns, and
the deterministic and stochastic tolerance rules at their own boundaries, the log scale of errors and
costs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import t as student_t

from pipeline.experiments import baseline, compare
from pipeline.store import Data, write_artifact
from pipeline.experiments.compare import Reference, Row, judge, read_baseline, read_metrics
from pipeline.errors import LamicError
from tests.conftest import lamic


def ref(mean=1.0, tolerance=0.25, better="lower", gated=True, std=0.1, n=5, scale="linear"):
    return Reference(mean, std, n, better, tolerance, gated, scale)


def entry(mean, tolerance, better, gated=True, std=0.0, n=5):
    return {"mean": mean, "std": std, "n": n, "better": better, "tolerance": tolerance, "gated": gated}


def write(path: Path, data) -> str:
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return str(path)


def baseline_file(tmp_path: Path, metrics: dict, **extra) -> str:
    return write(tmp_path / "baseline.json", {"made": {"configs": ["c.yaml"]}, "metrics": metrics, **extra})


def verdicts(stdout: str) -> dict[str, str]:
    lines = stdout.splitlines()
    end = next(i for i, line in enumerate(lines) if line.startswith("params"))
    return {line.split()[0]: line.split(None, 6)[6] for line in lines[1:end]}


# --- judge at the boundary ---------------------------------------------------------------------

UP, DOWN = math.nextafter(1.25, 2.0), math.nextafter(0.75, 0.0)  # one ulp beyond mean +- 0.25


@pytest.mark.parametrize(
    ("better", "new", "verdict"),
    [
        ("lower", 1.25, "within"), ("lower", 0.75, "within"), ("lower", UP, "worse"), ("lower", DOWN, "better"),
        ("higher", 1.25, "within"), ("higher", 0.75, "within"), ("higher", UP, "better"), ("higher", DOWN, "worse"),
        ("none", 1.25, "within"), ("none", 0.75, "within"), ("none", UP, "changed"), ("none", DOWN, "changed"),
        ("lower", 1.0, "within"), ("higher", 1.0, "within"), ("none", 1.0, "within"),
    ],
)
def test_a_verdict_at_and_one_ulp_beyond_the_tolerance(better, new, verdict):
    assert judge(new, ref(better=better)) == verdict


@pytest.mark.parametrize(
    ("better", "above", "below"), [("lower", "worse", "better"), ("higher", "better", "worse"), ("none", "changed", "changed")]
)
@pytest.mark.parametrize("mean", [1.0, -3.5, 0.0, 1e300])
def test_a_tolerance_of_exactly_zero_accepts_only_equality(better, above, below, mean):
    r = ref(mean=mean, tolerance=0.0, better=better)
    assert judge(mean, r) == "within"
    assert judge(math.nextafter(mean, math.inf), r) == above
    assert judge(math.nextafter(mean, -math.inf), r) == below


def test_a_negative_mean_is_judged_by_the_sign_of_the_change_not_of_the_value():
    r = ref(mean=-2.0, tolerance=0.5, better="lower")
    assert judge(-2.6, r) == "better" and judge(-1.4, r) == "worse" and judge(-2.5, r) == "within"


LOG2 = math.log(2.0)


@pytest.mark.parametrize(
    ("better", "new", "verdict"),
    [
        ("lower", 2.0, "within"), ("lower", 0.5, "within"), ("lower", math.nextafter(2.0, 3.0), "worse"),
        ("lower", math.nextafter(0.5, 0.0), "better"), ("lower", 0.0, "better"), ("lower", -1.0, "better"),
        ("higher", math.nextafter(2.0, 3.0), "better"), ("higher", 0.0, "worse"),
        ("none", math.nextafter(2.0, 3.0), "changed"), ("none", 0.0, "changed"), ("none", 1.0, "within"),
    ],
)
def test_on_a_log_scale_the_tolerance_is_a_factor_exact_at_its_boundary(better, new, verdict):
    r = ref(mean=0.0, tolerance=LOG2, better=better, scale="log")  # geometric mean 1, within a factor 2
    assert judge(new, r) == verdict


def test_a_log_reference_shows_its_geometric_mean_and_its_factor():
    r = ref(mean=math.log(4.0), tolerance=LOG2, scale="log")
    assert r.centre == 4.0 and r.offset(8.0) == pytest.approx(LOG2, abs=1e-15) and r.offset(0.0) == -math.inf
    row = Row("rmse", 5.0, r, "within")
    assert row.delta == 1.0 and row.delta_percent == 25.0  # of the geometric mean
    assert compare.format_rows([row]).splitlines()[1].split() == ["rmse", "5", "4", "+1", "+25.00", "×2", "within"]
    assert ref(mean=4.0).centre == 4.0 and ref(mean=4.0).offset(5.0) == 1.0


# --- which rows fail ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("verdict", "gated", "failed"),
    [("worse", True, True), ("worse", False, False), ("missing", True, True), ("missing", False, True),
     ("better", True, False), ("changed", True, False), ("within", True, False)],
)
def test_only_a_gated_worse_or_a_missing_metric_fails(verdict, gated, failed):
    assert Row("m", None if verdict == "missing" else 1.0, ref(gated=gated), verdict).failed is failed
    assert Row("m", 1.0, None, "new").failed is False


def test_delta_and_delta_percent():
    assert Row("m", 1.5, ref(mean=-2.0), "worse").delta == 3.5
    assert Row("m", 1.5, ref(mean=-2.0), "worse").delta_percent == 175.0  # of |mean|
    assert Row("m", 3.0, ref(mean=2.0), "worse").delta_percent == 50.0
    assert Row("m", 1.0, ref(mean=0.0), "worse").delta_percent is None
    assert Row("m", None, ref(), "missing").delta is None and Row("m", None, ref(), "missing").delta_percent is None
    assert Row("m", 1.0, None, "new").delta is None


def test_rows_follow_the_baseline_order_then_the_new_files(tmp_path):
    base = baseline_file(tmp_path, {"b": entry(1.0, 0.0, "lower"), "a": entry(1.0, 0.0, "higher"), "c": entry(1.0, 0.0, "none")})
    new = write(tmp_path / "new.json", {"metrics": {"z": 1.0, "c": 1.0, "a": 2.0, "y": 3.0}})
    rows = compare.compare(Path(new), Path(base))
    assert [(r.metric, r.verdict) for r in rows] == [("b", "missing"), ("a", "better"), ("c", "within"), ("z", "new"), ("y", "new")]
    assert [r.new for r in rows] == [None, 2.0, 1.0, 1.0, 3.0]


def test_compare_exits_1_naming_only_the_failing_metrics(tmp_path):
    base = baseline_file(tmp_path, {
        "rmse": entry(0.5, 0.25, "lower"), "min_obstacle_distance": entry(0.5, 0.25, "higher"),
        "final_cost_std": entry(0.5, 0.25, "lower", gated=False), "learned_gamma": entry(0.5, 0.25, "none"),
        "goal_error": entry(0.5, 0.25, "lower"),
    })
    new = write(tmp_path / "new.json", {"metrics": {"rmse": 0.75, "min_obstacle_distance": 0.2, "final_cost_std": 2.0,
                                                     "learned_gamma": 9.0, "extra": 1.0}})
    result = lamic("compare", new, base)
    assert result.exit_code == 1
    assert result.stderr.strip() == "lamic: 2 metric(s) worse than the baseline allows or missing: min_obstacle_distance, goal_error"
    assert verdicts(result.stdout) == {
        "rmse": "within", "min_obstacle_distance": "worse", "final_cost_std": "worse (not gated)",
        "learned_gamma": "changed", "goal_error": "missing", "extra": "new",
    }


def test_an_ungated_metric_is_marked_on_every_verdict_but_within_and_missing():
    rows = [Row("a", 2.0, ref(gated=False), v) for v in ("better", "worse", "changed", "within")] + [Row("b", None, ref(gated=False), "missing")]
    body = compare.format_rows(rows).splitlines()[1:]
    assert [line.split(None, 6)[-1] for line in body[:3]] == ["better (not gated)", "worse (not gated)", "changed (not gated)"]
    assert body[3].endswith("within") and body[4].endswith("missing")


def test_the_table_prints_each_number_in_its_format():
    line = compare.format_rows([Row("rmse", 1.5, ref(mean=2.0, tolerance=0.25), "better")]).splitlines()[1]
    assert line.split() == ["rmse", "1.5", "2", "-0.5", "-25.00", "0.25", "better"]
    line = compare.format_rows([Row("x", 1.0, None, "new")]).splitlines()[1]
    assert line.split() == ["x", "1", "-", "-", "-", "-", "new"]


def test_a_plain_metrics_file_as_baseline_shows_changes_and_fails_only_on_a_missing_metric(tmp_path):
    old = write(tmp_path / "old.json", {"rmse": 0.5, "goal_error": 0.1, "gone": 1.0})
    new = write(tmp_path / "new.json", {"rmse": 0.6, "goal_error": 0.1})
    assert read_baseline(Path(old)) == {k: Reference(v, 0.0, 1, "none", 0.0, False) for k, v in json.loads(Path(old).read_text()).items()}
    result = lamic("compare", new, old)
    assert verdicts(result.stdout) == {"rmse": "changed (not gated)", "goal_error": "within", "gone": "missing"}
    assert result.exit_code == 1 and result.stderr.strip().endswith("missing: gone")
    result = lamic("compare", new, write(tmp_path / "same.json", {"rmse": 0.5, "goal_error": 0.1}))
    assert result.exit_code == 0


def test_three_files_side_by_side_never_fail(tmp_path):
    a = write(tmp_path / "a.json", {"metrics": {"rmse": 1.0, "only_a": 2.0}})
    b = baseline_file(tmp_path, {"rmse": entry(1.5, 0.0, "lower")})
    c = write(tmp_path / "c.json", {"rmse": 4.0, "only_c": 1.0})
    result = lamic("compare", a, b, c)
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[1].split() == ["rmse", "1", "1.5", "4", "+3"]
    assert lines[2].split() == ["only_a", "2", "-", "-", "-"]
    assert lines[3].split() == ["only_c", "-", "-", "1", "-"]


def test_compare_needs_two_files():
    result = lamic("compare", "one.json")
    assert result.exit_code == 2 and result.stderr.strip() == "lamic: error: compare needs NEW BASELINE, or three or more metrics files"


# --- malformed input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ('{"metrics": {"rmse": true}}', "metric 'rmse' is 'True'; expected a finite number"),
        ('{"metrics": {"rmse": false}}', "metric 'rmse' is 'False'; expected a finite number"),
        ('{"rmse": false}', "metric 'rmse' is 'False'; expected a finite number"),
        ('{"metrics": {"rmse": null}}', "metric 'rmse' is 'None'; expected a finite number"),
        ('{"metrics": {"rmse": [1]}}', "metric 'rmse' is '[1]'; expected a finite number"),
        ('{"metrics": {"rmse": Infinity}}', "metric 'rmse' is inf; expected a finite number"),
        ('{"metrics": {"rmse": -Infinity}}', "metric 'rmse' is -inf; expected a finite number"),
        ('{"metrics": [1, 2]}', "'metrics' must be an object of name -> number"),
        ('{"metrics": 3}', "'metrics' must be an object of name -> number"),
        ('"rmse"', "expected a JSON object of metrics"),
        ("[" * 100000, "not a readable JSON file"),
        ('{"rmse": 1e400}', "metric 'rmse' is inf; expected a finite number"),
        ('{"rmse": 1' + "0" * 400 + "}", "metric 'rmse' is too large for a float"),
    ],
)
def test_a_malformed_metrics_file_exits_2_with_one_line(tmp_path, content, fragment):
    base = baseline_file(tmp_path, {"rmse": entry(1.0, 0.1, "lower")})
    bad = write(tmp_path / "bad.json", content)
    result = lamic("compare", bad, base)
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.strip() == f"lamic: error: {bad}: {fragment}" or (
        fragment == "not a readable JSON file" and result.stderr.startswith(f"lamic: error: {bad}: {fragment}")
    )
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_file_that_is_no_json_text_exits_2(tmp_path):
    base = baseline_file(tmp_path, {"rmse": entry(1.0, 0.1, "lower")})
    (tmp_path / "latin1.json").write_bytes(b'{"r\xe9": 1}')
    for bad in (tmp_path / "latin1.json", tmp_path):
        result = lamic("compare", str(bad), base)
        assert result.exit_code == 2 and result.stderr.startswith(f"lamic: error: {bad}: not a readable JSON file")
        assert len(result.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"n": True}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"n": 0}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"n": -3}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"n": 5.0}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"n": "5"}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"gated": 1}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"gated": "true"}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"gated": None}, "metrics.rmse: gated must be true or false and n a positive integer"),
        ({"mean": True}, "metrics.rmse.mean is 'True'; expected a finite number"),
        ({"std": False}, "metrics.rmse.std is 'False'; expected a finite number"),
        ({"tolerance": True}, "metrics.rmse.tolerance is 'True'; expected a finite number"),
        ({"tolerance": "0.1"}, "metrics.rmse.tolerance is '0.1'; expected a finite number"),
        ({"std": -1e-300}, "metrics.rmse: std and tolerance must be >= 0"),
        ({"tolerance": -1e-300}, "metrics.rmse: std and tolerance must be >= 0"),
        ({"better": "up"}, "metrics.rmse.better is 'up'; expected one of lower, higher, none"),
        ({"better": None}, "metrics.rmse.better is None; expected one of lower, higher, none"),
        ({"scale": "exp"}, "metrics.rmse.scale is 'exp'; expected one of linear, log"),
        ({"scale": True}, "metrics.rmse.scale is True; expected one of linear, log"),
        ({"scale": None}, "metrics.rmse.scale is None; expected one of linear, log"),
    ],
)
def test_a_malformed_baseline_entry_exits_2_naming_the_field(tmp_path, change, fragment):
    base = baseline_file(tmp_path, {"rmse": {**entry(1.0, 0.1, "lower", std=0.01), **change}})
    new = write(tmp_path / "new.json", {"rmse": 1.0})
    result = lamic("compare", new, base)
    assert result.exit_code == 2
    assert result.stderr.strip() == f"lamic: error: {base}: {fragment}"


@pytest.mark.parametrize("key", ["mean", "std", "n", "better", "tolerance", "gated"])
def test_a_baseline_entry_missing_a_field_names_it(tmp_path, key):
    item = entry(1.0, 0.1, "lower")
    del item[key]
    base = baseline_file(tmp_path, {"rmse": item})
    with pytest.raises(LamicError) as err:
        read_baseline(Path(base))
    assert str(err.value) == f"{base}: metrics.rmse: missing {key!r}"


def test_zero_std_and_tolerance_are_valid_n_of_one_too_and_the_scale_defaults_to_linear(tmp_path):
    base = baseline_file(tmp_path, {"rmse": entry(1.0, 0.0, "lower", std=0.0, n=1), "cost": {**entry(0.0, 0.5, "lower"), "scale": "log"}})
    assert read_baseline(Path(base)) == {"rmse": Reference(1.0, 0.0, 1, "lower", 0.0, True, "linear"),
                                         "cost": Reference(0.0, 0.0, 5, "lower", 0.5, True, "log")}


def test_a_file_is_a_baseline_only_with_made_and_an_object_of_metrics(tmp_path):
    assert compare.is_baseline({"made": {}, "metrics": {}})
    assert not compare.is_baseline({"metrics": {}})
    assert not compare.is_baseline({"made": {}, "metrics": [1]})
    path = tmp_path / "m.json"
    assert read_metrics(path, {"metrics": {"a": 1, "b": 2.5}, "verdicts": ["x"], "flags": []}) == {"a": 1.0, "b": 2.5}
    assert read_metrics(path, {"a": 1}) == {"a": 1.0} and isinstance(read_metrics(path, {"a": 1})["a"], float)
    # a baseline without "made" is read as a metrics file, whose values must be numbers
    with pytest.raises(LamicError, match="metric 'rmse' is"):
        read_baseline(path, {"metrics": {"rmse": entry(1.0, 0.1, "lower")}})


# --- params ------------------------------------------------------------------------------------


def test_params_come_from_the_file_or_from_the_runs_artifacts(tmp_path):
    for run, kp in (("a", 400.0), ("b", 500.0)):
        write_artifact(tmp_path / "runs" / run / "cdmp.h5", stage="train-cdmp", config={"train_cdmp": {"kp": kp, "dt": 0.001}},
                       inputs={}, seed=0, datasets={"x": Data(np.zeros(2), "m")})
        (tmp_path / "reports" / run).mkdir(parents=True)
        write(tmp_path / "reports" / run / "metrics.json", {"metrics": {"rmse": 1.0}})
    a, b = tmp_path / "reports" / "a" / "metrics.json", tmp_path / "reports" / "b" / "metrics.json"
    assert compare.params(a) == {"train_cdmp.kp": 400.0, "train_cdmp.dt": 0.001}
    lines = compare.params_diff([a, b]).splitlines()
    assert lines[1].split() == ["train_cdmp.kp", "400.0", "500.0"] and len(lines) == 2
    assert compare.params_diff([a, a]) == "params: no difference"
    beside = Path(write(tmp_path / "reports" / "a" / "other.json", {"rmse": 1.0}))
    assert compare.params(beside) is None  # only a run's metrics.json stands for its run
    loose = Path(write(tmp_path / "loose.json", {"rmse": 1.0}))
    assert compare.params(loose) is None
    assert compare.params_diff([a, loose]) == f"params: not found for {loose}"
    own = Path(write(tmp_path / "own.json", {"metrics": {}, "params": {"train_cdmp": {"kp": 400.0}, "x": {"y": {"z": 1}}}}))
    assert compare.params(own) == {"train_cdmp.kp": 400.0, "x.y.z": 1}
    lines = compare.params_diff([a, own]).splitlines()
    assert [line.split() for line in lines[1:]] == [["train_cdmp.dt", "0.001", '"-"'], ["x.y.z", '"-"', "1"]]


# --- directions --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("metric", "better"),
    [
        # the first pattern wins
        ("min_obstacle_distance_without_field", "none"), ("learned_gamma", "none"), ("learned_beta", "none"),
        ("saturated_share", "lower"), ("heldout_saturated", "lower"),
        ("mic_full_r_ratio", "none"), ("landscape_best_cost", "none"),
        ("min_obstacle_distance", "higher"), ("executed_clearance", "higher"), ("min_joint_limit_margin", "higher"),
        ("heldout_safe_share", "higher"), ("khatib_fajen_ratio", "higher"), ("push_spearman", "higher"),
        ("mic_full_spectral_radius", "lower"), ("procrustes_fajen", "lower"), ("rmse", "lower"), ("goal_error", "lower"),
        ("final_cost_mean", "lower"), ("regret", "lower"), ("joint_limit_violations", "lower"),
        ("duration", "none"), ("", "none"),
        # the anchors matter
        ("learned_gamma_error", "lower"), ("my_learned_gamma", "none"),
        ("final_landscape_cost", "lower"), ("mic_r_ratio_error", "lower"),
        ("a_ratio_rmse", "lower"), ("a_share_cost", "lower"), ("a_spearman_error", "lower"),
        ("x_mic_full_spectral_radius", "none"), ("min_obstacle_distance_without_field_error", "higher"),
        ("ratio", "none"), ("share", "none"),
        ("mic_full_unstable_steps", "none"), ("unstable_steps_error", "lower"), ("cdmp_min_distance", "higher"),
    ],
)
def test_a_metrics_direction_by_name(metric, better):
    assert baseline.direction(metric) == better


# --- the baseline rule -------------------------------------------------------------------------

# Two seeds whose spread is exactly DETERMINISTIC of their mean's magnitude (found by search).
EDGE_A, EDGE_B = 0.9313225741498172, 0.9313225750811398


def _t(gated: int, n: int) -> float:
    return float(student_t.ppf(1 - baseline.ALPHA / gated, n - 1))


def test_a_spread_of_exactly_the_deterministic_share_is_deterministic_and_one_ulp_more_is_not():
    v = np.array([EDGE_A, EDGE_B])
    assert np.ptp(v) == baseline.DETERMINISTIC * abs(v.mean())  # the boundary itself
    at = baseline.build({0: {"m": EDGE_A}, 1: {"m": EDGE_B}})["m"]
    assert at["deterministic"] is True and at["k"] is None and at["scale"] == "linear"
    assert at["tolerance"] == baseline.ABS + baseline.REL * abs(float(v.mean()))
    beyond = baseline.build({0: {"m": EDGE_A}, 1: {"m": math.nextafter(EDGE_B, 2.0)}})["m"]
    assert beyond["deterministic"] is False and beyond["k"] == _t(1, 2)  # no gated metric: M counts as 1


def test_a_deterministic_tolerance_is_abs_plus_rel_of_the_magnitude():
    built = baseline.build({s: {"goal_error": -2.0, "rmse": 0.0, "learned_gamma": 5.0} for s in range(3)})
    assert built["goal_error"] == {
        "mean": -2.0, "std": 0.0, "n": 3, "better": "lower", "scale": "linear", "deterministic": True, "gated": True,
        "tolerance": 1e-9 + 1e-6 * 2.0, "k": None,
    }
    assert built["rmse"]["deterministic"] is True and built["rmse"]["tolerance"] == 1e-9  # a zero metric
    assert built["learned_gamma"]["gated"] is False  # no direction: never gated


def test_a_single_seed_gives_deterministic_metrics():
    built = baseline.build({7: {"rmse": 0.5}})["rmse"]
    assert (built["n"], built["std"], built["deterministic"], built["scale"], built["tolerance"]) == (1, 0.0, True, "linear", 1e-9 + 0.5e-6)


def test_one_moving_metric_makes_the_whole_file_stochastic():
    built = baseline.build({s: {"min_obstacle_distance": 0.06 + 0.001 * s, "goal_error": 0.01} for s in range(5)})
    assert [built[m]["deterministic"] for m in built] == [False, False]
    # a constant metric of a moving file gets the floor, on the log scale for a positive error
    assert built["goal_error"]["scale"] == "log" and built["goal_error"]["std"] == 0.0
    k = _t(2, 5)
    assert built["goal_error"]["tolerance"] == pytest.approx(
        k * baseline.FLOOR * math.sqrt(1.2) + 1e-6 * abs(math.log(0.01)) + 1e-9, rel=1e-14, abs=0)


def test_a_stochastic_tolerance_is_the_bonferroni_prediction_interval_over_the_gated_metrics():
    values = np.array([1.0, 1.2, 0.9, 1.1, 1.3])
    samples = {s: {"final_cost_mean": v, "min_obstacle_distance": 0.05 * v, "clearance_flat": 0.05 + 1e-4 * v,
                   "learned_gamma": 100.0 * v, "final_cost_std": v}
               for s, v in enumerate(values.tolist())}
    built = baseline.build(samples)
    # gated: final_cost_mean, min_obstacle_distance, clearance_flat; learned_gamma has no direction
    # and final_cost_std is UNGATED
    k = _t(3, 5)
    assert [built[m]["gated"] for m in samples[0]] == [True, True, True, False, False]
    assert all(built[m]["k"] == k for m in samples[0])
    cost = built["final_cost_mean"]  # lower is better, all positive: log scale
    logs = np.log(values)
    assert cost["scale"] == "log" and cost["mean"] == float(logs.mean()) and cost["std"] == float(logs.std(ddof=1))
    assert cost["std"] > baseline.FLOOR
    assert cost["tolerance"] == pytest.approx(k * cost["std"] * math.sqrt(1.2) + 1e-6 * abs(cost["mean"]) + 1e-9, rel=1e-14, abs=0)
    dist = built["min_obstacle_distance"]  # higher is better: linear, its spread above the floor
    assert dist["scale"] == "linear" and dist["std"] > baseline.FLOOR * dist["mean"]
    assert dist["tolerance"] == pytest.approx(k * dist["std"] * math.sqrt(1.2) + 1e-6 * dist["mean"] + 1e-9, rel=1e-14, abs=0)
    flat = built["clearance_flat"]  # a spread below FLOOR |mean|: the floor stands in for it
    assert flat["std"] < baseline.FLOOR * flat["mean"]
    assert flat["tolerance"] == pytest.approx(k * baseline.FLOOR * flat["mean"] * math.sqrt(1.2) + 1e-6 * flat["mean"] + 1e-9, rel=1e-14, abs=0)
    assert built["final_cost_std"]["scale"] == "log" and built["final_cost_std"]["gated"] is False
    assert built["learned_gamma"]["scale"] == "linear"


def test_an_error_with_a_zero_sample_stays_linear():
    built = baseline.build({s: {"goal_error": v, "rmse": 1.0 + v} for s, v in enumerate([0.0, 0.1, 0.2])})
    assert built["goal_error"]["scale"] == "linear" and built["rmse"]["scale"] == "log"


def test_every_seed_that_built_a_baseline_is_within_it():
    rng = np.random.default_rng(5)
    samples = {s: {"rmse": float(rng.lognormal(0.0, 0.3)), "min_obstacle_distance": float(rng.normal(0.06, 0.005)), "procrustes": 0.64}
               for s in range(5)}
    built = baseline.build(samples)
    for seed, metrics in samples.items():
        for name, value in metrics.items():
            b = built[name]
            r = Reference(b["mean"], b["std"], b["n"], b["better"], b["tolerance"], b["gated"], b["scale"])
            assert judge(value, r) == "within", (seed, name)


def test_seeds_with_other_metrics_are_refused():
    with pytest.raises(ValueError, match="seed 1 has other metrics than seed 0"):
        baseline.build({0: {"rmse": 1.0}, 1: {"rmse": 1.0, "extra": 2.0}})
    with pytest.raises(ValueError, match="seed 2 has other metrics than seed 0"):
        baseline.build({2: {"goal_error": 1.0}, 0: {"rmse": 1.0}})


def test_the_rule_text_states_the_rule_as_applied():
    fixed = baseline.build({s: {"rmse": 1.0} for s in range(3)})
    assert baseline.rule_text(fixed) == (
        "deterministic (no metric moves over the seeds): tolerance 1e-09 + 1e-06 |mean|; "
        "only a gated metric worse beyond its tolerance, or a missing one, fails"
    )
    moving = baseline.build({s: {"rmse": 1.0 + s, "goal_error": 2.0 + s, "learned_gamma": 1.0} for s in range(5)})
    assert baseline.rule_text(moving) == (
        "by the spread over 5 seeds: k max(std, 0.05 |mean|) sqrt(1 + 1/n), with k = t(1 - 0.05/2, 4) = 2.78; "
        "errors and costs with positive samples on a log scale; "
        "only a gated metric worse beyond its tolerance, or a missing one, fails"
    )


def test_a_baseline_document_reads_back_as_the_references_it_built(tmp_path):
    samples = {s: {"rmse": 1.0 + 0.1 * s, "learned_gamma": 1000.0, "goal_error": 0.01} for s in (4, 0, 2)}
    doc = baseline.document(samples, ["configs/x.yaml"], {"control": {"horizon": 10}}, "abc123")
    assert doc["made"]["seeds"] == [0, 2, 4] and doc["made"]["configs"] == ["configs/x.yaml"]
    assert set(doc["made"]["machine"]) == {"cpu", "blas", "python", "numpy"}
    assert "t(1 - 0.05/2, 2)" in doc["rule"]  # rmse and goal_error are gated, learned_gamma is not
    assert doc["params"] == {"control": {"horizon": 10}}
    path = Path(write(tmp_path / "b.json", doc))
    refs = read_baseline(path)
    assert list(refs) == ["rmse", "learned_gamma", "goal_error"]
    for name, r in refs.items():
        b = doc["metrics"][name]
        assert r == Reference(b["mean"], b["std"], 3, b["better"], b["tolerance"], b["gated"], b["scale"])
    assert (refs["rmse"].scale, refs["learned_gamma"].scale, refs["learned_gamma"].gated) == ("log", "linear", False)
    assert compare.params(path) == {"control.horizon": 10}
    for seed, metrics in samples.items():  # each seed's own metrics pass the file
        new = Path(write(tmp_path / f"m{seed}.json", {"metrics": metrics}))
        assert [r.verdict for r in compare.compare(new, path)] == ["within"] * 3
