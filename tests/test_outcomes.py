"""Outcome tests (issue 12, Deliver 1): each fails if the science breaks, not only the plumbing.

* The toy's metrics against the stored baseline (reports/baseline/toy*.json, made by
  `lamic baseline`): every toy metric is deterministic, so its tolerance is the baseline's tight
  1e-9 + 1e-6 |mean| and any change of behaviour in the DMP, the fields or the metrics shows.
* A small arm run (learn-hyper at the tests' SMALL size, a few seconds) with a field known to
  avoid, asserting what must hold physically: clearance, convergence, joint limits, and minimal
  intervention under the position reading.

Thresholds come from the problem's scales (the 5 cm safety radius, the joints' travel, the
movement's peak speed, verdicts.MIC_RATIO / MIC_SHARE), never from what the run happens to give.
Measured on seed 0 (2026-12-14) beside each threshold.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from pipeline import verdicts
from pipeline.experiments.baseline import ABS, REL
from pipeline.experiments.compare import judge, read_baseline, read_metrics
from pipeline.config import load_config
from pipeline.robots import make_robot
from tests.conftest import REPO, SMALL, lamic, run_shipped

TOY = "configs/toy.yaml"  # its report.setups names toy_straight.yaml: one `run` makes both
TOY_RUNS = ("toy", "toy_straight")
ICUB = "configs/icub_transport.yaml"
# The seed-0 landscape optimum at the paper's sizes under the shipped tanh field map, (gamma,
# beta) = (6463, 2.15) (crkr.h5 landscape_gamma, landscape_beta; under the joint map it was (4030,
# 2.15)): its rollout passes 60 mm from the obstacle, clear of the 50 mm safety radius. Fixed here so that the
# physical checks do not hang on what a 10-trial learn-hyper happens to learn; control.track =
# configured makes the controller track train-cdmp's rollout under exactly this field.
AVOIDING_FIELD = (
    "--set", "train_cdmp.fields.fajen.gamma=6463", "--set", "train_cdmp.fields.fajen.beta=2.15",
    "--set", "control.track=configured",
)


# ---------------------------------------------------------------------------------------------
# 1. The toy against its baseline


@pytest.fixture(scope="module")
def toy_run(toy_done):
    return toy_done


@pytest.mark.parametrize("run", TOY_RUNS)
def test_the_toy_reproduces_every_baseline_metric_within_its_tight_tolerance(toy_run, run, monkeypatch):
    metrics = toy_run / "reports" / run / "metrics.json"
    baseline = REPO / "reports" / "baseline" / f"{run}.json"
    monkeypatch.chdir(toy_run)
    result = lamic("compare", str(metrics), str(baseline))
    assert result.exit_code == 0, result.stdout + result.stderr

    # compare exits 0 on "better" too; here nothing may move at all. The baseline must still be
    # the deterministic one, or its tolerance would not be the tight one this test relies on.
    table = json.loads(baseline.read_text(encoding="utf-8"))["metrics"]
    loose = [m for m, e in table.items()
             if not e["deterministic"] or e["tolerance"] > (ABS + REL * abs(e["mean"])) * (1 + 1e-12)]
    assert not loose, f"{run}: baseline tolerances are no longer the deterministic ones: {loose}"
    references, new = read_baseline(baseline), read_metrics(metrics)
    assert set(references) <= set(new), f"{run}: metrics missing: {sorted(set(references) - set(new))}"
    moved = {m: (new[m], ref.centre, ref.tolerance) for m, ref in references.items() if judge(new[m], ref) != "within"}
    assert not moved, f"{run}: metrics off their baseline (new, baseline, tolerance): {moved}"


# ---------------------------------------------------------------------------------------------
# 2. The arm: a small run with a field that avoids


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """The shipped iCub config at SMALL size under AVOIDING_FIELD, up to evaluate (no report)."""
    root = run_shipped(tmp_path_factory.mktemp("arm_outcome"), ICUB, *SMALL, *AVOIDING_FIELD, "--until", "evaluate")
    config = load_config(root / ICUB)
    runs = root / "runs" / "icub_transport"
    out = {"config": config, "robot": make_robot(config),
           "obstacle": np.asarray(config.obstacle.position, dtype=float), "safety": config.obstacle.safety_radius,
           "metrics": json.loads((root / "reports" / "icub_transport" / "metrics.json").read_text())["metrics"]}
    with h5py.File(runs / "cdmp.h5", "r") as f:
        for name in ("rollouts/none/x", "rollouts/fajen/x", "rollouts/none/q", "rollouts/fajen/q",
                     "rollouts/none/min_distance", "rollouts/fajen/min_distance", "reference/x"):
            out[f"cdmp/{name}"] = f[name][()]
    with h5py.File(runs / "control.h5", "r") as f:
        out["control/precision"] = f.attrs["precision"]
        for name in ("t", "x", "states", "reference", "position/spectral_radius",
                     "position/pushes/deviation_high", "position/pushes/deviation_low"):
            out[f"control/{name}"] = f[name][()]
    return out


def distance(path, obstacle):
    return float(np.min(np.linalg.norm(path - obstacle, axis=-1)))


def test_the_field_keeps_the_hand_clear_of_the_obstacle_in_the_cdmp_and_in_the_executed_motion(arm):
    obstacle, safety = arm["obstacle"], arm["safety"]
    without = distance(arm["cdmp/rollouts/none/x"], obstacle)  # measured 15.9 mm: the bare DMP hits it
    cdmp = distance(arm["cdmp/rollouts/fajen/x"], obstacle)  # about 60 mm at the paper's sizes
    executed = distance(arm["control/x"], obstacle)
    assert arm["cdmp/rollouts/none/min_distance"] == pytest.approx(without, abs=1e-12)
    assert arm["cdmp/rollouts/fajen/min_distance"] == pytest.approx(cdmp, abs=1e-12)
    # the field moves the hand away, and by enough: outside the safety radius, planned and executed
    assert cdmp > without and executed > without
    assert cdmp >= safety, f"the CDMP under the field passes {1e3 * cdmp:.1f} mm from the obstacle"
    assert executed >= safety, f"the executed hand passes {1e3 * executed:.1f} mm from the obstacle"
    # the executed path is the hand of the executed joints, and evaluate scores that path
    np.testing.assert_allclose(arm["robot"].fk(arm["control/states"][:, :7]), arm["control/x"], atol=1e-9)
    assert arm["metrics"]["min_obstacle_distance"] == pytest.approx(executed, abs=1e-12)
    assert arm["metrics"]["min_obstacle_distance_without_field"] == pytest.approx(without, abs=1e-12)


def test_the_executed_motion_converges_to_its_goal(arm):
    n = 7
    states, reference = arm["control/states"], arm["control/reference"]
    assert arm["control/precision"] == "position"  # the shipped executed reading
    # the reference is train-cdmp's rollout under the configured field (control.track=configured)
    np.testing.assert_array_equal(reference[:, :n], arm["cdmp/rollouts/fajen/q"])
    travel = np.linalg.norm(reference[-1, :n] - reference[0, :n])  # measured 1.50 rad
    joint_error = np.linalg.norm(states[-1, :n] - reference[-1, :n])  # measured 1.25 mrad
    assert joint_error < 0.01 * travel, f"final joint error {joint_error:.3g} rad of a {travel:.3g} rad travel"
    # at rest: the final joint speed below 2 % of the movement's peak speed (measured 8.4 mrad/s,
    # 0.7 % of 1.23 rad/s; the CDMP's own phase leaves about 1 % at t = tau)
    peak = np.linalg.norm(reference[:, n:], axis=1).max()
    speed = np.linalg.norm(states[-1, n:])
    assert speed < 0.02 * peak, f"final joint speed {speed:.3g} rad/s of a {peak:.3g} rad/s peak"
    # the hand ends where the demonstrations end: within 1 % of the hand's travel (3.5 mm)
    demonstrated = arm["cdmp/reference/x"]
    hand_travel = np.linalg.norm(demonstrated[-1] - demonstrated[0])  # measured 0.350 m
    for name, path in (("CDMP", arm["cdmp/rollouts/fajen/x"]), ("executed", arm["control/x"])):
        miss = np.linalg.norm(path[-1] - demonstrated[-1])  # measured 0.16 mm (CDMP), 0.13 mm (executed)
        assert miss < 0.01 * hand_travel, f"the {name} hand ends {1e3 * miss:.2f} mm from the demonstrated end"
    assert arm["metrics"]["goal_error"] == pytest.approx(np.linalg.norm(arm["control/x"][-1] - demonstrated[-1]), abs=1e-12)


def test_no_joint_leaves_its_urdf_limits(arm):
    limits = arm["robot"].limits
    assert arm["metrics"]["joint_limit_violations"] == 0
    for name, q in (("executed", arm["control/states"][:, :7]), ("CDMP none", arm["cdmp/rollouts/none/q"]),
                    ("CDMP fajen", arm["cdmp/rollouts/fajen/q"])):
        margin = np.minimum(q - limits.lower, limits.upper - q)
        assert margin.min() > 0, f"{name}: a joint leaves its limits by {-margin.min():.3g} rad"
        if name == "executed":  # measured 36 mrad
            assert arm["metrics"]["min_joint_limit_margin"] == pytest.approx(margin.min(), abs=1e-12)


def test_under_the_position_reading_pushes_along_high_variance_deviate_more_and_the_loop_is_stable(arm):
    high, low = arm["control/position/pushes/deviation_high"], arm["control/position/pushes/deviation_low"]
    assert high.shape == low.shape and high.size >= 25 and np.all(low > 0)
    ratio = float(np.median(high / low))  # measured 5.66
    share = float(np.mean(high > low))  # measured 1.0
    assert ratio > verdicts.MIC_RATIO, f"median deviation ratio high/low {ratio:.3g}"
    assert share >= verdicts.MIC_SHARE, f"share of instants where the high-variance push deviates more {share:.3g}"
    assert arm["metrics"]["mic_position_ratio"] == pytest.approx(ratio, rel=1e-12)
    radius = arm["control/position/spectral_radius"]  # measured max 0.941
    assert np.all(np.isfinite(radius)) and radius.max() <= 1.0, f"largest spectral radius {radius.max():.4g}"


# Not asserted: that learning lowers the greedy cost (crkr.h5 curves/greedy_cost). At the SMALL
# size (2 runs of 10 trials after 5 initial samples) it rises in both runs (4.89 -> 5.28 and
# 5.54 -> 5.78 on seed 0), so it does not hold robustly there.
