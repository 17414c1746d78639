"""The figures of the execution under rigid-body dynamics (pipeline.report.dynamics, issue 24): each
drawn the fast way with matplotlib's own pixels on made-up arrays; which effort limits the torque
figure draws; the report's pairing of each kinematic claim with its counterpart under dynamics;
and the arm report writing the three figures and its section (on test_arm's run of the shipped
iCub config).
"""

from __future__ import annotations

import io
import json

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from pipeline import verdicts  # noqa: E402
from pipeline.report import dynamics  # noqa: E402
from pipeline.stages.arm import report as report_arm  # noqa: E402
from tests.test_report_speed_invariants import _both_ways  # noqa: E402  the same fast-against-exact check

DPI = 40
FIGURES = ("fig_sim_pushes.png", "fig_sim_torques.png", "fig_sim_paths.png")
T, W, P = 60, 51, 6


def _pixels(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _responses(count: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``count`` controllers' made-up push responses: a rise while the force is on and a decay,
    larger along the high-variance direction; the slowest ones still outside 1 mm at the end."""
    window_t = np.linspace(0.0, 1.0, W)
    rng = np.random.default_rng(4)
    out = {}
    for c in range(count):
        size = np.r_[np.geomspace(0.02, 0.06, P), np.geomspace(0.005, 0.015, P)] * (1 + 0.2 * c)
        decay = rng.uniform(0.08, 0.3, 2 * P)
        gap = size[:, None] * (1 - np.exp(-window_t / 0.05)) * np.exp(-window_t / decay[:, None])
        out[f"controller {c}" + ("\nK = 87 1/s², D = 13.3 1/s" if c == 2 else "")] = (gap, gap[:, -1] < 1e-3)
    return out


def _torques(n: int, effort: float):
    t = np.linspace(0.0, 8.0, T)
    gravity = np.sin(t[:, None] / 3 + np.arange(n)) * np.geomspace(4.0, 0.1, n)
    torque = gravity + 0.05 * np.sin(3 * t[:, None] + np.arange(n))
    saturated = np.zeros(n, dtype=np.int64)
    saturated[0] = 3 if effort < 10 else 0
    return t, torque, gravity, np.full(n, effort), saturated, [f"joint_{j}" for j in range(n)]


def _paths(offset: float):
    t = np.linspace(0.0, 8.0, T)
    s = t / t[-1]
    kinematic = offset + np.stack([0.24 + 0.1 * s, -0.3 + 0.3 * s ** 2, 0.62 + 0.2 * np.sin(np.pi * s / 2)], axis=1)
    simulated = kinematic + 0.004 * np.sin(np.pi * s)[:, None] * np.array([1.0, -0.5, 0.2])
    return t, simulated, kinematic, simulated + 1e-16


def _calls() -> dict[str, tuple]:
    window_t = np.linspace(0.0, 1.0, W)
    return {
        "pushes, three controllers": (dynamics.push_figure, (window_t, _responses(3), 0.2, 1e-3, 5.0, DPI)),
        "pushes, one": (dynamics.push_figure, (window_t, _responses(1), 0.2, 1e-3, 5.0, DPI)),
        "torques, limits far off": (dynamics.torque_figure, (*_torques(7, 50000.0), "computed_torque", DPI)),
        "torques, limits drawn, 5 joints": (dynamics.torque_figure, (*_torques(5, 6.0), "impedance", DPI)),
        "torques, one row": (dynamics.torque_figure, (*_torques(4, 6.0), "computed_torque", DPI)),
        "paths": (dynamics.paths_figure, (*_paths(0.0), "computed_torque", DPI)),
        "paths, offset text": (dynamics.paths_figure, (*_paths(1000.0), "computed_torque", DPI)),
    }


@pytest.mark.parametrize("name", list(_calls()))
def test_each_figure_is_a_png_drawn_the_fast_way_with_matplotlibs_pixels(monkeypatch, name):
    function, args = _calls()[name]
    fast, exact = _both_ways(monkeypatch, function, *args)
    assert fast[:8] == b"\x89PNG\r\n\x1a\n"
    image = Image.open(io.BytesIO(fast))
    assert image.mode == "RGB" and min(image.size) > 100
    assert np.array_equal(_pixels(fast), _pixels(exact))


def test_the_effort_limits_are_drawn_only_near_the_torques_and_said_to_be_off_the_axis_otherwise():
    _, torque, gravity, effort, _, _ = _torques(3, 50000.0)
    assert not dynamics.limits_drawn(torque, gravity, effort).any()
    assert dynamics.limits_note(torque, gravity, effort) == (
        "The URDF effort limits (±50000 N m, every joint's) are more than 10 times the largest torque, far off the axis: not drawn.")
    near = np.array([10.0, 50000.0, 1.0])  # joint 0 peaks at 4 N m, joint 2 at 0.15
    assert dynamics.limits_drawn(torque, gravity, near).tolist() == [True, False, True]
    assert dynamics.limits_note(torque, gravity, near).startswith("The URDF effort limits (±50000 N m, 1 joint's)")
    assert dynamics.limits_note(torque, gravity, np.array([50000.0, 50000.0, 1.0])).startswith(
        "The URDF effort limits (±50000 N m, 2 joints')")
    assert dynamics.limits_note(torque, gravity, np.array([5.0, 5.0, 1.0])) == ""


class _Sim:
    """What the report's section reads of sim.h5."""

    def __init__(self, rows: list[verdicts.Verdict]):
        self.attrs = {"controller": "computed_torque", "reading": "position", "verdicts": json.dumps([r.to_json() for r in rows])}


def test_each_kinematic_claim_sits_beside_its_counterpart_under_dynamics():
    d = "under dynamics (computed_torque): "
    push = "minimal intervention (position reading): pushes along high-variance directions deviate more"
    kinematic = [
        verdicts.judge("the field bypasses the obstacle (§4.2)", "closest approach", 0.07, ">=", 0.05, 201, unit="m"),
        verdicts.judge(push, "share", 1.0, ">=", 0.8, 25),
        verdicts.judge(push, "ratio", 5.7, ">=", 1.2, 25),
        verdicts.judge("minimal intervention (full reading): pushes along high-variance directions deviate more", "share", 0.7, ">=", 0.8, 25),
    ]
    effort = verdicts.judge("minimal intervention as effort: computed_torque spends less torque than the constant-gain PD",
                            "effort ratio", 0.62, "<", 1.0, 1)
    simulated = [verdicts.judge(d + "pushes along high-variance directions deviate the hand more", "share", 1.0, ">=", 0.8, 25),
                 verdicts.judge(d + "pushes along high-variance directions deviate the hand more", "ratio", 3.4, ">=", 1.2, 25),
                 effort]
    scored = [verdicts.judge(d + "the hand keeps the safety radius", "closest approach of the simulated hand", 0.049, ">=", 0.05, 201, unit="m")]
    header, rows = report_arm.dynamic_verdict_table(kinematic + simulated + scored, _Sim(simulated))
    assert header == report_arm.DYNAMIC_HEADER
    assert rows == [
        ["the field bypasses the obstacle (§4.2)", "closest approach", "0.07 m", ">= 0.05 m", "holds",
         "the hand keeps the safety radius", "closest approach of the simulated hand", "0.049 m", ">= 0.05 m", "fails"],
        [push, "share", "1", ">= 0.8", "holds", "pushes along high-variance directions deviate the hand more", "the same", "1", ">= 0.8", "holds"],
        [push, "ratio", "5.7", ">= 1.2", "holds", "pushes along high-variance directions deviate the hand more", "the same", "3.4", ">= 1.2", "holds"],
        ["— (no kinematic counterpart)", "—", "—", "—", "—", effort.claim, "effort ratio", "0.62", "< 1", "holds"],
    ]


def test_the_report_checks_convergence_against_the_simulate_stages_threshold():
    from pipeline.stages.arm.simulate import CONTROLLERS, CONVERGENCE

    assert report_arm.SIM_CONVERGENCE == CONVERGENCE
    assert tuple(report_arm.CONTROLLER_LABELS) == CONTROLLERS


def test_the_arm_report_draws_the_dynamics_figures_and_its_section(icub_run):
    reports = icub_run / "reports" / "icub_transport"
    report = (reports / "report.md").read_text()
    for name in FIGURES:
        assert Image.open(reports / name).mode == "RGB"
        assert f"({name})" in report
    section = report.split("## Execution under rigid-body dynamics")[1].split("\n## ")[0]
    assert "the convergence check" in section and "within the check" in section
    assert "| the goal is reached (issue 23) |" in section and "| the goal is reached |" in section
    assert "| pushes not recovered within the window |" in section
    assert "MIC, computed torque (the paper's reading), executed" in section
    assert "far off the axis: not drawn." in report  # the iCub URDF's 50000 N m placeholders
    assert report.index("## Minimal intervention control, both readings") < report.index("## Execution under rigid-body dynamics")
