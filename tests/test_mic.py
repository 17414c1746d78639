"""Minimal intervention control: batch LQT (31) against a dense solve and a Riccati recursion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from pipeline.core.mic import double_integrator, lifted, lqt_gains, simulate


def spd(rng, d, scale=1.0):
    m = rng.standard_normal((d, d))
    return scale * (m @ m.T + d * np.eye(d))


def test_the_first_command_equals_a_dense_least_squares_solve():
    rng = np.random.default_rng(0)
    n, m, dt = 2, 6, 0.05
    a, b = double_integrator(n, dt)
    reference = rng.standard_normal((m + 1, 2 * n))
    precision = np.stack([spd(rng, 2 * n) for _ in range(m + 1)])
    r = 0.01 * np.eye(n)
    gain, feedforward = lqt_gains(reference, precision, a, b, horizon=m, control_weight=r)
    state = rng.standard_normal(2 * n)
    sx, su = lifted(a, b, m)
    # min |Qbar^1/2 (Sx tau + Su U - mubar)|^2 + |Rbar^1/2 U|^2 as one stacked least-squares problem
    q_half = np.zeros(((m + 1) * 2 * n, (m + 1) * 2 * n))
    for i, p in enumerate(precision):
        q_half[i * 2 * n : (i + 1) * 2 * n, i * 2 * n : (i + 1) * 2 * n] = np.linalg.cholesky(p).T
    r_half = np.kron(np.eye(m), np.linalg.cholesky(r).T)
    lhs = np.vstack([q_half @ su, r_half])
    rhs = np.concatenate([q_half @ (reference.ravel() - sx @ state), np.zeros(m * n)])
    u_dense = np.linalg.lstsq(lhs, rhs, rcond=None)[0][:n]
    np.testing.assert_allclose(gain[0] @ state + feedforward[0], u_dense, rtol=1e-8, atol=1e-10)


def test_a_long_horizon_with_constant_weights_gives_the_riccati_gain():
    n, dt = 3, 0.04
    a, b = double_integrator(n, dt)
    q = np.diag(np.r_[np.full(n, 100.0), np.full(n, 1.0)])
    r = 0.01 * np.eye(n)
    steps, horizon = 2, 150
    gain, feedforward = lqt_gains(
        np.zeros((steps, 2 * n)), np.tile(q, (steps, 1, 1)), a, b, horizon=horizon, control_weight=r
    )
    # The batch cost weighs tau_{t+1} .. tau_{t+m}; Riccati's stationary gain for the same Q and R:
    p = solve_discrete_are(a, b, q, r)
    riccati = -np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    np.testing.assert_allclose(gain[0], riccati, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(feedforward, 0.0, atol=1e-12)


def test_the_gains_grow_when_the_variance_shrinks():
    n, dt = 2, 0.04
    a, b = double_integrator(n, dt)
    stiffness = []
    for variance in (1e-1, 1e-2, 1e-3):
        precision = np.tile(np.eye(2 * n) / variance, (3, 1, 1))
        gain, _ = lqt_gains(np.zeros((3, 2 * n)), precision, a, b, horizon=10, control_weight=0.01 * np.eye(n))
        stiffness.append(-np.diag(gain[0][:, :n]).mean())
    assert stiffness[0] < stiffness[1] < stiffness[2] and stiffness[0] > 0


def test_the_closed_loop_tracks_a_reference_and_recovers_from_a_push():
    n, dt, steps = 2, 0.02, 300
    a, b = double_integrator(n, dt)
    t = np.arange(steps) * dt
    q_ref = np.stack([np.sin(t), 0.5 * t], axis=1)
    qd_ref = np.stack([np.cos(t), np.full(steps, 0.5)], axis=1)
    reference = np.concatenate([q_ref, qd_ref], axis=1)
    precision = np.tile(np.diag([1e4, 1e4, 1e2, 1e2]), (steps, 1, 1))
    gain, feedforward = lqt_gains(reference, precision, a, b, horizon=10, control_weight=0.01 * np.eye(n))
    states, commands = simulate(reference[0], gain, feedforward, a, b)
    # (the last windows repeat the final reference, so the very end is left out)
    assert np.max(np.abs(states[:-20, :n] - q_ref[:-20])) < 0.01 and commands.shape == (steps - 1, n)
    pushed, _ = simulate(reference[0], gain, feedforward, a, b, pushes={100: np.r_[0.0, 0.0, 1.0, 0.0]})
    deviation = np.abs(pushed[:, 0] - q_ref[:, 0])
    assert deviation[105] > 0.01 and deviation[200] < 0.01


def test_a_horizon_of_zero_is_refused_by_shape():
    a, b = double_integrator(1, 0.1)
    with pytest.raises(ValueError):
        lqt_gains(np.zeros((2, 2)), np.tile(np.eye(2), (2, 1, 1)), a, b, horizon=0, control_weight=np.eye(1))
