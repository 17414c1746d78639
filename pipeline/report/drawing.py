"""A figure's layout and PNG bytes, without the work matplotlib (3.11) repeats, and with the same
pixels as ``fig.tight_layout(rect=rect)`` followed by ``fig.savefig(buf, format="png")``.

Only matplotlib's public API is used (no attribute of it whose name starts with ``_``), so that an
upgrade cannot take away what this relies on unannounced; what it relies on matplotlib doing is
listed below, and the tests compare every figure with matplotlib's own path (``EXACT``).

What is repeated, per figure of a report, and what is done instead:

- ``savefig`` after ``tight_layout`` draws the figure twice: tight_layout leaves a placeholder
  layout engine behind, for which savefig runs a first, invisible draw. ``png`` draws once
  (``fig.canvas.draw()``) and encodes the canvas's pixels itself.
- Within one measuring or drawing pass nothing moves, yet each axis computes its ticks (locator,
  labels) four to eight times: for its own extent or drawing, its label's position, each spine's
  extent and the title's placement. ``_fixed_ticks`` computes them once, as matplotlib would at
  that moment, and hands each axis the result for the pass as a ``FixedLocator`` and a
  ``FixedFormatter`` (with the offset text), of the ticks in view only, so that no tick object is
  made or updated for a tick never drawn. For a layout pass it leaves out, too, the ticks whose
  label is empty or hidden, but for the two at each end: such a tick adds to the layout only the
  empty box at its label's place (of which the union takes the ends) and its mark's length on
  the spine (the same for every tick of its kind).
- ``tight_layout`` with a ``rect`` measures every axes twice at the same positions (once for the
  margins, again inside the rect); the second measurement is the first's, unless the axes moved
  (each axes' public ``get_tightbbox``, which the layout calls, is wrapped for the call).
- An axes with a title measures its y axis once more in every pass, to move the title above an
  offset text or top tick labels. Where there is none and the title clears the axes' top edge,
  matplotlib leaves it at the top (y = 1). There, a layout pass measures instead a stand-in for
  what the layout takes of the title (its box, narrowed to 1 px about its middle, as
  ``Axes.get_tightbbox(for_layout_only=True)`` narrows it), and ``png`` sets the title at y = 1
  with ``Axes.set_title(y=...)``, which tells matplotlib the title is placed. The ticks being
  fixed first, the offset texts a pass will show are known before it.

PNG bytes are stored as RGB when every pixel is opaque (the figures' white background makes them
so): the same image, smaller and faster to encode than RGBA; zlib level COMPRESSION.

``EXACT = True`` takes matplotlib's own path (tight_layout, savefig, RGBA): the tests draw every
figure both ways and compare the pixels, so that an upgrade of matplotlib that changed any of the
above would be caught.
"""

from __future__ import annotations

import io
from contextlib import ExitStack, contextmanager

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FixedFormatter, FixedLocator, NullLocator  # noqa: E402
from matplotlib.transforms import IdentityTransform, ScaledTranslation  # noqa: E402
from PIL import Image  # noqa: E402

EXACT = False
# zlib level of the PNG files: 3 encodes a quarter faster than the default 6, for files 2-4 % larger
# (still smaller than matplotlib's RGBA at 6).
COMPRESSION = 3
# A tick is kept for a pass unless it lies this share of the axis's span outside the view:
# matplotlib draws only the ticks within 1e-10 of it, so a kept tick it leaves out costs nothing.
VIEW_TOLERANCE = 1e-6


def tight_layout(fig, rect: tuple[float, float, float, float] | None = None) -> None:
    """``fig.tight_layout(rect=rect)``, each axes measured once, each axis's ticks computed once; the
    figure is as it was afterwards but for the axes' positions."""
    if EXACT:
        fig.tight_layout(rect=rect)
        return
    with ExitStack() as stack:
        if stack.enter_context(_fixed_ticks(fig, layout=True)):
            stack.enter_context(_titles_measured_at_top(fig, fig.canvas.get_renderer()))
        if rect is not None:
            for ax in fig.axes:
                stack.enter_context(_measured_once(ax))
        fig.tight_layout(rect=rect)


def png(fig) -> bytes:
    """The figure drawn once, as PNG bytes at its dpi; the figure is closed."""
    if EXACT:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", metadata={"Software": None})
        plt.close(fig)
        return buf.getvalue()
    with _fixed_ticks(fig) as fixed:
        if fixed:
            renderer = fig.canvas.get_renderer()
            for ax in _titles_at_top(fig, renderer):
                title = ax.title
                # set_title resets the font, colour and alignment unless given: given as they are
                ax.set_title(title.get_text(), y=1.0, fontproperties=title.get_fontproperties().copy(), color=title.get_color(),
                             horizontalalignment=title.get_horizontalalignment(), verticalalignment=title.get_verticalalignment())
        fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    image = Image.frombuffer("RGBA", (rgba.shape[1], rgba.shape[0]), rgba, "raw", "RGBA", 0, 1)
    if rgba[..., 3].min() == 255:
        image = image.convert("RGB")
    buf = io.BytesIO()
    image.save(buf, format="png", dpi=(fig.dpi, fig.dpi), compress_level=COMPRESSION)
    plt.close(fig)
    return buf.getvalue()


def _flat(fig) -> list:
    """The figure's plain 2-D axes, which nothing moves within a pass: not 3-D (which redo their
    projection in every pass), not placed by a locator (a colorbar's, which moves it when it is
    measured or drawn), and of free aspect (a fixed one shrinks the box when it is applied)."""
    return [
        ax for ax in fig.axes
        if ax.name != "3d" and ax.get_axes_locator() is None and ax.axison
        and ax.get_aspect() == "auto" and ax.get_box_aspect() is None
    ]


@contextmanager
def _fixed_ticks(fig, layout: bool = False):
    """Within this block (one layout pass if ``layout``, else one drawing pass) every plain 2-D
    axis has the ticks matplotlib would compute for it now, fixed; yields whether they were (not
    when a layout engine would move the axes within the pass). The locators and formatters are
    restored after."""
    engine = fig.get_layout_engine()
    if engine is not None and not isinstance(engine, PlaceHolderLayoutEngine):
        yield False
        return
    saved = []  # (ticker, locator, formatter) of each ticker fixed
    try:
        for ax in _flat(fig):
            ax.apply_aspect()  # the box the pass will see (each pass starts with it)
            for axis in (ax.xaxis, ax.yaxis):
                if axis.get_visible():
                    saved += _fix(axis, {id(ticker) for ticker, _, _ in saved}, layout)
        yield True
    finally:
        for ticker, locator, formatter in reversed(saved):
            ticker.locator, ticker.formatter = locator, formatter


def _fix(axis, done: set, layout: bool) -> list:
    """Fix ``axis``'s major and minor ticks (not a ticker already fixed through a shared axis, nor a
    NullLocator); returns the tickers fixed with their locator and formatter before."""
    found = []
    for which, ticker in (("major", axis.major), ("minor", axis.minor)):
        if id(ticker) in done or isinstance(ticker.locator, NullLocator):
            continue
        # as the drawing takes them: the minor ones without those at a major tick
        locs = np.asarray(axis.get_majorticklocs() if which == "major" else axis.get_minorticklocs(), dtype=float)
        labels = ticker.formatter.format_ticks(locs)
        tick = (axis.majorTicks if which == "major" else axis.minorTicks)[0]  # the one whose properties new ticks copy
        shown = tick.label1.get_visible() or tick.label2.get_visible()
        found.append((ticker, ticker.locator, ticker.formatter, locs, labels, shown))
    for ticker, _, formatter, locs, labels, shown in found:
        drawn = _along(axis, locs)
        keep = _in_view(axis, drawn)
        if layout:
            keep &= _measured(drawn, keep, np.array([shown and bool(label) for label in labels], dtype=bool))
        ticker.locator = FixedLocator(locs[keep])
        ticker.formatter = FixedFormatter([label for label, k in zip(labels, keep) if k])
        # read once both tickers were formatted, as the drawing reads it
        ticker.formatter.set_offset_string(formatter.get_offset())
    return [(ticker, locator, formatter) for ticker, locator, formatter, *_ in found]


def _along(axis, locs: np.ndarray) -> np.ndarray:
    """``locs`` where the axis draws them (its scale's transform applied)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return axis.get_transform().transform(locs)


def _in_view(axis, drawn: np.ndarray) -> np.ndarray:
    """Which of the positions ``drawn`` (from ``_along``) are not clearly outside the axis's view."""
    low, high = sorted(_along(axis, np.asarray(axis.get_view_interval(), dtype=float)))
    margin = VIEW_TOLERANCE * (high - low)
    return ~((drawn < low - margin) | (drawn > high + margin))  # NaN: kept, for matplotlib to judge


def _measured(drawn: np.ndarray, kept: np.ndarray, labelled: np.ndarray) -> np.ndarray:
    """Of the ticks ``kept``, those a layout needs: each with a label to measure, and of the others
    the two lowest and the two highest (two, in case the outermost is not drawn after all)."""
    plain = np.flatnonzero(kept & ~labelled)
    finite = np.isfinite(drawn[plain])
    order = plain[finite][np.argsort(drawn[plain][finite], kind="stable")]
    need = labelled.copy()
    need[plain[~finite]] = True  # where it is drawn is not known here: kept
    need[order[:2]] = True
    need[order[-2:]] = True
    return need


def _decorated(fig) -> bool:
    """Whether any plain 2-D axes has what matplotlib moves a title for: a visible y offset text
    (its fixed formatter's, the one this pass shows) or x ticks or label at the top. (A colorbar
    is no axes' twin or child, so it cannot move a title.)"""
    for ax in _flat(fig):
        offset = ax.yaxis.get_offset_text()
        if ax.yaxis.get_visible() and offset.get_visible() and ax.yaxis.major.formatter.get_offset():
            return True
        if ax.xaxis.get_ticks_position() in ("top", "unknown") or ax.xaxis.get_label_position() == "top":
            return True
    return False


def _titles_at_top(fig, renderer) -> list:
    """The titled axes where matplotlib's placement leaves the title at the top (y = 1), within a
    pass whose ticks are fixed: nothing to avoid (``_decorated``), and every title at y = 1, at the
    default pad, and clear of its axes' top edge. None when the figure has 3-D or child axes, a
    left or right title, or a titled axes placed by a locator. (The figures never call
    ``align_titles``.)"""
    if any(ax.name == "3d" or ax.child_axes for ax in fig.axes) or _decorated(fig):
        return []
    titled = [ax for ax in fig.axes if ax.get_title("center") or ax.get_title("left") or ax.get_title("right")]
    flat = _flat(fig)
    pad = ScaledTranslation(0.0, matplotlib.rcParams["axes.titlepad"] / 72, fig.dpi_scale_trans).get_matrix()
    for ax in titled:
        title = ax.title
        if ax not in flat or ax.get_title("left") or ax.get_title("right") or title.get_position()[1] != 1.0:
            return []
        if not np.array_equal(ax.titleOffsetTrans.get_matrix(), pad):  # set_title would reset another pad
            return []
        if title.get_window_extent(renderer).ymin < ax.get_window_extent(renderer).ymax:
            return []
    return titled


@contextmanager
def _titles_measured_at_top(fig, renderer):
    """Within this block (a layout pass with fixed ticks), each title ``_titles_at_top`` finds is
    empty, and the layout measures in its place a stand-in: an unclipped line in display space
    across the box ``Axes.get_tightbbox(for_layout_only=True)`` takes of the title."""
    standins = []
    try:
        for ax in _titles_at_top(fig, renderer):
            title = ax.title
            box = title.get_window_extent(renderer)
            x0, x1 = box.x0, box.x1
            if box.width > 0:  # narrowed as get_tightbbox narrows it
                x0 = (box.x0 + box.x1) / 2 - 0.5
                x1 = x0 + 1.0
            line = Line2D([x0, x1], [box.y0, box.y1], transform=IdentityTransform(), clip_on=False, linestyle="none", marker="None")
            ax.add_artist(line)  # (not add_line: the data limits stay as they are)
            standins.append((title, title.get_text(), line))
            title.set_text("")
        yield
    finally:
        for title, text, line in standins:
            line.remove()
            title.set_text(text)


@contextmanager
def _measured_once(ax):
    """Within this block ``ax.get_tightbbox`` keeps its result per arguments and while the axes and
    the figure stay where and as large as they are (a copy of it is returned each time)."""
    measure = ax.get_tightbbox
    seen = {}

    def once(*args, **kwargs):
        fig = ax.get_figure(root=True)
        key = (tuple(map(id, args)), tuple((name, id(value)) for name, value in sorted(kwargs.items())),
               tuple(ax.get_position().bounds), tuple(fig.get_size_inches()), fig.dpi)
        if key not in seen:
            seen[key] = measure(*args, **kwargs)
        box = seen[key]
        return None if box is None else box.frozen()

    ax.get_tightbbox = once
    try:
        yield
    finally:
        del ax.get_tightbbox
