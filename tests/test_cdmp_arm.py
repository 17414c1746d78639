"""The arm's constrained DMP under a Cartesian field: bounds, finiteness and the Cartesian-to-xi map."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import dmp
from pipeline.core.cdmp import CartesianCoupling, avoidance_rollouts, damped_pinv_apply
from pipeline.core.demos import synthetic_joint_demos
from pipeline.core.fields import fajen


@pytest.fixture(scope="module")
def arm_dmp(icub):
    """A constrained DMP fitted to one smooth iCub right-arm motion."""
    (t, q, _), = synthetic_joint_demos(
        np.array([-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]),
        np.array([-0.827, 0.893, 0.222, 0.787, -0.009, 0.039, 0.0]),
        np.array([-1.3, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0]),
        via_at=0.5, count=1, duration=8.0, dt=0.04, deviation=0.0, duration_spread=0.0, warp=0.0,
        noise=0.0, velocity_noise=0.0, rng=np.random.default_rng(0),
    )
    bounds = dmp.TanhBounds(icub.limits.lower, icub.limits.upper)
    model = dmp.fit(t, bounds.to_free(q), n_basis=40, alpha=4.0, kp=1600.0, kv=80.0, ridge=1e-8)
    return t, q, bounds, model


@pytest.mark.parametrize("gamma", [1e3, 1e6])
def test_an_enormous_field_with_the_obstacle_on_the_path_keeps_every_joint_in_its_limits(icub, arm_dmp, gamma):
    t, q, bounds, model = arm_dmp
    obstacle = icub.fk(q[len(q) // 2]) + 1e-4  # right on the path, midway
    out, x, xd = avoidance_rollouts(
        model, bounds, icub.fk_jacobian_batch, lambda x, xd: fajen(x, xd, obstacle, gamma, 3.2),
        batch=1, dt=0.04, n_steps=len(t) - 1, damping=1e-2, pinv_damping=1e-3,
    )
    for values in (out.q, out.qd, out.xi, out.xid, x, xd, out.coupling):
        assert np.all(np.isfinite(values))
    assert np.all(out.q >= bounds.lower) and np.all(out.q <= bounds.upper)
    assert np.max(np.abs(out.coupling)) > 0  # the field did act


def test_without_a_field_the_cdmp_reproduces_its_trajectory(icub, arm_dmp):
    t, q, bounds, model = arm_dmp
    out, x, _ = avoidance_rollouts(
        model, bounds, icub.fk_jacobian_batch, None, batch=1, dt=0.04, n_steps=len(t) - 1, damping=1e-2, pinv_damping=1e-3
    )
    assert np.max(np.abs(out.q[0] - q)) < 0.02  # rad: the tolerance README documents
    np.testing.assert_allclose(x[0], icub.fk(out.q[0]), atol=1e-12)


def test_the_cartesian_to_xi_map_agrees_with_finite_differences(icub, arm_dmp):
    """A coupling p_x mapped to xi by D^+ J^+ moves the hand by p_x to first order."""
    _, q, bounds, _ = arm_dmp
    xi = bounds.to_free(q[60])[None]
    p_x = np.array([[0.3, -0.2, 0.5]])
    qk = bounds.to_bounded(xi)
    _, jac = icub.fk_jacobian_batch(qk)
    p_q = damped_pinv_apply(jac, p_x, 1e-6)
    step = dmp.damped_inverse(bounds.derivative(xi), 1e-9) * p_q  # xi-space term, as rollout applies it
    h = 1e-4
    moved = (icub.fk(bounds.to_bounded(xi + h * step)) - icub.fk(bounds.to_bounded(xi - h * step))) / (2 * h)
    np.testing.assert_allclose(moved, p_x, rtol=1e-5, atol=1e-8)


def test_the_coupling_records_the_path_it_saw(icub):
    coupling = CartesianCoupling(icub.fk_jacobian_batch, None, 1e-3)
    q = np.tile(np.array([-0.5, 0.5, 0.2, 0.9, 0.0, 0.0, 0.0]), (2, 1))
    assert np.all(coupling(0.0, q, np.ones_like(q)) == 0.0)
    x, xd = coupling.path(q, np.ones_like(q))
    assert x.shape == (2, 2, 3) and np.allclose(x[:, 0], icub.fk(q))


def test_the_tanh_map_moves_the_hand_by_p_x_to_first_order_and_is_the_least_norm_xi_term(icub, arm_dmp):
    """field_map tanh: p_xi = (J D)^+ p_x, added to tau^2 xi'' as it is, moves the hand by p_x."""
    _, q, bounds, _ = arm_dmp
    xi = bounds.to_free(q[60])[None]
    p_x = np.array([[0.3, -0.2, 0.5]])
    slope = bounds.derivative(xi)
    coupling = CartesianCoupling(icub.fk_jacobian_batch, lambda x, xd: p_x, 1e-9, field_map="tanh")
    assert coupling.in_tanh_space
    step = coupling(0.0, bounds.to_bounded(xi), np.zeros_like(xi), slope)
    h = 1e-4
    moved = (icub.fk(bounds.to_bounded(xi + h * step)) - icub.fk(bounds.to_bounded(xi - h * step))) / (2 * h)
    np.testing.assert_allclose(moved, p_x, rtol=1e-5, atol=1e-8)
    # of every xi-space term with that image it has the least norm: lstsq's minimum-norm solution
    _, jac = icub.fk_jacobian_batch(bounds.to_bounded(xi))
    least = np.linalg.lstsq(jac[0] * slope[0], p_x[0], rcond=None)[0]
    np.testing.assert_allclose(step[0], least, rtol=1e-6, atol=1e-9)


def test_near_a_limit_the_tanh_map_moves_that_joint_less_than_the_joint_map(icub, arm_dmp):
    """The weighted least-norm reading: a joint whose D is small gets a small share of the field
    under (J D)^+, while D^+ J^+ amplifies its share by 1 / D."""
    _, q, bounds, _ = arm_dmp
    near = q[60].copy()
    near[5] = bounds.upper[5] - 1e-3  # wrist_pitch 1 mrad inside its upper limit
    xi = bounds.to_free(near)[None]
    slope = bounds.derivative(xi)
    p_x = np.array([[0.3, -0.2, 0.5]])
    field = lambda x, xd: p_x  # noqa: E731
    joint = CartesianCoupling(icub.fk_jacobian_batch, field, 1e-3)(0.0, near[None], np.zeros((1, 7)))
    joint_xi = dmp.damped_inverse(slope, 1e-2) * joint  # as rollout applies the joint map
    tanh_xi = CartesianCoupling(icub.fk_jacobian_batch, field, 1e-2, field_map="tanh")(0.0, near[None], np.zeros((1, 7)), slope)
    assert abs(tanh_xi[0, 5]) * slope[0, 5] < 0.1 * abs(joint_xi[0, 5]) * slope[0, 5]  # its move in q, rad/s^2


def test_a_rollout_adds_a_tanh_space_coupling_without_d_plus(arm_dmp):
    t, q, bounds, model = arm_dmp

    class Constant:
        in_tanh_space = True

        def __init__(self):
            self.slopes = []

        def __call__(self, t, q, qd, slope):
            self.slopes.append(slope)
            return np.full_like(q, 0.5)

    coupling = Constant()
    out = dmp.rollout(model, dt=0.04, n_steps=10, coupling=coupling, bounds=bounds, damping=1e-2)
    free = dmp.rollout(model, dt=0.04, n_steps=10, bounds=bounds, damping=1e-2)
    # one step: xi' gains dt / tau^2 * 0.5 exactly, whatever D is
    np.testing.assert_allclose(out.xid[0, 1] - free.xid[0, 1], 0.04 / model.tau**2 * 0.5, rtol=1e-12)
    np.testing.assert_allclose(coupling.slopes[0], bounds.derivative(out.xi[:, 0]), rtol=0)
    np.testing.assert_array_equal(out.coupling[0, 0], np.full(7, 0.5))


def test_an_unknown_field_map_is_refused(icub):
    with pytest.raises(ValueError, match="field_map must be one of joint, tanh"):
        CartesianCoupling(icub.fk_jacobian_batch, None, 1e-3, field_map="cartesian")
