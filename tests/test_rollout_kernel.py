"""The compiled arm rollout (core.rollout_kernel) against its references: pinocchio for the
kinematics, the numpy path (core.cdmp.avoidance_rollouts) for the rollouts.

Equivalence is stated per row, by the row's own conditioning. Bitwise equality is not the goal:
the kernel rounds differently (libm's tanh instead of numpy's, a 3 x 3 Cholesky instead of LU),
and stiff rows amplify one ulp into much more. The yardstick is the row's one-ulp sensitivity S:
the largest change of q (rad) that the numpy path shows under one ulp of log gamma or log beta,
either way, or under one ulp of rounding noise at every step in tanh, FK, the Jacobian and the
field (a few seeded draws: the kernel rounds at every step too).

* Rows with S < 1e-13 are *well-conditioned*; there the kernel agrees to 1e-12. The decade
  between the two is the margin for estimating S from a few draws: selected by one ulp of log
  gamma alone below 1e-12 (the issue's first rule), rows just under the line were measured to
  differ by up to 1.6e-12.
* On the other, *stiff*, rows the kernel's difference is of the size of S: its median ratio to
  S is at most 1, and no row exceeds ten times S. Measured: medians 0.3-0.5, largest 1.6-2.6 on
  these rows; on the shipped run's saturated rows, where tanh rounds to exactly +-1 and a joint
  sits on its limit, up to 6.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from pipeline.core import dmp, fields, rollout_kernel
from pipeline.core.cdmp import avoidance_rollouts, fajen_rollouts
from pipeline.core.chain import fk_jacobian as chain_fk_jacobian
from pipeline.core.demos import synthetic_joint_demos
from pipeline.core.rollout_kernel import Rollouts, fk_jacobian_batch
from pipeline.robots import UrdfArm

from conftest import REPO

WELL = 1e-13  # rad: S below this makes a row well-conditioned
AGREE = 1e-12  # rad: the agreement on well-conditioned rows
ARM4 = REPO / "tests" / "data" / "arm4.urdf"


def compiled_fk(robot, q):
    c = robot.chain
    return fk_jacobian_batch(c.parents, c.rotations, c.translations, c.axes, c.columns, c.tip_joint, c.tip_offset, q)


def arm4(joints=("yaw", "shoulder", "elbow", "wrist"), base_xyz=(0.1, -0.2, 0.3), base_rpy=(0.3, -0.2, 1.0)):
    return UrdfArm(ARM4, list(joints), "tool", list(base_xyz), list(base_rpy), {"gripper": 0.02}, "test")


@pytest.mark.parametrize("name", ["icub", "arm4", "arm4 in another joint order"])
def test_compiled_kinematics_equal_pinocchio(name, icub):
    robot = {"icub": icub, "arm4": arm4(), "arm4 in another joint order": arm4(("elbow", "yaw", "wrist", "shoulder"))}[name]
    q = np.random.default_rng(7).uniform(robot.limits.lower, robot.limits.upper, (200, robot.n_joints))
    x, jac = compiled_fk(robot, q)
    for b in range(len(q)):
        x_pin, jac_pin = robot.fk_jacobian(q[b])  # pinocchio, the oracle
        np.testing.assert_allclose(x[b], x_pin, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac[b], jac_pin, rtol=0, atol=1e-12)
        x_np, jac_np = chain_fk_jacobian(robot.chain, q[b])  # the readable reference
        np.testing.assert_allclose(x_np, x_pin, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac_np, jac_pin, rtol=0, atol=1e-12)


def test_a_prismatic_joint_leaves_the_rollouts_to_numpy():
    robot = UrdfArm(ARM4, ["yaw", "shoulder", "elbow", "wrist", "gripper"], "tool", [0, 0, 0], [0, 0, 0], {}, "test")
    assert robot.chain is None
    model, bounds = _model(robot, n_steps=10)
    chosen = fajen_rollouts(model, bounds, robot.fk_jacobian_batch, robot.chain, cutoff=False, dt=0.04, n_steps=10,
                            damping=1e-2, pinv_damping=1e-3)  # fmt: skip
    assert not isinstance(chosen, Rollouts)


def test_the_kernel_is_chosen_for_a_revolute_chain_unless_told_not_to(icub):
    model, bounds = _model(icub, n_steps=10)
    common = dict(cutoff=False, dt=0.04, n_steps=10, damping=1e-2, pinv_damping=1e-3)
    assert isinstance(fajen_rollouts(model, bounds, icub.fk_jacobian_batch, icub.chain, **common), Rollouts)
    assert not isinstance(fajen_rollouts(model, bounds, icub.fk_jacobian_batch, icub.chain, compiled=False, **common), Rollouts)
    assert not isinstance(fajen_rollouts(model, None, icub.fk_jacobian_batch, icub.chain, **common), Rollouts)


def _model(robot, n_steps: int):
    """A constrained DMP through the middle of the arm's range, n_steps steps of 0.04 s."""
    lo, hi = robot.limits.lower, robot.limits.upper
    span = hi - lo
    (t, q, _), = synthetic_joint_demos(
        lo + 0.3 * span, lo + 0.6 * span, lo + 0.45 * span, via_at=0.5, count=1, duration=0.04 * n_steps, dt=0.04,
        deviation=0.0, duration_spread=0.0, warp=0.0, noise=0.0, velocity_noise=0.0, rng=np.random.default_rng(0),
    )  # fmt: skip
    bounds = dmp.TanhBounds(lo, hi)
    return dmp.fit(t, bounds.to_free(q), n_basis=20, alpha=4.0, kp=1600.0, kv=80.0, ridge=1e-8), bounds


class Rows:
    """A batch of Fajen rollouts on the iCub arm over learn-hyper's (gamma, beta) box."""

    def __init__(self, icub, cutoff: bool, count: int = 40, n_steps: int = 100, field_map: str = "joint"):
        (t, q, _), = synthetic_joint_demos(
            np.array([-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]), np.array([-0.8, 0.9, 0.2, 0.8, 0.0, 0.0, 0.0]),
            np.array([-1.3, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0]), via_at=0.5, count=1, duration=0.04 * n_steps, dt=0.04,
            deviation=0.0, duration_spread=0.0, warp=0.0, noise=0.0, velocity_noise=0.0, rng=np.random.default_rng(0),
        )  # fmt: skip
        self.bounds = dmp.TanhBounds(icub.limits.lower, icub.limits.upper)
        self.model = dmp.fit(t, self.bounds.to_free(q), n_basis=20, alpha=4.0, kp=1600.0, kv=80.0, ridge=1e-8)
        rng = np.random.default_rng(11)
        self.obstacles = icub.fk(q[len(q) // 2]) + rng.uniform(-0.05, 0.05, (count, 3))
        self.log_gamma = rng.uniform(np.log(300.0), np.log(30000.0), count)
        self.log_beta = rng.uniform(np.log(0.5), np.log(10.0), count)
        self.icub, self.cutoff = icub, cutoff
        # mu per map: 1e-3 m for J^+ (train_cdmp.pinv_damping's default), 1e-2 for (J D)^+
        pinv = 1e-3 if field_map == "joint" else 1e-2
        self.common = dict(dt=0.04, n_steps=n_steps, damping=1e-2, pinv_damping=pinv, field_map=field_map)
        self.numpy = fajen_rollouts(self.model, self.bounds, icub.fk_jacobian_batch, None, cutoff=cutoff, **self.common)

    def run(self, rollouts, log_gamma=None, log_beta=None):
        lg = self.log_gamma if log_gamma is None else log_gamma
        lb = self.log_beta if log_beta is None else log_beta
        return rollouts(self.obstacles, np.exp(lg), np.exp(lb))

    def compiled(self):
        return self.run(fajen_rollouts(self.model, self.bounds, self.icub.fk_jacobian_batch, self.icub.chain,
                                       cutoff=self.cutoff, **self.common))  # fmt: skip

    def deviation(self, q, reference) -> np.ndarray:
        """Per row, max |q - reference| over steps and joints, (B,) rad."""
        return np.abs(q - reference).max(axis=(1, 2))

    def gamma_ulp(self, reference) -> np.ndarray:
        """Per row, the largest move of q under one ulp of log gamma, either way (the issue's rule)."""
        return np.max([self.deviation(self.run(self.numpy, np.nextafter(self.log_gamma, side))[0].q, reference)
                       for side in (-np.inf, np.inf)], axis=0)  # fmt: skip

    def sensitivity(self, reference, draws: int = 4) -> np.ndarray:
        """Per row, S of the module docstring, (B,) rad."""
        moves = [self.gamma_ulp(reference)]
        moves += [self.deviation(self.run(self.numpy, None, np.nextafter(self.log_beta, side))[0].q, reference)
                  for side in (-np.inf, np.inf)]  # fmt: skip
        gamma, beta = np.exp(self.log_gamma), np.exp(self.log_beta)
        for seed in range(draws):
            noise = RoundingNoise(np.random.default_rng(seed))
            field = lambda x, xd: noise(fields.fajen(x, xd, self.obstacles, gamma, beta, cutoff=self.cutoff))  # noqa: E731
            out, _, _ = avoidance_rollouts(self.model, noise.bounds(self.bounds), noise.kinematics(self.icub.fk_jacobian_batch),
                                           field, batch=len(gamma), **self.common)  # fmt: skip
            moves.append(self.deviation(out.q, reference))
        return np.max(moves, axis=0)


class RoundingNoise:
    """One ulp, up or down at random, added to every value that passes through it."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def __call__(self, a: np.ndarray) -> np.ndarray:
        return np.nextafter(a, np.where(self.rng.random(np.shape(a)) < 0.5, -np.inf, np.inf))

    def kinematics(self, fk):
        return lambda q: tuple(self(v) for v in fk(q))

    def bounds(self, bounds):
        noise = self

        class Noisy:
            def bounded_and_derivative(self, xi):
                return tuple(noise(v) for v in bounds.bounded_and_derivative(xi))

        return Noisy()


MAPS = [(False, "joint"), (True, "joint"), (False, "tanh"), (True, "tanh")]


@pytest.fixture(scope="module", params=MAPS, ids=[f"{'cut-off' if c else 'eq. 12'}, {m} map" for c, m in MAPS])
def rows(request, icub):
    """The rows, both paths' results and every row's S, for each field and field map."""
    cutoff, field_map = request.param
    rows = Rows(icub, cutoff=cutoff, field_map=field_map)
    rows.reference, rows.x_ref, rows.xd_ref = rows.run(rows.numpy)
    rows.out, rows.x, rows.xd = rows.compiled()
    rows.S = rows.sensitivity(rows.reference.q)
    return rows


def test_well_conditioned_rows_agree_to_1e_12(rows):
    reference, out = rows.reference, rows.out
    well = rows.S < WELL
    assert well.sum() >= 10, "too few well-conditioned rows for the comparison to mean anything"
    assert np.all(rows.deviation(out.q, reference.q)[well] <= AGREE)
    assert np.all(rows.deviation(out.xi, reference.xi)[well] <= AGREE)
    np.testing.assert_allclose(rows.x[well], rows.x_ref[well], rtol=0, atol=AGREE)
    # velocities and the coupling carry their own scales: 1e-12 relative to each row's largest
    for ours, theirs in ((rows.xd, rows.xd_ref), (out.qd, reference.qd), (out.coupling, reference.coupling)):
        scale = np.abs(theirs[well]).max(axis=(1, 2), keepdims=True)
        assert np.all(np.abs(ours[well] - theirs[well]) <= AGREE * np.maximum(scale, 1.0))


def test_stiff_rows_differ_by_their_own_one_ulp_sensitivity(rows):
    stiff = rows.S >= WELL
    assert stiff.sum() >= 3, "no stiff rows: the box no longer reaches the stiff regime"
    ratio = rows.deviation(rows.out.q, rows.reference.q)[stiff] / rows.S[stiff]
    assert np.median(ratio) <= 1.0
    assert ratio.max() <= 10.0


def test_a_diverging_rollout_is_an_error_at_the_same_step_on_both_paths(icub):
    rows = Rows(icub, cutoff=False, count=3, n_steps=20)
    rows.log_gamma[1] = np.inf  # gamma = inf: the coupling is not finite from the first step
    with pytest.raises(dmp.DivergenceError) as numpy_error:
        rows.run(rows.numpy)
    with pytest.raises(dmp.DivergenceError) as compiled_error:
        rows.compiled()
    assert (compiled_error.value.step, compiled_error.value.reason) == (numpy_error.value.step, numpy_error.value.reason)


def test_a_field_diverging_after_idle_steps_is_an_error_at_the_same_later_step_on_both_paths(icub):
    # row 1's obstacle lies behind the start's motion, so the cut-off keeps its infinite field
    # idle until the path turns towards it: both paths must find it at that step, not before
    rows = Rows(icub, cutoff=True, count=3, n_steps=20)
    _, x, xd = rows.run(rows.numpy)
    heading = xd[1, 1] / np.linalg.norm(xd[1, 1])
    rows.obstacles[1] = x[1, 0] - 0.2 * heading
    rows.log_gamma[1] = np.inf
    with pytest.raises(dmp.DivergenceError) as numpy_error:
        rows.run(rows.numpy)
    with pytest.raises(dmp.DivergenceError) as compiled_error:
        rows.compiled()
    assert numpy_error.value.step > 0
    assert numpy_error.value.reason == "the coupling term is not finite"
    assert (compiled_error.value.step, compiled_error.value.reason) == (numpy_error.value.step, numpy_error.value.reason)


def diverges(run) -> dmp.DivergenceError:
    """The DivergenceError ``run()`` raises, every RuntimeWarning made an error: none may come first."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(dmp.DivergenceError) as err:
            run()
    return err.value


STATE, COUPLING = "the state is not finite", "the coupling term is not finite"
# Arithmetic past the float range in the arm's rollouts, in row 1 of three (gamma) or in all (the
# model, the damping): (cut-off, change, (step, reason)). Each gamma lies at least a factor 1.4 inside
# the range of gamma that fails at its step (measured), so no rounding of either path moves it.
OVERFLOWS = {
    # the kick builds up until pull - kp xi - tau kv xi' overflows (numpy's "overflow in subtract")
    "gamma = 1e300: the state overflows in the step": (False, dict(gamma=1e300), (14, STATE)),
    "gamma = 1e307: gamma phi exp(-beta phi) / |a x xd| overflows": (False, dict(gamma=1e307), (0, COUPLING)),
    "gamma = 1e307 under the cut-off": (True, dict(gamma=1e307), (2, COUPLING)),
    "kp = 1e300: kp xi overflows": (False, dict(kp=1e300), (2, STATE)),
    # before the first step, in the forcing (the kernel's too, computed once in Rollouts)
    "kp = 1.5e308: kp g overflows": (False, dict(kp=1.5e308), (1, STATE)),
    # gamma = 1e6 flings a joint to tanh = +-1 exactly (xi ~ 6e4 at step 2), and damping^2 underflows:
    # D / (D^2 + damping^2) is 0 / 0, which the kernel raised as a ZeroDivisionError
    "damping = 1e-300 at a saturated joint: 0 / 0": (False, dict(gamma=1e6, damping=1e-300), (3, STATE)),
    # |xd|^2 overflows in the field, whose gain is then 0 (inactive) and its direction not finite: the
    # kernel took the row as idle and found the state one step later
    "start velocity + 1e200: |xd|^2 overflows in the field": (False, dict(start_velocity=1e200), (0, COUPLING)),
}


def overflowing(icub, cutoff, gamma=None, kp=None, damping=None, start_velocity=None) -> Rows:
    """Three of the rows, changed as an OVERFLOWS case says."""
    rows = Rows(icub, cutoff=cutoff, count=3, n_steps=20)
    if gamma is not None:
        rows.log_gamma[1] = np.log(gamma)
    if kp is not None:
        rows.model = dataclasses.replace(rows.model, kp=kp)
    if start_velocity is not None:
        rows.model = dataclasses.replace(rows.model, start_velocity=rows.model.start_velocity + start_velocity)
    if damping is not None:
        rows.common = {**rows.common, "damping": damping}
    rows.numpy = fajen_rollouts(rows.model, rows.bounds, icub.fk_jacobian_batch, None, cutoff=cutoff, **rows.common)
    return rows


@pytest.mark.parametrize("case", OVERFLOWS)
def test_an_overflow_is_lamics_error_at_the_same_step_on_both_paths_and_no_warning(icub, case):
    cutoff, change, expected = OVERFLOWS[case]
    rows = overflowing(icub, cutoff, **change)
    numpy_error = diverges(lambda: rows.run(rows.numpy))
    compiled_error = diverges(rows.compiled)  # Rollouts is built inside: its forcing is checked too
    assert (numpy_error.step, numpy_error.reason) == expected
    assert (compiled_error.step, compiled_error.reason) == expected
    assert str(compiled_error) == str(numpy_error)


def test_the_numpy_path_under_khatib_past_the_float_range_is_lamics_error_at_its_step(icub):
    # eta (1/rho - 1/rho0) / rho^3 overflows where the hand enters rho0 = 0.5 m, at the start
    rows = Rows(icub, cutoff=False, count=1, n_steps=20)
    _, x, _ = rows.run(rows.numpy)
    obstacle = x[0, 5] + np.array([0.0, 0.0, 0.05])
    field = lambda x, xd: fields.khatib(x, obstacle, 1e307, 0.5)  # noqa: E731
    error = diverges(lambda: avoidance_rollouts(rows.model, rows.bounds, icub.fk_jacobian_batch, field, batch=1, **rows.common))
    assert (error.step, error.reason) == (0, COUPLING)


def test_at_a_tie_between_rows_both_paths_report_the_state(icub, monkeypatch):
    # core.dmp.rollout checks every row's state before any row's coupling: when row 0's coupling and
    # row 1's state stop being finite at the same step it reports the state, and so must the kernel
    rows = Rows(icub, cutoff=False, count=2, n_steps=20)

    def coupling(t, q, qd):  # row 1: a finite 1e308 at step 4, kp xi overflows at 5; row 0: inf at 6
        p = np.zeros((2, 7))
        p[1] = 1e308 if round(t / 0.04) == 4 else 0.0
        p[0] = np.inf if round(t / 0.04) == 6 else 0.0
        return p

    error = diverges(lambda: dmp.rollout(rows.model, dt=0.04, n_steps=20, coupling=coupling, batch=2))
    assert (error.step, error.reason) == (6, STATE)

    def kernel(*args):  # the same failures, as the kernel writes them: (code, step) per row
        args[-1][:] = [[rollout_kernel.COUPLING_NOT_FINITE, 6], [rollout_kernel.STATE_NOT_FINITE, 6]]

    monkeypatch.setattr(rollout_kernel, "_rollouts", kernel)
    error = diverges(rows.compiled)
    assert (error.step, error.reason) == (6, STATE)
