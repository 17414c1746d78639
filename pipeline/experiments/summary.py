"""A sweep's results in one table and one page: reports/<sweep>/summary.csv and summary.html.

``table`` gathers one row per variant of a sweep (pipeline.experiments.sweep): its swept values and its
metrics, read from reports/<sweep>/<variant>/metrics.json. ``write`` publishes the table as CSV,
for pandas and spreadsheets (``csv_bytes``: a text cell that a spreadsheet would run as a formula
is escaped, OWASP's rule), and as a self-contained HTML page (figures inline as PNG data URIs or
inline SVG, in the style of pipeline.report.document; no network, one small inline script) that
shows, in this order, what a reader looks at first first:

* for a sweep over scenes, its verdicts (pipeline.verdicts.scenes); for a sweep over LASA shapes
  (a ``demos.shape`` column, issue 25), "Table 1 over the LASA shapes": the shares of the cases
  where each claim holds (pipeline.verdicts.lasa), per shape in how many of its positions, and the
  small multiples of pipeline.report.lasa, every shape with both avoiding paths, drawn from the
  variants' demos.h5 and cdmp.h5 (``lasa_panels``) and written beside the page too
  (fig_lasa_shapes.png). Both also write reports/<sweep>/verdicts.json;
* the parallel coordinates (pipeline.report.coordinates): every variant as one line through its
  swept values and the chosen metrics (the sweep file's ``metrics``, else those that vary, at most
  MAX_AXES), failed variants marked;
* the verdict shares per swept value: for each swept column and each of its values, the share of
  the variants where each claim (``holds: <claim>``) holds, with its n;
* one figure per swept parameter that takes more than one value: a grid of small panels, one per
  metric that varies among the variants that succeeded (at most MAX_PANELS), each the metric
  against the parameter: a line through the mean over seeds with the seeds' range (min to max) as
  error bars and each variant as a faint dot, one line per combination of the other swept
  parameters (at most MAX_LINES; beyond that, one line averaged over them);
* for a sweep of exactly two swept numeric parameters with several values each, one figure of
  heat maps, one panel per varying metric, each cell the mean over seeds, annotated;
* last, closed until clicked, the table (the metrics that vary over the sweep; the constant ones in
  one sentence above it), its first column in view as it scrolls and each column sorted on a click.

So a sweep's page holds at most (number of swept parameters + 2) figures, however many metrics
its pipeline writes (a synthetic 200-variant toy sweep: 481 kB, 1.3 MB before issue 26; tests/test_summary_page.py).
Failed variants, and those without metrics, are in the table (with their error), marked in the
parallel coordinates and in no other figure.

matplotlib is imported by ``write`` only, so that `lamic --help` does not load it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.errors import LamicError

if TYPE_CHECKING:
    import pandas as pd

OK, FAILED, NO_METRICS = "ok", "failed", "missing metrics"
MAX_PANELS = 48  # metrics shown per figure; the arm writes 37, the toy 14
MAX_LINES = 6  # lines per panel (combinations of the other parameters) before they are averaged
# heat-map cells annotated with their value; beyond, the colour alone and a colour bar: a panel of
# 8 columns is ~30 px a cell at DPI, the width of a 3-digit number at 6 pt (10 x 10 overlapped)
MAX_ANNOTATED = 64
PAGE_COLOURS = 256  # a page's figure as a palette PNG of so many colours: a third of the bytes, the same to the eye
COLUMNS = 4  # panels per row of a figure
DPI = 90  # the page is read on screen; 4 panels of 2.9 in fill its 1100 px


# --- The table -----------------------------------------------------------------------------------


def table(root: Path, variants: list[dict]) -> pd.DataFrame:
    """One row per variant, in the order given, with the columns

    * ``variant``: the variant's name; ``run``: its run, ``<sweep>/<variant>``; ``seed``: run.seed;
    * one column per swept key, its value in that variant; a key whose values are lists (such as
      obstacle.position) is split into one numeric column per element, ``key[0]``, ``key[1]``, ...;
    * ``status``: "ok" (it ran and has metrics), "failed" (it raised: see ``error``) or
      "missing metrics" (no reports/<run>/metrics.json, or one that cannot be read: see ``error``);
    * ``error``: what failed, or empty;
    * every metric of any variant, in the order the metrics files list them, NaN where a variant
      has no such metric, then for each of the paper's claims judged in the metrics file,
      ``holds: <claim>``: 1 where it holds, 0 where it fails, NaN where it is undecided.
    """
    import pandas as pd

    from pipeline.experiments.compare import read_metrics

    keys = _swept_columns(variants)
    rows = []
    for variant in variants:
        row = {"variant": variant["name"], "run": variant["run"], "seed": variant.get("seed")}
        row.update(_values(variant.get("values", {}), keys))
        values, error = {}, variant.get("error") or None
        path = Path(root) / "reports" / variant["run"] / "metrics.json"
        if error is not None:
            status = FAILED
        elif not path.exists():
            status, error = NO_METRICS, f"no {path.relative_to(root)}"
        else:
            try:
                values, status = {**read_metrics(path), **_claims(path)}, OK
            except LamicError as err:
                status, error = NO_METRICS, str(err)
        rows.append({**row, "status": status, "error": error, **values})
    metrics = list(dict.fromkeys(k for row in rows for k in row if k not in {*keys, *_FIXED}))
    return pd.DataFrame(rows, columns=["variant", "run", "seed", *keys, "status", "error", *metrics])


_FIXED = ("variant", "run", "seed", "status", "error")
HOLDS_PREFIX = "holds: "  # a verdict's column: 1 holds, 0 fails, NaN undecided


def _claims(path: Path) -> dict[str, float]:
    """``holds: <claim>`` -> 1.0 / 0.0 / NaN for each verdict of a metrics file (read_metrics has
    checked the file), so a heat map of it shows where each claim holds."""
    from pipeline.verdicts import FAILS, HOLDS

    verdicts = json.loads(path.read_text(encoding="utf-8")).get("verdicts", [])
    out = {}
    for verdict in verdicts if isinstance(verdicts, list) else []:
        if isinstance(verdict, dict) and isinstance(verdict.get("claim"), str):
            out[f"{HOLDS_PREFIX}{verdict['claim']}"] = {HOLDS: 1.0, FAILS: 0.0}.get(verdict.get("verdict"), math.nan)
    return out


def _swept_columns(variants: list[dict]) -> list[str]:
    """The swept value columns, in the order the keys first appear: ``key``, or ``key[i]`` for
    each element of a key that any variant gives a list (as many as the longest list)."""
    lengths: dict[str, int | None] = {}  # None: a scalar key
    for variant in variants:
        for key, value in variant.get("values", {}).items():
            if isinstance(value, (list, tuple)):
                lengths[key] = max(lengths.get(key) or 0, len(value))
            else:
                lengths.setdefault(key, None)
    return [column for key, n in lengths.items() for column in ([key] if n is None else [f"{key}[{i}]" for i in range(n)])]


def _values(values: dict, columns: list[str]) -> dict:
    """A variant's swept values by column (``_swept_columns``); a missing one is NaN."""
    out = {}
    for key, value in values.items():
        if isinstance(value, (list, tuple)):
            out.update({f"{key}[{i}]": item for i, item in enumerate(value)})
        elif f"{key}[0]" in columns:  # a scalar where other variants give a list
            out[f"{key}[0]"] = value
        else:
            out[key] = value
    return {column: out.get(column, math.nan) for column in columns}


def parts(frame: pd.DataFrame) -> tuple[list[str], list[str]]:
    """The swept value columns (between seed and status) and the metric columns (after error)."""
    columns = list(frame.columns)
    return columns[columns.index("seed") + 1 : columns.index("status")], columns[columns.index("error") + 1 :]


# --- The CSV ------------------------------------------------------------------------------------

FORMULA_START = ("=", "+", "-", "@", "\t", "\r")  # OWASP, "CSV Injection": what a spreadsheet reads as a formula


def csv_bytes(frame: pd.DataFrame) -> bytes:
    """summary.csv: ``frame`` as CSV, safe to open in a spreadsheet (OWASP's CSV injection rule).

    Every text cell, and every column name, that begins with ``=``, ``+``, ``-``, ``@``, a tab or a
    carriage return gets a single quote before it (``'=HYPERLINK(...)``, ``'-1+2``), so that a
    spreadsheet shows it as text instead of running it as a formula; and every text cell is quoted
    (``"..."``, an inner ``"`` doubled), so that a separator inside it (a ``;`` where the
    spreadsheet's locale splits on it) cannot start a new cell. Text is a swept value given as a
    string, a variant's or run's name, a status or an error. Numbers are not text: a metric or a
    swept value of -0.3 is written as the number -0.3, unquoted, and reads back as a number (a
    number is no formula). pandas reads the file back as it did before; an escaped text cell
    reads back with its quote (``'=HYPERLINK(...)``)."""
    import csv

    safe = frame.rename(columns=_text_cell)
    for column in safe.columns:
        if not _numeric(safe[column]):  # text, or text and numbers mixed: each cell by its own type
            safe[column] = safe[column].map(_text_cell)
    return safe.to_csv(index=False, quoting=csv.QUOTE_NONNUMERIC).encode()


def _text_cell(value):
    """A text cell with OWASP's quote before a formula's first character; any other value as it is."""
    if isinstance(value, str) and value.startswith(FORMULA_START):
        return "'" + value
    return value


# --- What varies ---------------------------------------------------------------------------------


def varying(frame: pd.DataFrame, columns: list[str]) -> list[str]:
    """The columns that take more than one value in ``frame`` (NaN not counted)."""
    return [c for c in columns if frame[c].dropna().astype(str).nunique() > 1]


def _numeric(column) -> bool:
    import pandas as pd

    return pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column)


# --- The page ------------------------------------------------------------------------------------


def write(root: Path, sweep: str, variants: list[dict], focus: list[str] | None = None) -> tuple[Path, Path]:
    """Write reports/<sweep>/summary.csv (``table``, every metric at full precision) and
    reports/<sweep>/summary.html (see the module docstring); return their paths. Both are drawn
    before either is written, and they are published together or not at all."""
    from pipeline.store import Publication

    from pipeline.verdicts import lasa, scenes

    frame = table(root, variants)
    folder = Path(root) / "reports" / sweep
    shapes = lasa_figure(root, frame) if lasa.is_lasa(frame) else None
    page = html(sweep, frame, focus, shapes)
    over_scenes = scenes.rows(frame)
    with Publication() as publication:
        publication.file(folder / "summary.csv", csv_bytes(frame))
        publication.file(folder / "summary.html", page.encode())
        verdicts = None
        if over_scenes:  # a sweep over scenes: its verdicts for CI and scripts, as metrics.json has a run's
            verdicts = {"verdicts": [v.to_json() for v in over_scenes], "counts": scenes.counts(frame)}
        elif lasa.is_lasa(frame):
            verdicts = lasa.to_json(frame)
        if verdicts is not None:
            publication.file(folder / "verdicts.json", (json.dumps(verdicts, indent=2) + "\n").encode())
        if shapes is not None and shapes[3] is not None:
            publication.file(folder / shapes[1], shapes[3])
        publication.commit()
    return folder / "summary.csv", folder / "summary.html"


def html(sweep: str, frame: pd.DataFrame, focus: list[str] | None = None, shapes: tuple | None = None) -> str:
    """The summary page of a sweep's table; with ``focus``, its figures show those metrics only
    (the sweep file's ``metrics``), in that order. ``shapes``: a LASA sweep's small multiples
    (``lasa_figure``), shown in its section. What a reader looks at first comes first: the
    verdicts, the shares per swept value and the figures; the table of every variant is last, closed."""
    from pipeline.report.document import html_page
    from pipeline.verdicts.lasa import SHAPE

    params, metrics = parts(frame)
    ok = frame[frame["status"] == OK]
    moving = varying(ok, [m for m in metrics if ok[m].notna().any()])
    missing = [m for m in focus or [] if m not in metrics]
    if focus:
        moving = [m for m in focus if m in moving]
    constant = [m for m in metrics if m not in moving and ok[m].notna().any()]
    swept = varying(ok, params)
    counts = frame["status"].value_counts()
    blocks: list[tuple] = [
        ("h", f"Sweep {sweep}", 1),
        ("p", f"{len(frame)} variants: " + ", ".join(f"{counts.get(s, 0)} {s}" for s in (OK, FAILED, NO_METRICS))
         + ". summary.csv beside this page holds the same table with every metric at full precision."),
    ]
    blocks += _lasa_verdicts(frame, shapes)
    blocks += _scene_verdicts(frame)
    blocks += parallel_blocks(frame, varying(frame, params), moving if focus else [m for m in moving if not m.startswith(HOLDS_PREFIX)])
    blocks += share_blocks(frame, varying(frame, params))
    if missing:
        blocks.append(("p", "The sweep file names metrics no variant has: " + ", ".join(missing) + "."))
    if focus:
        blocks.append(("p", "The figures show the metrics the sweep file names; summary.csv holds every metric."))
    if constant:
        blocks.append(("p", "The same in every variant that succeeded: "
                       + ", ".join(f"{m} = {_number(ok[m].dropna().iloc[0])}" for m in constant) + "."))
    table = ("details", "Variants", [
        ("p", f"All {len(frame)} variants, their swept values, status, error and the metrics that vary. Click a column's name to sort by it "
         "(again to reverse); blanks stay last."),
        _table_block(frame, params, moving)])
    if not moving or not swept:
        why = ("no variant succeeded" if ok.empty else
               f"no {'metric' if not moving else 'swept parameter'} varies among the variants that succeeded")
        blocks.append(("p", f"No figures: {why}."))
        return html_page(f"Sweep {sweep}", [*blocks, table])
    shown = moving[:MAX_PANELS]
    if len(moving) > MAX_PANELS:
        blocks.append(("p", f"Figures show the first {MAX_PANELS} of the {len(moving)} metrics that vary; summary.csv has them all."))
    drawn = swept
    if SHAPE in swept:  # 30 names on one axis cannot be read; the section above shows every shape
        drawn = [p for p in swept if p != SHAPE]
        blocks.append(("p", f"No figure against {SHAPE}: \"Table 1 over the LASA shapes\" above counts each shape and "
                       "draws it."))
    for param in drawn:
        others = [p for p in swept if p != param]
        png, averaged = _against(ok, param, others, shown)
        png = _palette(png)
        over = f"seeds and the {averaged} combinations of {', '.join(others)}" if averaged else "seeds"
        caption = (f"Each metric against {param}: the line joins the means over {over}, the bars span their range "
                   f"(min to max), each dot is one variant")
        if others and not averaged:
            caption += f"; one line per value of {', '.join(others)}"
        blocks += [("h", f"Against {param}", 2), ("figure", f"against_{_slug(param)}.png", caption + ".", png)]
    if len(swept) == 2 and all(_numeric(ok[p]) for p in swept):
        a, b = swept
        blocks += [
            ("h", f"Heat maps over {a} and {b}", 2),
            ("figure", "heatmaps.png", f"Heat map of each metric over {a} (x) and {b} (y): each cell the mean over "
             "seeds, blank where no variant succeeded.", _palette(_heat_maps(ok, a, b, shown))),
        ]
    return html_page(f"Sweep {sweep}", [*blocks, table])


# --- Verdict shares per swept value and the parallel coordinates ---------------------------------

MAX_AXES = 12  # metrics on the parallel-coordinates view, after the swept values


def _levels(frame: pd.DataFrame, columns: list[str]) -> list[str]:
    """The columns whose values are levels to compare: numbers or strings. A structure (a scene's
    obstacle, a dict in ``obstacles[0]``) is unique to its variant and is left out."""
    return [c for c in columns if all(isinstance(v, (int, float, str)) or hasattr(v, "item") for v in frame[c].dropna())]


def _ordered(column) -> list:
    """A swept column's values (NaN not counted), numbers by value, anything else by its text."""
    values = column.dropna().unique()
    return sorted(values) if _numeric(column) else sorted(values, key=str)


def share_blocks(frame: pd.DataFrame, swept: list[str]) -> list[tuple]:
    """For each swept column and each of its values, the share of that value's variants where each
    verdict (a ``holds: <claim>`` column of ``table``) holds, of those where it is decided, with
    that number; a failed variant, and a verdict undecided in a variant, count in no share. []
    when no variant has a verdict or nothing is swept (a swept structure, such as a scene's
    obstacle, is no level: ``_levels``)."""
    claims = [m for m in parts(frame)[1] if m.startswith(HOLDS_PREFIX) and frame[m].notna().any()]
    swept = _levels(frame, swept)
    if not claims or not swept:
        return []
    blocks: list[tuple] = [
        ("h", "Verdict shares per swept value", 2),
        ("p", "For each value of a swept parameter, the share of its variants where each of the paper's claims holds, of those "
         "where it is decided (h of n); failed variants, and a claim undecided in a variant, are in no share. \"variants\" "
         "counts every variant with that value, \"ok\" those that ran."),
    ]
    for param in swept:
        rows = []
        for value in _ordered(frame[param]):
            part = frame[frame[param] == value]
            cells = []
            for claim in claims:
                decided = part[claim].dropna()
                held = int((decided == 1.0).sum())
                cells.append(f"{held / len(decided):.2f} ({held} of {len(decided)})" if len(decided) else "")
            rows.append([_number(value), str(len(part)), str(int((part["status"] == OK).sum())), *cells])
        blocks += [("h", f"Over {param}", 3),
                   ("sortable", [param, "variants", "ok", *(c[len(HOLDS_PREFIX):] for c in claims)], rows)]
    return blocks


def parallel_blocks(frame: pd.DataFrame, swept: list[str], metrics: list[str]) -> list[tuple]:
    """The parallel-coordinates view (pipeline.report.coordinates) of every variant over the swept
    columns and the first MAX_AXES of ``metrics``: one line per variant, coloured by the first
    metric, a failed variant (or one without metrics) red and dashed through the "no value" band;
    [] with fewer than two axes. A swept structure (``_levels``) has no axis."""
    from pipeline.report import coordinates

    shown = metrics[:MAX_AXES]
    swept = _levels(frame, swept)
    columns = [*swept, *shown]
    if len(columns) < 2 or frame.empty:
        return []
    axes = [(c, [_plain_value(v) for v in frame[c]]) for c in columns]
    labels = [f"{row.variant} (seed {_number(row.seed)}): {row.status}" for row in frame.itertuples(index=False)]
    marked = [status != OK for status in frame["status"]]
    markup = coordinates.svg(axes, labels, marked, colour_by=len(swept) if shown else None, text=_number)
    caption = (f"Every variant as one line through its swept values ({', '.join(swept) or 'none varies'}) and "
               + (f"the metrics {', '.join(shown)}" if shown else "no metric") + ", each axis from its smallest value (bottom) "
               "to its largest (top)" + (f"; coloured by {shown[0]} (dark low, yellow high)" if shown else "")
               + "; failed variants, and those without metrics, red and dashed; a missing value in the band below the axes. "
               "Hover over a line to see its variant.")
    if len(metrics) > MAX_AXES:
        caption += f" The first {MAX_AXES} of the {len(metrics)} metrics shown; the figures below have them all."
    return [("h", "Parallel coordinates", 2), ("svg", caption, markup)]


def _plain_value(value):
    """A cell as the view takes it: a Python number, a string, or None when missing."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if hasattr(value, "item"):  # a numpy scalar
        value = value.item()
    return value if isinstance(value, (int, float, str)) and not isinstance(value, bool) else str(value)


def _scene_verdicts(frame: pd.DataFrame) -> list[tuple]:
    """A scene sweep's verdicts (pipeline.verdicts.scenes), with the cases they count; [] otherwise."""
    from pipeline.verdicts import HEADER, scenes

    rows = scenes.rows(frame)
    if not rows:
        return []
    n = scenes.counts(frame)
    text = (f"{n['ran']} scene x seed cases ran; {n['feasible']} are feasible (some (γ, β) of learn-hyper's grid keeps the "
            f"hand's safety radius on the scene), {n['infeasible']} infeasible, left out of the shares.")
    if n.get("links_infeasible"):
        text += (f" The link row is infeasible in {n['links_infeasible']} of the feasible cases (an obstacle meets the arm "
                 "resting at its goal posture at the end, where every rollout ends), left out of its share.")
    if "wins" in n:
        text += (f" CrKR against the grid optimum fixed, by the held-out needy safe share: {n['wins']} wins, "
                 f"{n['ties']} ties, {n['losses']} losses.")
    return [("h", "Verdicts over the scenes", 2), ("p", text), ("table", HEADER, [r.row() for r in rows])]


# --- Table 1 over the LASA shapes (issue 25) ----------------------------------------------------

LASA_AT = 0.5  # the obstacle position the small multiples show: the shipped config's (configs/lasa.yaml)
LASA_DPI = 100  # 6 panels of 2.25 in to a row: 1350 px, legible when the page scales it to 1100
LASA_FIGURE = "fig_lasa_shapes.png"


def _lasa_verdicts(frame: pd.DataFrame, shapes: tuple | None) -> list[tuple]:
    """A LASA sweep's section: the shares (pipeline.verdicts.lasa), per obstacle position, the
    small multiples, then per shape: where the claims hold, split or part, and the counts; [] for
    any other sweep."""
    from pipeline.verdicts import HEADER, lasa

    rows = lasa.rows(frame)
    if not rows:
        return []
    n = lasa.counts(frame)
    ok = frame[frame["status"] == "ok"]
    ats = sorted(ok[lasa.AT].dropna().unique()) if lasa.AT in frame.columns else []
    where = f", the obstacle at {', '.join(_number(float(a)) for a in ats)} of each GMR mean path's arc length" if ats else ""
    text = (f"{n['ran']} of the {n['variants']} shape x position cases ran ({n['shapes']} shapes{where}). Each share is over "
            f"the cases where its claim is decided. The paper judges Table 1 on one path, so these shares are statistics of the "
            f"benchmark, not the paper's claims; each is judged against {lasa.SHARE:g}, the 4-in-5 majority by which a claim "
            f"holds over seeds (pipeline.verdicts.SEED_SHARE). Of the cases where both are decided, (a) and (b) hold together "
            f"in {n['a_and_b']}, (a) without (b) in {n['a_only']}, (b) without (a) in {n['b_only']}, neither in {n['neither']}.")
    shapes_rows = lasa.per_shape(frame)
    both = lasa.split(shapes_rows, lasa.BOTH)

    def names(items: list[str]) -> str:
        return ", ".join(items) if items else "none"

    lists = [
        f"(a) and (b) hold together at every position: {names(both['all'])}.",
        f"(a) and (b) hold together at some positions but not all (the verdict depends on where the obstacle stands): "
        f"{names(both['some'])}.",
        f"(a) holds where (b) fails, at some position: {names(lasa.apart(shapes_rows, 'a_only'))}.",
        f"(b) holds where (a) fails, at some position: {names(lasa.apart(shapes_rows, 'b_only'))}.",
        f"Neither claim at any position: {names([e['shape'] for e in shapes_rows if e['combinations']['neither'] == e['positions']])}.",
    ]
    for claim in (lasa.A, lasa.B):
        lists.append(f"{lasa.SHORT[claim]} depends on the position on: {names(lasa.split(shapes_rows, claim)['some'])}.")
    unsafe = [e["shape"] for e in shapes_rows if e["holding"][lasa.SAFE][0] < e["holding"][lasa.SAFE][1]]
    lists.append(f"A field enters the safety radius at some position of: {names(unsafe)}.")
    header = ["shape", "positions", *(lasa.SHORT[claim] for claim, _ in lasa.CLAIMS)]
    table = [[e["shape"], str(e["positions"]), *(f"{h} of {d}" for h, d in (e["holding"][c] for c, _ in lasa.CLAIMS))]
             for e in shapes_rows]
    blocks = [("h", "Table 1 over the LASA shapes", 2), ("p", text), ("table", HEADER, [r.row() for r in rows])]
    positions = lasa.per_position(frame)
    if len(positions) > 1:
        blocks += [("h", "Per obstacle position", 3),
                   ("p", "In how many of the shapes each claim holds with the obstacle at each position, of those where it is decided."),
                   ("table", ["obstacle.at", "cases", *(lasa.SHORT[claim] for claim, _ in lasa.CLAIMS)],
                    [[_number(e["at"]), str(e["cases"]), *(f"{h} of {d}" for h, d in (e["holding"][c] for c, _ in lasa.CLAIMS))]
                     for e in positions])]
    if shapes is not None:  # the small multiples, or why there are none
        blocks.append(shapes if shapes[3] is not None else ("p", shapes[2]))
    return blocks + [("h", "Per shape", 3), ("list", lists),
                     ("p", "In how many of each shape's positions each claim holds, of those where it is decided."),
                     ("table", header, table)]


def lasa_figure(root: Path, frame: pd.DataFrame) -> tuple:
    """The small multiples of a LASA sweep as a page block, ("figure", LASA_FIGURE, caption, png),
    at the obstacle position nearest LASA_AT; png None (and the caption saying why) when no
    variant's artifacts could be read."""
    from pipeline.report.lasa import shapes_figure

    panels, at, missing = lasa_panels(root, frame)
    where = f"the obstacle at {_number(at)} of each GMR mean path's arc length" if at is not None else "the obstacle as configured"
    if not panels:
        return ("figure", LASA_FIGURE, "No small multiples: no variant's demos.h5 and cdmp.h5 could be read"
                + (f" ({'; '.join(missing)})" if missing else "") + ".", None)
    caption = (f"Every shape with {where}: its demonstrations (grey), their GMR mean (blue, the DMP's demonstration), the "
               "obstacle and its safety radius r (dashed), and the paths of the Khatib (red) and Fajen (green) fields; each title "
               "says whether (a) and (b) hold there, and names a field whose path enters r. Every panel has the same scale.")
    if missing:
        caption += " Not drawn: " + "; ".join(missing) + "."
    return ("figure", LASA_FIGURE, caption, shapes_figure(panels, LASA_DPI, where))


def lasa_panels(root: Path, frame: pd.DataFrame, at: float = LASA_AT) -> tuple[list, float | None, list[str]]:
    """One pipeline.report.lasa.ShapePanel per shape, from the variant at the obstacle position
    nearest ``at`` (the first of a shape's variants there), read from its artifacts; also that
    position (None for a sweep without ``obstacle.at``) and the shapes not drawn, with why."""
    from pipeline.report.lasa import ShapePanel
    from pipeline.verdicts import lasa

    ok = frame[frame["status"] == "ok"]
    chosen = None
    if lasa.AT in ok.columns and ok[lasa.AT].notna().any():
        positions = ok[lasa.AT].dropna().astype(float)
        chosen = float(positions.iloc[(positions - at).abs().argmin()])
        ok = ok[ok[lasa.AT].astype(float) == chosen]
    panels, missing = [], []
    for _, row in ok.drop_duplicates(lasa.SHAPE).iterrows():
        try:
            arrays = _lasa_arrays(Path(root) / "runs" / row["run"])
        except LamicError as err:
            missing.append(f"{row[lasa.SHAPE]} ({err})")
            continue

        def verdict(claim: str):
            value = row.get(f"holds: {claim}", math.nan)
            return None if value is None or not value == value else bool(value)  # NaN: undecided

        breaches = tuple(name for name, claim in zip(("khatib", "fajen"), lasa.SAFE_FIELDS) if verdict(claim) is False)
        panels.append(ShapePanel(name=str(row[lasa.SHAPE]), **arrays, verdicts={"(a)": verdict(lasa.A), "(b)": verdict(lasa.B)},
                                 breaches=breaches))
    return panels, chosen, missing


def _lasa_arrays(folder: Path) -> dict:
    """What a LASA variant's panel draws, from its artifacts (the one place that reads them):
    demos.h5 ``q`` (M, K, 2) m; cdmp.h5 ``gmr/mean`` (K, 2) m, ``rollouts/<field>/x`` of khatib
    and fajen, ``scene/positions`` (O, 2) m and ``scene/safety_radius`` m, and the obstacles'
    radii from its config (0 where not given). A LamicError if one cannot be read."""
    import numpy as np

    from pipeline.store import Artifact

    demos = Artifact(folder / "demos.h5", "demos")
    cdmp = Artifact(folder / "cdmp.h5", "train-cdmp")
    t = demos.array("t", (None,))
    q = demos.array("q", (None, t.shape[0], 2))
    names = cdmp.dataset_names()
    mean = cdmp.array("gmr/mean", (None, 2)) if "gmr/mean" in names else q[0]
    paths = {name: cdmp.array(f"rollouts/{name}/x", (None, 2)) for name in ("khatib", "fajen") if f"rollouts/{name}/x" in names}
    positions = cdmp.array("scene/positions", (None, None))[:, :2]
    config = cdmp.config
    listed = config.get("obstacles") or [config.get("obstacle") or {}]
    radii = np.array([float((o or {}).get("radius", 0.0)) for o in listed][: positions.shape[0]]
                     + [0.0] * max(0, positions.shape[0] - len(listed)))
    return {"demonstrations": q, "mean": mean, "paths": paths, "obstacles": positions, "radii": radii,
            "safety": float(cdmp.array("scene/safety_radius", ()))}


def _table_block(frame: pd.DataFrame, params: list[str], metrics: list[str]) -> tuple:
    """The variants' table, sortable: the variant's name first (it stays in view), then its seed,
    swept values, status, error and the given metrics."""
    columns = ["variant", "seed", *params, "status", "error", *metrics]
    rows = [[_number(v) for v in row] for row in frame[columns].itertuples(index=False)]
    return ("sortable", columns, rows)


def _number(value) -> str:
    """A cell: a number to 4 significant digits, nothing for NaN or None."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return format(value, ".4g")
    return str(value)


def _palette(png: bytes) -> bytes:
    """A figure for the page as a palette PNG of PAGE_COLOURS colours, without dithering (a plot's
    flat colours and anti-aliased edges keep their look; a 200-variant page is a third the size)."""
    import io

    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    buffer = io.BytesIO()
    image.quantize(colors=PAGE_COLOURS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        buffer, format="png", optimize=True, dpi=image.info.get("dpi", (DPI, DPI)))
    return buffer.getvalue()


def _title(metric: str) -> str:
    """A panel's title, wrapped to its width (a claim's name is long)."""
    import textwrap

    return "\n".join(textwrap.wrap(metric, 40))


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")


# --- Figures -------------------------------------------------------------------------------------


def _grid(n: int, width: float = 2.9, height: float = 2.3):
    """A figure of n small panels, COLUMNS to a row; the unused panels hidden."""
    from pipeline.report.drawing import plt

    cols = min(COLUMNS, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), dpi=DPI, squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _positions(column) -> tuple[dict, list[str] | None]:
    """Where each value of a parameter goes on the x axis: a number at itself, any other value
    at its rank among the sorted values (then the tick labels are returned too)."""
    values = sorted(column.dropna().unique(), key=str) if not _numeric(column) else sorted(column.dropna().unique())
    if _numeric(column):
        return {v: float(v) for v in values}, None
    return {v: float(k) for k, v in enumerate(values)}, [str(v) for v in values]


def _against(ok: pd.DataFrame, param: str, others: list[str], metrics: list[str]) -> tuple[bytes, int]:
    """The figure of every metric against ``param``; also how many combinations of the other
    parameters were averaged into one line (0 when each has its own)."""
    from pipeline.report import drawing

    where, labels = _positions(ok[param])
    ok = ok[ok[param].notna()].assign(_x=lambda f: f[param].map(where))
    groups = list(ok.groupby(others, dropna=False, sort=True)) if others else [((), ok)]
    averaged = len(groups) if len(groups) > MAX_LINES else 0
    if averaged:
        groups = [((), ok)]
    fig, axes = _grid(len(metrics))
    colours = drawing.plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, metric in zip(axes, metrics):
        for k, (key, part) in enumerate(groups):
            colour = colours[k % len(colours)]
            part = part[part[metric].notna()]
            if part.empty:
                continue
            stats = part.groupby("_x")[metric].agg(["mean", "min", "max"])
            ax.plot(part["_x"], part[metric], ".", color=colour, alpha=0.3, ms=4)
            label = ", ".join(f"{o}={_number(v)}" for o, v in zip(others, key if isinstance(key, tuple) else (key,)))
            # vlines rather than errorbar: a third of the drawing time, for the same bars without caps
            ax.vlines(stats.index, stats["min"], stats["max"], color=colour, lw=1)
            ax.plot(stats.index, stats["mean"], "o-", color=colour, ms=3, lw=1, label=label or None)
        ax.set_title(_title(metric), fontsize=8)
        ax.set_xlabel(param, fontsize=7)
        ax.tick_params(labelsize=7)
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels, rotation=30)
        elif len(where) <= 6:  # a few values: tick each one, as the sweep named it
            ax.set_xticks(list(where.values()), [_number(v) for v in where])
    top = 1.0
    if len(groups) > 1:
        handles, names = axes[0].get_legend_handles_labels()
        fig.legend(handles, names, loc="upper center", ncol=min(len(names), 3), fontsize=7, frameon=False)
        top = 1.0 - 0.35 * math.ceil(len(names) / 3) / fig.get_figheight()
    drawing.tight_layout(fig, rect=(0, 0, 1, top))
    return drawing.png(fig), averaged


def _heat_maps(ok: pd.DataFrame, a: str, b: str, metrics: list[str]) -> bytes:
    """One heat map per metric over parameters a (x) and b (y): the mean over seeds per cell."""
    import numpy as np

    from pipeline.report import drawing

    fig, axes = _grid(len(metrics), width=3.1, height=2.6)
    for ax, metric in zip(axes, metrics):
        grid = ok.pivot_table(index=b, columns=a, values=metric, aggfunc="mean", dropna=False).sort_index().sort_index(axis=1)
        values = grid.to_numpy(dtype=float)
        image = ax.imshow(np.ma.masked_invalid(values), origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(grid.shape[1]), [_number(v) for v in grid.columns], fontsize=6, rotation=45)
        ax.set_yticks(range(grid.shape[0]), [_number(v) for v in grid.index], fontsize=6)
        ax.set_xlabel(a, fontsize=7)
        ax.set_ylabel(b, fontsize=7)
        ax.set_title(_title(metric), fontsize=8)
        if values.size > MAX_ANNOTATED:  # too many cells to read a number in each: a colour bar instead
            fig.colorbar(image, ax=ax, fraction=0.05, pad=0.03).ax.tick_params(labelsize=6)
        else:
            low, high = np.nanmin(values), np.nanmax(values)
            for (i, j), value in np.ndenumerate(values):
                if np.isfinite(value):
                    dark = high > low and (value - low) / (high - low) < 0.5  # viridis is dark at its low end
                    ax.text(j, i, format(value, ".3g"), ha="center", va="center", fontsize=6, color="white" if dark else "black")
    drawing.tight_layout(fig)
    return drawing.png(fig)
