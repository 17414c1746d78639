"""Null-space IK (9), the Cartesian constraint in joint space (10) and the Gaussian product (11)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.core.fusion import cartesian_to_joint_covariance, damped_pinv, gaussian_product, nullspace_ik
from pipeline.robots import UrdfArm
from tests.conftest import REPO

ARM4 = REPO / "tests" / "data" / "arm4.urdf"


def arm4():
    return UrdfArm(ARM4, ["yaw", "shoulder", "elbow", "wrist"], "tool", [0.1, 0, 0.2], [0, 0, 0.5], {"gripper": 0.02}, "test")


def spd(rng, k, d):
    a = rng.standard_normal((k, d, d))
    return a @ a.transpose(0, 2, 1) + 0.1 * np.eye(d)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), d=st.integers(1, 6))
def test_the_gaussian_product_satisfies_its_identities_and_is_symmetric(seed, d):
    rng = np.random.default_rng(seed)
    a, b = spd(rng, 4, d), spd(rng, 4, d)
    ma, mb = rng.standard_normal((2, 4, d))
    mean, cov = gaussian_product(ma, a, mb, b)
    inv = np.linalg.inv
    np.testing.assert_allclose(inv(cov), inv(a) + inv(b), rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(mean, np.einsum("kij,kj->ki", cov, np.einsum("kij,kj->ki", inv(a), ma) + np.einsum("kij,kj->ki", inv(b), mb)), rtol=1e-7, atol=1e-9)
    mean2, cov2 = gaussian_product(mb, b, ma, a)
    np.testing.assert_allclose(mean2, mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov2, cov, rtol=1e-9, atol=1e-12)


def test_equal_scalar_covariances_give_the_midpoint():
    ma, mb = np.array([[0.0, 2.0, -1.0]]), np.array([[1.0, 4.0, 3.0]])
    cov = 0.3 * np.eye(3)[None]
    mean, fused = gaussian_product(ma, cov, mb, cov)
    np.testing.assert_allclose(mean, 0.5 * (ma + mb))
    np.testing.assert_allclose(fused, 0.15 * np.eye(3)[None])


def test_pinocchio_jacobians_agree_with_finite_differences_of_fk(icub):
    rng = np.random.default_rng(0)
    for robot in (icub, arm4()):
        lo, hi = robot.limits.lower, robot.limits.upper
        for _ in range(5):
            q = rng.uniform(lo + 0.1, hi - 0.1)
            _, jac = robot.fk_jacobian(q)
            h = 1e-6
            numeric = np.stack([(robot.fk(q + h * e) - robot.fk(q - h * e)) / (2 * h) for e in np.eye(robot.n_joints)], axis=1)
            np.testing.assert_allclose(jac, numeric, atol=1e-7)


def test_ik_reaches_a_reachable_cartesian_target(icub):
    rng = np.random.default_rng(1)
    lo, hi = icub.limits.lower, icub.limits.upper
    q_target = rng.uniform(lo + 0.3, hi - 0.3)
    q_secondary = np.tile(rng.uniform(lo + 0.3, hi - 0.3), (30, 1))
    x = np.tile(icub.fk(q_target), (30, 1))
    q, qd, pinv, null = nullspace_ik(
        icub.fk_jacobian, x, np.zeros_like(x), q_secondary, np.zeros_like(q_secondary), damping=0.02, singular_value=0.02, feedback=1.0
    )
    assert np.max(np.linalg.norm(icub.fk(q) - x, axis=1)) < 1e-6
    # The null-space projector annihilates J, and qd = 0 for a resting target.
    _, jac = icub.fk_jacobian(q[-1])
    np.testing.assert_allclose(jac @ null[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(qd, 0.0, atol=1e-12)


def test_ik_tracks_a_moving_target_and_open_loop_drifts_more():
    robot = arm4()
    t = np.linspace(0, 1, 101)
    q_path = np.stack([0.5 * t, 0.2 + 0.3 * t, 1.0 + 0.4 * np.sin(np.pi * t), 0.1 * t], axis=1)
    x, _ = robot.cartesian(q_path, np.zeros_like(q_path))
    secondary = q_path + 0.2
    errors = {}
    for k in (0.0, 1.0):
        q, *_ = nullspace_ik(robot.fk_jacobian, x, np.zeros_like(x), secondary, np.zeros_like(secondary), damping=0.02, singular_value=0.02, feedback=k)
        errors[k] = np.max(np.linalg.norm(robot.fk(q) - x, axis=1))
    assert errors[1.0] < 1e-4 and errors[0.0] > errors[1.0]


def test_damped_pinv_is_the_moore_penrose_inverse_away_from_singularities():
    jac = np.array([[1.0, 0.0, 0.5], [0.0, 2.0, 0.0]])
    np.testing.assert_allclose(damped_pinv(jac, 0.1, 1e-3), np.linalg.pinv(jac), rtol=1e-12)
    singular = np.array([[1.0, 0.0], [1.0, 0.0]])
    assert np.all(np.isfinite(damped_pinv(singular, 0.1, 0.05)))


def test_the_cartesian_covariance_maps_through_the_block_pseudo_inverse():
    rng = np.random.default_rng(2)
    n = 4
    pinv = rng.standard_normal((1, n, 3))
    null = rng.standard_normal((1, n, n))
    cx, cq = spd(rng, 1, 6), spd(rng, 1, 2 * n)
    out = cartesian_to_joint_covariance(cx, cq, pinv, null)
    big_pinv = np.block([[pinv[0], np.zeros((n, 3))], [np.zeros((n, 3)), pinv[0]]])
    big_null = np.block([[null[0], np.zeros((n, n))], [np.zeros((n, n)), null[0]]])
    np.testing.assert_allclose(out[0], big_pinv @ cx[0] @ big_pinv.T + big_null @ cq[0] @ big_null.T, rtol=1e-12)
