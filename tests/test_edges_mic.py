"""Edge regimes of core.mic: the LQT with a horizon of one step against its closed form (with
time-varying weights, and at the end where windows repeat the last sample), the lifted matrices
block by block, the simulation's push timing, and the push window at its limit."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.mic import (
    control_scale,
    double_integrator,
    full_precision,
    lifted,
    lqt_gains,
    position_precision,
    push_response,
    simulate,
)


def spd(rng, d, scale=1.0):
    m = rng.standard_normal((d, d))
    return scale * (m @ m.T + d * np.eye(d))


def test_a_horizon_of_one_step_is_the_one_step_closed_form():
    # min (A x + B u - mu_{t+1})^T Q_{t+1} (A x + B u - mu_{t+1}) + u^T R u (the tau_t term does not
    # depend on u): u = (B^T Q_{t+1} B + R)^-1 B^T Q_{t+1} (mu_{t+1} - A x)
    rng = np.random.default_rng(0)
    n, dt, steps = 2, 0.05, 6
    a, b = double_integrator(n, dt)
    reference = rng.standard_normal((steps, 2 * n))
    precision = np.stack([spd(rng, 2 * n, 10.0 ** (k - 2)) for k in range(steps)])  # very different per step
    r = spd(rng, n, 1e-3)
    gain, feedforward = lqt_gains(reference, precision, a, b, horizon=1, control_weight=r)
    for t in range(steps):
        nxt = min(t + 1, steps - 1)  # the last window repeats the last sample
        q = precision[nxt]
        h = b.T @ q @ b + r
        np.testing.assert_allclose(gain[t], -np.linalg.solve(h, b.T @ q @ a), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(feedforward[t], np.linalg.solve(h, b.T @ q @ reference[nxt]), rtol=1e-10, atol=1e-12)


def test_a_horizon_of_one_step_for_one_joint_by_hand():
    # n = 1, Q = diag(p, w), R = rho: B = [0, dt], so B^T Q B = w dt^2 and B^T Q A = [0, w dt]
    dt, p, w, rho = 0.1, 50.0, 3.0, 0.02
    a, b = double_integrator(1, dt)
    q = np.tile(np.diag([p, w]), (2, 1, 1))
    mu = np.array([[0.0, 0.0], [0.4, -0.7]])
    gain, ff = lqt_gains(mu, q, a, b, horizon=1, control_weight=np.array([[rho]]))
    denom = w * dt**2 + rho
    np.testing.assert_allclose(gain[0], [[0.0, -w * dt / denom]], rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(ff[0], [w * dt * -0.7 / denom], rtol=1e-14)
    # one step ahead a command cannot move the position: the position weight p plays no part
    gain_p, _ = lqt_gains(mu, np.tile(np.diag([1e6 * p, w]), (2, 1, 1)), a, b, horizon=1, control_weight=np.array([[rho]]))
    np.testing.assert_allclose(gain_p, gain, rtol=1e-12, atol=1e-12)


def test_the_lifted_matrices_block_by_block():
    a, b = double_integrator(1, 0.1)
    sx, su = lifted(a, b, 3)
    powers = [np.linalg.matrix_power(a, i) for i in range(4)]
    np.testing.assert_allclose(sx, np.vstack(powers), rtol=1e-15)
    assert su.shape == (8, 3)
    for i in range(4):
        for j in range(3):
            block = su[2 * i : 2 * i + 2, j : j + 1]
            np.testing.assert_allclose(block, powers[i - 1 - j] @ b if j < i else np.zeros((2, 1)), rtol=1e-15, atol=0)
    np.testing.assert_array_equal(a, [[1.0, 0.1], [0.0, 1.0]])
    np.testing.assert_array_equal(b, [[0.0], [0.1]])


def test_simulate_applies_a_push_before_the_step_it_is_given_for():
    a, b = double_integrator(1, 0.5)
    steps = 4
    gain = np.zeros((steps, 1, 2))
    ff = np.array([[1.0], [0.0], [-2.0], [0.0]])
    states, commands = simulate(np.array([0.0, 0.0]), gain, ff, a, b, pushes={0: np.array([1.0, 0.0]), 2: np.array([0.0, 3.0])})
    # x0 = (1, 0) (pushed); u0 = 1 -> x1 = (1, 0.5); u1 = 0 -> x2 = (1.25, 0.5), pushed to (1.25, 3.5);
    # u2 = -2 -> x3 = (3.0, 2.5)
    np.testing.assert_allclose(states, [[1.0, 0.0], [1.0, 0.5], [1.25, 3.5], [3.0, 2.5]], rtol=1e-15)
    np.testing.assert_array_equal(commands, [[1.0], [0.0], [-2.0]])


def test_a_push_window_may_end_exactly_at_the_last_step():
    a, b = double_integrator(1, 0.1)
    gain = np.tile(np.array([[[-4.0, -3.0]]]), (10, 1, 1))
    closed = a + b @ gain[0]
    out = push_response(gain, a, b, np.array([6]), np.array([[0.0, 1.0]]), 3)  # 6 + 3 = 9 = T - 1
    np.testing.assert_allclose(out[0], [closed @ [0.0, 1.0], closed @ closed @ [0.0, 1.0], np.linalg.matrix_power(closed, 3) @ [0.0, 1.0]], rtol=1e-14)
    with pytest.raises(ValueError, match="runs past the last step 9"):
        push_response(gain, a, b, np.array([7]), np.array([[0.0, 1.0]]), 3)
    assert push_response(gain, a, b, np.array([], dtype=int), np.zeros((0, 2)), 3).shape == (0, 3, 2)


def test_precisions_of_a_diagonal_covariance_by_hand():
    cov = np.diag([0.04, 0.01, 0.5, 2.0])[None]
    np.testing.assert_allclose(full_precision(cov, 0.01)[0], np.diag(1 / np.array([0.05, 0.02, 0.51, 2.01])), rtol=1e-14)
    pos = position_precision(cov, 0.01, 0.0)[0]
    np.testing.assert_allclose(pos, np.diag([20.0, 50.0, 0.0, 0.0]), rtol=1e-14)
    # the velocity weight alone fills the velocity block, whatever the velocity covariance
    np.testing.assert_allclose(position_precision(cov, 0.0, 7.0)[0][2:, 2:], 7 * np.eye(2), rtol=0)
    simple, exact = control_scale(np.diag([1.0, 4.0])[None], *double_integrator(1, 0.1), 1)
    np.testing.assert_allclose(simple, [0.01, 0.04], rtol=1e-14)  # eigenvalues times dt^2
    np.testing.assert_allclose(exact, [[4.0 * 0.01]], rtol=1e-14)  # B^T Q B = w dt^2
