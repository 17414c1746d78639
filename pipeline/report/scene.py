"""Figures of the arm's scene (issue 23): every obstacle in 3-D with the hand's paths, each
obstacle's distance to the hand and to the nearest link over time, and a filmstrip of the whole arm
passing the obstacles.

Each function takes arrays (m, s) and returns PNG bytes (matplotlib, Agg). An obstacle is a sphere
of its radius (a point for radius 0) with its safety shell, radius + r, drawn lightly; a moving one
is drawn at a few instants, fading in from its start. Obstacles are numbered from 0, as the config's
``obstacles.<i>``. The 3-D panels share one view angle and scale their axes equally.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from pipeline.report.drawing import png, tight_layout  # noqa: E402

INSTANTS = 6  # how many instants a moving obstacle and the filmstrip are drawn at
VIEW = dict(elev=25.0, azim=-125.0)  # the 3-D view: over the robot's right shoulder (from behind it, -x, to its right, -y), above
TIME_MAP = "viridis"
TIME_SPAN = (0.0, 0.85)  # the part of TIME_MAP used, without its palest end
HAND_COLOR, BARE_COLOR, ARM_COLOR, LINK_COLOR = "tab:red", "0.35", "tab:blue", "tab:purple"


def instants(k: int, count: int = INSTANTS, keep: int | None = None) -> np.ndarray:
    """``count`` sample indices spread evenly over 0 .. k - 1, first and last included; with
    ``keep``, the one nearest to it (not the first or the last, unless it is one) becomes it."""
    chosen = np.unique(np.round(np.linspace(0, k - 1, min(count, k))).astype(int))
    if keep is not None and keep not in chosen:
        inner = np.arange(1, chosen.shape[0] - 1) if chosen.shape[0] > 2 else np.arange(chosen.shape[0])
        nearest = inner[np.argmin(np.abs(chosen[inner] - keep))]
        chosen[nearest] = keep
        chosen = np.sort(chosen)
    return chosen


def moving(centres: np.ndarray) -> np.ndarray:
    """Which obstacles move, (M,) bool, from their centres (T, M, 3)."""
    return np.ptp(centres, axis=0).max(axis=1) > 0


def describe(centres: np.ndarray, radii: np.ndarray) -> list[str]:
    """Each obstacle in a few words: its number, where it is (or from where to where) and its radius."""
    out = []
    for i, (track, radius) in enumerate(zip(np.moveaxis(centres, 1, 0), radii)):
        where = f"at {_point(track[0])}" if not moving(centres)[i] else f"moving from {_point(track[0])} to {_point(track[-1])}"
        out.append(f"obstacle {i} {where}, " + (f"radius {1e3 * radius:g} mm" if radius > 0 else "a point"))
    return out


def _point(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{c:.3g}" for c in np.round(p, 9) + 0.0) + ")"


def _times(count: int) -> np.ndarray:
    """``count`` colours (count, 4) of TIME_MAP, early to late."""
    return plt.get_cmap(TIME_MAP)(np.linspace(*TIME_SPAN, count))


def _sphere(ax, centre: np.ndarray, radius: float, color, alpha: float, rows: int = 12) -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 2 * rows), np.linspace(0, np.pi, rows))
    ax.plot_surface(centre[0] + radius * np.cos(u) * np.sin(v), centre[1] + radius * np.sin(u) * np.sin(v),
                    centre[2] + radius * np.cos(v), color=color, alpha=alpha, linewidth=0, shade=False)


def _obstacle(ax, centre: np.ndarray, radius: float, safety: float, color="0.2", fade: float = 1.0, ring: bool = False) -> None:
    """One obstacle at one instant: its body (a marker for a point) and its safety shell, lightly:
    a pale sphere, or with ``ring`` only its outline as the fixed view sees it (for an obstacle
    drawn at several instants, whose spheres would merge)."""
    if radius > 0:
        _sphere(ax, centre, radius, color, 0.55 * fade)
    else:
        ax.scatter(*centre, color=color, alpha=fade, s=22, depthshade=False)
    if ring:
        _outline(ax, centre, radius + safety, color=color, alpha=fade, lw=1.0)
    else:
        _sphere(ax, centre, radius + safety, color, 0.07 * fade)


def _outline(ax, centre: np.ndarray, radius: float, **style) -> None:
    """A sphere's outline as seen from VIEW: the circle about ``centre`` across the line of sight."""
    elev, azim = np.radians(VIEW["elev"]), np.radians(VIEW["azim"])
    sight = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    across = np.array([-np.sin(azim), np.cos(azim), 0.0])
    up = np.cross(sight, across)
    a = np.linspace(0, 2 * np.pi, 64)[:, None]
    ax.plot(*(centre + radius * (np.cos(a) * across + np.sin(a) * up)).T, **style)


def _limits(points: np.ndarray, pad: float = 0.01) -> np.ndarray:
    """The box (2, 3) m around ``points`` (N, 3), ``pad`` wider on every side."""
    return np.stack([points.min(axis=0) - pad, points.max(axis=0) + pad])


def _equal_axes(ax, box: np.ndarray, small: bool = False) -> None:
    """The limits ``box`` (2, 3) with equal scaling on the three axes, the fixed view, and the axes
    labelled (smaller, with fewer ticks, in a filmstrip panel)."""
    for i, axis in enumerate("xyz"):
        getattr(ax, f"set_{axis}lim")(*box[:, i])
        getattr(ax, f"{axis}axis").set_major_locator(MaxNLocator(3 if small else 5))
        getattr(ax, f"{axis}axis").set_rotate_label(False)  # (else the z label reads backwards from this side)
        getattr(ax, f"set_{axis}label")(f"{axis} (m)", fontsize=7 if small else 9, labelpad=-4 if small else 4,
                                        rotation=90 if axis == "z" else 0)
    ax.tick_params(labelsize=6 if small else 8, pad=-2 if small else 0)
    ax.set_box_aspect(tuple(box[1] - box[0]), zoom=1.1)
    ax.view_init(**VIEW)


def _shadow(ax, points: np.ndarray, floor: float, **style) -> None:
    """A path (N, 3) dropped onto the floor z = ``floor``, for depth."""
    ax.plot(points[:, 0], points[:, 1], np.full(points.shape[0], floor), **{"color": "0.75", "lw": 1.0, **style})


def _disc(ax, centre: np.ndarray, radius: float, floor: float, **style) -> None:
    """An obstacle's (or its shell's) outline dropped onto the floor."""
    a = np.linspace(0, 2 * np.pi, 48)
    ax.plot(centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), np.full(a.shape, floor), **{"color": "0.7", "lw": 0.8, **style})


def _label(ax, centre: np.ndarray, reach: float, text: str) -> None:
    """An obstacle's number beside its shell, up and to the left as the fixed view shows it."""
    azim = np.radians(VIEW["azim"])
    left = -np.array([-np.sin(azim), np.cos(azim), 0.0])
    ax.text(*(centre + reach * (0.75 * left + np.array([0.0, 0.0, 0.75]))), text, fontsize=10, fontweight="bold",
            ha="right", va="bottom")


def _extent(centres: np.ndarray, radii: np.ndarray, safety: float) -> np.ndarray:
    """The corners of every obstacle's safety shell at every instant, (2 T M, 3)."""
    reach = (radii + safety)[None, :, None]
    return np.concatenate([(centres - reach).reshape(-1, 3), (centres + reach).reshape(-1, 3)])


def scene_figure(t: np.ndarray, executed: np.ndarray, bare: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                 safety: float, dpi: int) -> bytes:
    """The scene in 3-D: every obstacle with its safety shell, the executed hand path and the path
    without a field, each dropped onto the floor of the box as a light shadow. A moving obstacle is
    drawn at INSTANTS instants coloured by time along its track, and the hand marked where it was
    at the same instants, in the same colours.

    Parameters
    ----------
    t : ndarray, shape (K,)
        s.
    executed, bare : ndarray, shape (K, 3)
        The executed hand path and the path without a field, m.
    centres : ndarray, shape (K, M, 3)
        Each obstacle's centre at the times t, m.
    radii : ndarray, shape (M,)
        m.
    safety : float
        The safety radius r, m.
    """
    height = 8.0
    fig = plt.figure(figsize=(8.5, height), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    which = instants(t.shape[0])
    colors = _times(which.shape[0])
    box = _limits(np.concatenate([executed, bare, _extent(centres, radii, safety)]))
    floor = box[0, 2]
    handles = [
        Line2D([], [], color=HAND_COLOR, lw=1.8, label="executed hand path"),
        Line2D([], [], color=BARE_COLOR, lw=1.4, ls=":", label="hand path without a field"),
        Line2D([], [], color="k", marker="s", mfc="white", ls="none", label="start"),
        Line2D([], [], color="k", marker="D", ls="none", label="goal"),
    ]
    _shadow(ax, executed, floor)
    _shadow(ax, bare, floor, ls=":")
    ax.plot(*bare.T, color=BARE_COLOR, lw=1.4, ls=":")
    ax.plot(*executed.T, color=HAND_COLOR, lw=1.8)
    ax.scatter(*executed[0], marker="s", color="white", edgecolor="k", s=40, depthshade=False)
    ax.scatter(*executed[-1], marker="D", color="k", s=32, depthshade=False)
    moves = moving(centres)
    for i, radius in enumerate(radii):
        track = centres[:, i]
        if moves[i]:
            ax.plot(*track.T, color="0.3", lw=0.9, ls="-.")
            _shadow(ax, track, floor, ls="-.")
            for s, (k, color) in enumerate(zip(which, colors)):
                _obstacle(ax, track[k], radius, safety, color=color, fade=0.35 + 0.65 * s / max(1, which.shape[0] - 1), ring=True)
            at = track[which[-1]]
        else:
            _obstacle(ax, track[0], radius, safety)
            at = track[0]
        _disc(ax, at, radius + safety, floor)
        if radius > 0:
            _disc(ax, at, radius, floor, color="0.55")
        _label(ax, at, radius + safety, str(i))
    handles += [Patch(color="0.2", alpha=0.55, label="obstacle, numbered (a dot: radius 0)"),
                Patch(color="0.2", alpha=0.12, label=f"its safety shell, radius + r (r = {1e3 * safety:g} mm)"),
                Line2D([], [], color="0.75", lw=1.0, label="shadows on the floor of the box, for depth")]
    if moves.any():
        ax.scatter(*executed[which].T, color=colors, edgecolor="k", s=28, depthshade=False)
        handles += [Line2D([], [], color="0.3", lw=0.9, ls="-.", label="a moving obstacle's track"),
                    Line2D([], [], color="0.3", lw=1.0, label="a moving obstacle's safety shell: its outline")]
        handles += [Line2D([], [], color=c, marker="o", mec="k", ls="none",
                           label=f"t = {t[k]:.1f} s" + (": the hand and the moving obstacles then" if s == 0 else ""))
                    for s, (k, c) in enumerate(zip(which, colors))]
    _equal_axes(ax, box)
    ax.set_title("\n".join(describe(centres, radii)), fontsize=9)
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    rows = (len(handles) + 1) // 2
    # placed by hand: a 3-D axes keeps its labels inside its box, and tight_layout would only
    # measure it twice (0.2 in per legend row at 8 pt, 0.16 in per title line at 9 pt)
    top = 1 - (0.2 + 0.16 * radii.shape[0]) / height
    fig.subplots_adjust(left=0.0, right=1.0, bottom=(0.2 * (1 + rows) + 0.3) / height, top=top)
    return png(fig)


def clearance_figure(t: np.ndarray, hand: np.ndarray, bare: np.ndarray | None, links: np.ndarray | None,
                     link_names: list[str], obstacles: list[str], safety: float, dpi: int,
                     hand_link: str | None = None) -> bytes:
    """Each obstacle's distance to the executed hand point and to the nearest link over time, one
    panel per obstacle, against the safety radius r and 0 (touching); below 0 a surface is inside
    the obstacle. The nearest link is the one whose collision mesh comes closest to that obstacle
    over the motion; the hand's own link is drawn too where it is another, the other links thin.

    Parameters
    ----------
    t : ndarray, shape (K,)
        s.
    hand : ndarray, shape (K, M)
        The executed hand point's distance to each obstacle's surface, m.
    bare : ndarray, shape (K, M), or None
        The same for the hand path without a field.
    links : ndarray, shape (K, L, M), or None
        Each link's collision mesh's signed distance to each obstacle's surface, m; None when the
        robot has no collision geometry (the hand alone is drawn).
    link_names : list of L str
    obstacles : list of M str
        Each panel's title (``describe``).
    safety : float
        m.
    hand_link : str, optional
        The name of the link that carries the hand point, if it is one of ``link_names``.
    """
    m = hand.shape[1]
    cols = min(m, 3)
    rows = int(np.ceil(m / cols))
    height = 4.0 * rows + 0.9
    fig, axes = plt.subplots(rows, cols, figsize=(max(6.0 * cols, 8.0), height), dpi=dpi, sharex=True, squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= m:
            ax.axis("off")
            continue
        curves = {}
        if links is not None:
            per_link = links[:, :, i].min(axis=0)
            nearest = int(np.argmin(per_link))
            own = link_names.index(hand_link) if hand_link in link_names else None
            for j in range(links.shape[1]):
                if j not in (nearest, own):
                    ax.plot(t, 1e3 * links[:, j, i], color="0.6", lw=0.6, zorder=1)
            curves[f"nearest link, {link_names[nearest]}"] = (links[:, nearest, i], dict(color=LINK_COLOR, lw=1.8, zorder=4))
            if own is not None and own != nearest:
                curves[f"the hand's link, {hand_link}"] = (links[:, own, i], dict(color=HAND_COLOR, lw=1.0, ls="--", zorder=4))
        curves["hand point, executed"] = (hand[:, i], dict(color=HAND_COLOR, lw=1.6, zorder=5))
        if bare is not None:
            curves["hand point, without a field"] = (bare[:, i], dict(color=BARE_COLOR, lw=1.2, ls=":", zorder=3))
        handles = []
        for label, (d, style) in curves.items():
            k = int(np.argmin(d))
            (line,) = ax.plot(t, 1e3 * d, label=f"{label}: closest {1e3 * d[k]:.1f} mm at {t[k]:.1f} s", **style)
            ax.plot(t[k], 1e3 * d[k], marker="o", ms=4, color=line.get_color(), zorder=style["zorder"])
            handles.append(line)
        if links is not None and links.shape[1] > 1 + (own is not None and own != nearest):
            handles.append(Line2D([], [], color="0.6", lw=0.6, label="the other links"))
        lowest = min(0.0, min(1e3 * d.min() for d, _ in curves.values()))
        ax.axhspan(min(lowest, 0.0) - 1e3, 0.0, color="k", alpha=0.08, lw=0)  # inside the obstacle
        ax.axhspan(0.0, 1e3 * safety, color="tab:red", alpha=0.07, lw=0)
        ax.axhline(0.0, color="k", lw=1.0)
        ax.axhline(1e3 * safety, color="k", lw=1.0, ls="--")
        for level, text in ((0.0, "0: touching"), (safety, f"safety radius r = {1e3 * safety:g} mm")):
            # at the left, where the arm is still far from every obstacle
            ax.text(0.01, 1e3 * level, text, transform=ax.get_yaxis_transform(), ha="left", va="bottom", fontsize=8)
        top = 1e3 * max(d.max() for d in [*(d for d, _ in curves.values()), *([] if links is None else [links[:, :, i]])])
        span = max(top, 1e3 * safety) - lowest
        ax.set_ylim(lowest - 0.08 * span, max(top, 1e3 * safety) + 0.05 * span)
        ax.set_title(obstacles[i], fontsize=9)
        ax.set_ylabel("distance to its surface (mm)")
        ax.grid(alpha=0.3)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8, frameon=False)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Distance to each obstacle's surface: the hand point and the arm's links\n"
                 "(shaded: inside the safety radius; grey: inside the obstacle)", fontsize=10)
    tight_layout(fig)
    return png(fig)


def filmstrip_figure(t: np.ndarray, arm: np.ndarray, executed: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                     safety: float, dpi: int, highlight: tuple[int, str] | None = None) -> bytes:
    """The arm at INSTANTS instants, one 3-D panel each (same view, same limits): its links as a
    polyline through the joint origins to the hand, the earlier poses faint, the hand path so far,
    and every obstacle where it is at that instant; the arm, the path and the obstacles are
    dropped onto the floor of the box as light shadows.

    Parameters
    ----------
    t : ndarray, shape (K,)
        s.
    arm : ndarray, shape (K, P, 3)
        The arm's polyline at every instant, from the shoulder to the hand, m.
    executed : ndarray, shape (K, 3)
        The executed hand path, m.
    centres : ndarray, shape (K, M, 3)
        m.
    radii : ndarray, shape (M,)
        m.
    safety : float
        m.
    highlight : (k, text), optional
        An instant to include (the whole arm's closest approach) and what its panel's title adds.
    """
    which = instants(t.shape[0], keep=None if highlight is None else highlight[0])
    cols = 3
    rows = int(np.ceil(which.shape[0] / cols))
    moves = moving(centres)
    legend = 0.2 * np.ceil((6 + moves.any()) / cols) + 0.2  # in, below the panels: 0.2 in per row of 8 pt and a margin
    height = 4.0 * rows + legend
    fig = plt.figure(figsize=(4.6 * cols, height), dpi=dpi)
    box = _limits(np.concatenate([arm[which].reshape(-1, 3), executed, _extent(centres, radii, safety)]))
    floor = box[0, 2]
    for s, k in enumerate(which):
        ax = fig.add_subplot(rows, cols, s + 1, projection="3d")
        ax.plot(*executed.T, color=HAND_COLOR, lw=0.7, alpha=0.25)
        ax.plot(*executed[: k + 1].T, color=HAND_COLOR, lw=1.4)
        for earlier in which[:s]:
            ax.plot(*arm[earlier].T, color=ARM_COLOR, lw=1.2, alpha=0.18)
        _shadow(ax, arm[k], floor, lw=2.0)
        _shadow(ax, executed[: k + 1], floor)
        ax.plot(*arm[k].T, color=ARM_COLOR, lw=2.6, marker="o", ms=3.5)
        ax.scatter(*arm[k, 0], color="k", s=30, depthshade=False)
        for i, radius in enumerate(radii):
            if moves[i]:
                ax.plot(*centres[:, i].T, color="0.3", lw=0.8, ls="-.")
            _obstacle(ax, centres[k, i], radius, safety)
            _disc(ax, centres[k, i], radius + safety, floor)
            if s == 0:
                _label(ax, centres[k, i], radius + safety, str(i))
        _equal_axes(ax, box, small=True)
        note = f"\n{highlight[1]}" if highlight is not None and k == highlight[0] else ""
        ax.text2D(0.5, 0.99, f"t = {t[k]:.2f} s{note}", transform=ax.transAxes, ha="center", va="top", fontsize=9)
    handles = [Line2D([], [], color=ARM_COLOR, lw=2.6, marker="o", ms=3.5, label="the arm: joint origins, shoulder (black) to hand"),
               Line2D([], [], color=ARM_COLOR, lw=1.2, alpha=0.3, label="its earlier poses"),
               Line2D([], [], color=HAND_COLOR, lw=1.4, label="executed hand path so far"),
               Patch(color="0.2", alpha=0.55, label="obstacle, numbered in the first panel (a dot: radius 0)"),
               Patch(color="0.2", alpha=0.12, label=f"safety shell, radius + r (r = {1e3 * safety:g} mm)"),
               Line2D([], [], color="0.75", lw=1.5, label="shadows on the floor of the box, for depth")]
    if moves.any():
        handles.append(Line2D([], [], color="0.3", lw=0.8, ls="-.", label="a moving obstacle's track"))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("The arm passing the obstacles (forward kinematics of the executed joints)", fontsize=10)
    # placed by hand, as in scene_figure; each panel's time is written at the top of its axes, above the box
    fig.subplots_adjust(left=0.015, right=0.995, bottom=legend / height, top=1 - 0.4 / height, wspace=0.02, hspace=0.0)
    return png(fig)
