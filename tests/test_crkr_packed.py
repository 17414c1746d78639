"""core.crkr's packed factor and the reuse of a trial's solve: the BLAS flags, the layout, the
bit-identity of predict-then-add against add alone, and agreement with the dense reference to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_triangular
from scipy.linalg.blas import dtpsv
from scipy.linalg.lapack import dtpttr

from pipeline.core.crkr import Crkr, dense_predict, gaussian_kernel

# non-stiff data, as in learn-hyper and benchmarks/bench.py
BANDWIDTH, RIDGE, PRIOR = 0.02, 0.5, np.array([0.2, -0.1])


def data(n, seed=0):
    rng = np.random.default_rng(seed)
    states = rng.uniform(-0.05, 0.05, (n, 3))
    actions = rng.uniform(-1.0, 1.0, (n, 2)) + np.array([0.5, -0.3])
    costs = rng.uniform(0.1, 5.0, n)
    return states, actions, costs


def fresh(capacity):
    return Crkr(3, 2, bandwidth=BANDWIDTH, ridge=RIDGE, prior_mean=PRIOR, capacity=capacity)


def rows_of(lower):
    return np.concatenate([lower[i, : i + 1] for i in range(lower.shape[0])])


@pytest.mark.parametrize("n", [1, 2, 7, 64])
def test_upper_transposed_dtpsv_on_the_packed_rows_of_l_solves_l_v_equal_k(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n))
    lower = np.linalg.cholesky(a @ a.T + n * np.eye(n))
    k = rng.standard_normal(n)
    ref = solve_triangular(lower, k, lower=True)
    packed = rows_of(lower)
    np.testing.assert_allclose(dtpsv(n, packed, k.copy(), lower=0, trans=1), ref, rtol=1e-13, atol=1e-15)
    # the other readings of the same buffer are different systems
    assert not np.allclose(dtpsv(n, packed, k.copy(), lower=0, trans=0), ref) or n == 1
    # a longer buffer's prefix is the packed factor: appending rows leaves it a valid argument
    longer = np.concatenate([packed, rng.standard_normal(n + 1)])
    np.testing.assert_array_equal(dtpsv(n, longer[: packed.size], k.copy(), lower=0, trans=1),
                                  dtpsv(n, packed, k.copy(), lower=0, trans=1))
    # dtpttr unpacks the same buffer into U = L^T
    upper, info = dtpttr(n, packed)
    assert info == 0
    np.testing.assert_array_equal(upper, lower.T)


def test_the_packed_buffer_holds_the_rows_of_the_cholesky_factor():
    states, actions, costs = data(60)
    p = fresh(80)
    for i in range(60):
        p.add(states[i], actions[i], costs[i])
    gram = gaussian_kernel(states, states, BANDWIDTH) + RIDGE * np.diag(costs)
    ref = rows_of(np.linalg.cholesky(gram))
    np.testing.assert_allclose(p._packed[: ref.size], ref, rtol=0, atol=1e-13)
    assert np.all(p._packed[ref.size :] == 0)  # nothing written past row n - 1


def counting(policy):
    calls = []
    inner = policy._whitened

    def whitened(state):
        calls.append(policy.n)
        return inner(state)

    policy._whitened = whitened
    return calls


def test_predict_then_add_is_bit_identical_to_add_alone_and_solves_once():
    n = 250
    states, actions, costs = data(n, seed=3)
    other = np.random.default_rng(4).uniform(-0.05, 0.05, (n, 3))
    trial, alone, elsewhere = fresh(n), fresh(n), fresh(n)
    trial_calls = counting(trial)
    elsewhere_calls = counting(elsewhere)
    for i in range(n):
        trial.predict(states[i][None])  # the learn-hyper trial: a view of a row, then the row itself
        trial.add(states[i], actions[i], costs[i])
        alone.add(states[i].copy(), actions[i], costs[i])
        elsewhere.predict(other[i][None])  # a predict at another state must not be reused
        elsewhere.add(states[i], actions[i], costs[i])
        size = (i + 1) * (i + 2) // 2
        for p in (trial, elsewhere):
            assert np.array_equal(p._packed[:size], alone._packed[:size])
            assert np.array_equal(p._white[: i + 1], alone._white[: i + 1])
    # one solve per trial (none at n = 0); the mismatched predict costs a second solve in add
    assert trial_calls == list(range(1, n))
    assert elsewhere_calls == [m for m in range(1, n) for _ in range(2)]
    query = np.random.default_rng(5).uniform(-0.05, 0.05, (40, 3))
    for q in (query, query[:1]):
        a, b, c = trial.predict(q), alone.predict(q), elsewhere.predict(q)
        for x, y in ((a, b), (c, b)):
            assert np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1])


def test_a_kept_solve_is_used_only_for_an_exactly_equal_state_and_the_same_factor():
    states, actions, costs = data(6, seed=6)
    p = fresh(10)
    p.add(states[0], actions[0], costs[0])
    calls = counting(p)
    p.predict(states[1][None])
    p.add(np.array(states[1].tolist()), actions[1], costs[1])  # an equal copy: kept
    assert calls == [1]
    p.predict(states[2][None])
    nudged = states[2].copy()
    nudged[0] = np.nextafter(nudged[0], 1.0)
    p.add(nudged, actions[2], costs[2])  # one ulp away: solved again
    assert calls == [1, 2, 2]
    p.predict(states[3][None])
    p.add(states[4], actions[4], costs[4])
    p.add(states[3], actions[3], costs[3])  # an add in between: the factor changed, solved again
    assert calls == [1, 2, 2, 3, 3, 4]
    p.predict(states[5][None])
    p.predict(states[:3])  # a many-state predict leaves the kept solve valid
    p.add(states[5], actions[5], costs[5])
    assert calls == [1, 2, 2, 3, 3, 4, 5]


def test_the_learn_hyper_pattern_agrees_with_the_dense_reference_to_1e_12():
    """Tolerance rule: a mean within 1e-12 of the dense one on the scale of the actions, i.e.
    |mean - ref| <= 1e-12 max(1, max |ref|) (elementwise relative error is meaningless where a mean
    crosses 0); a variance, which lies in [lambda, 1 + lambda] = [0.5, 1.5], within 1e-12 absolute.
    Measured errors at n = 800: 2e-14 on the means and 2e-15 on the variances."""
    n = 800
    states, actions, costs = data(n, seed=7)
    query = np.random.default_rng(8).uniform(-0.05, 0.05, (50, 3))
    p = fresh(n)
    for i in range(n):
        p.predict(states[i][None])
        p.add(states[i], actions[i], costs[i])
        if i + 1 in (1, 10, 100, 400, 800):
            ref_mean, ref_var = dense_predict(states[: i + 1], actions[: i + 1], costs[: i + 1], query,
                                              bandwidth=BANDWIDTH, ridge=RIDGE, prior_mean=PRIOR)
            scale = max(1.0, np.abs(ref_mean).max())
            for rows in (slice(None), slice(0, 1)):  # the many-state and the single-state path
                mean, var = p.predict(query[rows])
                np.testing.assert_allclose(mean, ref_mean[rows], rtol=0, atol=1e-12 * scale)
                np.testing.assert_allclose(var, ref_var[rows], rtol=0, atol=1e-12)
