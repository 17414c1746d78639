"""Null-space IK (9) on a task the arm can meet only in part (a planar arm asked for a 3-D
point: its Jacobian always has a zero singular value, so the damped pseudo-inverse is in use at
every step), and its start at the demonstrated posture (the mutation campaign's survivors in
pipeline/core/fusion.py)."""

from __future__ import annotations

import numpy as np

from pipeline.core.fusion import nullspace_ik

LINKS = np.array([0.4, 0.3, 0.2])


def planar(q):
    """A 3-link arm in the xy-plane: position (3,), Jacobian (3, 3) with a zero z row."""
    angles = np.cumsum(q)
    pos = np.array([np.sum(LINKS * np.cos(angles)), np.sum(LINKS * np.sin(angles)), 0.0])
    jac = np.zeros((3, 3))
    for j in range(3):
        jac[0, j] = -np.sum(LINKS[j:] * np.sin(angles[j:]))
        jac[1, j] = np.sum(LINKS[j:] * np.cos(angles[j:]))
    return pos, jac


def task(k=60, dt=0.02):
    t = np.arange(k) * dt
    q2 = np.stack([0.3 + 0.4 * t, 0.8 - 0.2 * t, 0.5 + 0.1 * np.sin(3 * t)], axis=1)
    qd2 = np.gradient(q2, dt, axis=0)
    # the primary task is the secondary task's own hand path, shifted by 1 to 3 cm (so the IK's
    # start, too, must move the demonstrated posture onto it)
    x = np.stack([planar(q)[0] for q in q2]) + np.stack([0.01 + 0.02 * t / t[-1], -0.01 * t / t[-1], 0 * t], axis=1)
    xd = np.gradient(x, dt, axis=0)
    return x, xd, q2, qd2


def test_a_task_with_an_unreachable_direction_is_tracked_in_the_reachable_ones():
    x, xd, q2, qd2 = task()
    q, qd, pinv, null = nullspace_ik(planar, x, xd, q2, qd2, damping=1e-3, singular_value=1e-2, feedback=1.0)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd))
    hand = np.stack([planar(row)[0] for row in q])
    assert np.max(np.linalg.norm(hand[:, :2] - x[:, :2], axis=1)) < 1e-4  # m: the plane is met
    # the zero-singular-value direction (z) gets no joint motion: J^+ maps z to nothing
    np.testing.assert_allclose(pinv[:, :, 2], 0.0, atol=1e-12)


def test_the_ik_starts_at_the_demonstrated_posture_when_it_already_meets_the_task():
    x, xd, q2, qd2 = task()
    x = np.stack([planar(row)[0] for row in q2])  # the secondary task meets the primary exactly
    q, _, _, _ = nullspace_ik(planar, x, np.gradient(x, 0.02, axis=0), q2, qd2, damping=1e-3, singular_value=1e-2, feedback=1.0)
    np.testing.assert_allclose(q[0], q2[0], atol=1e-9)
    np.testing.assert_allclose(q, q2, atol=1e-4)  # and stays on it
