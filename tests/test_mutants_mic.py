"""MIC diagnostics a reader of the report relies on: an LQT loop's damping is positive, the
disturbance growth starts at 1, and the R scale of issue 10 weighs each step's own window of
precisions (the mutation campaign's survivors in pipeline/core/mic.py)."""

from __future__ import annotations

import numpy as np

from pipeline.core.mic import control_scale, double_integrator, impedance, transition_norm
from tests.test_mic import anisotropic, pushed


def test_the_lqt_loop_resists_velocity_its_damping_is_positive():
    # A position-tracking LQT on a double integrator brakes: -K_qd is positive definite. A sign
    # error would report an accelerating "damping" as if it were a damper.
    t, cov, _ = anisotropic(steps=30, angle=0.6)
    imp = impedance(pushed(t, cov, 0.5)[2])
    assert np.all(imp["damping"] > 0)
    assert np.all(imp["damping_eigenvalues"] > 0)
    assert np.all(imp["stiffness_eigenvalues"] > 0)


def test_the_transition_norm_starts_at_one_and_follows_the_product_of_closed_loops():
    t, cov, _ = anisotropic(steps=30, angle=0.6)
    gain = pushed(t, cov, 0.5)[2]
    a, b = double_integrator(2, t[1] - t[0])
    norms = transition_norm(gain, a, b)
    assert norms[0] == 1.0  # Phi(0, 0) = I
    phi = np.eye(4)
    for k in range(1, 5):
        phi = (a + b @ gain[k - 1]) @ phi
        np.testing.assert_allclose(norms[k], np.linalg.norm(phi, 2), rtol=1e-12)


def test_the_exact_r_scale_uses_each_steps_own_window_of_precisions():
    # One step ahead on a double integrator, S_u's first-command block is B: the block R is
    # added to at step t is B^T Q_{t+1} B = dt^2 w_{t+1} (velocity weight w), the last step
    # repeating Q_{T-1} as lqt_gains does.
    dt, steps = 0.1, 5
    a, b = double_integrator(1, dt)
    weights = np.array([1.0, 2.0, 3.0, 5.0, 8.0])
    precision = np.stack([np.diag([1.0, w]) for w in weights])
    _, exact = control_scale(precision, a, b, 1)
    ahead = weights[np.minimum(np.arange(steps) + 1, steps - 1)]
    np.testing.assert_allclose(exact[:, 0], dt**2 * ahead, rtol=1e-12)
