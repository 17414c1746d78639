"""Stage control end to end on the shipped iCub config (learn-hyper at the tests' SMALL size):
both readings in one artifact, the executed one at the top level, verdict rows, sensitivity."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from pipeline import verdicts
from pipeline.config import load_config
from pipeline.core.mic import double_integrator
from tests.conftest import REPO, SMALL, lamic

ICUB = "configs/icub_transport.yaml"
READINGS = ("full", "position")


@pytest.fixture(scope="module")
def icub_control(icub_copy):
    return icub_copy


def control_h5(root):
    return h5py.File(root / "runs" / "icub_transport" / "control.h5", "r")


def test_both_readings_are_in_the_artifact_with_their_shapes(icub_control):
    with control_h5(icub_control) as f:
        steps, n = f["t"].shape[0], 7
        spec = json.loads(f.attrs["config"])["control"]
        pushes, sens = spec["pushes"], len(spec["sensitivity"])
        for r in READINGS:
            shapes = {
                "states": (steps, 2 * n), "commands": (steps - 1, n), "gains": (steps, n, 2 * n),
                "stiffness": (steps, n), "damping": (steps, n), "stiffness_eigenvalues": (steps, n),
                "damping_eigenvalues": (steps, n), "spectral_radius": (steps,), "x": (steps, 3),
                "pushes/deviation_high": (pushes,), "pushes/deviation_low": (pushes,), "pushes/deviation": (2 * pushes,),
            }
            for name, shape in shapes.items():
                assert f[f"{r}/{name}"].shape == shape, (r, name)
            for key in ("ratio", "share", "spearman", "spectral_radius", "r_ratio"):
                assert f[f"sensitivity/{r}/{key}"].shape == (sens,)
            # the stored R scale is R over the median precision times dt^2
            assert f.attrs[f"{r}_r_ratio"] == pytest.approx(f.attrs[f"{r}_control_weight"] / f.attrs[f"{r}_median_precision_dt2"])
            assert f.attrs[f"{r}_unstable_steps"] == int(np.sum(f[f"{r}/spectral_radius"][()] > verdicts.SPECTRAL_RADIUS))
            # eigenvalues of the symmetric part bound the diagonal (Rayleigh quotient of e_j)
            eig, diag = f[f"{r}/stiffness_eigenvalues"][()], f[f"{r}/stiffness"][()]
            assert np.all(eig[:, :1] <= diag + 1e-9) and np.all(diag <= eig[:, -1:] + 1e-9)
        assert f["sensitivity/R"].shape == (sens,) and f["pushes/direction_high"].shape == (pushes, n)
        # the paper's R is dead-beat on this scale
        assert f.attrs["full_r_ratio"] < 1e-2 < f.attrs["position_r_ratio"]


def test_the_executed_reading_is_at_the_top_level_and_the_other_can_be_chosen(icub_control, monkeypatch):
    shipped = load_config(REPO / ICUB).control.precision
    other = {"full": "position", "position": "full"}[shipped]
    with control_h5(icub_control) as f:
        assert f.attrs["precision"] == shipped
        for name in ("states", "gains", "stiffness", "x", "pushes/deviation"):
            np.testing.assert_array_equal(f[name][()], f[f"{shipped}/{name}"][()])
        assert f.attrs["tracking_rmse"] == f.attrs[f"{shipped}_tracking_rmse"]
        assert f.attrs["push_spearman"] == f.attrs[f"{shipped}_push_spearman"]
    monkeypatch.chdir(icub_control)
    result = lamic("control", "--config", ICUB, "--quiet", *SMALL, "--set", f"control.precision={other}")
    assert result.exit_code == 0, result.stderr
    with control_h5(icub_control) as f:
        np.testing.assert_array_equal(f["x"][()], f[f"{other}/x"][()])
        assert f.attrs["tracking_rmse"] == f.attrs[f"{other}_tracking_rmse"]
    assert lamic("control", "--config", ICUB, "--quiet", *SMALL).exit_code == 0  # back to the shipped reading


def test_verdict_rows_name_their_reading_and_match_the_stored_statistics(icub_control):
    with control_h5(icub_control) as f:
        rows = [verdicts.from_json(v) for v in json.loads(f.attrs["verdicts"])]
        assert len(rows) == 10
        # each CrKR weighting's learned policy executed, its closest approach judged against r
        per_weighting = {v.variant: v for v in rows if v.variant}
        assert sorted(per_weighting) == ["cost", "reward"]
        metrics = json.loads(f.attrs["metrics"])
        shipped = load_config(REPO / ICUB)
        obstacle = np.asarray(shipped.obstacle.position, dtype=float)
        for w, row in per_weighting.items():
            closest = float(np.min(np.linalg.norm(f[f"weights/{w}/x"][()] - obstacle, axis=1)))
            assert row.value == closest and metrics[f"crkr_{w}_executed_min_distance"] == [closest, "m"]
        np.testing.assert_array_equal(f[f"weights/{shipped.learn_hyper.weights}/x"][()], f["x"][()])  # the motion tracked is that one's
        for r in READINGS:
            own = [v for v in rows if f"({r} reading)" in v.claim]
            assert len(own) == 4 and all(v.verdict in (verdicts.HOLDS, verdicts.FAILS) for v in own)
            values = sorted(v.value for v in own)
            stored = sorted([f.attrs[f"{r}_push_share"], f.attrs[f"{r}_push_median_ratio"],
                             f.attrs[f"{r}_push_spearman"], f.attrs[f"{r}_spectral_radius_max"]])
            np.testing.assert_allclose(values, stored)
            stable = next(v for v in own if "stable" in v.claim)
            assert (stable.verdict == verdicts.HOLDS) == (f.attrs[f"{r}_unstable_steps"] == 0)
        metrics = json.loads(f.attrs["metrics"])
        assert {"mic_position_ratio", "mic_full_share", "mic_position_spearman", "mic_full_r_ratio"} <= set(metrics)


def test_the_reference_is_a_motion_of_the_double_integrator_and_is_tracked_to_the_end(icub_control):
    with control_h5(icub_control) as f:
        t, ref = f["t"][()], f["reference"][()]
        n = ref.shape[1] // 2
        a, _ = double_integrator(n, t[1] - t[0])
        np.testing.assert_allclose((ref[:-1] @ a.T)[:, :n], ref[1:, :n], atol=1e-12)
        assert np.all(ref[-1, n:] == 0.0)
        # the end-of-motion drift of issue 10 (0.065 rad) is gone: the dead-beat full reading ends on it
        assert f.attrs["full_final_joint_error"] < 1e-4 and f.attrs["full_final_hand_error"] < 1e-4
        assert f.attrs["reference_velocity_change"] == pytest.approx(np.abs(ref[:, n:] - f["reference_cdmp_qd"][()]).max())


def test_the_mic_figures_render_from_the_artifact(icub_control):
    from pipeline.store import Artifact
    from pipeline.report.mic import figures_from_artifact

    art = Artifact(icub_control / "runs" / "icub_transport" / "control.h5", "control")
    figures = figures_from_artifact(art, [f"j{i}" for i in range(7)], 50)
    assert set(figures) == {"gains_full.png", "gains_position.png", "mic_sensitivity.png"}
    assert all(png[:4] == b"\x89PNG" for png in figures.values())
