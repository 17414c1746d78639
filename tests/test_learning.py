"""core.learning: the CrKR learning loop over a cheap analytic evaluator, a quadratic cost bowl in
(log gamma, log beta) whose minimum moves with the obstacle."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import learning
from pipeline.core.crkr import dense_predict

CENTRE = np.array([0.3, -0.1, 0.5])
REGION = np.array([0.1, 0.1, 0.1])
LOW, HIGH = np.log([300.0, 0.5]), np.log([30000.0, 10.0])
BEST = np.log([800.0, 5.0])  # the bowl's minimum at the centre, away from the prior (the box's middle)


def bowl(slope: float = 0.0, floor: float = 1.0):
    """An evaluator: cost floor + |a - a*(s)|^2 with a*(s) = BEST + slope (s - centre) / region on
    (s_x, s_z); a clearance that falls with the distance to a*, and a flag for far-off actions.
    It records the number of rows of every call."""
    calls = []

    def evaluate(obstacles, actions):
        calls.append(len(actions))
        target = BEST + slope * ((obstacles - CENTRE) / REGION)[:, [0, 2]]
        gap = np.sum((actions - target) ** 2, axis=1)
        return {"cost": floor + gap, "min_distance": 0.1 / (1.0 + gap), "saturated": gap > 4.0}

    evaluate.calls = calls
    return evaluate


def settings(**changes) -> learning.Settings:
    base = dict(runs=3, initial=5, trials=40, heldout=7, probe_every=10, exploration=1.0, bandwidth=0.1, ridge=0.5,
                centre=CENTRE, region=REGION, low=LOW, high=HIGH)
    return learning.Settings(**{**base, **changes})


def test_the_shapes_and_the_order_of_the_evaluator_calls():
    evaluate, tracked = bowl(), []

    def track(items, total):
        tracked.append((items, total))
        return items

    done = learning.learn(evaluate, settings(), np.random.default_rng(0), track=track)
    assert done.state.shape == (3, 45, 3) and done.action.shape == (3, 45, 2) and done.initial == 5
    assert set(done.scores) == {"cost", "min_distance", "saturated"}
    assert all(v.shape == (3, 45) and v.dtype == float for v in done.scores.values())
    np.testing.assert_array_equal(done.probe_trial, [0, 10, 20, 30, 40])
    assert done.probe_cost.shape == (3, 5) and done.greedy_action.shape == (3, 2)
    assert all(v.shape == (3,) for v in done.greedy.values())
    assert done.heldout_state.shape == (7, 3) and done.heldout_action.shape == (3, 7, 2)
    assert all(v.shape == (3, 7) for v in done.heldout.values())
    # the initial samples in one call, a row per run for each trial and probe, the held-out in one
    assert evaluate.calls == [15] + [3] * (40 + 5) + [21]
    assert tracked == [(range(5, 45), 40)]


def test_the_samples_lie_in_their_boxes_and_their_scores_are_the_evaluators():
    evaluate = bowl(slope=1.0)
    done = learning.learn(evaluate, settings(), np.random.default_rng(1))
    assert np.all(np.abs(done.state - CENTRE) <= REGION)
    assert np.all(np.abs(done.heldout_state - CENTRE) <= REGION)
    initial = done.action[:, :5]
    assert np.all((initial >= LOW) & (initial <= HIGH))
    again = evaluate(done.state.reshape(-1, 3), done.action.reshape(-1, 2))
    for name, values in again.items():
        np.testing.assert_array_equal(done.scores[name], np.asarray(values, dtype=float).reshape(3, 45))
    np.testing.assert_array_equal(done.probe_cost[:, -1], done.greedy["cost"])
    for r in range(3):
        held = evaluate(done.heldout_state, done.heldout_action[r])
        for name in held:
            np.testing.assert_array_equal(done.heldout[name][r], held[name])


def test_the_final_policy_is_the_crkr_over_all_of_a_runs_samples():
    done = learning.learn(bowl(slope=1.0), settings(), np.random.default_rng(2))
    s = settings()
    for r in range(3):
        query = np.vstack([CENTRE, done.heldout_state])
        mean, _ = dense_predict(done.state[r], done.action[r], done.scores["cost"][r], query,
                                bandwidth=s.bandwidth, ridge=s.ridge, prior_mean=s.prior_mean)
        np.testing.assert_allclose(mean[0], done.greedy_action[r], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(mean[1:], done.heldout_action[r], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(s.prior_mean, 0.5 * (LOW + HIGH))


def test_the_same_seed_gives_the_same_bits_and_each_run_and_the_heldout_set_have_their_own_stream():
    a = learning.learn(bowl(), settings(), np.random.default_rng(5))
    b = learning.learn(bowl(), settings(), np.random.default_rng(5))
    for field in ("state", "action", "probe_cost", "greedy_action", "heldout_state", "heldout_action"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    other = learning.learn(bowl(), settings(), np.random.default_rng(6))
    assert not np.array_equal(a.state, other.state)
    # a run's samples depend on the seed and its index only: two runs are the first two of three
    two = learning.learn(bowl(), settings(runs=2), np.random.default_rng(5))
    np.testing.assert_array_equal(two.state, a.state[:2])
    np.testing.assert_array_equal(two.action, a.action[:2])
    # the held-out obstacles do not depend on how long the runs learned
    short = learning.learn(bowl(), settings(trials=12), np.random.default_rng(5))
    np.testing.assert_array_equal(short.heldout_state, a.heldout_state)


@pytest.mark.parametrize("seed", range(4))
def test_learning_lowers_the_greedy_cost_at_the_centre(seed):
    done = learning.learn(bowl(), settings(trials=100), np.random.default_rng(seed))
    start, final = np.median(done.probe_cost[:, 0]), np.median(done.probe_cost[:, -1])
    assert final < 0.8 * start
    # and it ends near the bowl's minimum, far nearer than the prior mean it started from
    assert np.median(done.greedy["cost"]) - 1.0 < 0.25 * (bowl()(CENTRE[None], settings().prior_mean[None])["cost"][0] - 1.0)


@pytest.mark.parametrize("seed", range(3))
def test_where_the_minimum_moves_with_the_obstacle_the_policy_beats_the_best_fixed_action(seed):
    evaluate = bowl(slope=1.5, floor=0.1)
    done = learning.learn(evaluate, settings(trials=100, heldout=40), np.random.default_rng(seed))
    # BEST is the best fixed action over the region (a*(s) is linear in s and the region symmetric)
    fixed = learning.at_fixed(evaluate, done.heldout_state, BEST)
    assert done.heldout["cost"].mean() < fixed["cost"].mean()


def test_an_evaluator_without_a_cost_or_empty_counts_are_refused():
    with pytest.raises(ValueError, match="'cost'"):
        learning.learn(lambda s, a: {"price": np.ones(len(a))}, settings(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="trials must be >= 1"):
        settings(trials=0)


def test_the_median_run_and_share():
    assert learning.median_run([3.0, 1.0, 2.0]) == 2
    assert learning.median_run([4.0, 1.0, 3.0, 2.0]) == 2  # the upper of the two middle ones
    assert learning.median_run([5.0]) == 0
    assert learning.share(np.array([True, False, True, True])) == 0.75
    assert np.isnan(learning.share(np.zeros((2, 0), dtype=bool)))


def test_the_weights_of_costs_and_of_rewards():
    costs = np.array([[0.5, 2.0], [10.0, 1.0]])
    np.testing.assert_array_equal(learning.sample_weights(costs, "cost", 2.0), costs)  # eq. (25) as printed
    np.testing.assert_array_equal(learning.sample_weights(costs, "reward", 2.0), np.exp(costs / 2.0))
    with pytest.raises(ValueError, match="overflows at cost 2000 with T = 1; raise the temperature"):
        learning.sample_weights(np.array([1.0, 2000.0]), "reward", 1.0)
    with pytest.raises(ValueError, match="weights must be one of cost, reward"):
        settings(weights="rank")
    with pytest.raises(ValueError, match="temperature must be > 0"):
        settings(weights="reward", temperature=0.0)


def test_the_cost_weighting_is_the_default_and_the_crkr_of_the_costs_themselves():
    a = learning.learn(bowl(slope=1.0), settings(), np.random.default_rng(3))
    b = learning.learn(bowl(slope=1.0), settings(weights="cost", temperature=7.0), np.random.default_rng(3))
    np.testing.assert_array_equal(a.action, b.action)  # T plays no part in eq. (25)


def test_reward_weights_are_the_crkr_of_exp_cost_over_t_on_the_same_draws():
    s = settings(weights="reward", temperature=0.5)
    done = learning.learn(bowl(slope=1.0), s, np.random.default_rng(4))
    for r in range(3):
        mean, _ = dense_predict(done.state[r], done.action[r], np.exp(done.scores["cost"][r] / 0.5), CENTRE[None],
                                bandwidth=s.bandwidth, ridge=s.ridge, prior_mean=s.prior_mean)
        np.testing.assert_allclose(mean[0], done.greedy_action[r], rtol=1e-9, atol=1e-9)
    # the same streams: the obstacles drawn are those of the cost weighting's run
    cost = learning.learn(bowl(slope=1.0), settings(), np.random.default_rng(4))
    np.testing.assert_array_equal(done.state, cost.state)
    np.testing.assert_array_equal(done.heldout_state, cost.heldout_state)


def test_reward_weights_trust_a_cheaper_sample_exponentially_more():
    # two samples at one state: the CrKR mean weighs their actions in the ratio w_costly / w_cheap
    # (K = ones, (K + lambda C)^-1 k is proportional to (w2, w1)): c2 / c1 under eq. (25), and
    # exp((c2 - c1) / T) under the reward weights, whatever the ridge
    state = np.zeros((2, 1))
    actions = np.array([[1.0, 0.0], [0.0, 1.0]])  # the cheap sample's action, the costly one's
    costs = np.array([1.0, 3.0])
    for weights, ratio in (("cost", 3.0), ("reward", np.exp(2.0))):
        w = learning.sample_weights(costs, weights, 1.0)
        mean, _ = dense_predict(state, actions, w, state[:1], bandwidth=1.0, ridge=0.5, prior_mean=np.zeros(2))
        np.testing.assert_allclose(mean[0, 0] / mean[0, 1], ratio, rtol=1e-12)
