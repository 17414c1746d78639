"""Scenes of several, sized, moving obstacles acting at control points on the arm's links (issue 23):
the fields (core.fields.fajen_scene, khatib_scene, distance_factor), the tracks (core.scene), the
control points' kinematics (core.chain.points_fk_jacobian) and the compiled kernel
(core.rollout_kernel.Rollouts.scene) against its numpy reference (core.cdmp.scene_rollouts).

Kernel against numpy follows tests/test_rollout_kernel.py: per row, by the row's one-ulp
sensitivity S, the largest move of q under one ulp of log gamma or log beta, either way. S is
measured here with the kernel itself, which costs milliseconds: it is a property of the row's
dynamics, not of the path that integrates them. Rows with S < 1e-13 agree to 1e-12; the others
differ by at most ten times S. A chaos-free check comes beside it: the numpy coupling evaluated at
the kernel's own states is the kernel's coupling at every step.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import dmp, fields, scene
from pipeline.core.cdmp import (
    PointsCoupling, chain_points, fajen_rollouts, points_rollouts, scene_field, scene_rollouts, step_index,
)  # fmt: skip
from pipeline.core.chain import ControlPoints, fk_jacobian, points_fk_jacobian
from pipeline.core.demos import synthetic_joint_demos
from pipeline.core.rollout_kernel import Rollouts, fk_jacobian_batch, points_fk_jacobian_batch
from pipeline.robots import UrdfArm

from conftest import REPO

WELL = 1e-13  # rad: S below this makes a row well-conditioned
AGREE = 1e-12  # rad: the agreement on well-conditioned rows
DT, STEPS = 0.04, 60


def arm_points(chain) -> ControlPoints:
    """Four points on four joints of the iCub arm: the hand, mid-forearm, the elbow, mid-upper-arm."""
    return ControlPoints(
        [chain.tip_joint, 4, 3, 2], [chain.tip_offset, 0.5 * chain.translations[5], np.zeros(3), 0.5 * chain.translations[3]],
        ("hand", "forearm", "elbow", "upper arm"),
    )  # fmt: skip


# --- the fields -------------------------------------------------------------------------------


def random_states(rng, count=500):
    x = rng.uniform(-1, 1, (count, 3))
    xd = rng.standard_normal((count, 3))
    return x, xd


@pytest.mark.parametrize("cutoff", [False, True])
def test_one_static_obstacle_without_falloff_is_fajen_bit_for_bit(cutoff):
    rng = np.random.default_rng(1)
    x, xd = random_states(rng)
    centre = rng.uniform(-1, 1, (500, 3))
    gamma, beta = rng.uniform(0, 1e4, 500), rng.uniform(0.1, 20, 500)
    radius = rng.uniform(0, 0.1, (500, 1))  # without falloff the radius does not enter
    p = fields.fajen_scene(x, xd, centre[:, None], np.zeros((500, 1, 3)), radius, gamma, beta, cutoff=cutoff)
    assert np.array_equal(p, fields.fajen(x, xd, centre, gamma, beta, cutoff=cutoff))
    # a scene shared by every row, (M, d)
    shared = fields.fajen_scene(x, xd, centre[:1], np.zeros((1, 3)), radius[0], gamma, beta, cutoff=cutoff)
    assert np.array_equal(shared, fields.fajen(x, xd, centre[0], gamma, beta, cutoff=cutoff))


def test_one_obstacle_without_falloff_is_khatib_bit_for_bit():
    rng = np.random.default_rng(2)
    x, _ = random_states(rng)
    centre = x + rng.uniform(-0.3, 0.3, (500, 3))
    radius = rng.choice([0.0, 0.05], (500, 1))
    p = fields.khatib_scene(x, centre[:, None], radius, 1e-3, 0.4)
    assert np.array_equal(p, fields.khatib(x, centre, 1e-3, 0.4, radius[:, 0]))
    assert np.array_equal(fields.khatib_scene(x, centre[:, None], np.zeros((500, 1)), 1e-3, 0.4), fields.khatib(x, centre, 1e-3, 0.4))


def test_the_distance_factor_is_one_up_to_the_surface_and_decays_beyond():
    centre, radius = np.zeros(3), 0.1
    x = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, -0.6]])
    factor = fields.distance_factor(x, centre, radius, 10.0)
    np.testing.assert_array_equal(factor[:3], 1.0)
    np.testing.assert_allclose(factor[3:], np.exp(-10.0 * np.array([0.2, 0.5])), rtol=1e-15)
    np.testing.assert_array_equal(fields.distance_factor(x, centre, radius, 0.0), 1.0)


def test_far_obstacles_steer_less_under_a_falloff():
    rng = np.random.default_rng(3)
    x, xd = random_states(rng, 200)
    centres = x[:, None] + rng.uniform(0.3, 0.6, (200, 2, 3)) * rng.choice([-1, 1], (200, 2, 3))  # 0.5-1 m away
    rates, radii = np.zeros_like(centres), np.full((200, 2), 0.05)
    norms = [np.linalg.norm(fields.fajen_scene(x, xd, centres, rates, radii, 1000.0, 2.0, falloff=k), axis=1) for k in (0.0, 2.0, 10.0)]
    active = norms[0] > 0
    assert active.sum() > 150
    assert np.all(norms[1][active] < norms[0][active]) and np.all(norms[2][active] < norms[1][active])
    # each term scaled by its own factor: the sum of the scaled one-obstacle fields
    terms = [fields.fajen(x, xd, centres[:, m], 1000.0, 2.0) * fields.distance_factor(x, centres[:, m], 0.05, 10.0)[:, None]
             for m in range(2)]  # fmt: skip
    assert np.array_equal(fields.fajen_scene(x, xd, centres, rates, radii, 1000.0, 2.0, falloff=10.0), terms[0] + terms[1])


def test_an_obstacle_moving_with_the_hand_exerts_no_field():
    rng = np.random.default_rng(4)
    x, xd = random_states(rng, 100)
    centre = x[:, None] + rng.uniform(-0.2, 0.2, (100, 1, 3))
    assert np.all(fields.fajen_scene(x, xd, centre, xd[:, None], np.zeros((100, 1)), 1e4, 1.0) == 0.0)
    assert np.all(np.linalg.norm(fields.fajen_scene(x, xd, centre, np.zeros((100, 1, 3)), np.zeros((100, 1)), 1e4, 1.0), axis=1) > 0)
    # and in general the angle is taken against the relative velocity
    rate = rng.standard_normal((100, 1, 3))
    moving = fields.fajen_scene(x, xd, centre, rate, np.zeros((100, 1)), 1e4, 1.0, cutoff=True)
    assert np.array_equal(moving, fields.fajen(x, xd - rate[:, 0], centre[:, 0], 1e4, 1.0, cutoff=True))


def test_khatib_at_a_spheres_surface_distance_is_khatib_of_a_point_at_that_distance():
    rng = np.random.default_rng(5)
    direction = rng.standard_normal((300, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    centre, radius, rho = rng.uniform(-1, 1, (300, 3)), rng.uniform(0.01, 0.2, 300), rng.uniform(0.01, 0.39, 300)
    sphere = fields.khatib(centre + (radius + rho)[:, None] * direction, centre, 1e-3, 0.4, radius)
    point = fields.khatib(centre + rho[:, None] * direction, centre, 1e-3, 0.4)
    size = np.linalg.norm(point, axis=1)
    assert np.all(size > 0)
    # to rounding, relative to each term's size (the positions round in their own, larger units)
    assert np.all(np.linalg.norm(sphere - point, axis=1) <= 1e-12 * size)


# --- the tracks -------------------------------------------------------------------------------


def test_tracks_at_constant_velocity():
    t = np.arange(11) * 0.1
    positions, velocities = np.array([[0.1, 0.2, 0.3], [1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.0], [0.5, -0.2, 0.1]])
    centres, rates = scene.tracks(t, positions, velocities, [None, None])
    assert centres.shape == rates.shape == (11, 2, 3)
    np.testing.assert_array_equal(centres[:, 0], np.broadcast_to(positions[0], (11, 3)))
    np.testing.assert_allclose(centres[:, 1], positions[1] + t[:, None] * velocities[1], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rates, np.broadcast_to(velocities, (11, 2, 3)))


def test_a_path_is_interpolated_and_takes_the_later_segments_velocity_at_a_waypoint():
    path = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [3.0, 1.0, 2.0, 0.0]])
    t = np.array([0.0, 0.5, 1.0, 2.0, 3.0])
    centres, rates = scene.tracks(t, np.full((1, 3), 9.0), np.full((1, 3), 9.0), [path])  # position and velocity ignored
    np.testing.assert_allclose(centres[:, 0], [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [1, 1, 0], [1, 2, 0]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rates[:, 0], [[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]])  # t = 1: the later segment
    np.testing.assert_allclose(scene.surface_distances(np.zeros(3), centres[2:3], np.array([0.25])), [[0.75]], rtol=1e-15)


# --- control points ---------------------------------------------------------------------------


def arm4(joints=("yaw", "shoulder", "elbow", "wrist")):
    return UrdfArm(REPO / "tests" / "data" / "arm4.urdf", list(joints), "tool", [0.1, -0.2, 0.3], [0.3, -0.2, 1.0],
                   {"gripper": 0.02}, "test")  # fmt: skip


@pytest.mark.parametrize("name", ["icub", "arm4 in another joint order"])
def test_control_points_match_fk_at_the_tip_and_finite_differences_elsewhere(name, icub):
    robot = icub if name == "icub" else arm4(("elbow", "yaw", "wrist", "shoulder"))
    chain = robot.chain
    rng = np.random.default_rng(6)
    offsets = np.vstack([chain.tip_offset, rng.uniform(-0.05, 0.05, (chain.n_joints, 3))])
    points = ControlPoints(np.r_[chain.tip_joint, np.arange(chain.n_joints)], offsets, tuple(f"p{i}" for i in range(len(offsets))))
    h = 1e-6
    for q in rng.uniform(robot.limits.lower, robot.limits.upper, (20, robot.n_joints)):
        x, jac = points_fk_jacobian(chain, points, q)
        tip_x, tip_jac = fk_jacobian(chain, q)
        assert np.array_equal(x[0], tip_x) and np.array_equal(jac[0], tip_jac)  # the hand, bit for bit
        for j in range(robot.n_joints):
            step = np.zeros(robot.n_joints)
            step[j] = h
            central = (points_fk_jacobian(chain, points, q + step)[0] - points_fk_jacobian(chain, points, q - step)[0]) / (2 * h)
            np.testing.assert_allclose(jac[:, :, j], central, rtol=0, atol=1e-9)
    q = rng.uniform(robot.limits.lower, robot.limits.upper, (50, robot.n_joints))
    args = (chain.parents, chain.rotations, chain.translations, chain.axes, chain.columns)
    x, jac = points_fk_jacobian_batch(*args, points.joints, points.offsets, q)
    for b in range(50):
        x_ref, jac_ref = points_fk_jacobian(chain, points, q[b])
        np.testing.assert_allclose(x[b], x_ref, rtol=0, atol=1e-14)
        np.testing.assert_allclose(jac[b], jac_ref, rtol=0, atol=1e-14)
    tip_x, tip_jac = fk_jacobian_batch(*args, chain.tip_joint, chain.tip_offset, q)
    assert np.array_equal(x[:, 0], tip_x) and np.array_equal(jac[:, 0], tip_jac)


def test_control_points_refuse_bad_shapes_and_joints_outside_the_chain(icub):
    with pytest.raises(ValueError):
        ControlPoints([0, 1], np.zeros((3, 3)), ("a", "b"))
    with pytest.raises(ValueError):
        ControlPoints([0], np.zeros((1, 3)), ("a", "b"))
    with pytest.raises(ValueError):
        ControlPoints([], np.zeros((0, 3)), ())
    with pytest.raises(ValueError):
        ControlPoints([7], np.zeros((1, 3)), ("past the hand",)).check(icub.chain)
    hand = ControlPoints.hand(icub.chain)
    assert hand.count == 1 and hand.joints[0] == icub.chain.tip_joint and hand.names == ("hand",)


def test_the_step_index_is_exact_on_rollouts_time_grid():
    for dt in (0.04, 0.01, 1e-3, 1 / 3, 0.1, 7e-5):
        t = np.arange(200_001) * dt
        assert all(step_index(float(t[k]), dt) == k for k in range(0, 200_001, 997))
        assert step_index(float(t[-1]), dt) == 200_000


# --- rollouts ---------------------------------------------------------------------------------


class Scene:
    """Rows of rollouts on the iCub arm, each with its own scene of three obstacles near the
    path: a static sphere, a sphere at constant velocity and a point on a path of waypoints."""

    def __init__(self, icub, count: int = 8, n_steps: int = STEPS, seed: int = 11):
        (t, q, _), = synthetic_joint_demos(
            np.array([-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]), np.array([-0.8, 0.9, 0.2, 0.8, 0.0, 0.0, 0.0]),
            np.array([-1.3, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0]), via_at=0.5, count=1, duration=DT * n_steps, dt=DT,
            deviation=0.0, duration_spread=0.0, warp=0.0, noise=0.0, velocity_noise=0.0, rng=np.random.default_rng(0),
        )  # fmt: skip
        self.icub, self.n_steps = icub, n_steps
        self.bounds = dmp.TanhBounds(icub.limits.lower, icub.limits.upper)
        self.model = dmp.fit(t, self.bounds.to_free(q), n_basis=20, alpha=4.0, kp=1600.0, kv=80.0, ridge=1e-8)
        rng = np.random.default_rng(seed)
        mid, grid = icub.fk(q[len(q) // 2]), np.arange(n_steps + 1) * DT
        self.centres = np.empty((count, n_steps + 1, 3, 3))
        self.rates = np.empty_like(self.centres)
        for b in range(count):
            start = mid + rng.uniform(-0.06, 0.06, (3, 3))
            velocity = np.vstack([np.zeros(3), rng.uniform(-0.03, 0.03, 3), np.zeros(3)])
            path = np.column_stack([[0.0, grid[-1] / 2, grid[-1]], start[2] + rng.uniform(-0.05, 0.05, (3, 3))])
            self.centres[b], self.rates[b] = scene.tracks(grid, start, velocity, [None, None, path])
        self.radii = np.column_stack([rng.uniform(0.01, 0.03, count), rng.uniform(0.0, 0.02, count), np.zeros(count)])
        self.log_gamma = rng.uniform(np.log(30.0), np.log(300.0), count)
        self.log_beta = rng.uniform(np.log(1.0), np.log(10.0), count)

    def paths(self, points=None, compiled=True, *, cutoff=False, falloff=0.0, field_map="joint"):
        pinv = 1e-3 if field_map == "joint" else 1e-2
        return scene_rollouts(self.model, self.bounds, self.icub.fk_jacobian_batch, self.icub.chain, points=points,
                              cutoff=cutoff, falloff=falloff, dt=DT, n_steps=self.n_steps, damping=1e-2, pinv_damping=pinv,
                              field_map=field_map, compiled=compiled)  # fmt: skip

    def run(self, rollouts, log_gamma=None, log_beta=None, static=False):
        lg = self.log_gamma if log_gamma is None else log_gamma
        lb = self.log_beta if log_beta is None else log_beta
        centres, rates = (self.centres[:, :1], np.zeros_like(self.centres[:, :1])) if static else (self.centres, self.rates)
        return rollouts(centres, rates, self.radii, np.exp(lg), np.exp(lb))

    def sensitivity(self, kernel, reference) -> np.ndarray:
        """Per row, S of the module docstring, (B,) rad, from the kernel."""
        moves = []
        for side in (-np.inf, np.inf):
            for lg, lb in ((np.nextafter(self.log_gamma, side), None), (None, np.nextafter(self.log_beta, side))):
                moves.append(np.abs(self.run(kernel, lg, lb)[0].q - reference).max(axis=(1, 2)))
        return np.max(moves, axis=0)


CASES = [(c, m, k) for m in ("joint", "tanh") for c in (False, True) for k in (0.0, 10.0)]


@pytest.mark.parametrize("cutoff, field_map, falloff", CASES,
                         ids=[f"{'cut-off' if c else 'eq. 12'}, {m} map, k = {k:g}" for c, m, k in CASES])  # fmt: skip
def test_the_kernel_agrees_with_numpy_on_moving_sized_obstacles_at_four_points(icub, cutoff, field_map, falloff):
    rows = Scene(icub)
    if falloff == 0:
        # the Fajen field does not fade with distance: without a falloff every obstacle steers every
        # point at full strength, and gamma 30-300 flings rows at the joint limits, where they turn
        # stiff (S up to 1e-4); a third of it keeps them well-conditioned
        rows.log_gamma -= np.log(3.0)
    points = arm_points(icub.chain)
    setting = dict(cutoff=cutoff, falloff=falloff, field_map=field_map)
    kernel = rows.paths(points, **setting)
    reference, x_ref, xd_ref = rows.run(rows.paths(points, compiled=False, **setting))
    out, x, xd = rows.run(kernel)
    deviation = np.abs(out.q - reference.q).max(axis=(1, 2))
    S = rows.sensitivity(kernel, out.q)
    well = S < WELL
    assert well.sum() >= len(S) // 2, "too few well-conditioned rows for the comparison to mean anything"
    assert np.all(deviation[well] <= AGREE)
    assert np.all(deviation[~well] <= 10 * S[~well])
    np.testing.assert_allclose(x[well], x_ref[well], rtol=0, atol=AGREE)
    for ours, theirs in ((xd, xd_ref), (out.qd, reference.qd), (out.coupling, reference.coupling)):
        scale = np.abs(theirs[well]).max(axis=(1, 2), keepdims=True)
        assert np.all(np.abs(ours[well] - theirs[well]) <= AGREE * np.maximum(scale, 1.0))
    # the field did act, at more than the hand: the four points steer otherwise than the hand alone
    alone = rows.run(rows.paths(None, **setting))[0]
    free = rows.run(rows.paths(None, **{**setting, "falloff": 0.0}), log_gamma=np.full(len(S), -np.inf))[0]
    assert np.abs(out.q - free.q).max() > 1e-3 and np.abs(out.q - alone.q).max() > 1e-6
    # chaos-free: the numpy coupling at the kernel's own states is the kernel's, at every step
    gamma, beta = np.exp(rows.log_gamma), np.exp(rows.log_beta)
    field = scene_field(rows.centres, rows.rates, rows.radii, gamma, beta, falloff=falloff, cutoff=cutoff)
    coupling = PointsCoupling(chain_points(icub.chain, points), field, 1e-3 if field_map == "joint" else 1e-2, field_map, DT)
    for k in range(rows.n_steps):
        p = coupling(out.t[k], out.q[:, k], out.qd[:, k], rows.bounds.derivative(out.xi[:, k]))
        scale = np.abs(p).max(axis=1, keepdims=True)
        assert np.all(np.abs(p - out.coupling[:, k]) <= 1e-10 * np.maximum(scale, 1e-300))


def test_a_static_scene_given_at_every_step_is_the_static_scene_on_both_paths(icub):
    rows = Scene(icub, count=4, n_steps=20)
    points = arm_points(icub.chain)
    for compiled in (True, False):
        rollouts = rows.paths(points, compiled, falloff=5.0)
        out, x, xd = rows.run(rollouts, static=True)
        every = np.repeat(rows.centres[:, :1], rows.n_steps + 1, axis=1)
        again, x2, xd2 = rollouts(every, np.zeros_like(every), rows.radii, np.exp(rows.log_gamma), np.exp(rows.log_beta))
        for a, b in ((out.q, again.q), (out.coupling, again.coupling), (x, x2), (xd, xd2)):
            assert np.array_equal(a, b)


def one_point_scene(obstacles):
    """A static point obstacle per row as a scene: centres, rates (B, 1, 1, 3), radii (B, 1)."""
    centres = obstacles[:, None, None, :]
    return centres, np.zeros_like(centres), np.zeros((len(obstacles), 1))


@pytest.mark.parametrize("field_map", ["joint", "tanh"])
@pytest.mark.parametrize("cutoff", [False, True])
def test_one_static_point_at_the_hand_is_the_fajen_rollout_bit_for_bit(icub, cutoff, field_map):
    rows = Scene(icub, count=12, n_steps=40)
    rng = np.random.default_rng(12)
    obstacles = rows.centres[:, 0, 0] + rng.uniform(-0.05, 0.05, (12, 3))
    gamma, beta = np.exp(rng.uniform(np.log(300.0), np.log(30000.0), 12)), np.exp(rng.uniform(np.log(0.5), np.log(10.0), 12))
    common = dict(cutoff=cutoff, dt=DT, n_steps=rows.n_steps, damping=1e-2, pinv_damping=1e-3, field_map=field_map)
    fk = icub.fk_jacobian_batch
    for compiled in (False, True):
        old = fajen_rollouts(rows.model, rows.bounds, fk, icub.chain, compiled=compiled, **common)(obstacles, gamma, beta)
        for points in (None, ControlPoints.hand(icub.chain)):
            if points is not None and not compiled:
                continue  # numpy with points takes core.chain's kinematics, not pinocchio's: below
            new = scene_rollouts(rows.model, rows.bounds, fk, icub.chain, points=points, compiled=compiled, **common)(
                *one_point_scene(obstacles), gamma, beta)
            for a, b in zip((old[0].xi, old[0].xid, old[0].q, old[0].qd, old[0].coupling, old[1], old[2]),
                            (new[0].xi, new[0].xid, new[0].q, new[0].qd, new[0].coupling, new[1], new[2])):  # fmt: skip
                assert np.array_equal(a, b)
    # numpy through core.chain's kinematics for the hand: CartesianCoupling on fk_jacobian, bit for bit
    from pipeline.core.cdmp import avoidance_rollouts

    def chain_fk(q):
        both = [fk_jacobian(icub.chain, row) for row in q]
        return np.stack([b[0] for b in both]), np.stack([b[1] for b in both])

    old = avoidance_rollouts(rows.model, rows.bounds, chain_fk, lambda x, xd: fields.fajen(x, xd, obstacles, gamma, beta, cutoff=cutoff),
                             batch=12, **{k: v for k, v in common.items() if k != "cutoff"})  # fmt: skip
    new = points_rollouts(rows.model, rows.bounds, chain_points(icub.chain, ControlPoints.hand(icub.chain)),
                          scene_field(*one_point_scene(obstacles), gamma, beta, cutoff=cutoff), batch=12,
                          **{k: v for k, v in common.items() if k != "cutoff"})  # fmt: skip
    assert np.array_equal(old[0].q, new[0].q) and np.array_equal(old[0].coupling, new[0].coupling)
    assert np.array_equal(old[1], new[1]) and np.array_equal(old[2], new[2])


@pytest.mark.parametrize("field_map", ["joint", "tanh"])
@pytest.mark.parametrize("gamma", [1e307, np.inf])
def test_a_diverging_scene_is_an_error_at_the_same_step_on_both_paths(icub, field_map, gamma):
    rows = Scene(icub, count=3, n_steps=20)
    rows.log_gamma[1] = np.log(gamma)
    points = arm_points(icub.chain)
    errors = []
    for compiled in (False, True):
        with pytest.raises(dmp.DivergenceError) as err:
            rows.run(rows.paths(points, compiled, falloff=10.0, field_map=field_map))
        errors.append(err.value)
    assert (errors[1].step, errors[1].reason) == (errors[0].step, errors[0].reason)
    assert errors[0].reason == "the coupling term is not finite"


def test_scenes_of_the_wrong_shape_are_refused_on_both_paths(icub):
    rows = Scene(icub, count=2, n_steps=10)
    for compiled in (False, True):
        rollouts = rows.paths(None, compiled)
        gamma = beta = np.ones(2)
        with pytest.raises(ValueError):  # Tc neither 1 nor n_steps + 1
            rollouts(rows.centres[:, :5], rows.rates[:, :5], rows.radii, gamma, beta)
        with pytest.raises(ValueError):
            rollouts(rows.centres, rows.rates, rows.radii[:, :2], gamma, beta)
        with pytest.raises(ValueError):
            rollouts(rows.centres, rows.rates[:, :, :2], rows.radii, gamma, beta)
        with pytest.raises(ValueError):
            rollouts(rows.centres, rows.rates, rows.radii, np.ones(3), beta)


def test_the_kernel_is_chosen_for_a_chain_with_bounds_and_points_need_a_chain(icub):
    rows = Scene(icub, count=1, n_steps=10)
    common = dict(cutoff=False, dt=DT, n_steps=10, damping=1e-2, pinv_damping=1e-3)
    fk, chain = icub.fk_jacobian_batch, icub.chain
    assert isinstance(scene_rollouts(rows.model, rows.bounds, fk, chain, **common).__self__, Rollouts)
    assert not hasattr(scene_rollouts(rows.model, rows.bounds, fk, chain, compiled=False, **common), "__self__")
    assert not hasattr(scene_rollouts(rows.model, None, fk, chain, **common), "__self__")
    with pytest.raises(ValueError):
        scene_rollouts(rows.model, rows.bounds, fk, None, points=arm_points(chain), **common)
    with pytest.raises(ValueError):
        Rollouts(rows.model, rows.bounds, chain, falloff=-1.0, **common)
