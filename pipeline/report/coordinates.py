"""A parallel-coordinates view as inline SVG: one vertical axis per quantity, one polyline per
item (a sweep's variant) through its value on each axis.

Drawn in Python as text, so the page that holds it needs no script, no network and no image
decoder: hovering a line thickens it (CSS, pipeline.report.document) and shows its label (the
polyline's <title>). Every text that comes from the data (axis names, category values, labels) is
escaped here.

An axis of numbers runs from its smallest value (bottom) to its largest (top), labelled at both
ends; an axis of other values (strings) spaces them evenly in sorted order, each labelled. A
missing value (NaN, None: a metric of a failed variant) is drawn in a "no value" band below the
axes. Marked items (failed variants) are red and dashed, drawn over the others; the rest are
coloured by their value on ``colour_by`` (a viridis-like ramp, dark low, yellow high).
"""

from __future__ import annotations

import html
import math

WIDTH = 1060  # px; the page is 1100 wide
HEIGHT = 300  # the axes' height
TOP = 180  # room for the slanted axis names
SIDE = 60  # left of the first axis
RIGHT = 150  # right of the last: its name slants out that far
SLANT = -50  # degrees
BAND = 28  # the "no value" band, below the axes
BOTTOM = 40
NAME_CHARS = 36  # an axis name is cut beyond (its <title> holds it whole)
MAX_LABELLED = 12  # categories labelled on an axis; beyond, its first and last
MARKED = "#d62728"
RAMP = ((0x44, 0x01, 0x54), (0x3B, 0x52, 0x8B), (0x21, 0x91, 0x8C), (0x5E, 0xC9, 0x62), (0xFD, 0xE7, 0x25))


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def colour(share: float) -> str:
    """The ramp's colour at ``share`` in [0, 1]."""
    share = min(max(share, 0.0), 1.0) * (len(RAMP) - 1)
    k = min(int(share), len(RAMP) - 2)
    a, b, t = RAMP[k], RAMP[k + 1], share - k
    return "#" + "".join(f"{round(x + (y - x) * t):02x}" for x, y in zip(a, b))


def _scale(values: list, height: float, text) -> tuple:
    """(y of a value or None, tick labels [(y, text)]) of one axis; y 0 at the top, ``height`` at the bottom."""
    present = [v for v in values if not _missing(v)]
    if present and all(_is_number(v) for v in present):
        low, high = min(present), max(present)
        span = high - low

        def y(value):
            return None if _missing(value) else (height / 2 if span == 0 else height * (1 - (value - low) / span))

        ticks = [(0.0, text(high)), (height, text(low))] if span else [(height / 2, text(low))]
        return y, ticks
    categories = sorted({str(v) for v in present})
    where = {c: (height / 2 if len(categories) == 1 else height * (1 - k / (len(categories) - 1))) for k, c in enumerate(categories)}
    shown = categories if len(categories) <= MAX_LABELLED else [categories[0], categories[-1]]
    return (lambda value: None if _missing(value) else where[str(value)]), [(where[c], c) for c in shown]


def svg(axes: list[tuple[str, list]], labels: list[str], marked: list[bool], colour_by: int | None = None,
        text=str) -> str:
    """The view of len(labels) items over ``axes`` [(name, one value per item)]; ``marked`` items
    red and dashed; the others coloured by axis ``colour_by`` (numbers only; grey without). ``text``
    formats a number for a tick label."""
    e = html.escape
    n = len(axes)
    step = (WIDTH - SIDE - RIGHT) / (n - 1) if n > 1 else 0.0
    xs = [SIDE + k * step if n > 1 else WIDTH / 2 for k in range(n)]
    scales = [_scale(values, HEIGHT, text) for _, values in axes]
    base = TOP + HEIGHT + BAND  # the "no value" band's line
    out = [f'<svg width="{WIDTH}" height="{base + BOTTOM}" viewBox="0 0 {WIDTH} {base + BOTTOM}" role="img" '
           f'aria-label="parallel coordinates of {len(labels)} variants over {n} axes">']
    out.append(f'<line x1="{SIDE - 20}" y1="{base}" x2="{WIDTH - RIGHT + 20}" y2="{base}" stroke="#bbb" stroke-dasharray="2 3"/>'
               f'<text x="{SIDE - 20}" y="{base + 16}" font-size="10" fill="#777">no value</text>')
    for x, (name, _), (_, ticks) in zip(xs, axes, scales):
        short = name if len(name) <= NAME_CHARS else name[: NAME_CHARS - 1] + "…"
        out.append(f'<line x1="{x:.1f}" y1="{TOP}" x2="{x:.1f}" y2="{TOP + HEIGHT}" stroke="#444"/>'
                   f'<text transform="translate({x:.1f},{TOP - 8}) rotate({SLANT})" font-size="11"><title>{e(name)}</title>{e(short)}</text>')
        for y, label in ticks:
            out.append(f'<text x="{x + 4:.1f}" y="{TOP + y + 4:.1f}" font-size="9" fill="#333" stroke="#fff" stroke-width="3" paint-order="stroke">{e(str(label))}</text>')
    colours = ["#888"] * len(labels)
    if colour_by is not None:
        values = axes[colour_by][1]
        numbers = [v for v, m in zip(values, marked) if not m and _is_number(v) and not _missing(v)]
        if numbers:
            low, high = min(numbers), max(numbers)
            colours = ["#888" if not _is_number(v) or _missing(v) else colour(0.5 if high == low else (v - low) / (high - low))
                       for v in values]
    order = [k for k in range(len(labels)) if not marked[k]] + [k for k in range(len(labels)) if marked[k]]
    for k in order:  # the marked last, on top
        points = " ".join(f"{x:.1f},{(base if y is None else TOP + y):.1f}"
                          for x, y in ((x, scale(values[k])) for x, (scale, _), (_, values) in zip(xs, scales, axes)))
        style = f'stroke="{MARKED}" stroke-dasharray="4 3"' if marked[k] else f'stroke="{colours[k]}"'
        out.append(f'<polyline class="variant" {style} points="{points}"><title>{e(labels[k])}</title></polyline>')
    out.append("</svg>")
    return "".join(out)
