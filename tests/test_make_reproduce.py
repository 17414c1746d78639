"""`make reproduce` lists each stage once (issue 26, item 13): the Makefile's stage rules, one
`lamic run --until STAGE --brief` per stage, run for real on the toy and its companion run
toy_straight in a temporary folder (this checkout's Makefile, lamic as `python -m cli`). Every
stage's line appears exactly once, a companion's under its heading, and a second `make reproduce`
runs no stage at all."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.stages import TOY
from tests.conftest import REPO

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="no make on this machine: the Makefile's rules cannot be run")

SMALL_SCAN = "scan:\n  bumps: [0.0, 0.05]\n  durations: [0.2]\n"  # a test's size: the scan's grid is most of the toy's time


def _small(config: Path) -> None:
    text = config.read_text()
    start = text.index("scan:\n")
    end = text.index("\n\n", start)
    config.write_text(text[:start] + SMALL_SCAN + text[end + 1:])


def _make(root: Path) -> str:
    """`make reproduce` of the toy runs in ``root``; its output (stdout and stderr)."""
    lamic = f"{sys.executable} -m cli"
    # not the variables of a make this test runs under (`make test QUIET=1` passes QUIET down in MAKEFLAGS)
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "QUIET")}
    done = subprocess.run(
        ["make", "--no-print-directory", "-f", str(REPO / "Makefile"), "reproduce", "RUNS=toy toy_straight", f"LAMIC={lamic}",
         "QUIET="],
        cwd=root, capture_output=True, text=True, timeout=300, env=env,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout + done.stderr


def _stage_lines(output: str) -> dict[tuple[int, str], int]:
    """How many times each (depth, stage) has a line of its own: ``[k/N] stage wrote|fresh``."""
    counts: dict[tuple[int, str], int] = {}
    for line in output.splitlines():
        found = re.match(r"^( *)(?:\[\d+/\d+\] )?(\S+) +(?:wrote |fresh)", line)
        if found and found.group(2) in [s.name for s in TOY]:
            key = (len(found.group(1)) // 3, found.group(2))
            counts[key] = counts.get(key, 0) + 1
    return counts


def test_make_reproduce_lists_each_stage_once_and_a_second_make_runs_nothing(workdir):
    for name in ("toy.yaml", "toy_straight.yaml"):
        _small(workdir / "configs" / name)
    # the Makefile's own prerequisites, as if installed: .venv/.installed newer than what it is made from
    for name in ("pyproject.toml", "requirements.lock"):
        (workdir / name).write_text("")
    (workdir / ".venv").mkdir()
    (workdir / ".venv" / ".installed").write_text("")

    first = _make(workdir)
    names = [s.name for s in TOY]
    # the toy's stages at depth 0, its companion toy_straight's (run by the toy's report) at depth 1:
    # each once; toy_straight's own rules then find its artifacts made
    assert _stage_lines(first) == {**{(0, n): 1 for n in names}, **{(1, n): 1 for n in names}}, first
    assert first.count("-- companion run toy_straight") == 1
    assert (workdir / "reports" / "toy" / "report.html").is_file()

    second = _make(workdir)
    assert _stage_lines(second) == {}, second
    assert "reports written: reports/toy/report.html" in second

    # an edit that changes no stage's content: make runs every recipe, each lists its own stage once
    config = workdir / "configs" / "toy.yaml"
    config.write_text(config.read_text() + "# a comment\n")
    third = _make(workdir)
    assert _stage_lines(third) == {(0, n): 1 for n in names}, third
    assert "wrote " not in third
