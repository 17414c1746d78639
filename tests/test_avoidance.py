"""Issue 22's pieces that are pure numerics: where a path passes an obstacle (core.approach), the
CrKR components and read-outs of core.learning, and the acceptance over seeds (verdicts.avoidance)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import approach, learning
from pipeline.core.crkr import Crkr
from pipeline.experiments import seeds as seeds_page
from pipeline.verdicts import FAILS, HOLDS
from pipeline.verdicts.avoidance import acceptance_rows


def planar_arm(q: np.ndarray):
    """Two unit links in the x-y plane from the origin: x (B, 3), J (B, 3, 2); reach 2."""
    a, b = q[:, 0], q[:, 0] + q[:, 1]
    x = np.stack([np.cos(a) + np.cos(b), np.sin(a) + np.sin(b), np.zeros_like(a)], axis=1)
    jac = np.zeros((len(q), 3, 2))
    jac[:, 0, 0], jac[:, 0, 1] = -np.sin(a) - np.sin(b), -np.sin(b)
    jac[:, 1, 0], jac[:, 1, 1] = np.cos(a) + np.cos(b), np.cos(b)
    return x, jac


def test_the_reach_is_found_from_below_and_close():
    lower, upper = np.array([-np.pi, -np.pi]), np.array([np.pi, np.pi])
    found = approach.reach(planar_arm, lower, upper, np.zeros(3), np.random.default_rng(0), samples=64)
    assert 2.0 - 1e-4 < found <= 2.0
    # a folded elbow (|q2| >= 2 rad) cannot stretch: the reach is 2 cos(1) there
    folded = approach.reach(planar_arm, np.array([-np.pi, 2.0]), np.array([np.pi, np.pi]), np.zeros(3), np.random.default_rng(0))
    assert folded == pytest.approx(2 * np.cos(1.0), abs=1e-6)


def test_a_passage_names_the_larger_part_of_the_steering_first():
    t = np.linspace(0.0, 1.0, 101)
    free = np.stack([t, np.full_like(t, 0.5), np.zeros_like(t)], axis=1)  # along x, 0.5 m out from the shoulder in y
    bump = np.exp(-((t - 0.5) / 0.1) ** 2)
    shoulder, obstacle = np.zeros(3), np.array([0.5, 0.5, 0.0])
    below_in = free + np.stack([0 * t, -0.02 * bump, -0.06 * bump], axis=1)
    p = approach.passage(free, below_in, obstacle, shoulder, reach=0.8)
    assert p.side == "below, inside" and p.step == 50
    assert p.vertical == pytest.approx(-0.06) and p.radial == pytest.approx(-0.02 / np.sqrt(2))  # outward is (1, 1, 0) / sqrt 2
    assert p.reach_margin == pytest.approx(0.8 - np.linalg.norm(below_in[50]))
    out_up = free + np.stack([0 * t, 0.05 * bump, 0.01 * bump], axis=1)
    assert approach.passage(free, out_up, obstacle, shoulder, reach=0.8).side == "outside, above"


def _settings(**changes) -> learning.Settings:
    base = dict(runs=2, initial=6, trials=20, heldout=4, probe_every=5, exploration=0.3, bandwidth=0.1, ridge=0.5,
                centre=np.zeros(2), region=np.ones(2), low=np.log([1.0, 0.5]), high=np.log([100.0, 8.0]))
    return learning.Settings(**{**base, **changes})


def _bowl(states, actions):
    """A cost whose best action depends on the state's sign: two basins in beta."""
    best_beta = np.where(states[:, 0] > 0, np.log(0.7), np.log(5.0))
    return {"cost": 1.0 + (actions[:, 1] - best_beta) ** 2 + 0.1 * (actions[:, 0] - np.log(10.0)) ** 2}


def test_one_mode_is_the_single_crkr_and_modes_split_the_beta_box():
    one, two = _settings(), _settings(modes=2)
    np.testing.assert_array_equal(one.mode_means(), one.prior_mean[None])
    means = two.mode_means()
    assert means.shape == (2, 2) and np.all(means[:, 0] == two.prior_mean[0])
    np.testing.assert_allclose(means[:, 1], two.low[1] + np.array([0.25, 0.75]) * (two.high[1] - two.low[1]))
    np.testing.assert_array_equal(two.mode_of(np.array([[0.0, two.low[1]], [0.0, two.high[1]], [0.0, means[1, 1]]])), [0, 1, 1])
    with pytest.raises(ValueError, match="modes"):
        _settings(modes=0)


def test_learning_with_modes_draws_the_same_obstacles_and_keeps_each_run_reproducible():
    a = learning.learn(_bowl, _settings(modes=2), np.random.default_rng(3))
    b = learning.learn(_bowl, _settings(modes=2), np.random.default_rng(3))
    np.testing.assert_array_equal(a.action, b.action)
    single = learning.learn(_bowl, _settings(), np.random.default_rng(3))
    np.testing.assert_array_equal(a.state, single.state)  # the components take turns; the draws are the same
    np.testing.assert_array_equal(a.heldout_state, single.heldout_state)


def test_local_cost_is_the_kernel_mean_of_a_components_own_costs():
    states = np.array([[0.0, 0.0], [1.0, 0.0]])
    costs = np.array([2.0, 4.0])
    out = learning.local_cost(states, costs, np.array([[0.0, 0.0], [0.5, 0.0]]), bandwidth=0.5)
    k = np.exp(-1.0 / (2 * 0.25))
    assert out[0] == pytest.approx((2.0 + 4.0 * k) / (1 + k)) and out[1] == pytest.approx(3.0)
    assert np.all(np.isinf(learning.local_cost(np.empty((0, 2)), np.empty(0), states, 0.5)))


def test_local_best_takes_the_cheapest_sample_within_a_bandwidth_and_the_mean_elsewhere():
    policy = Crkr(1, 2, bandwidth=0.1, ridge=0.5, prior_mean=np.zeros(2), capacity=4)
    for s, a, c in ((0.0, (1.0, 1.0), 5.0), (0.05, (2.0, 2.0), 1.0), (0.3, (3.0, 3.0), 0.5)):
        policy.add(np.array([s]), np.array(a), c)
    out = learning.greedy_actions(policy, np.array([[0.0], [2.0]]), "local_best")
    np.testing.assert_array_equal(out[0], [2.0, 2.0])  # 0.3 is farther than the bandwidth
    np.testing.assert_array_equal(out[1], policy.predict(np.array([[2.0]]))[0][0])


def test_the_acceptance_counts_seeds_against_thresholds_fixed_beforehand():
    good = {"min_obstacle_distance": 0.06, "joint_limit_violations": 0, "landscape_tanh_safe_cells": 12,
            "regret_median": 0.05, "heldout_needy_safe_share": 0.9, "fixed_needy_safe_share": 0.8}
    rows = acceptance_rows([good] * 9 + [{**good, "min_obstacle_distance": 0.03}], safety=0.05)
    by = {(r.claim, r.statistic): r for r in rows}
    keeps = next(r for r in rows if r.claim.startswith("the executed hand"))
    assert (keeps.value, keeps.threshold, keeps.n, keeps.verdict) == (9, 9, 10, HOLDS)
    rows = acceptance_rows([good] * 8 + [{**good, "min_obstacle_distance": 0.03, "joint_limit_violations": 2}] * 2, safety=0.05)
    verdict = {r.claim: r.verdict for r in rows if "mean" not in r.statistic}
    assert verdict["the executed hand keeps the safety radius at the paper's obstacle"] == FAILS
    assert verdict["no joint leaves its limits during avoidance"] == FAILS  # every seed must be clean
    assert verdict["the learned policy reaches the landscape's optimum"] == HOLDS
    assert len(by) == 7


def test_the_seeds_page_refuses_a_missing_run_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert seeds_page.main([]) == 2
    assert seeds_page.main(["no_such_run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lamic: error: ") and "no_such_run" in err[-1] and "Traceback" not in err[-1]


def test_weightings_learned_together_are_each_what_learning_alone_gives():
    together = learning.learn_together(_bowl, _settings(modes=2), np.random.default_rng(4), ("cost", "reward"))
    for w, done in together.items():
        alone = learning.learn(_bowl, _settings(modes=2, weights=w), np.random.default_rng(4))
        for name in ("state", "action", "probe_cost", "greedy_action", "heldout_state", "heldout_action"):
            np.testing.assert_array_equal(getattr(done, name), getattr(alone, name))
        np.testing.assert_array_equal(done.scores["cost"], alone.scores["cost"])
        np.testing.assert_array_equal(done.heldout["cost"], alone.heldout["cost"])
    assert not np.array_equal(together["cost"].action, together["reward"].action)  # the weights differ, so do the policies
    with pytest.raises(ValueError, match="distinct"):
        learning.learn_together(_bowl, _settings(), np.random.default_rng(4), ("cost", "cost"))
