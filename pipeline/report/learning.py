"""Figures of what learn-hyper learns: the cost landscape at the paper's obstacle with the learned
policies on it, and the learning curves (paper Figure 8) with the greedy policy readable.

Each function takes arrays as stored in crkr.h5 and returns PNG bytes (matplotlib, Agg).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.ticker import LogFormatter  # noqa: E402
from numpy.lib.stride_tricks import sliding_window_view  # noqa: E402

from pipeline.report.drawing import png, tight_layout  # noqa: E402


class PlainLog(LogFormatter):
    """The log-axis ticks LogFormatter labels, in plain numbers: "0.2" and "4", not "2e-01" and
    "4 × 10⁰" (with matplotlib's minus sign, as on the linear axes)."""

    def __call__(self, x, pos=None):
        return f"{x:g}".replace("-", "\N{MINUS SIGN}") if super().__call__(x, pos) else ""


def fig_landscape(
    gamma: np.ndarray,
    beta: np.ndarray,
    cost: np.ndarray,
    valley: np.ndarray,
    min_distance: np.ndarray,
    saturated: np.ndarray,
    optimum: tuple[float, float],
    greedy: np.ndarray,
    paper: tuple[float, float],
    safety: float,
    margin: float,
    dpi: int,
) -> bytes:
    """Contours of the cost over log γ x log β at the paper's obstacle.

    Parameters
    ----------
    gamma, beta : ndarray, shape (G0,), (G1,)
        The grid's axes (landscape/gamma, landscape/beta).
    cost, min_distance : ndarray, shape (G0, G1)
        cost[i, j] at (gamma[i], beta[j]); min_distance in m.
    valley, saturated : ndarray, shape (G0, G1)
        1 inside the valley (within verdicts.REGRET of the optimum) and for saturated rollouts.
    optimum : (gamma, beta)
        The grid optimum.
    greedy : ndarray, shape (R, 2)
        Each run's greedy (gamma, beta).
    paper : (gamma, beta)
        The paper's learned values.
    safety, margin : float
        Safety radius and margin, m: the contours d_min = r and d_min = r + m are drawn.
    """
    g, b = np.meshgrid(gamma, beta, indexing="ij")
    fig, ax = plt.subplots(figsize=(8.5, 6.2), dpi=dpi)
    positive = np.maximum(cost, np.min(cost[cost > 0]) if np.any(cost > 0) else 1e-12)
    levels = np.geomspace(positive.min(), positive.max(), 25) if positive.max() > positive.min() else None
    filled = ax.contourf(g, b, positive, levels=levels, norm=LogNorm(), cmap="viridis_r")
    bar = fig.colorbar(filled, ax=ax, label="cost (Procrustes + safety penalty), log scale", format="%.3g")
    bar.set_ticks(np.geomspace(positive.min(), positive.max(), 7))
    # d_min of a saturated rollout is not a function of the action (see core.landscape): not drawn
    resolved = np.ma.masked_where(np.asarray(saturated) > 0, min_distance)
    handles, labels = [], []
    if np.any(valley > 0) and np.any(valley <= 0):
        ax.contour(g, b, valley.astype(float), levels=[0.5], colors="w", linewidths=2.0)
    handles.append(plt.Line2D([], [], color="w", lw=2.0))
    labels.append("valley: within 10 % of the optimum")
    for level, style, text in ((safety, dict(colors="tab:red", linestyles="--"), f"d_min = r = {safety * 100:g} cm"),
                               (safety + margin, dict(colors="tab:orange", linestyles=":"), f"d_min = r + m = {(safety + margin) * 100:g} cm")):
        if resolved.count() and resolved.min() < level < resolved.max():
            ax.contour(g, b, resolved, levels=[level], linewidths=1.4, **style)
            handles.append(plt.Line2D([], [], color=style["colors"], ls=style["linestyles"], lw=1.4))
            labels.append(text)
    if np.any(saturated > 0) and np.any(saturated <= 0):
        ax.contourf(g, b, saturated.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
        ax.contour(g, b, saturated.astype(float), levels=[0.5], colors="k", linewidths=0.8)
        handles.append(plt.Rectangle((0, 0), 1, 1, facecolor="none", edgecolor="k", hatch="//"))
        labels.append("saturated: arm flung against its joint limits")
    ax.plot(*optimum, marker="*", ms=16, color="gold", mec="k", ls="none")
    handles.append(plt.Line2D([], [], marker="*", ms=12, color="gold", mec="k", ls="none"))
    labels.append(f"grid optimum ({optimum[0]:.4g}, {optimum[1]:.3g})")
    ax.plot(*paper, marker="D", ms=9, color="tab:red", mec="k", ls="none")
    handles.append(plt.Line2D([], [], marker="D", ms=8, color="tab:red", mec="k", ls="none"))
    labels.append(f"paper ({paper[0]:g}, {paper[1]:g})")
    greedy = np.atleast_2d(greedy)
    ax.plot(greedy[:, 0], greedy[:, 1], marker="o", ms=8, color="w", mec="k", ls="none")
    for r, (gr, br) in enumerate(greedy):
        ax.annotate(str(r), (gr, br), textcoords="offset points", xytext=(5, 4), fontsize=8, color="w")
    handles.append(plt.Line2D([], [], marker="o", ms=7, color="w", mec="k", ls="none"))
    labels.append(f"greedy policy of each of {len(greedy)} runs")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(gamma[0], gamma[-1])
    ax.set_ylim(beta[0], beta[-1])
    ax.set_xlabel("γ (s)")
    ax.set_ylabel("β (1/rad)")
    legend = ax.legend(handles, labels, fontsize=8, loc="upper right", framealpha=0.85)
    legend.get_frame().set_facecolor("0.85")
    ax.set_title(f"Cost landscape at the paper's obstacle ({len(gamma)} x {len(beta)} grid)")
    tight_layout(fig)
    return png(fig)


def figure8(
    trial_cost: np.ndarray,
    probe_trial: np.ndarray,
    probe_cost: np.ndarray,
    optimum_cost: float | None,
    dpi: int,
) -> bytes:
    """Learning curves (paper Figure 8), in two panels so that the greedy curve stays readable:
    above, the greedy policy's cost at the paper's obstacle per run and their median, with the
    landscape's optimum c* and the valley's edge 1.1 c*; below, the exploring trials (each at its
    own random obstacle) as faint points and their moving median.

    Parameters
    ----------
    trial_cost : ndarray, shape (R, trials)
        trials/cost without the initial samples.
    probe_trial : ndarray, shape (P,)
    probe_cost : ndarray, shape (R, P)
    optimum_cost : float or None
        The landscape's optimum cost (attr optimum_cost).
    """
    fig, (ax, ax_trials) = plt.subplots(2, 1, figsize=(10.5, 7.0), dpi=dpi, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    for r, curve in enumerate(probe_cost):
        ax.plot(probe_trial, curve, lw=0.9, alpha=0.6, marker=".", ms=3, label=f"run {r}" if len(probe_cost) <= 10 else None)
    ax.plot(probe_trial, np.median(probe_cost, axis=0), color="k", lw=2.2, label="median over runs")
    if optimum_cost is not None and np.isfinite(optimum_cost):
        ax.axhline(optimum_cost, color="gold", lw=1.6, label=f"landscape optimum c* = {optimum_cost:.3g}")
        ax.axhline(1.1 * optimum_cost, color="gold", lw=1.0, ls="--", label="valley edge 1.1 c*")
    ax.set_ylabel("greedy cost at the paper's obstacle")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)  # beside the curves, not on them
    ax.set_title("CrKR learning curves, cf. paper Figure 8")
    n = trial_cost.shape[1]
    trials = np.arange(n)
    for curve in trial_cost:
        ax_trials.plot(trials, curve, ls="none", marker=".", ms=1.5, color="0.5", alpha=0.25)
    window = max(1, min(25, n))
    if n >= window:
        pooled = np.median(trial_cost, axis=0)
        # the median of the last ``window`` trials (of all trials so far, for the first ones)
        head = [np.median(pooled[: k + 1]) for k in range(window - 1)]
        moving = np.concatenate([head, np.median(sliding_window_view(pooled, window), axis=1)])
        ax_trials.plot(trials, moving, color="0.2", lw=1.4, label=f"moving median\nof {window} trials\n(median over runs)")
        ax_trials.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax_trials.set_xlabel("trial")
    ax_trials.set_ylabel("exploring trial cost\n(random obstacle)")
    for a in (ax, ax_trials):
        a.set_yscale("log")
        a.yaxis.set_major_formatter(PlainLog())
        a.yaxis.set_minor_formatter(PlainLog(labelOnlyBase=False))
        a.grid(alpha=0.3, which="both")
    tight_layout(fig)
    return png(fig)


def fig_field_maps(gamma: np.ndarray, beta: np.ndarray, maps: dict, executed: str, safety: float, dpi: int) -> bytes:
    """The closest approach over (γ, β) at the paper's obstacle under each field map, side by side:
    where the field keeps the safety radius, and where it flings the arm against a joint limit.

    Parameters
    ----------
    gamma, beta : ndarray, shape (G0,), (G1,)
    maps : dict of str to (min_distance, saturated), each ndarray (G0, G1)
        Per field map (crkr.h5 landscape/maps/<map>/*): d_min in m, 1 for a saturated rollout.
    executed : str
        The map the run executes (its panel's title says so).
    safety : float
        r, m: the d_min = r contour and the count of unsaturated cells keeping it.
    """
    g, b = np.meshgrid(gamma, beta, indexing="ij")
    fig, axes = plt.subplots(1, len(maps), figsize=(6.0 * len(maps), 5.4), dpi=dpi, sharey=True, squeeze=False)
    top = 1e3 * max(float(np.max(d)) for d, _ in maps.values())
    for ax, (name, (distance, saturated)) in zip(axes[0], maps.items()):
        flung = np.asarray(saturated) > 0
        filled = ax.contourf(g, b, 1e3 * np.asarray(distance), levels=np.linspace(0.0, top, 21), cmap="magma")
        resolved = np.ma.masked_where(flung, 1e3 * np.asarray(distance))
        if resolved.count() and resolved.min() < 1e3 * safety < resolved.max():
            ax.contour(g, b, resolved, levels=[1e3 * safety], colors="c", linewidths=1.6)
        if np.any(flung) and not np.all(flung):
            ax.contourf(g, b, flung.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
            ax.contour(g, b, flung.astype(float), levels=[0.5], colors="w", linewidths=0.8)
        keeping = int(np.sum((np.asarray(distance) >= safety) & ~flung))
        ax.set_title(f"{name} map{' (executed)' if name == executed else ''}: {keeping} of {flung.size} cells\n"
                     f"keep r = {1e3 * safety:g} mm unsaturated (hatched: saturated)", fontsize=10)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("γ (s)")
    axes[0][0].set_ylabel("β (1/rad)")
    fig.colorbar(filled, ax=axes[0].tolist(), label="closest approach to the obstacle (mm); cyan: d_min = r")
    return png(fig)
