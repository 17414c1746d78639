"""Stage learn-hyper at a test's size: the landscape, regret, held-out split, saturation and verdicts
stored in crkr.h5 agree with one another."""

from __future__ import annotations

import json
import os
import shutil

import h5py
import numpy as np
import pytest

from pipeline.core import landscape as land
from pipeline.verdicts import HOLDS, REGRET, UNDECIDED, from_json
from tests.conftest import REPO, SMALL, lamic

ICUB = "configs/icub_transport.yaml"
SAFETY, PENALTY = 0.05, 20.0  # the shipped obstacle.safety_radius and learn_hyper.penalty


@pytest.fixture(scope="module")
def crkr(tmp_path_factory):
    root = tmp_path_factory.mktemp("lh")
    (root / "configs").mkdir()
    shutil.copy(REPO / ICUB, root / ICUB)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        result = lamic("run", "--config", ICUB, "--quiet", "--until", "learn-hyper", *SMALL, "--set", "learn_hyper.heldout=12")
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.stderr
    with h5py.File(root / "runs" / "icub_transport" / "crkr.h5", "r") as f:
        data = {}
        f.visititems(lambda name, obj: data.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        attrs = dict(f.attrs)
    with h5py.File(root / "runs" / "icub_transport" / "cdmp.h5", "r") as f:
        attrs["test_tau"] = float(f.attrs["tau"])
    return data, attrs


def test_the_landscape_is_a_log_grid_and_rescoring_it_reproduces_its_cost(crkr):
    data, attrs = crkr
    gamma, beta, cost = data["landscape/gamma"], data["landscape/beta"], data["landscape/cost"]
    assert gamma.shape == beta.shape == (6,) and cost.shape == (6, 6)
    np.testing.assert_allclose(np.diff(np.log(gamma)), np.diff(np.log(gamma))[0])
    assert (gamma[0], gamma[-1], beta[0], beta[-1]) == pytest.approx((300.0, 30000.0, 0.5, 10.0))
    rescored = land.cost(data["landscape/procrustes"], data["landscape/min_distance"], safety=SAFETY,
                         margin=attrs["margin"], penalty=PENALTY, saturated=data["landscape/saturated"] > 0)
    np.testing.assert_array_equal(rescored, cost)
    assert attrs["landscape_cost"] == cost.min()
    i, j = np.unravel_index(np.argmin(cost), cost.shape)
    assert (attrs["landscape_gamma"], attrs["landscape_beta"]) == (gamma[i], beta[j])
    valley = data["landscape/valley"] > 0
    np.testing.assert_array_equal(valley, cost <= 1.1 * cost.min())
    assert attrs["valley_gamma_min"] == gamma[np.nonzero(valley)[0]].min()
    at_margin = list(data["landscape/margin/margin"]).index(attrs["margin"])
    assert data["landscape/margin/cost"][at_margin] == attrs["landscape_cost"]


def test_trial_costs_are_the_documented_cost_and_the_saturated_share_is_theirs(crkr):
    data, attrs = crkr
    sat = data["trials/saturated"] > 0
    np.testing.assert_array_equal(sat, land.saturated(data["trials/peak_coupling"], dt=0.04, tau=attrs["test_tau"]))
    np.testing.assert_allclose(
        land.cost(data["trials/procrustes"], data["trials/min_distance"], safety=SAFETY, margin=attrs["margin"],
                  penalty=PENALTY, saturated=sat),
        data["trials/cost"], rtol=0, atol=0)
    assert attrs["saturated_share"] == pytest.approx(sat.mean())
    assert "xi-space coupling" in attrs["saturated_rule"]


def test_regret_is_against_the_optimum(crkr):
    data, attrs = crkr
    best = attrs["optimum_cost"]
    assert best == min(attrs["landscape_cost"], attrs["landscape_refined_cost"])
    np.testing.assert_allclose(data["greedy/regret"], (data["greedy/cost"] - best) / best)
    assert attrs["regret_median"] == pytest.approx(np.median(data["greedy/regret"]))


def test_heldout_obstacles_are_split_by_the_path_without_a_field(crkr):
    data, attrs = crkr
    needy = data["heldout/needy"] > 0
    np.testing.assert_array_equal(needy, data["heldout/none_distance"] < SAFETY)
    assert attrs["heldout_needy"] == needy.sum()
    safe = data["heldout/min_distance"] >= SAFETY
    fixed_safe = data["heldout/fixed_min_distance"] >= SAFETY
    if needy.any():
        assert attrs["heldout_needy_safe_share"] == pytest.approx(safe[:, needy].mean())
        assert attrs["fixed_needy_safe_share"] == pytest.approx(fixed_safe[needy].mean())
    else:
        assert np.isnan(attrs["heldout_needy_safe_share"])
    assert attrs["heldout_safe_share"] == pytest.approx(safe.mean())


def test_the_verdict_rows_are_stored_and_agree_with_the_numbers(crkr):
    data, attrs = crkr
    rows = [from_json(r) for r in json.loads(attrs["verdicts"])]
    assert len(rows) == 10 and sorted({r.variant for r in rows}) == ["cost", "reward"]
    by_claim = {r.claim: r for r in rows if r.variant == attrs["weights"]}
    assert len(by_claim) == 5
    regret_row = by_claim["the learned policy reaches the landscape's optimum"]
    assert regret_row.value == pytest.approx(np.median(data["greedy/regret"])) and regret_row.threshold == REGRET
    assert regret_row.verdict == (HOLDS if regret_row.value <= REGRET else "fails")
    share = by_claim["the learned policy avoids held-out obstacles that need avoiding"]
    if attrs["heldout_needy"] == 0:
        assert share.verdict == UNDECIDED
    for r in rows:
        assert r.verdict in ("holds", "fails", "undecided") and r.n >= 0


def test_the_learning_figures_render(crkr):
    from pipeline.report.learning import fig_landscape, figure8

    data, attrs = crkr
    png = fig_landscape(data["landscape/gamma"], data["landscape/beta"], data["landscape/cost"], data["landscape/valley"],
                        data["landscape/min_distance"], data["landscape/saturated"],
                        (attrs["landscape_gamma"], attrs["landscape_beta"]),
                        np.stack([data["greedy/gamma"], data["greedy/beta"]], axis=1), (1260.0, 3.2), SAFETY, attrs["margin"], 60)
    assert png.startswith(b"\x89PNG")
    initial = int(data["trials/initial"].sum())
    png = figure8(data["trials/cost"][:, initial:], data["curves/greedy_trial"], data["curves/greedy_cost"], attrs["optimum_cost"], 60)
    assert png.startswith(b"\x89PNG")


def test_the_median_run_is_stored_once_and_is_the_one_the_metrics_and_the_verdict_name(crkr):
    data, attrs = crkr
    cost = data["greedy/cost"]
    run = attrs["median_run"]
    assert isinstance(run, (int, np.integer)) and run == int(np.argsort(cost)[cost.shape[0] // 2])
    distance = float(data["greedy/min_distance"][run])
    assert json.loads(attrs["metrics"])["greedy_min_distance"] == [distance, "m"]
    rows = {r.claim: r for r in (from_json(r) for r in json.loads(attrs["verdicts"])) if r.variant == attrs["weights"]}
    assert rows["the learned policy's CDMP rollout keeps the safety radius at the paper's obstacle"].value == distance


def test_the_greedy_paths_stored_are_the_rollouts_their_scores_were_taken_of(crkr):
    data, attrs = crkr
    obstacle = np.asarray(json.loads(attrs["config"])["obstacle"]["position"], dtype=float)
    x = data["greedy/x"]
    assert x.shape[0] == data["greedy/q"].shape[0] == data["greedy/qd"].shape[0] == data["greedy/cost"].shape[0]
    np.testing.assert_array_equal(np.min(np.linalg.norm(x - obstacle, axis=2), axis=1), data["greedy/min_distance"])


def test_both_weightings_learn_from_the_same_draws_and_the_executed_one_fills_the_top_level(crkr):
    data, attrs = crkr
    by_weights = json.loads(attrs["by_weights"])
    assert sorted(by_weights) == ["cost", "reward"] and attrs["weights"] in by_weights
    mine = f"weights/{attrs['weights']}"
    for key in ("greedy/action", "greedy/cost", "greedy/regret", "greedy/q", "heldout/min_distance"):
        np.testing.assert_array_equal(data[f"{mine}/{key}"], data[key])
    # the same draws: the initial samples are scored alike, so the first greedy probe differs only
    # by the weights the initial samples got, and the held-out obstacles are the same
    other = f"weights/{'cost' if attrs['weights'] == 'reward' else 'reward'}"
    assert data[f"{other}/heldout/min_distance"].shape == data["heldout/min_distance"].shape
    assert not np.array_equal(data[f"{other}/greedy/action"], data["greedy/action"])
    metrics = json.loads(attrs["metrics"])
    for w, summary in by_weights.items():
        np.testing.assert_allclose(summary["regret_median"], np.median(data[f"weights/{w}/greedy/regret"]))
        assert metrics[f"crkr_{w}_regret_median"] == [summary["regret_median"], "1"]
        cost = data[f"weights/{w}/greedy/cost"]
        assert summary["median_run"] == int(np.argsort(cost)[cost.shape[0] // 2])


def test_the_landscape_is_surveyed_under_both_field_maps(crkr):
    data, attrs = crkr
    metrics = json.loads(attrs["metrics"])
    np.testing.assert_array_equal(data[f"landscape/maps/{attrs['field_map']}/cost"], data["landscape/cost"])
    for m in ("joint", "tanh"):
        d, flung = data[f"landscape/maps/{m}/min_distance"], data[f"landscape/maps/{m}/saturated"] > 0
        assert metrics[f"landscape_{m}_safe_cells"] == [int(np.sum((d >= SAFETY) & ~flung)), "1"]
    # the maps differ: the same grid, another way into tanh space
    assert not np.array_equal(data["landscape/maps/joint/min_distance"], data["landscape/maps/tanh/min_distance"])
