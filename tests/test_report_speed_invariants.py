"""The arm report's figures drawn the fast way (pipeline.report.drawing, pipeline.report.parallel)
are the figures matplotlib's own path draws: the same pixels, whichever process drew them.

No timing here: BENCHMARKS.md has those. These tests guard what the speed-ups rely on, so that a
matplotlib upgrade that breaks one of them fails here rather than changing a figure unseen.
"""

from __future__ import annotations

import ast
import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from pipeline import verdicts  # noqa: E402
from pipeline.report import arm, drawing, learning, mic, parallel  # noqa: E402

DPI = 40
N = 7  # joints: the joint panels' 2 x 4 grid with one panel off
NAMES = [f"joint_{j}" for j in range(N)]


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def _both_ways(monkeypatch, function, *args) -> tuple[bytes, bytes]:
    """(fast, exact): the figure drawn by drawing's path and by matplotlib's own. Each axes and its
    title must end where matplotlib's own path puts them, to the bit (recorded as the figure is
    closed): a layout a rounding away would draw the same pixels only most of the time."""
    placed = []
    close = plt.close

    def recording_close(fig):
        placed.append([(tuple(ax.get_position().bounds), ax.title.get_position()) for ax in fig.axes])
        close(fig)

    monkeypatch.setattr(plt, "close", recording_close)
    fast = function(*args)
    monkeypatch.setattr(drawing, "EXACT", True)
    exact = function(*args)
    monkeypatch.setattr(drawing, "EXACT", False)
    monkeypatch.setattr(plt, "close", close)
    assert placed[0] == placed[1]
    return fast, exact


def _calls(offset: float = 0.0, scale: float = 1.0) -> dict[str, parallel.Call]:
    """Every figure function of the arm report, as calls on small synthetic data. ``offset`` and
    ``scale`` move the linear-axis data where matplotlib puts an offset text on the y axis."""
    rng = np.random.default_rng(7)
    k, m, h, runs = 60, 3, 4, 3
    t = np.linspace(0.0, 8.0, k)
    q = np.sin(t[None, :, None] + rng.normal(size=(m, 1, N))) * 0.5 + rng.normal(scale=0.01, size=(m, k, N))
    x = np.cumsum(rng.normal(scale=0.01, size=(m, k, 3)), axis=1) + np.array([0.3, -0.2, 0.7])

    def gmm(d):
        means = rng.normal(size=(h, d))
        a = rng.normal(size=(h, d, d))
        return means, a @ np.transpose(a, (0, 2, 1)) + np.eye(d)

    lower, upper = -np.ones(N) - rng.random(N), np.ones(N) + rng.random(N)
    styles = [dict(color="tab:blue", lw=2.0), dict(color="0.5", ls=":"), dict(color="tab:red", ls="--")]
    paths = {f"path {i}": (x[i], styles[i]) for i in range(m)}
    joints = {f"rollout {i}": (q[i], styles[i]) for i in range(m)}
    gamma, beta = np.geomspace(300, 3e4, 8), np.geomspace(0.5, 10, 7)
    cost = np.outer(np.log(gamma), np.log(beta)) + 1.0
    valley = (cost < np.quantile(cost, 0.2)).astype(float)
    min_distance = np.outer(np.linspace(0.02, 0.09, 8), np.ones(7))
    saturated = np.zeros_like(cost)
    saturated[-2:, -2:] = 1.0
    steps = 50
    ts = np.linspace(0.0, 8.0, steps)
    eig = np.sort(rng.normal(scale=30.0, size=(steps, N)), axis=1)
    pushes = {"variance_high": np.geomspace(1e-4, 1e-2, 6), "variance_low": np.geomspace(1e-6, 1e-4, 6),
              "deviation_high": np.geomspace(1e-3, 1e-2, 6), "deviation_low": np.geomspace(1e-4, 1e-3, 6),
              "verdicts": [verdicts.judge("minimal intervention (position reading): pushes deviate more", "share of instants", 0.8, ">=", 0.8, 6),
                           verdicts.judge("minimal intervention (position reading): deviation grows", "Spearman", 0.2, ">=", 0.3, 12)]}
    r = np.geomspace(1e-3, 1e3, 7)
    reading = {key: offset + scale * rng.random(7) for key in ("ratio", "share", "spearman", "spectral_radius")}
    readings = {"full": {**reading, "chosen": 1e-2, "scale": 22.0}, "position": {**reading, "chosen": 1.0, "scale": 9.6}}
    return {
        "fig5": (arm.figure5, (t, x, q, gmm(4), gmm(1 + N), NAMES, DPI)),
        "fused": (arm.fused_joints, (t, q, q.mean(axis=0), q.std(axis=0), lower, upper, NAMES, DPI)),
        "fig7": (arm.figure7, (t, paths, np.array([0.31, -0.25, 0.73]), 0.05, 0.01, DPI)),
        "joints": (arm.joints_figure, (t, joints, lower, upper, NAMES, DPI)),
        "fig8": (learning.figure8, (rng.lognormal(size=(runs, 40)), np.arange(0, 40, 5), rng.lognormal(size=(runs, 8)), 0.5, DPI)),
        "landscape": (learning.fig_landscape, (gamma, beta, cost, valley, min_distance, saturated, (1260.0, 3.2),
                                               np.array([[1000.0, 2.0], [2000.0, 4.0]]), (1260.0, 3.2), 0.05, 0.01, DPI)),
        "gains": (mic.gains_figure, (ts, "position", eig[:, ::-1], eig, eig / 10, eig / 10, offset + scale * (0.9 + 0.1 * rng.random(steps)),
                                     np.geomspace(1e-3, 1e-1, steps), pushes, 0.1, NAMES, DPI)),
        "sensitivity": (mic.sensitivity_figure, (r, readings, {"ratio": offset + scale, "share": offset, "spearman": offset,
                                                                "spectral_radius": offset + scale}, DPI)),
    }


CALLS = list(_calls())


@pytest.mark.parametrize("name", CALLS)
@pytest.mark.parametrize(("offset", "scale"), [(0.0, 1.0), (1000.0, 1e-4)], ids=["plain", "offset-text"])
def test_a_figure_drawn_the_fast_way_has_matplotlibs_pixels(monkeypatch, name, offset, scale):
    function, args = _calls(offset, scale)[name]
    fast, exact = _both_ways(monkeypatch, function, *args)
    assert np.array_equal(_pixels(fast), _pixels(exact))
    image = Image.open(io.BytesIO(fast))
    assert image.mode == "RGB" and image.info["dpi"] == pytest.approx(Image.open(io.BytesIO(exact)).info["dpi"])


def test_an_offset_text_that_only_the_drawing_brings_up_still_moves_the_title(monkeypatch):
    def figure():
        fig, ax = plt.subplots(figsize=(3, 2), dpi=DPI)
        ax.plot([0, 1], [1e-7, 3e-7])
        ax.set_title("a title wide enough to reach the offset text at the top left corner", fontsize=8)
        return drawing.png(fig)  # no layout pass first: the offset text is unknown until drawn

    fast, exact = _both_ways(monkeypatch, figure)
    assert np.array_equal(_pixels(fast), _pixels(exact))


def test_an_offset_text_that_only_the_layout_brings_up_still_moves_the_title(monkeypatch):
    def figure(check=False):
        fig, ax = plt.subplots(figsize=(3, 1.94), dpi=DPI)
        ax.plot([0, 1], [32.976, 32.976 + 0.0227])  # (found by trying: the layout adds a y tick, and the offset with it)
        ax.set_title("a title wide enough to reach the offset text", fontsize=8)
        fig.legend(["a"], loc="lower center")
        if check:  # the premise: no offset text at the figure's first size, one at its laid-out size
            renderer = fig.canvas.get_renderer()
            ax.yaxis.get_tightbbox(renderer)
            assert not ax.yaxis.get_offset_text().get_text()
        drawing.tight_layout(fig, rect=(0, 0.15, 1, 1))
        if check:
            ax.yaxis.get_tightbbox(renderer)
            assert ax.yaxis.get_offset_text().get_text()
        return drawing.png(fig)

    figure(check=True)
    fast, exact = _both_ways(monkeypatch, figure)
    assert np.array_equal(_pixels(fast), _pixels(exact))


def test_the_layout_leaves_the_figure_as_it_was_but_for_the_axes_positions():
    fig, axes = plt.subplots(1, 2, dpi=DPI)
    axes[0].plot([1, 2])
    axes[0].set_title("t")
    axes[1].set_yscale("log")
    axes[1].plot([1, 300])
    axes[1].set_title("log")
    twin = axes[1].twinx()
    every = (*axes, twin)

    def state():
        return ([(axis.major.locator, axis.major.formatter, axis.minor.locator, axis.minor.formatter)
                 for ax in every for axis in (ax.xaxis, ax.yaxis)],
                [(ax.get_title(), ax.title.get_position(), list(ax.get_children())) for ax in every])

    before = state()
    drawing.tight_layout(fig, rect=(0, 0.05, 1, 1))
    after = state()
    assert all(a is b for old, new in zip(before[0], after[0]) for a, b in zip(old, new))  # the tickers' own again
    assert before[1] == after[1]  # titles as they were, no stand-in left among the children
    assert not any("get_tightbbox" in vars(ax) for ax in every)
    plt.close(fig)


def test_the_report_code_uses_no_private_attribute_of_matplotlib_or_any_dependency():
    """No ``x._name`` (but the standard library's ``os._exit``) in the report package or in the
    sweep summary's figures: an upgrade may rename or drop a private name without notice."""
    root = Path(__file__).resolve().parents[1]
    files = sorted((root / "pipeline" / "report").glob("*.py")) + [root / "pipeline" / "experiments" / "summary.py"]
    private = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                if not (node.attr == "_exit" and isinstance(node.value, ast.Name) and node.value.id == "os"):
                    private.append(f"{path.relative_to(root)}:{node.lineno}: .{node.attr}")
    assert private == []


def test_figures_drawn_in_several_processes_are_the_bytes_drawn_in_one():
    calls = _calls()
    serial = parallel.render(calls, workers=1)
    assert list(serial) == list(calls)
    for workers in (2, 3):
        shared = parallel.render(calls, order=list(reversed(calls)), workers=workers)
        assert list(shared) == list(calls) and shared == serial


def _fails(_):
    raise ValueError("this figure cannot be drawn")


def test_an_error_in_a_figure_is_raised_here_as_in_a_serial_run():
    calls = {"fine": (arm.fused_joints, _calls()["fused"][1]), "broken": (_fails, (None,))}
    for workers in (1, 2):
        with pytest.raises(ValueError, match="cannot be drawn"):
            parallel.render(calls, order=["broken", "fine"], workers=workers)


def _dies_unless_in(parent: int) -> bytes:
    if os.getpid() != parent:
        os._exit(3)  # a forked copy dies without a word
    return b"drawn by the parent"


def test_a_figure_whose_process_died_is_drawn_by_the_parent():
    parent = os.getpid()
    calls = {name: (_dies_unless_in, (parent,)) for name in ("a", "b", "c")}
    assert parallel.render(calls, workers=2) == {name: b"drawn by the parent" for name in calls}


def test_the_drawing_ends_its_processes_when_the_work_beside_it_fails():
    with pytest.raises(RuntimeError, match="beside"):
        with parallel.Drawing(_calls(), workers=2) as pending:
            children = [child for child, _ in pending.children]
            raise RuntimeError("the work beside the drawing failed")
    assert children and not any(child.is_alive() for child in children)
