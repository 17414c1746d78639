"""One report, two renderings: Markdown beside its figures, and self-contained HTML.

A report is a list of blocks: ("h", text), ("p", text), ("list", [text, ...]),
("table", header, rows) and ("figure", file name, caption, png bytes). The Markdown links each
figure's file; the HTML carries it inline as a data URI, so report.html can be mailed alone.
"""

from __future__ import annotations

import base64
import html

STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45;color:#222}"
    "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.3em .7em;text-align:right}"
    "td:first-child,th:first-child{text-align:left}img{max-width:100%}figcaption{color:#555;font-size:.9em}"
)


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
        elif kind == "table":
            header, rows = block[1], block[2]
            lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
            out.append("\n".join(lines))
        elif kind == "figure":
            out.append(f"![{block[2]}]({block[1]})\n\n*{block[2]}*")
    return "\n\n".join(out) + "\n"


def html_page(title: str, blocks: list[tuple]) -> str:
    e = html.escape
    body = []
    for block in blocks:
        kind = block[0]
        if kind == "h":
            level = block[2] if len(block) > 2 else 2
            body.append(f"<h{level}>{e(block[1])}</h{level}>")
        elif kind == "p":
            body.append(f"<p>{e(block[1])}</p>")
        elif kind == "list":
            body.append("<ul>" + "".join(f"<li>{e(item)}</li>" for item in block[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{e(h)}</th>" for h in block[1])
            rows = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in row) + "</tr>" for row in block[2])
            body.append(f"<table><tr>{head}</tr>{rows}</table>")
        elif kind == "figure":
            data = base64.b64encode(block[3]).decode()
            body.append(f'<figure><img alt="{e(block[2])}" src="data:image/png;base64,{data}"><figcaption>{e(block[2])}</figcaption></figure>')
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title><style>{STYLE}</style></head>"
        f"<body>{''.join(body)}</body></html>\n"
    )
