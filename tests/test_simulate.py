"""The simulate stage (issue 24): the control stage's minimal intervention control under rigid-body
dynamics, pushes as forces; core.forces' measures of a push; evaluate's scores of the simulated
motion. core.dynamics itself is tested against pinocchio in tests/test_dynamics.py."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from pipeline.core import dynamics, forces
from pipeline.robots import make_robot
from pipeline.config import load_config
from tests.conftest import REPO, SMALL, lamic

ICUB = "configs/icub_transport.yaml"


@pytest.fixture(scope="module")
def arm(icub_copy):
    """The shipped iCub config run at a test's size."""
    return icub_copy


def _read(root, name: str) -> tuple[dict, dict]:
    with h5py.File(root / "runs" / "icub_transport" / name) as f:
        data = {}
        f.visititems(lambda key, obj: data.__setitem__(key, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        return data, dict(f.attrs)


def test_computed_torque_with_the_exact_model_is_the_double_integrator_the_lqt_assumed(arm):
    _, attrs = _read(arm, "sim.h5")
    metrics = json.loads(attrs["metrics"])
    assert attrs["controller"] == "computed_torque" and attrs["integrator"] == "rk4"
    assert metrics["sim_model_gap"][0] < 1e-9  # m: the hand against the held law integrated as qdd = u
    # and the 1 kHz execution of the held law is close to, not equal to, the LQT's discrete states (27)
    assert 1e-6 < metrics["sim_kinematic_gap"][0] < 0.05


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_halving_the_step_moves_the_executed_hand_path_by_less_than_a_tenth_of_a_millimetre(arm, integrator, monkeypatch):
    if integrator == "euler":
        monkeypatch.chdir(arm)
        result = lamic("simulate", "--config", ICUB, *SMALL, "--set", "simulate.integrator=euler")
        assert result.exit_code == 0, result.stderr
    _, attrs = _read(arm, "sim.h5")
    assert attrs["integrator"] == integrator
    assert 0.0 <= attrs["convergence"] < 1e-4


def test_a_window_without_force_retraces_the_unpushed_run_and_a_push_moves_the_hand(arm):
    config = load_config(arm / ICUB)
    robot = make_robot(config)
    inertias, effort = robot.dynamics()
    control, _ = _read(arm, "control.h5")
    n, t = robot.n_joints, control["t"]
    gain, feedforward = control["position/gains"], control["position/feedforward"]
    start = control["reference"][0]
    common = dict(gain=gain, feedforward=feedforward, control_dt=t[1] - t[0], sim_dt=1e-3, model_based=True, effort=effort)
    free = dynamics.simulate(robot.chain, inertias, start[:n], start[n:], steps=3000, **common)
    begin = np.array([400, 1234, 2000])  # sim steps, one of them inside a control step
    window = dict(q0=free.q[0, begin], qd0=free.qd[0, begin], t0=begin * 1e-3, steps=500)
    still = dynamics.simulate(robot.chain, inertias, **window, **common)
    for b, k in enumerate(begin):
        np.testing.assert_array_equal(still.hand[b], free.hand[0, k : k + 501])
    pushed = dynamics.simulate(robot.chain, inertias, **window, force=np.array([[0.0, 0.0, 5.0]] * 3),
                               start=begin * 1e-3, duration=0.2, **common)
    response = forces.responses(pushed.hand, still.hand, 1e-3, 200, 1e-3)
    assert (response["peak"] > 1e-3).all() and (response["gap"][:, 0] == 0).all()
    assert (pushed.hand[:, 200, 2] > still.hand[:, 200, 2]).all()  # pushed up, it went up


def test_the_pushes_follow_the_cartesian_covariances_extreme_directions(arm):
    sim, _ = _read(arm, "sim.h5")
    fused, _ = _read(arm, "fused.h5")
    high, low, variance = sim["pushes/direction_high"], sim["pushes/direction_low"], sim["pushes/variance"]
    count = high.shape[0]
    np.testing.assert_allclose(np.linalg.norm(high, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(high * low, axis=1), 0.0, atol=1e-12)
    cov = fused["gmr/cartesian/cov"][:, :3, :3]
    for i, when in enumerate(sim["pushes/time"]):
        c = np.stack([[np.interp(when, fused["t"], cov[:, a, b]) for b in range(3)] for a in range(3)])
        assert high[i] @ c @ high[i] == pytest.approx(variance[i], rel=1e-9)
        assert low[i] @ c @ low[i] == pytest.approx(variance[count + i], rel=1e-9)
        assert variance[i] == pytest.approx(np.linalg.eigvalsh(c)[-1], rel=1e-9)


def test_the_pd_baseline_has_constant_gains_of_mics_mean_stiffness_and_damping(arm):
    _, attrs = _read(arm, "sim.h5")
    control, _ = _read(arm, "control.h5")
    gain = control["position/gains"]
    n = gain.shape[1]
    assert attrs["pd_stiffness"] == pytest.approx(np.mean(np.trace(-gain[:, :, :n], axis1=1, axis2=2)) / n, rel=1e-12)
    assert attrs["pd_damping"] == pytest.approx(np.mean(np.trace(-gain[:, :, n:], axis1=1, axis2=2)) / n, rel=1e-12)
    sim, _ = _read(arm, "sim.h5")
    for name in ("computed_torque", "impedance", "pd"):
        assert sim[f"{name}/pushes/gap"].shape[0] == 2 * sim["pushes/time"].shape[0]
        assert np.isfinite(sim[f"{name}/torque"]).all()


def test_effort_limits_in_the_config_clip_the_torque_and_the_saturation_is_reported(arm, tmp_path, monkeypatch):
    shutil.copytree(arm / "runs", tmp_path / "runs")
    (tmp_path / "configs").mkdir()
    shutil.copy(arm / ICUB, tmp_path / ICUB)
    monkeypatch.chdir(tmp_path)
    result = lamic("simulate", "--config", ICUB, *SMALL, "--set", "simulate.effort=[0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]")
    assert result.exit_code == 0, result.stderr
    assert "hit their URDF effort limits" not in result.stderr and "effort limits at" in result.stderr
    _, attrs = _read(tmp_path, "sim.h5")
    assert attrs["effort_source"] == "simulate.effort"
    share = json.loads(attrs["metrics"])["sim_saturation_share"][0]
    assert 0.0 < share < 1.0
    sim, _ = _read(tmp_path, "sim.h5")
    assert np.abs(sim["torque"]).max() <= 0.5 + 1e-12


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("simulate.dt=0.003", "simulate.dt (0.003 s) must divide train_cdmp.dt (0.04 s)"),
        ("simulate.push_duration=1.5", "simulate.push_duration (1.5 s) must be shorter than simulate.push_window ("),
        ("simulate.effort=[1.0, 2.0]", "simulate.effort needs 7 values (N m), one per robot.joints; got 2"),
        ("simulate.integrator=leapfrog", "simulate.integrator"),
    ],
)
def test_a_bad_simulate_section_is_refused_in_one_line(arm, monkeypatch, override, fragment):
    monkeypatch.chdir(arm)
    result = lamic("simulate", "--config", ICUB, *SMALL, "--set", override)
    assert result.exit_code == 2
    assert fragment in result.stderr and len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr


def test_evaluate_scores_the_simulated_motion_beside_the_kinematic_one(arm):
    written = json.loads((arm / "reports" / "icub_transport" / "metrics.json").read_text())
    metrics, claims = written["metrics"], [row["claim"] for row in written["verdicts"]]
    for key in ("sim_min_obstacle_distance", "sim_min_link_distance", "sim_goal_error", "sim_joint_limit_violations",
                "sim_computed_torque_ratio", "sim_pd_effort_motion", "sim_convergence"):
        assert key in metrics
    assert metrics["sim_min_obstacle_distance"] == pytest.approx(metrics["min_obstacle_distance"], abs=0.02)
    for claim in ("under dynamics (computed_torque): the hand keeps the safety radius",
                  "under dynamics (computed_torque): no arm link touches an obstacle",
                  "under dynamics (computed_torque): the goal is reached",
                  "under dynamics (computed_torque): no joint leaves its limits",
                  "under dynamics (computed_torque): the closed loop is stable, every push's deviation decays",
                  "under dynamics (computed_torque): every push recovers within the window",
                  "minimal intervention as effort: computed_torque spends less torque than the constant-gain PD"):
        assert claim in claims


def test_a_push_recovers_when_its_gap_stays_inside_the_tolerance_to_the_windows_end():
    k, on = 11, 3
    gap = np.zeros((4, k))
    gap[1, 2:6] = 0.01  # leaves during the push, back at sample 6: 3 samples after the push's end
    gap[2, -1] = 0.01  # outside at the last sample: not recovered
    gap[3, 1] = 0.01  # outside only while pushed: recovered at once
    free = np.zeros((4, k, 3))
    pushed = free.copy()
    pushed[:, :, 0] = gap
    out = forces.responses(pushed, free, 0.1, on, 1e-3)
    np.testing.assert_allclose(out["recovery"][[0, 1, 3]], [0.0, 0.3, 0.0])
    assert np.isnan(out["recovery"][2])
    np.testing.assert_allclose(out["peak"], [0.0, 0.01, 0.01, 0.01])
    np.testing.assert_allclose(out["mean"], gap.mean(axis=1))


def test_the_pd_law_commands_the_nominal_acceleration_on_the_nominal_state_and_resists_a_gap():
    rng = np.random.default_rng(4)
    states, commands = rng.normal(size=(6, 4)), rng.normal(size=(6, 2))
    gain, feedforward = forces.pd_law(states, commands, 50.0, 14.0)
    u = feedforward + np.einsum("tij,tj->ti", gain, states)
    np.testing.assert_allclose(u, commands, atol=1e-12)
    pushed = states + np.array([0.1, 0.0, 0.0, 0.0])
    u = feedforward + np.einsum("tij,tj->ti", gain, pushed)
    np.testing.assert_allclose(u[:, 0] - commands[:, 0], -5.0, atol=1e-12)
    assert forces.effort(np.ones((3, 2)), np.zeros((3, 2)), 0.5) == pytest.approx(3.0)


def test_the_shipped_configs_name_the_paper_controller_and_its_defaults(arm):
    config = load_config(REPO / ICUB)
    assert (config.simulate.controller, config.simulate.dt, config.simulate.push_force, config.simulate.push_duration) == (
        "computed_torque", 1e-3, 5.0, 0.2)
