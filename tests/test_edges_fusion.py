"""Edge regimes of core.fusion and core.cdmp: the damped pseudo-inverses against their SVD closed
forms between a singular value of 0 and the threshold, null-space IK with a moving secondary task
(closed form for linear kinematics, exact finite differences for a nonlinear arm), the Gaussian
product with singular factors, and the Cartesian coupling's bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import cdmp, dmp
from pipeline.core.fusion import damped_pinv, gaussian_product, nullspace_ik


def orthogonal(rng, n):
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def jacobian_with(singular_values, n, seed=0):
    rng = np.random.default_rng(seed)
    m = len(singular_values)
    u, v = orthogonal(rng, m), orthogonal(rng, n)
    s = np.zeros((m, n))
    s[np.arange(m), np.arange(m)] = singular_values
    return u @ s @ v.T, u, v


def svd_closed_form(u, v, s, lam2):
    """V diag(s / (s^2 + lambda^2)) U^T."""
    m = len(s)
    return v[:, :m] @ np.diag(np.asarray(s) / (np.square(s) + lam2)) @ u.T


EPS_SV, DAMP = 0.04, 0.1


@pytest.mark.parametrize("ratio", [0.0, 1e-6, 0.25, 0.5, 0.9, 0.999, 1.0, 1.5])
def test_damped_pinv_equals_the_svd_closed_form_from_zero_to_past_the_threshold(ratio):
    # s_min = ratio * eps; lambda^2 = (1 - ratio^2) damping^2 below the threshold, 0 at and above it
    s = [2.0, 0.7, ratio * EPS_SV]
    jac, u, v = jacobian_with(s, 5, seed=1)
    lam2 = (1.0 - ratio**2) * DAMP**2 if ratio < 1.0 else 0.0
    expected = svd_closed_form(u, v, s, lam2)
    got = damped_pinv(jac, DAMP, EPS_SV)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * scale)
    # the weakest direction's gain, read back through U and V
    gain = v[:, 2] @ got @ u[:, 2]
    closed = ratio * EPS_SV / ((ratio * EPS_SV) ** 2 + lam2)
    assert gain == pytest.approx(closed, rel=1e-9, abs=1e-12)
    # the strong directions are damped by the same lambda
    assert v[:, 0] @ got @ u[:, 0] == pytest.approx(2.0 / (4.0 + lam2), rel=1e-12)


def test_damped_pinv_at_an_exact_singularity_is_finite_and_fully_damped():
    # an exactly rank-deficient Jacobian (a zero row): s_min = 0 to the bit, lambda = damping
    jac = np.array([[0.0, 3.0, 0.0, 0.0], [4.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    got = damped_pinv(jac, DAMP, EPS_SV)
    expected = np.zeros((4, 3))
    expected[1, 0] = 3.0 / (9.0 + DAMP**2)
    expected[0, 1] = 4.0 / (16.0 + DAMP**2)
    np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-300)
    # and on an exactly diagonal one with s_min exactly the threshold, it is Moore-Penrose
    at = np.array([[1.0, 0.0, 0.0], [0.0, EPS_SV, 0.0]])
    np.testing.assert_allclose(damped_pinv(at, DAMP, EPS_SV), [[1.0, 0.0], [0.0, 1.0 / EPS_SV], [0.0, 0.0]], rtol=1e-14)
    # just below it, lambda^2 = (1 - r^2) damping^2 with r = 0.5
    half = np.array([[1.0, 0.0, 0.0], [0.0, 0.5 * EPS_SV, 0.0]])
    lam2 = 0.75 * DAMP**2
    np.testing.assert_allclose(
        damped_pinv(half, DAMP, EPS_SV),
        [[1.0 / (1.0 + lam2), 0.0], [0.0, 0.5 * EPS_SV / (0.25 * EPS_SV**2 + lam2)], [0.0, 0.0]],
        rtol=1e-14,
    )


@pytest.mark.parametrize("mu", [1e-3, 0.05])
def test_cdmp_damped_pinv_apply_equals_the_svd_closed_form(mu):
    # batch of three Jacobians: s_min = 0, s_min = mu, s_min = 10 mu; v along every singular direction
    rows = []
    for seed, smin in enumerate((0.0, mu, 10 * mu)):
        jac, u, v = jacobian_with([1.5, 0.4, smin], 4, seed=seed + 10)
        rows.append((jac, u, v, np.array([1.5, 0.4, smin])))
    jac = np.stack([r[0] for r in rows])
    vec = np.random.default_rng(0).standard_normal((3, 3))
    got = cdmp.damped_pinv_apply(jac, vec, mu)
    for k, (_, u, v, s) in enumerate(rows):
        expected = svd_closed_form(u, v, s, mu**2) @ vec[k]
        # the solve's precision is eps times the condition of J J^T + mu^2 I
        cond = (1.5**2 + mu**2) / (s[-1] ** 2 + mu**2)
        np.testing.assert_allclose(got[k], expected, rtol=0, atol=8 * np.finfo(float).eps * cond * np.abs(expected).max())
    # along the weakest direction the gain is s / (s^2 + mu^2): 0 at s = 0, 1/(2 mu) at s = mu
    _, u, v, _ = rows[1]
    weak = cdmp.damped_pinv_apply(jac[1:2], u[:, 2][None], mu)[0]
    assert weak @ v[:, 2] == pytest.approx(1.0 / (2.0 * mu), rel=1e-9)
    _, u, v, _ = rows[0]
    assert abs(cdmp.damped_pinv_apply(jac[0:1], u[:, 2][None], mu)[0] @ v[:, 2]) <= 1e-12 / mu


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_cdmp_damped_pinv_apply_gives_a_non_finite_row_nan_without_reaching_blas(bad):
    # a diverged field in one row: that row is NaN (a non-finite coupling term for core.dmp to
    # report), the others are what they are without it, and no floating-point flag is raised
    # (BLAS flags inf and NaN or not depending on its kernel)
    jac = np.stack([jacobian_with([1.5, 0.4, s], 4, seed=20 + k)[0] for k, s in enumerate((0.3, 0.01, 0.2))])
    vec = np.random.default_rng(1).standard_normal((3, 3))
    clean = cdmp.damped_pinv_apply(jac, vec, 0.05)
    assert np.isfinite(clean).all()
    vec[1, 2] = bad
    with np.errstate(invalid="raise", over="raise", divide="raise"):
        got = cdmp.damped_pinv_apply(jac, vec, 0.05)
        assert np.isnan(got[1]).all()
        np.testing.assert_array_equal(got[[0, 2]], clean[[0, 2]])
        # the same for a non-finite Jacobian
        broken = jac.copy()
        broken[2, 0, 1] = bad
        got = cdmp.damped_pinv_apply(broken, np.random.default_rng(1).standard_normal((3, 3)), 0.05)
        assert np.isnan(got[2]).all()
        np.testing.assert_array_equal(got[:2], clean[:2])


# --- null-space IK with a moving secondary task ---------------------------------------------------

def linear_kinematics(a):
    return lambda q: (a @ q, a)


def test_ik_with_linear_kinematics_is_the_closed_form_for_positions_and_velocities():
    # x = A q: q_t = A^+ x_t + N q2_t and qd_t = A^+ xd_t + N qd2_t exactly (feedback 0 or 1)
    rng = np.random.default_rng(5)
    a = rng.standard_normal((3, 5))
    k = 30
    x, xd = rng.standard_normal((2, k, 3))
    q2, qd2 = rng.standard_normal((2, k, 5))
    pinv = np.linalg.pinv(a)
    null = np.eye(5) - pinv @ a
    for feedback in (0.0, 1.0):
        q, qd, pinvs, nulls = nullspace_ik(linear_kinematics(a), x, xd, q2, qd2, damping=0.1, singular_value=1e-3, feedback=feedback)
        np.testing.assert_allclose(q, x @ pinv.T + q2 @ null.T, rtol=0, atol=1e-11)
        np.testing.assert_allclose(qd, xd @ pinv.T + qd2 @ null.T, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pinvs, np.broadcast_to(pinv, (k, 5, 3)), atol=1e-13)
        np.testing.assert_allclose(nulls, np.broadcast_to(null, (k, 5, 5)), atol=1e-13)
    # without the null-space velocity term the result would differ by N qd2, which is not small
    assert np.abs(qd2 @ null.T).max() > 0.5


def arm(q):
    """A yaw joint carrying a planar 3-link arm (links 0.4, 0.3, 0.2): FK and its Jacobian."""
    l1, l2, l3 = 0.4, 0.3, 0.2
    c1, c12, c123 = np.cos(q[1]), np.cos(q[1] + q[2]), np.cos(q[1] + q[2] + q[3])
    s1, s12, s123 = np.sin(q[1]), np.sin(q[1] + q[2]), np.sin(q[1] + q[2] + q[3])
    r = l1 * c1 + l2 * c12 + l3 * c123
    z = l1 * s1 + l2 * s12 + l3 * s123
    dr = np.array([0.0, -z, -(l2 * s12 + l3 * s123), -l3 * s123])
    dz = np.array([0.0, r, l2 * c12 + l3 * c123, l3 * c123])
    cy, sy = np.cos(q[0]), np.sin(q[0])
    x = np.array([r * cy, r * sy, z])
    jac = np.stack([dr * cy, dr * sy, dz])
    jac[0, 0], jac[1, 0] = -r * sy, r * cy
    return x, jac


def test_the_test_arm_jacobian_matches_finite_differences():
    q = np.array([0.3, 0.5, -0.8, 0.6])
    h = 1e-6
    numeric = np.stack([(arm(q + h * e)[0] - arm(q - h * e)[0]) / (2 * h) for e in np.eye(4)], axis=1)
    np.testing.assert_allclose(arm(q)[1], numeric, atol=1e-9)


def moving_task(k=60, dt=0.01):
    t = np.arange(k) * dt
    q_path = np.stack([0.3 + 0.4 * t, 0.5 + 0.2 * np.sin(2 * t), -0.8 + 0.3 * t, 0.6 - 0.5 * t], axis=1)
    x = np.stack([arm(q)[0] for q in q_path])
    # a secondary task that moves on its own (a swing of the last joints), so N qd2 is large
    q2 = q_path + np.stack([0 * t, 0 * t, 0.4 * np.sin(3 * t), 0.8 * t], axis=1)
    return t, x, q2


def test_ik_velocity_is_the_forward_difference_of_its_positions_with_the_null_space_term():
    # With feedback 0, q_{t+1} - q_t = J^+(q_t) (x_{t+1} - x_t) + N(q_t) (q2_{t+1} - q2_t), so with
    # forward-difference task velocities qd_t must equal (q_{t+1} - q_t) / dt to rounding.
    dt = 0.01
    t, x, q2 = moving_task(dt=dt)
    xd = np.zeros_like(x)
    qd2 = np.zeros_like(q2)
    xd[:-1], qd2[:-1] = np.diff(x, axis=0) / dt, np.diff(q2, axis=0) / dt
    q, qd, pinvs, nulls = nullspace_ik(arm, x, xd, q2, qd2, damping=0.02, singular_value=1e-3, feedback=0.0)
    np.testing.assert_allclose(qd[:-1], np.diff(q, axis=0) / dt, rtol=0, atol=1e-10)
    # the null-space term matters: without it the velocity misses the swing
    without = np.einsum("kij,kj->ki", pinvs, xd)
    assert np.abs(without[:-1] - np.diff(q, axis=0) / dt).max() > 0.1
    # the primary task: J qd = xd, and the start sits on x_0
    for k in (0, 20, 58):
        np.testing.assert_allclose(arm(q[k])[1] @ qd[k], xd[k], atol=1e-10)
    np.testing.assert_allclose(arm(q[0])[0], x[0], atol=1e-9)


def test_the_ik_start_is_the_secondary_posture_brought_onto_the_task_within_the_null_space():
    # x_0 far from FK(q2_0): the start must reach x_0 and keep the secondary task's null-space
    # component, N(q_0) (q2_0 - q_0) = 0 to second order, whatever the number of iterations
    q2 = np.array([[0.3, 0.5, -0.8, 0.6]] * 2)
    x0 = arm(q2[0] + np.array([0.25, -0.3, 0.35, 0.4]))[0]
    x = np.stack([x0, x0])
    q, _, pinvs, nulls = nullspace_ik(arm, x, np.zeros_like(x), q2, np.zeros_like(q2), damping=0.02, singular_value=1e-3, feedback=1.0)
    np.testing.assert_allclose(arm(q[0])[0], x0, atol=1e-9)
    assert np.linalg.norm(nulls[0] @ (q2[0] - q[0])) < 1e-4
    # the null direction's component really is free: a secondary posture shifted along it moves q.
    # N is a rank-1 projector here (4 joints, 3D task), so its direction is the eigenvector of
    # eigenvalue 1; a column of N is not (column 0 is rounding noise: the yaw joint moves x).
    eigval, eigvec = np.linalg.eigh(0.5 * (nulls[0] + nulls[0].T))
    np.testing.assert_allclose(eigval, [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    direction = eigvec[:, -1]
    np.testing.assert_allclose(arm(q[0])[1] @ direction, np.zeros(3), atol=1e-12)
    shifted = q2 + 0.3 * direction
    q_shift, *_ = nullspace_ik(arm, x, np.zeros_like(x), shifted, np.zeros_like(q2), damping=0.02, singular_value=1e-3, feedback=1.0)
    np.testing.assert_allclose(arm(q_shift[0])[0], x0, atol=1e-9)
    # the start moves along the null direction by about the shift (to first order in it)
    assert abs(direction @ (q_shift[0] - q[0])) > 0.2


def test_closed_loop_ik_follows_the_moving_secondary_task_in_the_null_space():
    dt = 0.01
    t, x, q2 = moving_task(dt=dt)
    xd = np.gradient(x, dt, axis=0)
    qd2 = np.gradient(q2, dt, axis=0)
    q, qd, pinvs, nulls = nullspace_ik(arm, x, xd, q2, qd2, damping=0.02, singular_value=1e-3, feedback=1.0)
    # closed loop: only one step's linearisation error (|dq|^2 ~ 1e-5) remains, and it does not drift
    errors = np.linalg.norm(np.stack([arm(v)[0] for v in q]) - x, axis=1)
    assert errors.max() < 3e-5 and errors[-1] < errors.max()
    open_loop, *_ = nullspace_ik(arm, x, xd, q2, qd2, damping=0.02, singular_value=1e-3, feedback=0.0)
    assert np.linalg.norm(arm(open_loop[-1])[0] - x[-1]) > 10 * errors[-1]
    # N (q_t - q_{t-1}) follows N (q2_t - q2_{t-1}) to first order in the step
    step_q, step_q2 = np.diff(q, axis=0), np.diff(q2, axis=0)
    lhs = np.einsum("kij,kj->ki", nulls[:-1], step_q)
    rhs = np.einsum("kij,kj->ki", nulls[:-1], step_q2)
    np.testing.assert_allclose(lhs, rhs, atol=5e-4)
    # and qd agrees with the central difference of q to O(dt^2)
    central = (q[2:] - q[:-2]) / (2 * dt)
    assert np.abs(qd[1:-1] - central).max() < 0.02
    # the null-space velocity is the projected secondary velocity
    np.testing.assert_allclose(np.einsum("kij,kj->ki", nulls, qd), np.einsum("kij,kj->ki", nulls, qd2), atol=1e-12)


# --- Gaussian product with singular factors -------------------------------------------------------

def test_the_gaussian_product_with_complementary_singular_factors_takes_each_certain_part():
    # A certain in dimension 0, B in dimension 1: the product is the point (a0, b1) with zero covariance
    ma, mb = np.array([[1.5, -2.0]]), np.array([[7.0, 0.25]])
    a = np.diag([0.0, 1.0])[None]
    b = np.diag([1.0, 0.0])[None]
    mean, cov = gaussian_product(ma, a, mb, b)
    np.testing.assert_array_equal(mean, [[1.5, 0.25]])
    np.testing.assert_array_equal(cov, np.zeros((1, 2, 2)))
    # a certain factor against a vague one: the certain one wins where it is certain
    a = np.diag([0.0, 2.0])[None]
    b = np.diag([3.0, 6.0])[None]
    mean, cov = gaussian_product(ma, a, mb, b)
    np.testing.assert_allclose(mean, [[1.5, (6.0 * -2.0 + 2.0 * 0.25) / 8.0]], rtol=1e-15)
    np.testing.assert_allclose(cov, np.diag([0.0, 2.0 * 6.0 / 8.0])[None], rtol=1e-15, atol=0)


# --- the Cartesian coupling ---------------------------------------------------------------------

def test_cartesian_coupling_records_the_path_and_maps_the_field_through_the_damped_pinv():
    a = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, -0.2], [0.3, 0.0, 1.0]])

    def kinematics(q):
        return q @ a.T, np.broadcast_to(a, (q.shape[0], 3, 3))

    q, qd = np.array([[0.1, 0.2, 0.3], [1.0, -1.0, 0.5]]), np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    field = lambda x, xd: np.stack([xd[:, 0] + 1.0, -x[:, 1], np.full(len(x), 0.5)], axis=1)  # noqa: E731
    coupling = cdmp.CartesianCoupling(kinematics, field, 0.01)
    p = coupling(0.0, q, qd)
    x, xd = q @ a.T, qd @ a.T
    np.testing.assert_allclose(coupling.x[0], x, rtol=1e-15)
    np.testing.assert_allclose(coupling.xd[0], xd, rtol=1e-15)
    np.testing.assert_allclose(p, cdmp.damped_pinv_apply(np.broadcast_to(a, (2, 3, 3)), field(x, xd), 0.01), rtol=1e-15)
    # J p = J J^T (J J^T + mu^2)^-1 p_x: p_x up to the damping
    np.testing.assert_allclose(p @ a.T, field(x, xd), rtol=1e-3, atol=1e-4)
    # an idle or absent field gives exactly zero and still records the path
    idle = cdmp.CartesianCoupling(kinematics, lambda x, xd: np.zeros_like(x), 0.01)
    assert np.all(idle(0.0, q, qd) == 0.0) and len(idle.x) == 1
    none = cdmp.CartesianCoupling(kinematics, None, 0.01)
    assert np.all(none(0.0, q, qd) == 0.0) and len(none.xd) == 1
    xs, xds = coupling.path(q + 1.0, qd * 3.0)
    np.testing.assert_allclose(xs[:, 1], (q + 1.0) @ a.T, rtol=1e-15)
    np.testing.assert_allclose(xds[:, 1], (qd * 3.0) @ a.T, rtol=1e-15)
    assert xs.shape == (2, 2, 3)


def test_avoidance_rollouts_without_a_field_equal_the_plain_constrained_rollout():
    bounds = dmp.TanhBounds(np.full(3, -1.0), np.full(3, 1.0))
    centres, widths = dmp.basis(4, 3.0)
    model = dmp.Dmp(np.zeros((3, 4)), bounds.to_free(np.array([0.1, -0.2, 0.3])), bounds.to_free(np.array([0.5, 0.4, -0.6])),
                    np.zeros(3), 1.0, 50.0, 14.0, 3.0, centres, widths)
    a = np.diag([1.0, 2.0, 0.5])

    def kinematics(q):
        return q @ a.T, np.broadcast_to(a, (q.shape[0], 3, 3))

    out, x, xd = cdmp.avoidance_rollouts(model, bounds, kinematics, None, batch=2, dt=0.01, n_steps=50, damping=1e-3, pinv_damping=0.01)
    plain = dmp.rollout(model, dt=0.01, n_steps=50, bounds=bounds, damping=1e-3, batch=2)
    np.testing.assert_array_equal(out.q, plain.q)
    np.testing.assert_allclose(x, plain.q @ a.T, rtol=1e-15)
    np.testing.assert_allclose(xd, plain.qd @ a.T, rtol=1e-15)
