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


# --- Both readings, impedance, stability and pushes -----------------------------------------

from pipeline import verdicts  # noqa: E402
from pipeline.core.mic import (  # noqa: E402
    consistent_reference,
    control_scale,
    full_precision,
    impedance,
    position_precision,
    push_response,
    spectral_radius,
)
from pipeline.stages.arm.control import push_plan, push_statistics  # noqa: E402


class PushSpec:
    pushes, push_window = 25, 0.2


def anisotropic(steps=120, dt=0.02, sd=(0.1, 0.01), angle=0.6):
    """2 joints, a constant Sigma_qq with standard deviations ``sd`` along axes turned by ``angle``
    (so the high-variance axis is no joint axis), Sigma_vv = 0.01 I and no cross-covariance."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    cov = np.zeros((steps, 4, 4))
    cov[:, :2, :2] = rot @ np.diag(np.square(sd)) @ rot.T
    cov[:, 2:, 2:] = 0.01 * np.eye(2)
    t = np.arange(steps) * dt
    return t, cov, rot


def pushed(t, cov, weight, precision=None):
    dt = t[1] - t[0]
    a, b = double_integrator(2, dt)
    precision = position_precision(cov, 1e-9, 0.0) if precision is None else precision
    gain, _ = lqt_gains(np.zeros((t.shape[0], 4)), precision, a, b, horizon=10, control_weight=weight * np.eye(2))
    plan = push_plan(t, cov[:, :2, :2], PushSpec)
    return plan, push_statistics(gain, a, b, plan, 0.2), gain


def test_the_push_plan_pushes_along_the_known_eigenvectors():
    t, cov, rot = anisotropic()
    plan = push_plan(t, cov[:, :2, :2], PushSpec)
    assert plan["step"].shape == (25,) and plan["step"][0] == 0 and plan["step"][-1] + plan["window"] == t.shape[0] - 1
    np.testing.assert_allclose(np.abs(plan["direction_high"] @ rot[:, 0]), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(plan["direction_low"] @ rot[:, 1]), 1.0, atol=1e-12)
    np.testing.assert_allclose(plan["variance_high"], 0.01)
    np.testing.assert_allclose(plan["variance_low"], 1e-4)


def test_position_reading_with_a_moderate_r_deviates_more_along_the_high_variance_axis():
    t, cov, _ = anisotropic()
    dt = t[1] - t[0]
    precision = position_precision(cov, 1e-9, 0.0)
    simple, _ = control_scale(precision, *double_integrator(2, dt), 10)
    weight = 0.1 * np.median(simple)  # R / (median(Q) dt^2) = 0.1, the shipped config's scale
    _, stats, _ = pushed(t, cov, weight)
    assert stats["ratio"] > verdicts.MIC_RATIO and stats["share"] == 1.0
    # the deviations are a mean over the window, not the first step's floor dt * |dv|
    assert np.all(stats["high"] > 2 * 0.2 * dt / 10) and np.all(np.ptp(stats["deviation"]) > 0)


def test_a_dead_beat_r_makes_both_pushes_deviate_alike():
    t, cov, _ = anisotropic()
    dt = t[1] - t[0]
    # dead-beat: R far below the smallest precision's one-command effect, Q_min dt^4 = 100 * 1.6e-7
    weight = 1e-6 * 100 * dt**4
    _, stats, _ = pushed(t, cov, weight)
    # Stated tolerance: within 0.1 %. Both deviations are the unavoidable first step dt |dv|,
    # then (nearly) nothing, whatever the variance.
    np.testing.assert_allclose(stats["high"], stats["low"], rtol=1e-3)
    np.testing.assert_allclose(stats["high"], 0.2 * dt / (0.2 / dt), rtol=2e-3)  # dt |dv| / window steps
    assert abs(stats["ratio"] - 1.0) < 1e-3 and stats["ratio"] < verdicts.MIC_RATIO


def test_push_response_equals_simulating_with_and_without_the_push():
    rng = np.random.default_rng(3)
    n, dt, steps = 2, 0.05, 40
    a, b = double_integrator(n, dt)
    reference = rng.standard_normal((steps, 2 * n))
    precision = np.stack([spd(rng, 2 * n) for _ in range(steps)])
    gain, feedforward = lqt_gains(reference, precision, a, b, horizon=5, control_weight=0.1 * np.eye(n))
    start = rng.standard_normal(2 * n)
    base, _ = simulate(start, gain, feedforward, a, b)
    jumps = rng.standard_normal((3, 2 * n))
    at = np.array([0, 7, 30])
    batch = push_response(gain, a, b, at, jumps, 9)
    for k, jump, gap in zip(at, jumps, batch):
        one, _ = simulate(start, gain, feedforward, a, b, pushes={int(k): jump})
        np.testing.assert_allclose(gap, one[k + 1 : k + 10] - base[k + 1 : k + 10], atol=1e-10)
    with pytest.raises(ValueError):
        push_response(gain, a, b, np.array([35]), jumps[:1], 9)


def test_the_spectral_radius_agrees_with_the_characteristic_polynomial():
    # One joint: A + B K = [[1, dt], [dt k1, 1 + dt k2]], eigenvalues from trace and determinant.
    rng = np.random.default_rng(5)
    dt = 0.04
    a, b = double_integrator(1, dt)
    gain = rng.normal(scale=30.0, size=(50, 1, 2))
    k1, k2 = gain[:, 0, 0], gain[:, 0, 1]
    trace, det = 2 + dt * k2, 1 + dt * k2 - dt**2 * k1
    disc = (trace**2 - 4 * det).astype(complex)
    roots = np.stack([(trace + np.sqrt(disc)) / 2, (trace - np.sqrt(disc)) / 2])
    np.testing.assert_allclose(spectral_radius(gain, a, b), np.abs(roots).max(axis=0), rtol=1e-10)


def test_q_qd_cross_covariance_makes_the_full_reading_unstable_and_dropping_it_does_not():
    t, cov, _ = anisotropic(steps=40)
    # velocity errors that go with position errors: corr 0.8 between each q and its qd
    cov[:, :2, 2:] = cov[:, 2:, :2] = 0.8 * np.sqrt(np.diagonal(cov[:, :2, :2], axis1=1, axis2=2)[:, :, None] * 0.01) * np.eye(2)
    dt = t[1] - t[0]
    a, b = double_integrator(2, dt)
    for precision, unstable in ((full_precision(cov, 1e-9), True), (position_precision(cov, 1e-9, 1.0), False)):
        gain, _ = lqt_gains(np.zeros((40, 4)), precision, a, b, horizon=10, control_weight=1e-2 * np.eye(2))
        assert (spectral_radius(gain, a, b).max() > verdicts.SPECTRAL_RADIUS) == unstable


def test_stiffness_eigenvalues_of_a_decoupled_case_equal_its_diagonal():
    t, cov, _ = anisotropic(steps=30, angle=0.0)  # axis-aligned: the joints decouple
    _, _, gain = pushed(t, cov, 0.5)
    imp = impedance(gain)
    np.testing.assert_allclose(imp["stiffness_eigenvalues"], np.sort(imp["stiffness"], axis=1), rtol=1e-9)
    np.testing.assert_allclose(imp["damping_eigenvalues"], np.sort(imp["damping"], axis=1), rtol=1e-9)
    assert np.all(imp["stiffness"] > 0) and imp["stiffness"][0, 1] > imp["stiffness"][0, 0]  # stiffer where the variance is small
    # turned axes: off-diagonal stiffness, eigenvalues are no longer the diagonal, but the same set as before
    t, cov, _ = anisotropic(steps=30, angle=0.6)
    turned = impedance(pushed(t, cov, 0.5)[2])
    np.testing.assert_allclose(turned["stiffness_eigenvalues"], imp["stiffness_eigenvalues"], rtol=1e-6)
    assert np.abs(turned["stiffness"] - turned["stiffness_eigenvalues"]).max() > 1.0


def test_readings_and_the_r_scale():
    rng = np.random.default_rng(2)
    cov = np.stack([spd(rng, 4, 0.01) for _ in range(5)])
    np.testing.assert_allclose(full_precision(cov, 0.0) @ cov, np.broadcast_to(np.eye(4), (5, 4, 4)), atol=1e-9)
    p = position_precision(cov, 0.0, 2.0)
    np.testing.assert_allclose(p[:, :2, :2] @ cov[:, :2, :2], np.broadcast_to(np.eye(2), (5, 2, 2)), atol=1e-9)
    np.testing.assert_array_equal(p[:, :2, 2:], 0.0)
    np.testing.assert_allclose(p[:, 2:, 2:], np.broadcast_to(2 * np.eye(2), (5, 2, 2)))
    a, b = double_integrator(2, 0.1)
    simple, exact = control_scale(np.tile(np.diag([1.0, 1.0, 0.0, 0.0]), (3, 1, 1)), a, b, 1)
    # zero eigenvalues (velocity_weight 0) are left out; one step ahead, u moves qd by dt u and q not at all
    np.testing.assert_allclose(simple, 0.01)
    np.testing.assert_allclose(exact, 0.0, atol=1e-15)
    simple, exact = control_scale(np.tile(np.eye(4), (3, 1, 1)), a, b, 2)
    # two steps: qd by dt u (twice), q by dt^2 u: dt^2 + dt^2 + dt^4
    np.testing.assert_allclose(exact, 0.01 + 0.01 + 1e-4)


def test_the_consistent_reference_is_a_trajectory_of_the_double_integrator():
    dt = 0.04
    q = np.cumsum(np.random.default_rng(1).standard_normal((20, 3)), axis=0)
    ref = consistent_reference(q, dt)
    a, _ = double_integrator(3, dt)
    np.testing.assert_allclose((ref[:-1] @ a.T)[:, :3], ref[1:, :3], atol=1e-12)
    np.testing.assert_array_equal(ref[-1, 3:], 0.0)


def test_the_transition_norm_is_the_norm_of_the_product_of_closed_loops():
    rng = np.random.default_rng(8)
    a, b = double_integrator(2, 0.05)
    gain = rng.normal(scale=5.0, size=(6, 2, 4))
    from pipeline.core.mic import transition_norm

    growth = transition_norm(gain, a, b)
    phi = np.eye(4)
    for t in range(1, 6):
        phi = (a + b @ gain[t - 1]) @ phi
        assert growth[t] == pytest.approx(np.linalg.svd(phi, compute_uv=False)[0], rel=1e-12)
    assert growth[0] == 1.0
