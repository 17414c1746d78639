"""The CI gate has both powers (`make gate`, not part of `make test`): a run of the shipped configs
under a seed outside the baseline's seeds passes `lamic compare`, and each planted regression
fails it on a gated metric. The arm runs at the paper's sizes, as the baseline was made."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO, lamic, run_shipped

from pipeline.core import cdmp
from pipeline.stages.arm import rollout_evaluator, train_cdmp

pytestmark = pytest.mark.gate

ARM, TOY = "configs/icub_transport.yaml", "configs/toy.yaml"
OUTSIDE_SEED = 10  # the first seed after the baseline's 0-9, fixed before any run


def _arm(root, *sets: str):
    run_shipped(root, ARM, "--until", "evaluate", "--set", "report.seeds=[]", *sets)
    return root / "reports" / "icub_transport" / "metrics.json"


def _compare(metrics, name: str):
    result = lamic("compare", str(metrics), str(REPO / "reports" / "baseline" / f"{name}.json"))
    print(f"\n$ lamic compare {metrics.relative_to(metrics.parents[2])} reports/baseline/{name}.json")
    print(result.stdout + result.stderr)  # the gate's evidence in the CI log (make gate runs with -s)
    return result


def _gated_failures(result, name: str) -> list[str]:
    """The metrics compare named as failing; each must be gated in the baseline."""
    assert result.exit_code == 1, result.stdout
    named = result.stderr.rsplit(": ", 1)[1].strip().split(", ")
    table = json.loads((REPO / "reports" / "baseline" / f"{name}.json").read_text())["metrics"]
    assert all(table[m]["gated"] for m in named)
    return named


def test_the_arm_under_an_unseen_seed_passes(tmp_path):
    result = _compare(_arm(tmp_path, "--set", f"run.seed={OUTSIDE_SEED}"), "icub_transport")
    assert result.exit_code == 0, result.stdout + result.stderr


def test_a_flipped_fajen_steering_sense_fails(tmp_path, monkeypatch):
    # Every arm rollout under the Fajen field (train-cdmp's reference path, learn-hyper's compiled
    # one) is a function of core.cdmp.scene_rollouts, linear in gamma: a negative gamma flips the
    # field's sense in both. Planted where the stages took the name.
    original = cdmp.scene_rollouts

    def flipped(*args, **kwargs):
        rollouts = original(*args, **kwargs)
        return lambda centres, rates, radii, gamma, beta: rollouts(centres, rates, radii, -np.asarray(gamma), beta)

    for stage in (train_cdmp, rollout_evaluator):
        monkeypatch.setattr(stage, "scene_rollouts", flipped)
    assert _gated_failures(_compare(_arm(tmp_path), "icub_transport"), "icub_transport")


def test_a_control_weight_a_hundred_times_larger_fails(tmp_path):
    from pipeline.config import load_config

    control = load_config(REPO / ARM).control
    reading = control.precision
    weight = getattr(control, reading).control_weight
    metrics = _arm(tmp_path, "--set", f"control.{reading}.control_weight={100 * weight!r}")
    assert _gated_failures(_compare(metrics, "icub_transport"), "icub_transport")


def test_a_cdmp_with_five_basis_functions_fails(tmp_path):
    assert _gated_failures(_compare(_arm(tmp_path, "--set", "train_cdmp.n_basis=5"), "icub_transport"), "icub_transport")


def test_the_toy_passes_and_a_change_in_its_fourth_digit_fails(tmp_path):
    run_shipped(tmp_path, TOY, "--set", "report.setups=[]")
    metrics = tmp_path / "reports" / "toy" / "metrics.json"
    assert _compare(metrics, "toy").exit_code == 0
    data = json.loads(metrics.read_text())
    value = data["metrics"]["procrustes_fajen"]
    data["metrics"]["procrustes_fajen"] = float(f"{value:.4g}") + 10 ** (int(f"{value:e}".split("e")[1]) - 3)
    metrics.write_text(json.dumps(data))
    assert _gated_failures(_compare(metrics, "toy"), "toy") == ["procrustes_fajen"]
