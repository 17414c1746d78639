"""report.html as a page (issue 26, item 16): the Markdown's inline code is <code> in the HTML,
escaped, and a verdict cell carries its verdict as a class, so the page colours holds, fails and
undecided; report.md keeps its Markdown as it was."""

from __future__ import annotations

from pathlib import Path

from pipeline import provenance
from pipeline.config import load_config
from pipeline.report import document
from pipeline.verdicts import HEADER, judge, variant_table

REPO = Path(__file__).resolve().parents[1]


def test_the_provenance_block_shows_its_paths_as_code_not_backticks():
    config = load_config(REPO / "configs" / "icub_transport.yaml", ["report.dpi=50"])
    blocks = provenance.report_block(config, {"/data/demos.csv": "ab" * 32})
    page = document.html_page("lamic report: icub", blocks)
    assert "<li>Config: <code>configs/icub_transport.yaml</code></li>" in page.replace(str(REPO) + "/", "")
    assert "<code>--set report.dpi=50</code>" in page and "<code>/data/demos.csv</code> (sha256 abababab" in page
    assert "`" not in page
    markdown = document.markdown(blocks)  # report.md is unchanged: Markdown renders its own backticks
    assert "`--set report.dpi=50`" in markdown and "<code>" not in markdown


def test_inline_code_is_escaped_and_an_unpaired_backtick_stays_text():
    page = document.html_page("t", [("p", "run `<b>x & y</b>` then ` alone"), ("h", "the `a` key", 2),
                                    ("table", ["name"], [["`k<`"]]), ("figure", "f.png", "drawn from `f.csv`", b"\x89PNG")])
    assert "<p>run <code>&lt;b&gt;x &amp; y&lt;/b&gt;</code> then ` alone</p>" in page
    assert "<h2>the <code>a</code> key</h2>" in page and "<td><code>k&lt;</code></td>" in page
    assert 'alt="drawn from f.csv"' in page and "<figcaption>drawn from <code>f.csv</code></figcaption>" in page
    assert "<b>" not in page


def test_a_verdict_cell_carries_its_verdict_as_a_class_and_the_style_colours_each():
    rows = [judge("it holds", "s", 2.0, ">", 1.0, 5), judge("it fails", "s", 0.5, ">", 1.0, 5),
            judge("it is undecided", "s", float("nan"), ">", 1.0, 5)]
    page = document.html_page("t", [("table", HEADER, [v.row() for v in rows]),
                                    ("table", ["claim", "verdict of"], [["holds", "fails"]])])
    assert '<td class="holds">holds</td>' in page and '<td class="fails">fails</td>' in page
    assert '<td class="undecided">undecided</td>' in page
    assert "<td>holds</td><td>fails</td>" in page  # not a verdict column: no colour
    for verdict in ("holds", "fails", "undecided"):
        assert f"td.{verdict}" in document.STYLE
    per = [judge("c", "s", 2.0, ">", 1.0, 5, variant="cost"), judge("c", "s", 0.0, ">", 1.0, 5, variant="reward")]
    header, table = variant_table(per, ("cost", "reward"), {})
    page = document.html_page("t", [("table", header, table)])
    assert '<td class="holds">holds</td>' in page and '<td class="fails">fails</td>' in page


def test_a_report_page_without_a_sortable_table_has_no_script():
    page = document.html_page("t", [("p", "x"), ("table", HEADER, [])])
    assert "<script" not in page and "details{" not in page
