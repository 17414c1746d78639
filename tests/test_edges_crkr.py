"""Edge regimes of core.crkr: no samples, one and two samples in closed form, far queries, refused
additions (non-positive or non-finite costs, a full policy, a Gram matrix that lost definiteness)
that leave the policy untouched, and the kernel's scale."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.crkr import Crkr, dense_predict, gaussian_kernel


def policy(capacity=5, ridge=0.5, bandwidth=0.3, prior=(1.0, -2.0)):
    return Crkr(2, 2, bandwidth=bandwidth, ridge=ridge, prior_mean=list(prior), capacity=capacity)


def test_with_no_samples_the_prediction_is_the_prior_mean_and_one_plus_lambda():
    p = policy(ridge=0.37)
    query = np.array([[0.0, 0.0], [5.0, -3.0], [1e3, 1e3]])
    mean, var = p.predict(query)
    np.testing.assert_array_equal(mean, np.tile([1.0, -2.0], (3, 1)))
    np.testing.assert_array_equal(var, np.full(3, 1.37))
    # a single query given as a vector is one row
    mean, var = p.predict(np.array([0.2, 0.1]))
    assert mean.shape == (1, 2) and var.shape == (1,)


def test_one_sample_in_closed_form():
    # K = 1 + lambda c: mean = a0 + k(s) (a - a0) / (1 + lambda c), var = 1 + lambda - k(s)^2 / (1 + lambda c)
    lam, cost, h = 0.5, 0.8, 0.3
    p = policy(ridge=lam, bandwidth=h)
    s0, a = np.array([0.1, -0.2]), np.array([3.0, 0.5])
    p.add(s0, a, cost)
    query = np.array([[0.1, -0.2], [0.4, -0.2], [0.1, 0.7], [30.0, 0.0]])
    k = np.exp(-np.sum((query - s0) ** 2, axis=1) / (2 * h**2))
    mean, var = p.predict(query)
    prior = np.array([1.0, -2.0])
    np.testing.assert_allclose(mean, prior + np.outer(k, a - prior) / (1 + lam * cost), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(var, 1 + lam - k**2 / (1 + lam * cost), rtol=1e-14)
    # at the sample itself: a0 + (a - a0) / (1 + lambda c), and var = lambda (1 + c + lambda c) / (1 + lambda c)
    np.testing.assert_allclose(mean[0], prior + (a - prior) / 1.4, rtol=1e-15)
    assert var[0] == pytest.approx(lam * (1 + cost + lam * cost) / (1 + lam * cost), rel=1e-14)
    # far away the sample is forgotten
    np.testing.assert_array_equal(mean[3], prior)
    assert var[3] == 1 + lam


def test_two_samples_in_closed_form_and_a_costly_sample_is_trusted_less():
    lam, h = 0.5, 0.4
    s = np.array([[0.0, 0.0], [0.3, 0.1]])
    a = np.array([[1.0, 1.0], [-1.0, 0.0]])
    kss = np.exp(-0.1 / (2 * h**2))
    q = np.array([[0.15, 0.05]])
    kq = np.exp(-np.sum((q - s) ** 2, axis=1) / (2 * h**2))
    prior = np.array([0.2, 0.0])
    first = []
    for costs in ((0.1, 0.1), (0.1, 10.0)):
        p = Crkr(2, 2, bandwidth=h, ridge=lam, prior_mean=prior, capacity=2)
        for i in range(2):
            p.add(s[i], a[i], costs[i])
        gram = np.array([[1 + lam * costs[0], kss], [kss, 1 + lam * costs[1]]])
        inv = np.array([[gram[1, 1], -gram[0, 1]], [-gram[1, 0], gram[0, 0]]]) / (gram[0, 0] * gram[1, 1] - kss**2)
        mean, var = p.predict(q)
        np.testing.assert_allclose(mean[0], prior + kq @ inv @ (a - prior), rtol=1e-13)
        assert var[0] == pytest.approx(1 + lam - kq @ inv @ kq, rel=1e-13)
        first.append(mean[0, 0])
    # a costly second sample (action -1) pulls the midpoint's mean far less towards its action
    assert first[1] > first[0] + 0.5


@pytest.mark.parametrize("bad", [0.0, -1e-300, -2.0, np.nan, np.inf, -np.inf])
def test_a_non_positive_or_non_finite_cost_is_refused_and_changes_nothing(bad):
    p = policy()
    p.add(np.zeros(2), np.ones(2), 1.0)
    before = p.predict(np.array([[0.1, 0.0]]))
    with pytest.raises(ValueError, match="positive finite costs"):
        p.add(np.array([0.2, 0.0]), np.zeros(2), bad)
    assert p.n == 1
    after = p.predict(np.array([[0.1, 0.0]]))
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])


def test_a_full_policy_refuses_and_keeps_what_it_has():
    p = policy(capacity=1)
    p.add(np.zeros(2), np.ones(2), 1e-300)  # the smallest positive cost is accepted
    with pytest.raises(ValueError, match="full: capacity 1"):
        p.add(np.ones(2), np.zeros(2), 1.0)
    assert p.n == 1
    np.testing.assert_allclose(p.predict(np.zeros((1, 2)))[0], [[1.0, 1.0]], rtol=1e-15)


def test_a_duplicate_state_without_ridge_is_refused_as_a_lost_definiteness():
    # ridge 0: K of two identical states is singular, the pivot is exactly 0
    p = Crkr(1, 1, bandwidth=1.0, ridge=0.0, prior_mean=[0.0], capacity=3)
    p.add(np.array([0.5]), np.array([1.0]), 1.0)
    with pytest.raises(ValueError, match="positive definiteness"):
        p.add(np.array([0.5]), np.array([2.0]), 1.0)
    assert p.n == 1
    # a tiny ridge makes the same duplicate acceptable: the pivot is lambda c, and the mean at the
    # state is the average of the two actions up to lambda
    q = Crkr(1, 1, bandwidth=1.0, ridge=1e-6, prior_mean=[0.0], capacity=3)
    q.add(np.array([0.5]), np.array([1.0]), 1.0)
    q.add(np.array([0.5]), np.array([2.0]), 1.0)
    assert q.predict(np.array([[0.5]]))[0][0, 0] == pytest.approx(1.5, rel=1e-5)
    ref = dense_predict(np.array([[0.5], [0.5]]), np.array([[1.0], [2.0]]), np.ones(2), np.array([[0.5]]), bandwidth=1.0, ridge=1e-6, prior_mean=[0.0])
    np.testing.assert_allclose(q.predict(np.array([[0.5]]))[0], ref[0], rtol=1e-9)


def test_the_kernel_is_one_at_zero_distance_and_exp_minus_half_at_one_bandwidth():
    a = np.array([[0.0, 0.0], [3.0, 4.0]])
    b = np.array([[0.0, 0.0], [0.0, 0.7], [3.0, 4.0]])
    k = gaussian_kernel(a, b, 0.7)
    np.testing.assert_allclose(k[0], [1.0, np.exp(-0.5), np.exp(-25 / 0.98)], rtol=1e-14)
    assert k[1, 2] == 1.0  # rounding of |a|^2 + |b|^2 - 2 a.b is clipped, never above 1
    assert np.all(k <= 1.0)
