"""Cost-regularised kernel regression (24)-(25): incremental against dense, and learning."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.crkr import Crkr, dense_predict


def test_the_incremental_policy_equals_the_dense_computation():
    rng = np.random.default_rng(0)
    n, prior = 120, np.array([1.0, -2.0])
    states = rng.uniform(-1, 1, size=(n, 3))
    actions = rng.standard_normal((n, 2))
    costs = rng.uniform(0.05, 3.0, size=n)
    policy = Crkr(3, 2, bandwidth=0.4, ridge=0.5, prior_mean=prior, capacity=n)
    query = rng.uniform(-1, 1, size=(15, 3))
    for i in range(n):
        policy.add(states[i], actions[i], costs[i])
        if i in (0, 9, 59, n - 1):
            mean, var = policy.predict(query)
            ref_mean, ref_var = dense_predict(
                states[: i + 1], actions[: i + 1], costs[: i + 1], query, bandwidth=0.4, ridge=0.5, prior_mean=prior
            )
            np.testing.assert_allclose(mean, ref_mean, rtol=1e-8, atol=1e-10)
            np.testing.assert_allclose(var, ref_var, rtol=1e-8, atol=1e-10)


def test_the_variance_is_positive_and_bounded_by_one_plus_lambda():
    rng = np.random.default_rng(1)
    policy = Crkr(2, 1, bandwidth=0.3, ridge=0.5, prior_mean=[0.0], capacity=200)
    for _ in range(200):
        policy.add(rng.uniform(-1, 1, 2), rng.standard_normal(1), rng.uniform(0.01, 2))
    _, var = policy.predict(rng.uniform(-2, 2, size=(500, 2)))
    assert np.all(var >= 0) and np.all(var <= 1.5 + 1e-12)


def test_crkr_finds_a_known_optimum_and_its_exploration_shrinks():
    """Cost 0.01 + |a - a*(s)|^2 with a*(s) = (2 s1, -s2): the learned mean must approach a*."""
    rng = np.random.default_rng(2)

    def optimum(s):
        return np.stack([2 * s[..., 0], -s[..., 1]], axis=-1)

    trials = 600
    policy = Crkr(2, 2, bandwidth=0.3, ridge=0.5, prior_mean=[0.0, 0.0], capacity=trials)
    probe = rng.uniform(-0.5, 0.5, size=(25, 2))
    _, var_start = policy.predict(probe)
    error_start = np.abs(policy.predict(probe)[0] - optimum(probe)).mean()
    for _ in range(trials):
        s = rng.uniform(-0.5, 0.5, 2)
        mean, var = policy.predict(s[None])
        a = mean[0] + 0.5 * np.sqrt(var[0]) * rng.standard_normal(2)
        policy.add(s, a, 0.01 + np.sum((a - optimum(s)) ** 2))
    mean, var_end = policy.predict(probe)
    error_end = np.abs(mean - optimum(probe)).mean()
    assert error_end < 0.1 < error_start
    assert np.all(var_end < 0.7 * var_start)


def test_bad_costs_are_refused():
    policy = Crkr(1, 1, bandwidth=1.0, ridge=0.5, prior_mean=[0.0], capacity=2)
    with pytest.raises(ValueError, match="positive finite costs"):
        policy.add(np.zeros(1), np.zeros(1), 0.0)
    policy.add(np.zeros(1), np.zeros(1), 1.0)
    policy.add(np.ones(1), np.zeros(1), 1.0)
    with pytest.raises(ValueError, match="full"):
        policy.add(np.ones(1), np.zeros(1), 1.0)
