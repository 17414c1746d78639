"""The LASA benchmark's small multiples (issue 25): one panel per shape, with its demonstrations,
their GMR mean (the DMP's demonstration), the obstacle with its safety radius and both avoiding
paths, titled with the shape's name and whether Table 1's claims (a) and (b) hold on it.

``shapes_figure`` takes arrays (m) and returns PNG bytes (matplotlib, Agg); it opens no artifact
(pipeline.experiments.summary reads them). The colours are the toy report's (pipeline.report.toy,
Figure 4): the GMR mean blue, Khatib red, Fajen green; the demonstrations thin and grey here, so
that seven of them do not cover the mean.

Every panel has the same scale, equal on both axes: each spans SPAN, the largest extent any panel
needs (the shapes are scaled to one size, so the panels compare), centred on its own content.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from pipeline.report.drawing import png, tight_layout  # noqa: E402

COLUMNS = 6  # panels per row: 30 shapes in 5 rows
PANEL = 2.25  # in, each panel's side
MEAN_COLOR, DEMO_COLOR = "tab:blue", "0.6"
FIELD_STYLES = {"khatib": dict(color="tab:red", label="Khatib field"), "fajen": dict(color="tab:green", label="Fajen field")}
PAD = 0.04  # share of the span left around the content


@dataclass(frozen=True)
class ShapePanel:
    """One shape's panel.

    Attributes
    ----------
    name : str
        The shape's name.
    demonstrations : ndarray, shape (M, K, 2)
        m.
    mean : ndarray, shape (K, 2)
        Their GMR mean, m.
    paths : dict of field name -> ndarray, shape (K_r, 2)
        The avoiding paths (``khatib``, ``fajen``), m.
    obstacles : ndarray, shape (O, 2)
        Each obstacle's centre, m.
    radii : ndarray, shape (O,)
        m.
    safety : float
        The safety radius r, m.
    verdicts : dict of str -> bool or None
        Claim label ("(a)", "(b)") -> whether it holds (None: undecided).
    breaches : tuple of str
        The fields whose path enters the safety radius (named under the title).
    """

    name: str
    demonstrations: np.ndarray
    mean: np.ndarray
    paths: dict[str, np.ndarray]
    obstacles: np.ndarray
    radii: np.ndarray
    safety: float
    verdicts: dict[str, bool | None] = field(default_factory=dict)
    breaches: tuple[str, ...] = ()


def _word(value: bool | None) -> str:
    return "undecided" if value is None else "holds" if value else "fails"


def title(panel: ShapePanel) -> str:
    """The panel's title: the shape, whether each claim holds, and any field entering r."""
    text = panel.name
    if panel.verdicts:
        text += "\n" + ", ".join(f"{label} {_word(value)}" for label, value in panel.verdicts.items())
    if panel.breaches:
        names = [name.capitalize() for name in panel.breaches]
        text += "\n" + " and ".join(names) + (" enters r" if len(names) == 1 else " enter r")
    return text


def _points(panel: ShapePanel) -> np.ndarray:
    """Everything the panel draws, (N, 2) m: paths and each safety ring's bounding corners."""
    reach = (panel.radii + panel.safety)[:, None]
    rings = [panel.obstacles - reach, panel.obstacles + reach]
    return np.concatenate([panel.demonstrations.reshape(-1, 2), panel.mean, *panel.paths.values(), *rings])


def span(panels: list[ShapePanel]) -> float:
    """The side of every panel's square view, m: the largest extent of any panel's content, padded."""
    extents = [float(np.ptp(_points(p), axis=0).max()) for p in panels]
    return max(extents, default=1.0) * (1 + 2 * PAD) or 1.0


def shapes_figure(panels: list[ShapePanel], dpi: int, caption_at: str = "") -> bytes:
    """The small multiples: a panel per shape, COLUMNS to a row, one legend below them all.

    Parameters
    ----------
    panels : list of ShapePanel
    dpi : int
    caption_at : str
        Where the obstacle stands, in words, for the figure's heading (e.g. "obstacle at 0.5 of
        each GMR mean's arc length"); none if empty.
    """
    n = max(1, len(panels))
    cols = min(COLUMNS, n)
    rows = math.ceil(n / cols)
    legend_height = 0.55
    heading = 0.35 if caption_at else 0.0
    height = PANEL * 1.2 * rows + legend_height + heading  # room for three lines of title
    fig, axes = plt.subplots(rows, cols, figsize=(PANEL * cols, height), dpi=dpi, squeeze=False)
    side = span(panels)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, panel in zip(axes.flat, panels):
        for demo in panel.demonstrations:
            ax.plot(demo[:, 0], demo[:, 1], color=DEMO_COLOR, lw=0.6)
        ax.plot(panel.mean[:, 0], panel.mean[:, 1], color=MEAN_COLOR, lw=1.6)
        for name, path in panel.paths.items():
            ax.plot(path[:, 0], path[:, 1], lw=1.1, **{k: v for k, v in FIELD_STYLES.get(name, {}).items() if k != "label"})
        ax.plot(*panel.mean[0], marker="s", color="k", mfc="white", ms=4, ls="none")
        ax.plot(*panel.mean[-1], marker="D", color="k", ms=3.5, ls="none")
        for centre, radius in zip(panel.obstacles, panel.radii):
            ax.plot(*centre, "ko", ms=3)
            if radius > 0:
                ax.add_patch(plt.Circle(centre, radius, color="0.3", alpha=0.35, lw=0))
            ax.add_patch(plt.Circle(centre, radius + panel.safety, color="k", fill=False, ls="--", lw=0.7))
        middle = (_points(panel).min(axis=0) + _points(panel).max(axis=0)) / 2
        ax.set_xlim(middle[0] - side / 2, middle[0] + side / 2)
        ax.set_ylim(middle[1] - side / 2, middle[1] + side / 2)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color("0.75")
        ax.set_title(title(panel), fontsize=7.5, linespacing=1.15)
    handles = [
        Line2D([], [], color=DEMO_COLOR, lw=0.6, label="demonstrations"),
        Line2D([], [], color=MEAN_COLOR, lw=1.6, label="their GMR mean (the DMP's demonstration)"),
        *(Line2D([], [], lw=1.1, **style) for style in FIELD_STYLES.values()),
        Line2D([], [], color="k", marker="o", ms=3, ls="none", label="obstacle"),
        Line2D([], [], color="k", ls="--", lw=0.7, label="its safety radius r"),
        Line2D([], [], color="k", marker="s", mfc="white", ms=4, ls="none", label="start"),
        Line2D([], [], color="k", marker="D", ms=3.5, ls="none", label="goal"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    if caption_at:
        fig.suptitle(f"Table 1 over the LASA shapes: {caption_at}; every panel {side:.3g} m on a side", fontsize=10)
    tight_layout(fig, rect=(0, legend_height / height, 1, 1 - heading / height))
    return png(fig)
