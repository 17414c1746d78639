"""report.html and summary.html in a real browser (issue 26, item 17): headless Chromium loads each
page from its file and the test checks what a reader sees: every figure decodes (each <img> is
complete with a natural width; the inline SVG has a size and its lines), no console error or
uncaught exception, no request leaves the file (no network), a verdict cell is coloured by its
verdict, the Provenance block's paths are <code>, and a click on a column's name sorts the sweep's
table (numbers by value, blanks last, a second click reversing), its first column staying in view.

Chromium is driven through its DevTools protocol over a pipe (--remote-debugging-pipe: JSON
messages, each ended by a NUL byte, on file descriptors 3 and 4), with the standard library alone:
no browser-automation package, no chromedriver. The test is skipped, saying so, only where no
Chromium is installed (Debian's package ``chromium``; .ci/run installs it when it is missing).
"""

from __future__ import annotations

import json
import math
import os
import select
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.experiments import summary
from tests.conftest import run_shipped

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
TIMEOUT = 30.0  # s for any one answer of the browser; a page here loads in well under one
TOY_SMALL = ("--set", "report.setups=[]", "--set", "scan.bumps=[0.0,0.05]", "--set", "scan.durations=[0.1,0.2]",
             "--set", "report.dpi=50")


def browser_path() -> str | None:
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


class Browser:
    """A headless Chromium on a DevTools pipe: ``open`` a page, ``evaluate`` in it, ``click`` at a
    point as a mouse would; the page's console errors, exceptions and requests are collected."""

    def __init__(self, executable: str, profile: Path):
        commands_read, self._commands = os.pipe()  # the browser reads commands on its fd 3
        self._answers, answers_write = os.pipe()  # and writes answers and events on its fd 4

        def descriptors():
            os.dup2(commands_read, 3)
            os.dup2(answers_write, 4)

        self.process = subprocess.Popen(
            [executable, "--headless=new", "--no-sandbox", "--disable-gpu", "--remote-debugging-pipe",
             f"--user-data-dir={profile}", "--no-first-run", "--no-default-browser-check", "--disable-extensions",
             "--disable-background-networking", "--disable-component-update", "--window-size=1280,900", "about:blank"],
            pass_fds=(3, 4), preexec_fn=descriptors, start_new_session=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        os.close(commands_read)
        os.close(answers_write)
        self._buffer, self._next, self.events, self.session = b"", 0, [], None

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except (OSError, EOFError, TimeoutError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:  # its own process group: the renderers go with it
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        os.close(self._commands)
        os.close(self._answers)

    def _message(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._answers], [], [], left)[0]:
                raise TimeoutError("Chromium did not answer")
            chunk = os.read(self._answers, 1 << 16)
            if not chunk:
                raise EOFError("Chromium closed its pipe")
            self._buffer += chunk
        message, _, self._buffer = self._buffer.partition(b"\0")
        return json.loads(message)

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        """One command's result; the events that arrive meanwhile are kept in ``events``."""
        self._next += 1
        message = {"id": self._next, "method": method, "params": params or {}}
        if session or self.session:
            message["sessionId"] = session or self.session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + TIMEOUT
        while True:
            answer = self._message(deadline)
            if answer.get("id") == self._next:
                if "error" in answer:
                    raise RuntimeError(f"{method}: {answer['error']}")
                return answer.get("result", {})
            self.events.append(answer)

    def wait_for(self, event: str) -> dict:
        deadline = time.monotonic() + TIMEOUT
        while True:
            for k, seen in enumerate(self.events):
                if seen.get("method") == event:
                    return self.events.pop(k)
            self.events.append(self._message(deadline))

    def open(self, path: Path) -> None:
        """Load ``path`` in a new tab, with the console, the log and the network watched."""
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True}, session=None)["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.send(f"{domain}.enable")
        self.events.clear()
        self.send("Page.navigate", {"url": path.resolve().as_uri()})
        self.wait_for("Page.loadEventFired")

    def evaluate(self, expression: str):
        result = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in result:
            raise AssertionError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click(self, element: str) -> None:
        """A left click, pressed and released, at the middle of the element the JavaScript
        expression ``element`` gives."""
        box = self.evaluate(f"(() => {{ const e = {element}; e.scrollIntoView("
                            "{block: 'center', inline: 'center'}); const r = e.getBoundingClientRect(); "
                            "return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", {"type": kind, "x": box[0], "y": box[1], "button": "left", "clickCount": 1})

    def errors(self) -> list[str]:
        """The console errors, uncaught exceptions and log errors seen so far."""
        out = []
        for event in self.events:
            method, params = event.get("method"), event.get("params", {})
            if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
                out.append("console: " + " ".join(str(a.get("value", a.get("description"))) for a in params.get("args", [])))
            elif method == "Runtime.exceptionThrown":
                out.append("exception: " + json.dumps(params.get("exceptionDetails", {}))[:500])
            elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
                out.append("log: " + params["entry"].get("text", ""))
        return out

    def requests(self) -> list[str]:
        """Every URL the page asked for, itself included."""
        return [e["params"]["request"]["url"] for e in self.events if e.get("method") == "Network.requestWillBeSent"]


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    executable = browser_path()
    if executable is None:
        pytest.skip("no Chromium found (looked for " + ", ".join(BROWSERS) + "): install Debian's package chromium "
                    "(apt-get install chromium) to run the browser test; .ci/run does when it can")
    chromium = Browser(executable, tmp_path_factory.mktemp("profile"))
    try:
        chromium.send("Browser.getVersion")
        yield chromium
    finally:
        chromium.close()


IMAGES = """Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight])"""


def assert_page_is_whole(chromium: Browser, page: Path) -> None:
    """Every figure decoded, nothing asked of the network, no error on the console."""
    images = chromium.evaluate(IMAGES)
    assert images and all(complete and width > 0 and height > 0 for complete, width, height in images), images
    assert all(url.startswith(("file:", "data:")) for url in chromium.requests()), chromium.requests()
    assert chromium.errors() == [], chromium.errors()
    assert chromium.evaluate("document.images.length") == page.read_text().count("<img")


def test_a_toy_report_loads_whole_with_its_paths_as_code_and_verdicts_in_colour(browser, tmp_path):
    root = run_shipped(tmp_path, "configs/toy.yaml", *TOY_SMALL)
    page = root / "reports" / "toy" / "report.html"
    browser.open(page)
    assert_page_is_whole(browser, page)
    config = browser.evaluate("Array.from(document.querySelectorAll('li code')).map(c => c.textContent)")
    assert "configs/toy.yaml" in config  # the Provenance block's path, without its Markdown backticks
    assert "`" not in browser.evaluate("document.querySelector('ul').textContent")
    colours = browser.evaluate("""(() => { const out = {};
        for (const v of ['holds', 'fails', 'undecided']) { const c = document.querySelector('td.' + v);
          if (c) out[v] = [c.textContent, getComputedStyle(c).backgroundColor]; }
        return out; })()""")
    plain = browser.evaluate("getComputedStyle(document.querySelector('td')).backgroundColor")
    assert "holds" in colours, colours  # the toy's claims hold at its shipped set-up
    assert all(text == verdict for verdict, (text, _) in colours.items())
    backgrounds = [colour for _, colour in colours.values()]
    assert plain not in backgrounds and len(set(backgrounds)) == len(backgrounds), (plain, colours)


def synthetic_sweep(n: int = 24) -> pd.DataFrame:
    """A summary table as summary.table makes it: two swept values (one a string that tries to be
    markup and a formula), a metric with blanks, a verdict, failed variants."""
    rows = []
    for k in range(n):
        failed = k % 7 == 3
        rows.append({"variant": f"v{k:02d}", "run": f"web/v{k:02d}", "seed": k % 2,
                     "obstacle.at": [0.3, 0.5, 0.7][k % 3], "label": ["<script>alert(1)</script>", "=HYPERLINK(1)"][k % 2],
                     "status": "failed" if failed else "ok", "error": "LamicError: boom" if failed else None,
                     "distance": math.nan if failed or k % 5 == 0 else (k * 7919 % 23) / 10 - 1.0,
                     "rmse": math.nan if failed else 0.01 * k,
                     "holds: the field avoids": math.nan if failed else float(k % 2)})
    return pd.DataFrame(rows)


TABLE = "document.querySelector('details table.sortable')"  # the variants' table (the shares' come before)
HEADER = f"(name => Array.from({TABLE}.tHead.rows[0].cells).find(h => h.textContent === name).querySelector('button'))"
COLUMN = f"""(name => {{ const table = {TABLE};
  const k = Array.from(table.tHead.rows[0].cells).findIndex(h => h.textContent === name);
  return Array.from(table.tBodies[0].rows).map(r => r.cells[k].textContent); }})"""


def test_a_sweep_summary_loads_whole_and_its_table_sorts_on_a_click(browser, tmp_path):
    frame = synthetic_sweep()
    page = tmp_path / "summary.html"
    page.write_text(summary.html("web", frame))
    browser.open(page)
    assert_page_is_whole(browser, page)
    assert browser.evaluate("document.scripts.length") == 1  # the sorting; the swept "<script>" is text
    view = browser.evaluate("""(() => { const s = document.querySelector('figure svg'); const r = s.getBoundingClientRect();
        return [r.width, r.height, s.querySelectorAll('polyline').length, s.querySelectorAll('polyline[stroke-dasharray]').length]; })()""")
    assert view[0] > 500 and view[1] > 200 and view[2:] == [len(frame), int((frame["status"] != "ok").sum())]
    assert browser.evaluate("document.querySelector('details').open") is False  # the table is last, closed
    browser.click("document.querySelector('details > summary')")
    assert browser.evaluate("document.querySelector('details').open") is True

    def header(name: str) -> str:
        return f"{HEADER}('{name}')"

    before = browser.evaluate(f"{COLUMN}('distance')")
    browser.click(header("distance"))
    ascending = browser.evaluate(f"{COLUMN}('distance')")
    numbers = [float(v) for v in ascending if v]
    assert ascending != before and numbers == sorted(numbers) and ascending[len(numbers):] == [""] * (len(ascending) - len(numbers))
    assert len(numbers) == frame["distance"].notna().sum() and "-1" in ascending  # numerically: -1 first, not "-0.x"
    browser.click(header("distance"))
    descending = browser.evaluate(f"{COLUMN}('distance')")
    assert [float(v) for v in descending if v] == numbers[::-1] and descending[len(numbers):] == ascending[len(numbers):]
    browser.click(header("variant"))
    assert browser.evaluate(f"{COLUMN}('variant')") == sorted(frame["variant"])
    # the first column stays in view when the table scrolls sideways
    moved = browser.evaluate("""(() => { const w = document.querySelector('details .wide'); w.style.maxWidth = '300px';
        const first = w.querySelector('tbody td'), last = w.querySelector('tbody td:last-child');
        const before = first.getBoundingClientRect().left; w.scrollLeft = w.scrollWidth;
        return [before, first.getBoundingClientRect().left, w.scrollLeft > 0, last.getBoundingClientRect().left]; })()""")
    assert moved[2] and moved[0] == moved[1], moved
    assert browser.errors() == [], browser.errors()
