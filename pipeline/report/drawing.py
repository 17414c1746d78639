"""A figure's layout and PNG bytes, without the work matplotlib (3.11) repeats, and with the same
pixels as ``fig.tight_layout(rect=rect)`` followed by ``fig.savefig(buf, format="png")``.

What is repeated, per figure of a report:

- ``savefig`` after ``tight_layout`` draws the figure twice: tight_layout leaves a placeholder
  layout engine behind, for which savefig runs a first, invisible draw. ``png`` draws once.
- ``tight_layout`` with a ``rect`` measures every axes twice at the same positions (once for the
  margins, again inside the rect); the second measurement is taken from the first.
- Within one measuring or drawing pass, nothing moves, yet each axis computes its ticks (locator,
  labels, positions) four to eight times: for its own extent or drawing, its label's position,
  each spine's extent and the title's placement. ``_ticks_once`` computes them once per pass.
- An axes with a title measures its y axis once more in every pass, to move the title above
  an offset text or top tick labels. Where the layout pass found none and the title clears the
  axes' top edge, the drawing pass would leave the title at the top (y = 1): ``png`` skips the
  placement, and if the drawing brings up an offset text after all (a tick count changed by the
  layout can do it), draws the figure again with the placement.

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
from PIL import Image  # noqa: E402

EXACT = False
# zlib level of the PNG files: 3 encodes a quarter faster than the default 6, for files 2-4 % larger
# (still smaller than matplotlib's RGBA at 6).
COMPRESSION = 3


def tight_layout(fig, rect: tuple[float, float, float, float] | None = None) -> None:
    """``fig.tight_layout(rect=rect)``, each axes measured once and each axis's ticks computed once."""
    if EXACT:
        fig.tight_layout(rect=rect)
        return
    with ExitStack() as stack:
        stack.enter_context(_ticks_once(fig))
        if rect is not None:
            for ax in fig.axes:
                stack.enter_context(_override(ax, "get_tightbbox", _once(ax.get_tightbbox)))
        fig.tight_layout(rect=rect)


def png(fig) -> bytes:
    """The figure drawn once, as PNG bytes at its dpi; the figure is closed."""
    if EXACT:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", metadata={"Software": None})
        plt.close(fig)
        return buf.getvalue()
    pinned = _titles_at_top(fig, fig.canvas.get_renderer())
    with ExitStack() as stack:
        stack.enter_context(_ticks_once(fig))
        for ax in pinned:
            stack.enter_context(_override(ax, "_update_title_position", _leave))
        fig.canvas.draw()
    if pinned and _decorated(fig):  # an offset text came up in this pass: place the titles for it
        with _ticks_once(fig):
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
    """The figure's plain 2-D axes: not 3-D (which redo their projection in every pass) and not
    placed by a locator (a colorbar's, which moves it when it is measured or drawn)."""
    return [ax for ax in fig.axes if ax.name != "3d" and ax.get_axes_locator() is None]


def _decorated(fig) -> bool:
    """Whether any plain 2-D axes has what matplotlib moves a title for: a visible y offset text
    (as the last tick computation set it) or x ticks or label at the top. (A colorbar is no axes'
    twin or child, so it cannot move a title.)"""
    for ax in _flat(fig):
        offset = ax.yaxis.get_offset_text()
        if ax.yaxis.get_visible() and offset.get_visible() and offset.get_text():
            return True
        params = [ax.xaxis.get_tick_params(which=which) for which in ("major", "minor")]
        if ax.xaxis.get_label_position() == "top" or any(p.get("top") or p.get("labeltop") for p in params):
            return True
    return False


def _titles_at_top(fig, renderer) -> list:
    """The titled axes where matplotlib's placement would leave the title at the top (y = 1):
    nothing to avoid (``_decorated``), and the title clear of the axes' top edge. None when the
    figure has 3-D or child axes, a title off the top, a left or right title, or a titled axes
    placed by a locator. (The figures never call ``align_titles``.)"""
    if any(ax.name == "3d" or ax.child_axes for ax in fig.axes) or _decorated(fig):
        return []
    titled = [ax for ax in fig.axes if ax.get_title("center") or ax.get_title("left") or ax.get_title("right")]
    flat = _flat(fig)
    for ax in titled:
        if ax not in flat or ax.get_title("left") or ax.get_title("right") or ax.title.get_position()[1] != 1.0:
            return []
        if ax.title.get_window_extent(renderer).ymin < ax.get_window_extent(renderer).ymax:
            return []
    return titled


def _leave(renderer) -> None:
    """In place of Axes._update_title_position: the title stays where it is."""


@contextmanager
def _ticks_once(fig):
    """Within this block (one layout or drawing pass) each 2-D axis computes its ticks once."""
    with ExitStack() as stack:
        for ax in _flat(fig):
            for axis in (ax.xaxis, ax.yaxis):
                stack.enter_context(_override(axis, "_update_ticks", _once(axis._update_ticks)))
        yield


@contextmanager
def _override(obj, name: str, value):
    """``obj.name`` is ``value`` within the block, the class's attribute again after it."""
    setattr(obj, name, value)
    try:
        yield
    finally:
        delattr(obj, name)


def _once(method):
    """``method`` with its result kept per arguments (by identity)."""
    seen = {}

    def once(*args, **kwargs):
        key = (tuple(map(id, args)), tuple(sorted(kwargs.items())))
        if key not in seen:
            seen[key] = method(*args, **kwargs)
        return seen[key]

    return once
