"""summary.csv safe in a spreadsheet and summary.html a page to explore (issue 26, items 8 and 14).

summary.csv: a text cell a spreadsheet would run as a formula (OWASP's "CSV Injection": one that
begins with =, +, -, @, a tab or a carriage return) gets a single quote before it, every text cell is
quoted, and numbers, negative ones too, stay numbers. summary.html escapes every cell.

summary.html: the parallel coordinates and the verdict shares per swept value before the figures,
the figures before the table, the table last and closed, sortable, its first column sticky; its
size measured on a 200-variant table.
"""

from __future__ import annotations

import csv
import io
import math
import re

import numpy as np
import pandas as pd
import pytest

from pipeline.experiments import summary

HOSTILE = ["=HYPERLINK(\"http://x.example/?\"&A1,\"click\")", "@SUM(1)", "+1", "-1+2", "\tTAB", "\rCR",
           "<script>alert(1)</script>", "plain", "a;=1+1"]


def hostile_variants() -> list[dict]:
    """A variant per hostile string swept value (no run behind them: "missing metrics"), a numeric
    negative value beside it, and a failed one whose error begins with '-'."""
    out = [{"name": f"v{k}", "run": f"sw/v{k}", "seed": 0, "error": None, "values": {"label": text, "offset": -0.3 * k}}
           for k, text in enumerate(HOSTILE)]
    out.append({"name": "-bad", "run": "sw/-bad", "seed": 0, "error": "-: refused", "values": {"label": "=1", "offset": -1.5}})
    return out


def test_summary_csv_escapes_text_cells_a_spreadsheet_would_run_and_keeps_numbers(tmp_path):
    csv_path, _ = summary.write(tmp_path, "sw", hostile_variants())
    text = csv_path.read_bytes().decode()  # as written: a carriage return in a cell kept
    rows = list(csv.reader(io.StringIO(text, newline="")))
    labels = [row[3] for row in rows[1:]]
    escaped = {h: "'" + h if h[0] in "=+-@\t\r" else h for h in HOSTILE}
    assert labels == [escaped[h] for h in HOSTILE] + ["'=1"]
    assert [row[0] for row in rows[1:]][-1] == "'-bad" and rows[-1][1] == "sw/-bad" and rows[-1][6] == "'-: refused"
    assert not any(cell.startswith(("=", "+", "-", "@", "\t", "\r")) for row in rows for cell in row if not _number(cell))
    # every text cell quoted (a ';' inside cannot start a cell where ';' separates), numbers bare
    assert '"a;=1+1"' in text and ",-0.3," in text and ",-1.5," in text and ',"\'-1+2",' in text
    loaded = pd.read_csv(csv_path)
    assert loaded["offset"].dtype == float and loaded["offset"].tolist() == pytest.approx([-0.3 * k for k in range(9)] + [-1.5])
    assert loaded["label"].tolist()[:4] == ["'=HYPERLINK(\"http://x.example/?\"&A1,\"click\")", "'@SUM(1)", "'+1", "'-1+2"]


def _number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def test_a_column_name_like_a_formula_is_escaped_too_and_a_mixed_column_cell_by_cell():
    frame = pd.DataFrame({"variant": ["a", "b"], "=key": [1.0, 2.0], "mixed": [-0.5, "-x"]})
    rows = list(csv.reader(io.StringIO(summary.csv_bytes(frame).decode())))
    assert rows == [["variant", "'=key", "mixed"], ["a", "1.0", "-0.5"], ["b", "2.0", "'-x"]]


def test_summary_html_escapes_every_cell_and_label(tmp_path):
    _, page_path = summary.write(tmp_path, "sw", hostile_variants())
    page = page_path.read_text()
    assert "<script>alert" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert re.findall(r"<script[^>]*>", page) == ["<script>"]  # the table's sorting, and nothing the data brought
    assert 'http://x.example' not in page.replace("&quot;http://x.example", "")  # in text, escaped, never a link
    assert "href" not in page


# --- A page to explore --------------------------------------------------------------------------


def sweep_table(n: int = 200, seed: int = 0) -> pd.DataFrame:
    """A 200-variant summary table shaped as a toy sweep's: two swept positions (10 x 10) over two
    seeds, 14 metrics and 6 verdicts, a failed variant in 40."""
    rng = np.random.default_rng(seed)
    xs, ys = np.linspace(0.3, 0.5, 10), np.linspace(-0.05, 0.05, 10)
    rows = []
    for k in range(n):
        x, y, s = xs[k % 10], ys[(k // 10) % 10], k // 100
        failed = k % 40 == 7
        row = {"variant": f"position0_{x:.3f}-position1_{y:.3f}-s{s}", "run": f"big/v{k}", "seed": s,
               "obstacle.position[0]": x, "obstacle.position[1]": y, "status": "failed" if failed else "ok",
               "error": "LamicError: obstacle.position: the motion would start in collision" if failed else None}
        for m in range(14):
            row[f"metric_{m}"] = math.nan if failed else (m + 1) * (x + y ** 2) + 0.002 * rng.normal()
        for c in range(6):
            row[f"holds: claim {c} of the paper, in a long sentence"] = math.nan if failed else float(x + c * y > 0.4)
        rows.append(row)
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def big_page() -> str:
    return summary.html("big", sweep_table())


def test_the_page_puts_the_parallel_view_and_shares_first_and_the_table_last_and_closed(big_page):
    page = big_page
    order = [page.index(mark) for mark in ("<h2>Parallel coordinates</h2>", "<h2>Verdict shares per swept value</h2>",
                                           "<h2>Against obstacle.position[0]</h2>", "<h2>Heat maps over",
                                           "<details><summary><h2>Variants</h2></summary>")]
    assert order == sorted(order)
    assert page.index("</details>") > page.rindex("<img") and page.count("<details>") == 1  # closed: no "open"
    svg = page[page.index("<svg"): page.index("</svg>")]
    assert svg.count("<polyline") == 200 and svg.count('stroke-dasharray="4 3"') == 5  # the 5 failed, marked
    names = re.findall(r"<title>([^<]*)</title>", svg)
    assert names[:2] == ["obstacle.position[0]", "obstacle.position[1]"] and "metric_0" in names
    assert not any(n.startswith("holds: ") for n in names)  # the verdicts have their shares; at most MAX_AXES metrics
    assert sum(n.startswith("metric_") for n in names) == summary.MAX_AXES


def test_the_variants_table_is_sortable_with_a_sticky_first_column(big_page):
    table = big_page[big_page.index("<details>"):]
    assert '<table class="sortable"><thead><tr><th scope="col"><button type="button">variant</button></th>' in table
    assert "position:sticky;left:0" in big_page and table.count("<tr>") == 201
    assert "href" not in big_page and "http" not in big_page and "<link" not in big_page and "url(" not in big_page


def test_the_verdict_shares_count_each_value_of_each_swept_parameter():
    frame = pd.DataFrame({
        "variant": list("abcdef"), "run": [f"s/{v}" for v in "abcdef"], "seed": [0, 1, 0, 1, 0, 1],
        "kp": [400.0, 400.0, 800.0, 800.0, 800.0, 400.0], "track": ["learned", "demonstrated"] * 3,
        "status": ["ok", "ok", "ok", "ok", "failed", "ok"], "error": [None] * 4 + ["boom", None],
        "rmse": [0.1, 0.2, 0.3, 0.4, math.nan, 0.5],
        "holds: safe": [1.0, 0.0, 1.0, 1.0, math.nan, math.nan], "holds: close": [1.0, 1.0, 0.0, 1.0, math.nan, 1.0]})
    blocks = summary.share_blocks(frame, ["kp", "track"])
    tables = [b for b in blocks if b[0] == "sortable"]
    assert [t[1] for t in tables] == [["kp", "variants", "ok", "safe", "close"], ["track", "variants", "ok", "safe", "close"]]
    # kp 400: a, b, f ran; safe decided in a, b (f undecided): 1 of 2; close in all three: 3 of 3
    assert tables[0][2] == [["400", "3", "3", "0.50 (1 of 2)", "1.00 (3 of 3)"], ["800", "3", "2", "1.00 (2 of 2)", "0.50 (1 of 2)"]]
    assert tables[1][2] == [["demonstrated", "3", "3", "0.50 (1 of 2)", "1.00 (3 of 3)"],
                            ["learned", "3", "2", "1.00 (2 of 2)", "0.50 (1 of 2)"]]
    assert summary.share_blocks(frame.drop(columns=["holds: safe", "holds: close"]), ["kp"]) == []
    scene = frame.assign(**{"obstacles[0]": [{"radius": 0.01 * k} for k in range(6)]})  # a structure: no level
    assert summary.share_blocks(scene, ["obstacles[0]"]) == [] and summary.parallel_blocks(scene, ["obstacles[0]"], []) == []


def test_a_200_variant_page_stays_small(big_page, capsys):
    size = len(big_page.encode())
    with capsys.disabled():
        print(f"\nsummary.html of a 200-variant synthetic toy sweep: {size / 1e3:.0f} kB")
    assert size < 600_000
