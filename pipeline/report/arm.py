"""Figures of the arm experiment: the GMMs over the demonstrations (paper Figure 5) and the fused
joint trajectory with its uncertainty and the joint limits."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from pipeline.report.drawing import png, tight_layout  # noqa: E402


def _ellipse(ax, mean: np.ndarray, cov: np.ndarray, **style) -> None:
    """The 1σ contour of a 2-D Gaussian."""
    values, vectors = np.linalg.eigh(cov)
    angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
    width, height = 2 * np.sqrt(np.maximum(values[::-1], 0.0))
    ax.add_patch(Ellipse(mean, width, height, angle=angle, **style))


def figure5(
    t: np.ndarray,
    x: np.ndarray,
    q: np.ndarray,
    cartesian: tuple[np.ndarray, np.ndarray],
    joint: tuple[np.ndarray, np.ndarray],
    joint_names: list[str],
    dpi: int,
) -> bytes:
    """Demonstrations in gray with the GMM's components (1-sigma ellipses of the (t, .) marginals).

    Parameters
    ----------
    t : ndarray, shape (K,)
    x : ndarray, shape (M, K, 3)
    q : ndarray, shape (M, K, n)
    cartesian, joint : (means (H, D), covariances (H, D, D))
        The two GMMs, time in dimension 0.
    joint_names : list of str
    """
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), dpi=dpi, sharex=True)
    panels = [(x, cartesian, i, f"{'xyz'[i]} (m)") for i in range(3)]
    panels += [(q, joint, j, f"{joint_names[j]} (rad)") for j in range(3)]
    for ax, (data, (means, covs), i, label) in zip(axes.flat, panels):
        for demo in data:
            ax.plot(t, demo[:, i], color="0.6", lw=0.8)
        for mean, cov in zip(means, covs):
            dims = [0, 1 + i]
            _ellipse(ax, mean[dims], cov[np.ix_(dims, dims)], facecolor="tab:red", alpha=0.35, edgecolor="tab:red")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].set_title("Cartesian GMM")
    axes[1, 0].set_title("Joint GMM")
    fig.suptitle("GMM of the demonstrations (gray) with 1σ components (red), cf. paper Figure 5")
    tight_layout(fig)
    return png(fig)


def _joint_panels(lower: np.ndarray, upper: np.ndarray, names: list[str], dpi: int):
    """A grid of one panel per joint, each with its limits drawn; returns the figure and the
    joints' axes in order."""
    n = lower.shape[0]
    cols = 4
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(14, 3.2 * rows), dpi=dpi, sharex=True, squeeze=False)
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.axis("off")
            continue
        for limit in (lower[j], upper[j]):
            ax.axhline(limit, color="k", ls="--", lw=0.9)
        ax.set_title(names[j], fontsize=9)
        ax.set_ylabel("rad")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return fig, list(axes.flat)[:n]


def _finish_joint_panels(fig, handles, labels, title: str) -> bytes:
    handles = [*handles, plt.Line2D([], [], color="k", ls="--", lw=0.9)]
    labels = [*labels, "joint limits"]
    fig.legend(handles, labels, loc="lower right", ncol=len(labels), fontsize=9)
    fig.suptitle(title)
    tight_layout(fig, rect=(0, 0.04, 1, 1))
    return png(fig)


def fused_joints(
    t: np.ndarray,
    q_demos: np.ndarray,
    mean: np.ndarray,
    std: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    joint_names: list[str],
    dpi: int,
) -> bytes:
    """Each joint's fused mean with a +-2 sigma band, the demonstrations and the joint limits.

    Parameters
    ----------
    t : ndarray, shape (K,)
    q_demos : ndarray, shape (M, K, n)
    mean, std : ndarray, shape (K, n)
    lower, upper : ndarray, shape (n,)
    """
    fig, axes = _joint_panels(lower, upper, joint_names, dpi)
    for j, ax in enumerate(axes):
        for demo in q_demos:
            ax.plot(t, demo[:, j], color="0.7", lw=0.7)
        ax.fill_between(t, mean[:, j] - 2 * std[:, j], mean[:, j] + 2 * std[:, j], color="tab:blue", alpha=0.25)
        ax.plot(t, mean[:, j], color="tab:blue", lw=1.6)
    handles = [
        plt.Line2D([], [], color="0.7", lw=0.7),
        plt.Line2D([], [], color="tab:blue", lw=1.6),
        matplotlib.patches.Patch(color="tab:blue", alpha=0.25),
    ]
    labels = ["demonstrations", "fused mean", "fused ±2σ"]
    return _finish_joint_panels(fig, handles, labels, "Fused joint trajectory (Gaussian product of Cartesian and joint constraints)")


def _sphere(ax, centre: np.ndarray, radius: float) -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    ax.plot_surface(
        centre[0] + radius * np.cos(u) * np.sin(v),
        centre[1] + radius * np.sin(u) * np.sin(v),
        centre[2] + radius * np.cos(v),
        color="k",
        alpha=0.15,
        linewidth=0,
    )


def _paths_3d(ax, paths: dict[str, tuple[np.ndarray, dict]], obstacle: np.ndarray, safety: float) -> None:
    """The paths in 3-D around the obstacle and its safety sphere, at equal ranges and aspect so
    that the sphere looks round."""
    for x, style in paths.values():
        ax.plot(x[:, 0], x[:, 1], x[:, 2], **style)
    ax.scatter(*obstacle, color="k", s=30)
    _sphere(ax, obstacle, safety)
    every = np.concatenate([x for x, _ in paths.values()])
    middle = 0.5 * (every.min(axis=0) + every.max(axis=0))
    half = 0.5 * np.max(every.max(axis=0) - every.min(axis=0))
    for i, axis in enumerate("xyz"):
        getattr(ax, f"set_{axis}lim")(middle[i] - half, middle[i] + half)
        getattr(ax, f"set_{axis}label")(f"{axis} (m)")
    ax.set_box_aspect((1, 1, 1))
    ax.set_title("hand paths, with the obstacle's safety sphere", fontsize=10)


def _distances(ax, t, paths: dict[str, tuple[np.ndarray, dict]], obstacle: np.ndarray, safety: float, margin: float) -> list:
    """Each path's distance to the obstacle over time, its closest approach marked and stated in
    its label (the metric's min |x - o| over the same samples), with the safety radius r and the
    clearance r + m that learn-hyper's cost asks for labelled on their lines; returns the curves."""
    lines = []
    for label, (x, style) in paths.items():
        d = 1e3 * np.linalg.norm(x - obstacle, axis=1)
        k = int(np.argmin(d))
        (line,) = ax.plot(t, d, label=f"{label}; closest {d[k]:.1f} mm", **style)
        ax.plot(t[k], d[k], marker="o", ms=5, color=line.get_color(), zorder=line.get_zorder())
        lines.append(line)
    ax.axhspan(0.0, 1e3 * safety, color="tab:red", alpha=0.07, lw=0)
    # labelled at the right end, where the hand has left the obstacle for the goal
    for level, text, dashes in ((safety, "safety radius r", "-"), (safety + margin, "r + m, learn-hyper's clearance", ":")):
        ax.axhline(1e3 * level, color="k", lw=1.0, ls=dashes)
        ax.text(0.99, 1e3 * level, f"{text} = {1e3 * level:g} mm", transform=ax.get_yaxis_transform(), ha="right", va="bottom", fontsize=8)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("distance of the hand to the obstacle (mm)")
    ax.set_title("distance to the obstacle (shaded: inside r; the claim needs the executed closest ≥ r)", fontsize=10)
    ax.grid(alpha=0.3)
    return lines


def figure7(
    t: np.ndarray, paths: dict[str, tuple[np.ndarray, dict]], obstacle: np.ndarray, safety: float, margin: float, dpi: int
) -> bytes:
    """Cartesian paths in 3-D with the obstacle's safety sphere, and each path's distance to the
    obstacle over time against the safety radius (paper Figure 7). One legend, below the axes.

    Parameters
    ----------
    t : ndarray, shape (K,)
    paths : dict of label -> (x of shape (K, 3), matplotlib line style)
        Drawn in this order; give overlapping curves distinct widths, dashes and zorders.
    obstacle : ndarray, shape (3,)
    safety, margin : float
        The safety radius r and learn-hyper's margin m, m.
    """
    height = 7.0
    fig = plt.figure(figsize=(13, height), dpi=dpi)
    _paths_3d(fig.add_subplot(1, 2, 1, projection="3d"), paths, obstacle, safety)
    lines = _distances(fig.add_subplot(1, 2, 2), t, paths, obstacle, safety, margin)
    fig.legend(handles=lines, loc="lower center", ncol=1, fontsize=8, frameon=False)
    fig.suptitle("End-effector paths with and without the obstacle, cf. paper Figure 7")
    # room below the axes for the legend: about 0.2 in per row at 8 pt, and a margin
    tight_layout(fig, rect=(0, 0.2 * (1 + len(lines)) / height, 1, 1))
    return png(fig)


def joints_figure(
    t: np.ndarray, runs: dict[str, tuple[np.ndarray, dict]], lower: np.ndarray, upper: np.ndarray, names: list[str], dpi: int
) -> bytes:
    """Each joint with its limits, for every rollout in ``runs`` (label -> (q (K, n), style))."""
    fig, axes = _joint_panels(lower, upper, names, dpi)
    for j, ax in enumerate(axes):
        for label, (q, style) in runs.items():
            ax.plot(t, q[:, j], label=label, **style)
    handles, labels = axes[0].get_legend_handles_labels()
    return _finish_joint_panels(fig, handles, labels, "Joint trajectories of the constrained DMP, with and without the obstacle")
