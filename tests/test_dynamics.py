"""core.dynamics (issue 24): rigid-body dynamics of the arm against pinocchio, and the closed loop.

pinocchio's reduced model (UrdfArm's) is the oracle. It has no base placement, whereas the Chain
folds the base rotation into its root joints, so pinocchio gets the world's gravity rotated into
the URDF root's frame, R^T g, and a world force at the hand as R^T f.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pipeline.core import dynamics as dyn
from pipeline.robots import UrdfArm

REPO = Path(__file__).resolve().parents[1]


def _arm4():
    """The small test arm in another joint order than the URDF's, its base rotated (as in
    tests/test_scene_figures.py)."""
    return UrdfArm(REPO / "tests" / "data" / "arm4.urdf", ["elbow", "yaw", "wrist", "shoulder"], "tool",
                   [0.1, -0.2, 0.3], [0.3, -0.2, 1.0], {"gripper": 0.02}, "test")  # fmt: skip


@pytest.fixture(scope="module")
def arm4():
    return _arm4()


@pytest.fixture(params=["icub", "arm4 in another joint order"])
def robot(request, icub, arm4):
    return icub if request.param == "icub" else arm4


class Pinocchio:
    """pinocchio's reduced model of a UrdfArm, its arguments mapped from q order, gravity in its frame."""

    def __init__(self, robot, gravity=dyn.GRAVITY):
        self.robot = robot
        self.model = pin.Model(robot._model)  # a copy: the session's icub keeps its gravity
        self.model.gravity = pin.Motion(robot._rotation.T @ np.asarray(gravity), np.zeros(3))
        self.data = self.model.createData()

    def q(self, q):
        out = np.zeros(self.model.nq)
        out[self.robot._index] = q
        return out

    def v(self, v):
        out = np.zeros(self.model.nv)
        out[self.robot._columns] = v
        return out

    def back(self, tau):
        return np.asarray(tau)[self.robot._columns]

    def hand_force(self, q, force):
        """The world force at the hand point as pinocchio's Force on the hand's joint, LOCAL frame."""
        chain = self.robot.chain
        pin.forwardKinematics(self.model, self.data, self.q(q))
        joint = chain.tip_joint + 1
        local = self.data.oMi[joint].rotation.T @ (self.robot._rotation.T @ force)
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        fext[joint] = pin.Force(local, np.cross(chain.tip_offset, local))
        return fext


def _states(robot, count, seed):
    rng = np.random.default_rng(seed)
    n = robot.n_joints
    for _ in range(count):
        yield (rng.uniform(robot.limits.lower, robot.limits.upper), rng.uniform(-2.0, 2.0, n), rng.uniform(-5.0, 5.0, n))


def test_inverse_dynamics_mass_matrix_bias_and_gravity_are_pinocchios(robot):
    inertias, _ = robot.dynamics()
    ours, theirs = dyn.Dynamics(robot.chain, inertias), Pinocchio(robot)
    model, data, cols = theirs.model, theirs.data, robot._columns
    for q, qd, qdd in _states(robot, 5, seed=1):
        qp, vp, ap = theirs.q(q), theirs.v(qd), theirs.v(qdd)
        mass = pin.crba(model, data, qp)
        mass = np.triu(mass) + np.triu(mass, 1).T  # pinocchio fills the upper triangle
        np.testing.assert_allclose(ours.inverse(q, qd, qdd), theirs.back(pin.rnea(model, data, qp, vp, ap)), rtol=0, atol=1e-10)
        np.testing.assert_allclose(ours.mass_matrix(q), mass[np.ix_(cols, cols)], rtol=0, atol=1e-10)
        np.testing.assert_allclose(ours.bias(q, qd), theirs.back(pin.nonLinearEffects(model, data, qp, vp)), rtol=0, atol=1e-10)
        np.testing.assert_allclose(ours.gravity_torque(q), theirs.back(pin.computeGeneralizedGravity(model, data, qp)), rtol=0, atol=1e-10)


def test_forward_dynamics_under_a_hand_force_is_pinocchios_aba_and_inverts_the_rnea(robot):
    inertias, _ = robot.dynamics()
    ours, theirs = dyn.Dynamics(robot.chain, inertias), Pinocchio(robot)
    rng = np.random.default_rng(2)
    for q, qd, _ in _states(robot, 5, seed=3):
        tau, force = rng.uniform(-3.0, 3.0, robot.n_joints), rng.uniform(-20.0, 20.0, 3)
        expected = theirs.back(pin.aba(theirs.model, theirs.data, theirs.q(q), theirs.v(qd), theirs.v(tau), theirs.hand_force(q, force)))
        qdd = ours.forward(q, qd, tau, force)
        np.testing.assert_allclose(qdd, expected, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.inverse(q, qd, qdd, force), tau, rtol=0, atol=1e-10)


def test_the_hand_force_enters_as_minus_j_transpose_f(robot):
    inertias, _ = robot.dynamics()
    ours = dyn.Dynamics(robot.chain, inertias)
    for q, qd, qdd in _states(robot, 3, seed=4):
        force = np.array([3.0, -1.0, 2.0])
        _, jac = robot.fk_jacobian(q)
        np.testing.assert_allclose(ours.inverse(q, qd, qdd) - ours.inverse(q, qd, qdd, force), jac.T @ force, rtol=0, atol=1e-12)


def test_the_inertias_are_the_reduced_models_links_in_chain_order_and_efforts_in_q_order(arm4):
    inertias, effort = arm4.dynamics()
    model = arm4._model
    assert inertias.count == arm4.chain.n_joints == model.njoints - 1
    for i in range(inertias.count):
        assert inertias.mass[i] == model.inertias[i + 1].mass
        np.testing.assert_array_equal(inertias.com[i], model.inertias[i + 1].lever)
        np.testing.assert_array_equal(inertias.inertia[i], model.inertias[i + 1].inertia)
    # the locked gripper's finger (0.1 kg, 2 cm off the wrist's axis) is lumped into the wrist's link
    wrist = list(arm4.chain.columns).index(arm4.joint_names.index("wrist"))
    assert inertias.mass[wrist] == pytest.approx(0.6)
    assert inertias.com[wrist, 0] == pytest.approx(0.1 * 0.02 / 0.6)
    np.testing.assert_array_equal(effort, [10.0, 10.0, 10.0, 10.0])


def test_inertias_refuse_bad_shapes_masses_and_asymmetric_inertias():
    eye = np.eye(3)[None] * 0.01
    with pytest.raises(ValueError, match="shape|need"):
        dyn.Inertias(np.ones(2), np.zeros((2, 3)), eye)
    with pytest.raises(ValueError, match="> 0"):
        dyn.Inertias(np.zeros(1), np.zeros((1, 3)), eye)
    with pytest.raises(ValueError, match="finite"):
        dyn.Inertias(np.ones(1), np.full((1, 3), np.nan), eye)
    with pytest.raises(ValueError, match="symmetric"):
        dyn.Inertias(np.ones(1), np.zeros((1, 3)), eye + np.array([[[0, 1e-3, 0], [0, 0, 0], [0, 0, 0]]]))


# -- the closed loop ---------------------------------------------------------------------------

CONTROL_DT = 0.04  # s, the shipped control stage's (configs/icub_transport.yaml train_cdmp.dt)


def _pd_law(robot, duration=8.0, control_dt=CONTROL_DT):
    """A PD around a smooth reference, in the affine form of MIC's law: u = qdd_ref +
    Kp (q_ref - q) + Kd (qd_ref - qd) = k_c + K_c [q; qd], Kp 50..400 1/s^2, Kd = 2 sqrt(Kp);
    returns the gains, the feedforward and the reference's start state."""
    n = robot.n_joints
    t = np.arange(int(round(duration / control_dt)) + 1)[:, None] * control_dt
    mid, amp = 0.5 * (robot.limits.lower + robot.limits.upper), 0.25 * (robot.limits.upper - robot.limits.lower)
    w, phase = 2 * np.pi / duration, np.linspace(0.0, 1.0, n)
    q, qd, qdd = mid + amp * np.sin(w * t + phase), amp * w * np.cos(w * t + phase), -amp * w * w * np.sin(w * t + phase)
    kp = np.linspace(50.0, 400.0, n)
    kd = 2.0 * np.sqrt(kp)
    gain = np.broadcast_to(np.concatenate([-np.diag(kp), -np.diag(kd)], axis=1), (t.shape[0], n, 2 * n)).copy()
    return gain, qdd + kp * q + kd * qd, q[0], qd[0]


def test_unactuated_motion_without_gravity_conserves_the_kinetic_energy_to_1e_6_relative_rk4_1ms_1s(robot):
    inertias, _ = robot.dynamics()
    n = robot.n_joints
    q0 = 0.5 * (robot.limits.lower + robot.limits.upper)
    qd0 = np.random.default_rng(5).uniform(-1.0, 1.0, n)
    # the impedance law with a zero M0 and zero gains, gravity off: tau = 0 u + g = 0
    run = dyn.simulate(robot.chain, inertias, q0, qd0, np.zeros((1, n, 2 * n)), np.zeros((1, n)), control_dt=1.0, sim_dt=1e-3,
                       steps=1000, model_based=False, fixed_mass=np.zeros((n, n)), gravity=np.zeros(3), integrator="rk4",
                       record_every=10)  # fmt: skip
    assert not np.any(run.torque)
    assert np.ptp(run.q[0], axis=0).max() > 0.3  # it did move
    ours = dyn.Dynamics(robot.chain, inertias, gravity=np.zeros(3))
    energy = np.array([ours.kinetic_energy(q, qd) for q, qd in zip(run.q[0], run.qd[0])])
    assert energy[0] > 0
    assert np.abs(energy / energy[0] - 1.0).max() < 1e-6


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_computed_torque_with_the_exact_model_and_no_force_reproduces_the_double_integrator(icub, integrator):
    inertias, _ = icub.dynamics()
    gain, feedforward, q0, qd0 = _pd_law(icub)
    common = dict(control_dt=CONTROL_DT, sim_dt=1e-3, steps=8000, integrator=integrator, record_every=5)
    ours = dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, model_based=True, **common)
    ideal = dyn.reference(icub.chain, q0, qd0, gain, feedforward, **common)
    assert ours.diverged[0] == ideal.diverged[0] == -1
    assert np.abs(ours.q - ideal.q).max() < 1e-6
    assert np.abs(ours.hand - ideal.hand).max() < 1e-6
    np.testing.assert_array_equal(ours.t, ideal.t)
    np.testing.assert_array_equal(ours.saturated, 0)
    # and the hand is where core.chain puts it
    np.testing.assert_allclose(ours.hand[0, -1], icub.fk_jacobian(ours.q[0, -1])[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_halving_the_time_step_moves_the_hand_path_by_less_than_0_1_mm(icub, integrator):
    inertias, effort = icub.dynamics()
    gain, feedforward, q0, qd0 = _pd_law(icub)
    fixed = dyn.Dynamics(icub.chain, inertias).mass_matrix(q0)
    paths = []
    for sim_dt, every in ((1e-3, 1), (5e-4, 2)):
        run = dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, control_dt=CONTROL_DT, sim_dt=sim_dt,
                           steps=8 * every * 1000, model_based=False, fixed_mass=fixed, force=[0.0, 0.0, -5.0], start=3.0,
                           duration=0.2, effort=effort, integrator=integrator, record_every=every)  # fmt: skip
        paths.append(run.hand[0])
    assert np.linalg.norm(paths[0] - paths[1], axis=1).max() < 1e-4


def test_a_push_changes_nothing_before_it_starts_and_moves_the_hand_its_way(icub):
    inertias, _ = icub.dynamics()
    gain, feedforward, q0, qd0 = _pd_law(icub, duration=1.0)
    common = dict(control_dt=CONTROL_DT, sim_dt=1e-3, steps=600, model_based=True)
    calm = dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, **common)
    pushed = dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, force=[0.0, 0.0, 10.0], start=0.2, duration=0.1, **common)
    np.testing.assert_array_equal(pushed.q[:, :201], calm.q[:, :201])  # the state at 0.2 s: not pushed yet
    assert not np.array_equal(pushed.q[:, 202], calm.q[:, 202])
    lift = pushed.hand[0, 300, 2] - calm.hand[0, 300, 2]
    assert lift > 1e-4  # pushed up for 0.1 s, the hand is higher at its end
    assert np.abs(pushed.hand[0, -1] - calm.hand[0, -1]).max() < lift  # and the PD pulls it back


def test_the_law_is_held_over_each_control_step_on_the_runs_own_clock(arm4):
    n = arm4.n_joints
    rng = np.random.default_rng(6)
    gain, feedforward = rng.normal(size=(5, n, 2 * n)) * 0.1, rng.normal(size=(5, n))
    run = dyn.reference(arm4.chain, np.zeros((2, n)), np.zeros((2, n)), gain, feedforward, control_dt=0.01, sim_dt=1e-3,
                        steps=70, t0=[0.0, 0.015], integrator="euler")  # fmt: skip
    for b in range(2):
        for k in range(71):
            c = min(int(np.floor(run.t[b, k] / 0.01 + 1e-9)), 4)  # the last control step held
            state = np.concatenate([run.q[b, k], run.qd[b, k]])
            np.testing.assert_allclose(run.command[b, k], feedforward[c] + gain[c] @ state, rtol=0, atol=1e-13)
    assert run.torque is None and run.saturated is None


def test_a_tiny_effort_limit_clips_the_torque_and_counts_the_saturated_steps(icub):
    inertias, effort = icub.dynamics()
    gain, feedforward, q0, qd0 = _pd_law(icub, duration=0.5)
    common = dict(control_dt=CONTROL_DT, sim_dt=1e-3, steps=500, model_based=True)
    free = dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, effort=np.full(icub.n_joints, np.inf), **common)
    np.testing.assert_array_equal(free.saturated, 0)
    assert np.abs(free.torque).max() > 0.05
    assert np.array_equal(free.q, dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, effort=effort, **common).q)
    tiny = dyn.simulate(icub.chain, inertias, q0, qd0, gain, feedforward, effort=np.full(icub.n_joints, 0.05), **common)
    assert np.abs(tiny.torque).max() <= 0.05
    assert (tiny.saturated > 0).any() and (tiny.saturated <= 500).all()
    assert np.abs(tiny.hand - free.hand).max() > 1e-3  # the arm sags: it no longer tracks


def test_a_batch_equals_its_runs_one_at_a_time_bit_for_bit(icub):
    inertias, effort = icub.dynamics()
    gain, feedforward, q0, qd0 = _pd_law(icub, duration=2.0)
    rng = np.random.default_rng(7)
    batch = 3
    starts = q0 + rng.uniform(-0.05, 0.05, (batch, icub.n_joints))
    forces, start, duration, t0 = rng.uniform(-8.0, 8.0, (batch, 3)), [0.1, 0.25, 0.4], [0.2, 0.1, 0.3], [0.0, 0.5, 1.0]
    fixed = dyn.Dynamics(icub.chain, inertias).mass_matrix(q0)
    for integrator, model_based in (("rk4", True), ("euler", False)):
        common = dict(control_dt=CONTROL_DT, sim_dt=1e-3, steps=600, model_based=model_based, fixed_mass=fixed, effort=effort,
                      integrator=integrator, record_every=3)  # fmt: skip
        together = dyn.simulate(icub.chain, inertias, starts, qd0, gain, feedforward, force=forces, start=start,
                                duration=duration, t0=t0, **common)  # fmt: skip
        for b in range(batch):
            alone = dyn.simulate(icub.chain, inertias, starts[b], qd0, gain, feedforward, force=forces[b:b + 1], start=start[b],
                                 duration=duration[b], t0=t0[b], **common)  # fmt: skip
            for name in ("t", "q", "qd", "command", "torque", "hand", "saturated", "diverged"):
                assert np.array_equal(getattr(together, name)[b], getattr(alone, name)[0]), name


def test_a_diverging_run_stops_with_its_step_and_nan_records_the_others_go_on(arm4):
    inertias, _ = arm4.dynamics()
    n = arm4.n_joints
    q0 = np.tile(0.5 * (arm4.limits.lower + arm4.limits.upper), (2, 1))
    # a finite but absurd push from 0.1 s on: the velocity overflows within a few steps
    force = np.array([[0.0, 0.0, 0.0], [1e300, 0.0, 0.0]])
    run = dyn.simulate(arm4.chain, inertias, q0, np.zeros((2, n)), np.zeros((1, n, 2 * n)), np.zeros((1, n)), control_dt=0.05,
                       sim_dt=1e-3, steps=200, model_based=True, force=force, start=0.1, duration=1.0)  # fmt: skip
    assert run.diverged[0] == -1 and np.isfinite(run.q[0]).all()
    step = run.diverged[1]
    assert 100 < step < 110
    assert np.isfinite(run.q[1, :step]).all() and np.isnan(run.q[1, step:]).all() and np.isnan(run.hand[1, step:]).all()


def test_the_simulation_refuses_what_it_cannot_run(arm4):
    inertias, _ = arm4.dynamics()
    n = arm4.n_joints
    args = (arm4.chain, inertias, np.zeros(n), np.zeros(n), np.zeros((1, n, 2 * n)), np.zeros((1, n)))
    ok = dict(control_dt=0.01, sim_dt=1e-3, steps=10)
    with pytest.raises(ValueError, match="fixed_mass"):
        dyn.simulate(*args, model_based=False, **ok)
    with pytest.raises(ValueError, match="integrator"):
        dyn.simulate(*args, model_based=True, integrator="leapfrog", **ok)
    with pytest.raises(ValueError, match="start and duration"):
        dyn.simulate(*args, model_based=True, force=[1.0, 0.0, 0.0], **ok)
    with pytest.raises(ValueError, match="gain"):
        dyn.simulate(arm4.chain, inertias, np.zeros(n), np.zeros(n), np.zeros((1, n, n)), np.zeros((1, n)), model_based=True, **ok)
    with pytest.raises(ValueError, match="inertias"):
        dyn.Dynamics(arm4.chain, dyn.Inertias(np.ones(2), np.zeros((2, 3)), np.zeros((2, 3, 3))))
