"""Figures of the execution under rigid-body dynamics (stage simulate, issue 24): the pushes' responses
of each controller, the executed controller's joint torques against gravity and the effort limits,
and the simulated hand path beside the kinematic one and the double integrator's.

Each function takes arrays and returns PNG bytes (matplotlib, Agg). Lengths come in m and are drawn
in mm where they are deviations; times in s, torques in N m.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from pipeline.report.drawing import png, tight_layout  # noqa: E402
from pipeline.report.learning import PlainLog  # noqa: E402

HIGH_COLOR, LOW_COLOR = "tab:red", "tab:blue"  # pushes along the largest- and the smallest-variance direction
SIM_COLOR, KINEMATIC_COLOR, IDEAL_COLOR, GRAVITY_COLOR = "tab:red", "tab:blue", "k", "0.35"
LIMIT_REACH = 10.0  # an effort limit is drawn where it is within this factor of the joint's largest torque
FLOOR_DECADES = 4  # the push panels' log axis spans at most this many decades below the largest deviation


def limits_drawn(torque: np.ndarray, gravity: np.ndarray, effort: np.ndarray) -> np.ndarray:
    """Which joints' effort limits torque_figure draws, (n,) bool: those within LIMIT_REACH times
    the joint's largest |torque| or |gravity torque| (else the limit would squash the curves to a
    line at zero). torque, gravity (T, n) and effort (n,) in N m."""
    largest = np.maximum(np.abs(torque).max(axis=0), np.abs(gravity).max(axis=0))
    return np.asarray(effort) <= LIMIT_REACH * largest


def limits_note(torque: np.ndarray, gravity: np.ndarray, effort: np.ndarray, source: str = "URDF") -> str:
    """A sentence on the effort limits torque_figure leaves out, "" if it draws them all; ``source``
    names where the limits come from ("URDF", or "simulate.effort" where the config sets them)."""
    hidden = ~limits_drawn(torque, gravity, effort)
    if not hidden.any():
        return ""
    values = np.unique(np.asarray(effort)[hidden])
    count = int(hidden.sum())
    which = "every joint's" if hidden.all() else f"{count} joint{'s' * (count > 1)}'{'s' * (count == 1)}"
    return (f"The {source} effort limits ({', '.join(f'±{v:g}' for v in values)} N m, {which}) are more than "
            f"{LIMIT_REACH:g} times the largest torque, far off the axis: not drawn.")


def _quartiles(gap: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 25th, 50th and 75th percentiles over pushes (axis 0) of gaps (B, W)."""
    q25, q50, q75 = np.percentile(gap, [25.0, 50.0, 75.0], axis=0)
    return q25, q50, q75


def push_figure(window_t: np.ndarray, responses: dict[str, tuple[np.ndarray, np.ndarray]], duration: float,
                tolerance: float, force: float, dpi: int) -> bytes:
    """The push responses, one panel per controller: the hand's deviation from its unpushed path over
    each push's window against the time since the push's start, the pushes along the
    largest-variance direction (red) against those along the smallest (blue), as the median over
    the push instants with the inter-quartile band and each push as a thin line; the push's
    duration shaded, the recovery tolerance dashed. A log axis shared by the panels, so that the
    peak and the recovery below the tolerance read on one scale.

    Parameters
    ----------
    window_t : ndarray, shape (W,)
        Time since the push's start, s.
    responses : dict of panel title -> (gap, recovered)
        ``gap`` (2P, W) the hand's deviation, m, the first P rows the largest-variance pushes, the
        last P the smallest-variance ones at the same instants; ``recovered`` (2P,) bool, whether
        the push was back within ``tolerance`` by the window's end.
    duration : float
        How long the force is on, s.
    tolerance : float
        The recovery tolerance, m.
    force : float
        The push's force, N (for the title).
    """
    count = len(responses)
    height = 5.2 if count > 1 else 6.0
    fig, axes = plt.subplots(1, count, figsize=(max(5.4 * count, 9.0), height), dpi=dpi, sharey=True, squeeze=False)
    axes = axes[0]
    top = max(1e3 * float(gap.max()) for gap, _ in responses.values())
    ends = np.concatenate([gap[:, -1] for gap, _ in responses.values()]) * 1e3
    ends = ends[ends > 0]
    floor = min(0.2 * 1e3 * tolerance, 0.5 * float(ends.min()) if ends.size else np.inf)
    floor = max(floor, top * 10.0 ** -FLOOR_DECADES) if top > 0 else 1e-3
    for ax, (title, (gap, recovered)) in zip(axes, responses.items()):
        p = gap.shape[0] // 2
        mm = 1e3 * gap
        recovered = np.asarray(recovered, dtype=bool)
        ax.axvspan(0.0, duration, color="0.88", lw=0, zorder=0)
        for rows, color in ((slice(0, p), HIGH_COLOR), (slice(p, 2 * p), LOW_COLOR)):
            for line in mm[rows]:
                ax.plot(window_t, np.maximum(line, floor), color=color, lw=0.45, alpha=0.3, zorder=1)
            q25, q50, q75 = _quartiles(mm[rows])
            ax.fill_between(window_t, np.maximum(q25, floor), np.maximum(q75, floor), color=color, alpha=0.22, lw=0, zorder=2)
            ax.plot(window_t, np.maximum(q50, floor), color=color, lw=2.0, zorder=3)
        ax.axhline(1e3 * tolerance, color="k", ls="--", lw=1.0, zorder=4)
        peak_high, peak_low = (float(np.median(mm[rows].max(axis=1))) for rows in (slice(0, p), slice(p, 2 * p)))
        ax.set_title(f"{title}\nunrecovered: {int((~recovered[:p]).sum())} of {p} high, {int((~recovered[p:]).sum())} of {p} low; "
                     f"median peak {peak_high:.3g} / {peak_low:.3g} mm", fontsize=9)
        ax.set_yscale("log")
        ax.set_xlim(window_t[0], window_t[-1])
        ax.set_xlabel("time since the push's start (s)")
        ax.grid(alpha=0.35, which="major")
        ax.grid(alpha=0.12, which="minor")
    axes[0].set_ylim(floor, 1.6 * top if top > 0 else 1.0)
    axes[0].yaxis.set_major_formatter(PlainLog())
    axes[0].set_ylabel("hand's deviation from its unpushed path (mm)")
    handles = [
        Line2D([], [], color=HIGH_COLOR, lw=2.0, label="pushed along the largest-variance direction: median over the instants"),
        Line2D([], [], color=LOW_COLOR, lw=2.0, label="pushed along the smallest-variance direction: median over the instants"),
        Patch(color="0.5", alpha=0.3, label="inter-quartile band over the instants; thin: each push"),
        Patch(color="0.88", label=f"the force on ({duration:g} s)"),
        Line2D([], [], color="k", ls="--", lw=1.0, label=f"recovery tolerance {1e3 * tolerance:g} mm: recovered once the deviation stays below it"),
    ]
    columns = 2 if count > 1 else 1
    fig.legend(handles=handles, loc="lower center", ncol=columns, fontsize=8, frameon=False)
    fig.suptitle(f"Pushes of {force:g} N on the hand under rigid-body dynamics, each from the unpushed state at its instant", fontsize=11)
    # room below the axes for the legend: 0.2 in per row at 8 pt, and a margin
    tight_layout(fig, rect=(0, (0.2 * np.ceil(len(handles) / columns) + 0.2) / height, 1, 1))
    return png(fig)


def torque_figure(t: np.ndarray, torque: np.ndarray, gravity: np.ndarray, effort: np.ndarray, saturated: np.ndarray,
                  names: list[str], controller: str, dpi: int, source: str = "URDF") -> bytes:
    """The executed controller's joint torques over the unpushed motion, one panel per joint, with
    the gravity torque of the same configurations dashed and the effort limits where they are
    within LIMIT_REACH of the curves (``limits_note`` says which are left out).

    Parameters
    ----------
    t : ndarray, shape (T,)
        s.
    torque, gravity : ndarray, shape (T, n)
        The applied torque and the gravity torque g(q), N m.
    effort : ndarray, shape (n,)
        The effort limits, N m.
    saturated : ndarray, shape (n,)
        Simulation steps at which each joint's torque was clipped to its limit (unpushed and pushed).
    names : list of n str
        Joint names.
    controller : str
        The executed controller, for the title.
    source : str
        Where the effort limits come from, for the legend and ``limits_note``.
    """
    n = torque.shape[1]
    cols = 4
    rows = int(np.ceil(n / cols))
    note = limits_note(torque, gravity, effort, source)
    height = (3.6 if saturated.any() else 3.4) * rows + 0.9
    fig, axes = plt.subplots(rows, cols, figsize=(14, height), dpi=dpi, sharex=True, squeeze=False)
    drawn = limits_drawn(torque, gravity, effort)
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.axis("off")
            continue
        ax.plot(t, gravity[:, j], color=GRAVITY_COLOR, ls="--", lw=1.2)
        ax.plot(t, torque[:, j], color=SIM_COLOR, lw=1.4)
        if drawn[j]:
            for limit in (-effort[j], effort[j]):
                ax.axhline(limit, color="k", ls=":", lw=1.0)
        clipped = f"\nclipped at its limit at {int(saturated[j])} simulation steps, pushes included" if saturated[j] else ""
        ax.set_title(f"{names[j]}\nmax |τ| {np.abs(torque[:, j]).max():.3g} N m, max |τ − g| {np.abs(torque[:, j] - gravity[:, j]).max():.3g} N m"
                     f"{clipped}", fontsize=9)
        ax.set_ylabel("N m")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    if rows > 1 and n % cols:
        for ax in axes[-2, n % cols:]:  # above an empty panel: its own time labels
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel("t (s)")
    handles = [Line2D([], [], color=SIM_COLOR, lw=1.4, label=f"applied torque τ ({controller})"),
               Line2D([], [], color=GRAVITY_COLOR, ls="--", lw=1.2, label="gravity torque g(q) of the same configuration")]
    if drawn.any():
        handles.append(Line2D([], [], color="k", ls=":", lw=1.0, label=f"{source} effort limits ±τ_max"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    if note:  # above the legend's row (0.3 in at 9 pt)
        fig.text(0.5, 0.34 / height, note, ha="center", va="bottom", fontsize=8)
    fig.suptitle(f"Joint torques of the {controller} controller over the unpushed motion (rigid-body dynamics)", fontsize=11)
    tight_layout(fig, rect=(0, (0.4 + 0.2 * bool(note)) / height, 1, 1))
    return png(fig)


def paths_figure(t: np.ndarray, simulated: np.ndarray, kinematic: np.ndarray, ideal: np.ndarray, controller: str,
                 dpi: int) -> bytes:
    """The simulated hand path beside the kinematic one (the control stage's) and the double
    integrator's (the same held law, qdd = u): x, y and z over time, and the distance of the
    simulated path from the other two.

    Parameters
    ----------
    t : ndarray, shape (T,)
        s.
    simulated, kinematic, ideal : ndarray, shape (T, 3)
        The hand's position under rigid-body dynamics, in the control stage and under the double
        integrator, m.
    controller : str
        The executed controller, for the labels.
    """
    height = 8.0
    fig, axes = plt.subplots(2, 2, figsize=(13, height), dpi=dpi, sharex=True)
    styles = (
        (kinematic, dict(color=KINEMATIC_COLOR, lw=4.0, alpha=0.4, zorder=1), "kinematic (control stage)"),
        (simulated, dict(color=SIM_COLOR, lw=1.4, zorder=2), f"simulated ({controller}, rigid-body dynamics)"),
        (ideal, dict(color=IDEAL_COLOR, lw=1.0, ls=":", zorder=3), "double integrator qdd = u under the same held law"),
    )
    for i, (ax, axis) in enumerate(zip(axes.flat, "xyz")):
        for x, style, label in styles:
            ax.plot(t, x[:, i], label=label, **style)
        ax.set_ylabel(f"hand {axis} (m)")
        ax.set_title(f"{axis} over time", fontsize=9)
        ax.grid(alpha=0.3)
    ax = axes[1, 1]
    gap = 1e3 * np.linalg.norm(simulated - kinematic, axis=1)
    model = 1e3 * np.linalg.norm(simulated - ideal, axis=1)
    k = int(np.argmax(gap))
    ax.plot(t, gap, color=SIM_COLOR, lw=1.4, label=f"|simulated − kinematic|, at most {gap[k]:.3g} mm")
    ax.plot(t[k], gap[k], marker="o", ms=5, color=SIM_COLOR)
    ax.plot(t, model, color=IDEAL_COLOR, lw=1.0, ls=":", label=f"|simulated − double integrator|, at most {model.max():.3g} mm")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("distance between the hand paths (mm)")
    ax.set_title(f"the simulated hand path's distance from the kinematic one (at most {gap[k]:.3g} mm, t = {t[k]:.2f} s)\n"
                 "and from the double integrator's", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle("The hand path under rigid-body dynamics against the kinematic execution", fontsize=11)
    tight_layout(fig, rect=(0, 0.45 / height, 1, 1))
    return png(fig)
