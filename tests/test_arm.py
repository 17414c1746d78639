"""The arm experiment up to fusion: robots, demonstrations (synthetic and recorded), fit, fuse."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline.core.demos import to_common_grid
from tests.conftest import REPO, SMALL, lamic

ICUB = "configs/icub_transport.yaml"


@pytest.fixture
def arm_dir(icub_run, tmp_path, monkeypatch):
    """A fresh working directory with the iCub config and a copy of its demonstrations."""
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / ICUB, tmp_path / ICUB)
    shutil.copy(icub_run / "runs" / "icub_transport" / "demos.h5", tmp_path / "recorded.h5")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def read(run_root, name):
    return h5py.File(run_root / "runs" / "icub_transport" / name, "r")


def test_the_icub_pipeline_runs_and_every_stage_is_fresh_after(icub_run, monkeypatch):
    monkeypatch.chdir(icub_run)
    status = lamic("status", "--config", ICUB, *SMALL).stdout.split("\n")
    stages = ("demos", "fit", "fuse", "train-cdmp", "learn-hyper", "control", "simulate", "evaluate", "report")
    assert [line.split()[:2] for line in status if line] == [[s, "fresh"] for s in stages]
    reports = icub_run / "reports" / "icub_transport"
    figures = ("fig5_gmm.png", "fused_joints.png", "fig7_cartesian.png", "fig8_learning.png", "fig_landscape.png",
               "fig_field_maps.png", "joints.png", "gains_full.png", "gains_position.png", "mic_sensitivity.png",
               "fig_scene.png", "fig_clearance.png", "fig_filmstrip.png", "fig_sim_pushes.png", "fig_sim_torques.png",
               "fig_sim_paths.png")
    for name in figures:
        assert (reports / name).read_bytes()[:4] == b"\x89PNG"
    written = json.loads((reports / "metrics.json").read_text())
    metrics = written["metrics"]
    required = {"procrustes", "rmse", "min_obstacle_distance", "joint_limit_violations", "min_joint_limit_margin",
                "tracking_rmse", "goal_error", "learned_gamma", "learned_beta", "final_cost_mean", "final_cost_std",
                "regret_median", "heldout_needy_safe_share", "saturated_share", "mic_position_ratio", "mic_full_ratio"}
    assert required <= set(metrics) and metrics["joint_limit_violations"] == 0
    html = (reports / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(figures) and "The paper&#x27;s claims on this run" in html
    # every verdict row of metrics.json is a row of the report, with its value and verdict
    report = (reports / "report.md").read_text()
    for row in written["verdicts"]:
        assert f"| {row['claim']} | {row['statistic']} |" in report and row["verdict"] in ("holds", "fails", "undecided")


def test_synthetic_demonstrations_stay_strictly_inside_the_urdf_limits(icub_run, icub):
    with read(icub_run, "demos.h5") as f:
        q, x = f["q"][()], f["x"][()]
        assert q.shape == (5, f["t"].shape[0], 7)
    assert np.all(q > icub.limits.lower + 0.02) and np.all(q < icub.limits.upper - 0.02)
    np.testing.assert_allclose(x, icub.fk(q), atol=1e-12)  # x is FK of q
    spread = np.std(q, axis=0).max(axis=0)
    assert np.all(spread[:4] > 0.01)  # the demonstrations really differ


def test_the_paper_obstacle_lies_near_the_mean_path_about_midway(icub_run):
    with read(icub_run, "fused.h5") as f:
        t, mean = f["t"][()], f["gmr/cartesian/mean"][:, :3]
    dist = np.linalg.norm(mean - np.array([0.31, -0.25, 0.73]), axis=1)
    k = int(np.argmin(dist))
    assert dist[k] < 0.03 and 0.4 < t[k] / t[-1] < 0.6


def test_the_fused_trajectory_meets_the_cartesian_constraint_within_millimetres(icub_run, icub):
    with read(icub_run, "fused.h5") as f:
        mean, cov = f["fused/mean"][()], f["fused/cov"][()]
        target = f["gmr/cartesian/mean"][:, :3]
        assert f.attrs["cartesian_error_max_mm"] < 10.0
    np.testing.assert_allclose(icub.fk(mean[:, :7]), f_x := icub.fk(mean[:, :7]))
    assert np.max(np.linalg.norm(f_x - target, axis=1)) < 0.01
    assert np.all(np.linalg.eigvalsh(cov) > 0)  # a valid covariance at every step


def test_gmm_log_likelihoods_are_stored_and_increase(icub_run):
    with read(icub_run, "gmm.h5") as f:
        for space in ("cartesian", "joint"):
            trace = f[f"{space}/log_likelihood"][()]
            steps = np.diff(trace)
            # EM rises at every step until the first that gains less than fit.tol, which ends it;
            # with the covariance floor that last step may be a dip, but a negligible one.
            assert trace.size > 1 and np.all(steps[:-1] > 0)
            assert steps[-1] > -1e-3 * (trace[-1] - trace[0])
            assert f[f"{space}/priors"].shape == (5,)
        assert f["joint/means"].shape == (5, 15) and f["cartesian/means"].shape == (5, 7)


def test_another_arm_works_with_no_code_change(tmp_path, monkeypatch):
    config = {
        "run": {"name": "arm4"},
        "robot": {
            "kind": "urdf",
            "urdf": str(REPO / "tests" / "data" / "arm4.urdf"),
            "joints": ["yaw", "shoulder", "elbow", "wrist"],
            "frame": "tool",
            "locked": {"gripper": 0.02},
        },
        "obstacle": {"position": [0.3, 0.0, 0.4]},
        "demos": {"kind": "synthetic", "count": 4, "duration": 2.0, "dt": 0.02,
                  "start": [-0.5, 0.2, 1.0, 0.0], "via": [0.0, 0.5, 1.4, 0.2], "end": [0.5, 0.3, 1.2, -0.2]},
        "fit": {"components": 3},
        "train_cdmp": {"fields": {"fajen": {"gamma": 1000.0, "beta": 3.0}}},
        "learn_hyper": {"runs": 1, "initial": 3, "trials": 3, "heldout": 2},
        "control": {"pushes": 5},
    }
    (tmp_path / "arm4.yaml").write_text(yaml.safe_dump(config))
    monkeypatch.chdir(tmp_path)
    result = lamic("run", "--config", "arm4.yaml")
    assert result.exit_code == 0, result.stderr
    with h5py.File(tmp_path / "runs" / "arm4" / "fused.h5") as f:
        assert f["fused/mean"].shape[1] == 8
        # With one redundant joint the two constraints compete; the product stays within the
        # Cartesian GMR's own spread (3 sigma) of its mean.
        spread = np.sqrt(np.trace(f["gmr/cartesian/cov"][:, :3, :3], axis1=1, axis2=2))
        assert np.all(f["fused/cartesian_error"][()] < 3 * spread)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("robot.model=iCubNowhere", "robot.model: unknown model 'iCubNowhere'; valid models: "),
        (
            "robot.joints=[r_shoulder_pitch, r_shoulder_roll, r_shoulder_yaw, r_elbow_x, r_wrist_prosup, r_wrist_pitch, r_wrist_yaw]",
            "robot.joints: unknown joint 'r_elbow_x'; valid joints: ",
        ),
        ("robot.frame=r_paw", "robot.frame: unknown frame 'r_paw'; valid frames: "),
        ("robot.locked={l_knee_x: 0.1}", "robot.locked: unknown joint 'l_knee_x'"),
    ],
)
def test_unknown_model_joint_or_frame_are_named_with_the_valid_choices(arm_dir, override, fragment):
    result = lamic("demos", "--config", ICUB, "--set", override)
    assert result.exit_code == 2 and fragment in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    if "valid" in fragment:
        assert "r_hand" in result.stderr or "iCubGazeboV2_5" in result.stderr or "r_elbow" in result.stderr


def test_a_missing_or_broken_urdf_is_a_one_line_error(arm_dir):
    missing = lamic("demos", "--config", ICUB, "--set", "robot.model=null", "--set", "robot.urdf=nowhere.urdf")
    assert missing.exit_code == 2 and "nowhere.urdf does not exist" in missing.stderr
    (arm_dir / "configs" / "broken.urdf").write_text("<robot name='x'><link name='a'/><joint name='j'")
    broken = lamic("demos", "--config", ICUB, "--set", "robot.model=null", "--set", "robot.urdf=broken.urdf")
    assert broken.exit_code == 2 and "is not a readable URDF" in broken.stderr
    assert len(broken.stderr.strip().splitlines()) == 1


def export_csv(path, h5, demos=None, velocities=True):
    """Write demonstrations of a demos.h5 as the documented CSV."""
    with h5py.File(h5) as f:
        t, q, qd = f["t"][()], f["q"][()], f["qd"][()]
        names = json.loads(f.attrs["joint_names"])
    rows = []
    for m in demos if demos is not None else range(q.shape[0]):
        frame = pd.DataFrame(q[m], columns=names)
        if velocities:
            frame = frame.join(pd.DataFrame(qd[m], columns=[f"{n}_vel" for n in names]))
        frame.insert(0, "t", t)
        frame.insert(0, "demo", f"d{m}")
        rows.append(frame)
    pd.concat(rows).to_csv(path, index=False)
    return names


def test_recorded_demonstrations_import_from_csv_and_from_hdf5(arm_dir):
    export_csv(arm_dir / "recorded.csv", arm_dir / "recorded.h5")
    for source in ("recorded.csv", "recorded.h5"):
        result = lamic("demos", "--config", ICUB, "--from", source, "--force")
        assert result.exit_code == 0, result.stderr
        with h5py.File(arm_dir / "runs" / "icub_transport" / "demos.h5") as new, h5py.File(arm_dir / "recorded.h5") as old:
            np.testing.assert_allclose(new["q"][()], old["q"][()], atol=1e-9)
            np.testing.assert_allclose(new["qd"][()], old["qd"][()], atol=1e-9)
            assert new.attrs["source"].endswith(source)


def test_the_imported_file_is_an_input_whose_change_makes_demos_stale(arm_dir):
    csv = arm_dir / "configs" / "recorded.csv"
    export_csv(csv, arm_dir / "recorded.h5", velocities=False)
    text = (arm_dir / ICUB).read_text()
    start, end = text.index("demos:\n"), text.index("fit:\n")
    (arm_dir / ICUB).write_text(text[:start] + "demos:\n  kind: file\n  path: recorded.csv\n\n" + text[end:])
    assert lamic("demos", "--config", ICUB, "--quiet").exit_code == 0
    assert lamic("status", "--config", ICUB).stdout.startswith("demos        fresh")
    csv.write_text(csv.read_text().replace("d4,", "d9,"))
    assert "input file" in lamic("status", "--config", ICUB).stdout.splitlines()[0]


def test_demonstrations_of_different_lengths_share_one_grid_and_keep_consistent_velocities():
    demos = []
    for duration in (1.0, 1.5, 2.0):
        t = np.linspace(0, duration, int(duration * 100) + 1)
        s = t / duration
        q = np.stack([np.sin(np.pi * s), s**2], axis=1)
        qd = np.stack([np.pi / duration * np.cos(np.pi * s), 2 * s / duration], axis=1)
        demos.append((t, q, qd))
    grid, q, qd, durations = to_common_grid(demos, 0.01)
    assert grid[-1] == pytest.approx(1.5) and q.shape == (3, 151, 2)
    np.testing.assert_allclose(durations, [1.0, 1.5, 2.0])
    u = grid / grid[-1]
    exact_qd = np.stack([np.pi / 1.5 * np.cos(np.pi * u), 2 * u / 1.5], axis=1)  # d/dt on the common grid
    for m in range(3):  # the same normalised motion, so the same resampled trajectory
        # linear interpolation errs by at most h^2/8 max|q''| = 1.2e-4 here
        np.testing.assert_allclose(q[m], q[0], atol=2e-4)
        np.testing.assert_allclose(qd[m], exact_qd, atol=1e-3)


def test_the_seed_drives_the_demonstrations(arm_dir):
    assert lamic("demos", "--config", ICUB, "--quiet").exit_code == 0
    first = h5py.File(arm_dir / "runs" / "icub_transport" / "demos.h5")["q"][()]
    assert lamic("demos", "--config", ICUB, "--quiet", "--set", "run.seed=1").exit_code == 0
    other = h5py.File(arm_dir / "runs" / "icub_transport" / "demos.h5")["q"][()]
    assert first.shape != other.shape or not np.allclose(first, other)
    assert lamic("demos", "--config", ICUB, "--quiet", "--set", "run.seed=0").exit_code == 0
    again = h5py.File(arm_dir / "runs" / "icub_transport" / "demos.h5")["q"][()]
    np.testing.assert_array_equal(first, again)
