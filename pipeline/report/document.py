"""One report, two renderings: Markdown beside its figures, and self-contained HTML.

A report is a list of blocks: ("h", text), ("p", text), ("list", [text, ...]),
("table", header, rows), ("figure", file name, caption, png bytes) and, for pages to explore
(a sweep's summary.html), ("sortable", header, rows): a wide table whose first column stays in
view and whose columns sort on a click; ("details", title, [blocks]): a section shown on a click;
("svg", caption, markup): a figure drawn as inline SVG, its markup escaped by whoever made it.

The Markdown links each figure's file; the HTML carries it inline as a data URI, so report.html can
be mailed alone. Text is Markdown's: in the HTML an inline code span (`like this`) becomes <code>
and everything else is escaped, so no text of a block is ever markup. A table's verdict column
(verdicts.HEADER's "verdict", or a variant's "<label>: verdict") colours each cell by its verdict:
green holds, red fails, grey undecided or infeasible.

A page uses no network: its only script (the sorting, on a page with a sortable table) and its
style are inline, and it names no external file, font or script.
"""

from __future__ import annotations

import base64
import html
import re

from pipeline.verdicts import FAILS, HEADER, HOLDS, INFEASIBLE, UNDECIDED

STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45;color:#222}"
    "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.3em .7em;text-align:right}"
    "td:first-child,th:first-child{text-align:left}img{max-width:100%}figcaption{color:#555;font-size:.9em}"
    "code{font-family:monospace;font-size:.92em;background:#f2f2f2;padding:0 .2em;border-radius:3px}"
    # a verdict's colour, beside its word (the word alone says it to a reader who cannot tell the colours)
    f"td.{HOLDS}{{background:#d8f0d8}}td.{FAILS}{{background:#f7d4d4}}"
    f"td.{UNDECIDED},td.{INFEASIBLE}{{background:#e6e6e6;color:#555}}"
)
# Only on a page that has a sortable table or a section to open
STYLE_EXPLORE = (
    "details{margin:1em 0}summary{cursor:pointer}summary>h2{display:inline}"
    ".wide{overflow:auto;max-height:85vh;border:1px solid #bbb}.wide table{margin:0;border-collapse:separate;border-spacing:0}"
    ".wide th{position:sticky;top:0;background:#f4f4f4;z-index:2;min-width:4em;max-width:16em}.wide td{white-space:nowrap}"
    ".wide td:first-child,.wide th:first-child{position:sticky;left:0;background:#fff;z-index:1}"
    ".wide th:first-child{background:#f4f4f4;z-index:3}"
    ".wide th button{font:inherit;font-weight:bold;border:0;background:none;cursor:pointer;padding:0}"
    ".wide th[aria-sort=ascending] button::after{content:' \\25B2'}.wide th[aria-sort=descending] button::after{content:' \\25BC'}"
    "figure svg{max-width:100%;height:auto}svg text{font-family:sans-serif}"
    "svg .variant{fill:none;stroke-width:1.2;stroke-opacity:.55}svg .variant:hover{stroke-width:3;stroke-opacity:1}"
)
# Sorting a sortable table by a column, on a click on its name: numbers by value, other text in
# natural order, blanks last whichever the direction; a second click reverses.
SORT_SCRIPT = """
document.querySelectorAll('table.sortable').forEach(function (table) {
  var heads = table.tHead.rows[0].cells;
  Array.prototype.forEach.call(heads, function (head, column) {
    head.querySelector('button').addEventListener('click', function () {
      var down = head.getAttribute('aria-sort') === 'ascending';
      Array.prototype.forEach.call(heads, function (h) { h.removeAttribute('aria-sort'); });
      head.setAttribute('aria-sort', down ? 'descending' : 'ascending');
      var body = table.tBodies[0], sign = down ? -1 : 1;
      var rows = Array.prototype.map.call(body.rows, function (row) {
        var text = row.cells[column].textContent.trim(), number = text === '' ? NaN : Number(text);
        return {row: row, text: text, number: number};
      });
      rows.sort(function (a, b) {
        if ((a.text === '') !== (b.text === '')) { return a.text === '' ? 1 : -1; }
        var an = !isNaN(a.number), bn = !isNaN(b.number);
        if (an && bn) { return sign * (a.number - b.number); }
        if (an !== bn) { return sign * (an ? -1 : 1); }
        return sign * a.text.localeCompare(b.text, undefined, {numeric: true});
      });
      rows.forEach(function (r) { body.appendChild(r.row); });
    });
  });
});
"""

VERDICT_COLUMN = HEADER[-1]  # "verdict"; a verdicts.variant_table column is "<label>: verdict"
VERDICTS = (HOLDS, FAILS, UNDECIDED, INFEASIBLE)
CODE = re.compile(r"`([^`\n]+)`")  # Markdown's inline code span, one backtick each side


def _cell(value) -> str:
    """A Markdown table cell: a literal '|' would end the cell."""
    return str(value).replace("|", "\\|")


def markdown(blocks: list[tuple]) -> str:
    out = []
    for block in blocks:
        kind = block[0]
        if kind == "h":
            out.append(f"{'#' * block[2] if len(block) > 2 else '##'} {block[1]}")
        elif kind == "p":
            out.append(block[1])
        elif kind == "list":
            out.append("\n".join(f"- {item}" for item in block[1]))
        elif kind in ("table", "sortable"):
            header, rows = block[1], block[2]
            lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
            out.append("\n".join(lines))
        elif kind == "figure":
            out.append(f"![{block[2]}]({block[1]})\n\n*{block[2]}*")
        elif kind == "details":
            out.append(f"## {block[1]}\n\n" + markdown(block[2]).rstrip("\n"))
        elif kind == "svg":
            out.append(f"*{block[1]}* (drawn in the HTML page)")
    return "\n\n".join(out) + "\n"


def inline(text) -> str:
    """``text`` as HTML: escaped, each inline code span as <code>."""
    parts = CODE.split(str(text))  # even indices: plain text, odd: the code spans' contents
    return "".join(f"<code>{html.escape(part)}</code>" if k % 2 else html.escape(part) for k, part in enumerate(parts))


def plain(text) -> str:
    """``text`` without Markdown's code marks, escaped for an attribute value (an image's alt)."""
    return html.escape(CODE.sub(r"\1", str(text)))


def _verdict_columns(header: list) -> set[int]:
    return {k for k, name in enumerate(header) if name == VERDICT_COLUMN or str(name).endswith(f": {VERDICT_COLUMN}")}


def _table(header: list, rows: list, sortable: bool = False) -> str:
    """A table; a verdict column's cells carry their verdict as a class (the colour)."""
    verdict_columns = _verdict_columns(header)

    def td(k: int, value) -> str:
        text = str(value)
        if k in verdict_columns and text in VERDICTS:
            return f'<td class="{text}">{inline(text)}</td>'
        return f"<td>{inline(text)}</td>"

    if sortable:
        head = "".join(f'<th scope="col"><button type="button">{inline(h)}</button></th>' for h in header)
    else:
        head = "".join(f"<th>{inline(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(td(k, c) for k, c in enumerate(row)) + "</tr>" for row in rows)
    if not sortable:
        return f"<table><tr>{head}</tr>{body}</table>"
    return f'<div class="wide"><table class="sortable"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def _body(blocks: list[tuple]) -> list[str]:
    body = []
    for block in blocks:
        kind = block[0]
        if kind == "h":
            level = block[2] if len(block) > 2 else 2
            body.append(f"<h{level}>{inline(block[1])}</h{level}>")
        elif kind == "p":
            body.append(f"<p>{inline(block[1])}</p>")
        elif kind == "list":
            body.append("<ul>" + "".join(f"<li>{inline(item)}</li>" for item in block[1]) + "</ul>")
        elif kind in ("table", "sortable"):
            body.append(_table(block[1], block[2], sortable=kind == "sortable"))
        elif kind == "figure":
            data = base64.b64encode(block[3]).decode()
            body.append(f'<figure><img alt="{plain(block[2])}" src="data:image/png;base64,{data}">'
                        f"<figcaption>{inline(block[2])}</figcaption></figure>")
        elif kind == "details":
            body.append(f"<details><summary><h2>{inline(block[1])}</h2></summary>{''.join(_body(block[2]))}</details>")
        elif kind == "svg":
            body.append(f"<figure>{block[2]}<figcaption>{inline(block[1])}</figcaption></figure>")
    return body


def _kinds(blocks: list[tuple]) -> set[str]:
    return {kind for block in blocks for kind in ([block[0]] + (list(_kinds(block[2])) if block[0] == "details" else []))}


def html_page(title: str, blocks: list[tuple]) -> str:
    kinds = _kinds(blocks)
    style = STYLE + (STYLE_EXPLORE if kinds & {"sortable", "details", "svg"} else "")
    script = f"<script>{SORT_SCRIPT}</script>" if "sortable" in kinds else ""
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{plain(title)}</title><style>{style}</style></head>"
        f"<body>{''.join(_body(blocks))}{script}</body></html>\n"
    )
