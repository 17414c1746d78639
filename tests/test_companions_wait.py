"""A companion run another lamic process is using is waited for (issue 26, item 10): two runs whose
reports show the same companion (the toy's report.setups, toy_straight) may run at once. The
second says once that it waits, goes on when the companion is free and ends as a run alone does;
past --wait it refuses in one line, exit 2, with the companion untouched. The run a command is
named for is still refused at once when it is busy (tests/test_interrupt.py's busy tests too)."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import LAMIC, lamic, tree_hashes

SMALL_SCAN = "scan:\n  bumps: [0.0, 0.05]\n  durations: [0.2]\n"
HOLD = (
    "import sys\nfrom pathlib import Path\nfrom pipeline.experiments import runner\n"
    "with runner.locked(runner.Paths(Path('.'), sys.argv[1])):\n"
    "    print('held', flush=True)\n"
    "    sys.stdin.read()\n"  # until the test closes our stdin
)


@pytest.fixture
def toy(workdir) -> Path:
    """The shipped toy configs at a test's scan size in the working folder."""
    for name in ("toy.yaml", "toy_straight.yaml"):
        config = workdir / "configs" / name
        text = config.read_text()
        start = text.index("scan:\n")
        config.write_text(text[:start] + SMALL_SCAN + text[text.index("\n\n", start) + 1:])
    return workdir


def hold(root: Path, run: str) -> subprocess.Popen:
    """Another process holding ``run``'s lock until its stdin is closed."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, run], cwd=root, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def release(proc: subprocess.Popen) -> None:
    proc.stdin.close()
    proc.wait(timeout=30)


def test_a_run_waits_for_a_busy_companion_says_so_and_finishes_once_it_is_free(toy):
    holder = hold(toy, "toy_straight")
    try:
        # the companion itself, named directly, is refused at once, as a busy run always was
        direct = lamic("run", "-c", "configs/toy_straight.yaml")
        assert direct.exit_code == 2
        assert direct.stderr == f"lamic: error: runs/toy_straight: in use by lamic process {holder.pid}; wait for it to finish\n"
        run = subprocess.Popen([*LAMIC, "run", "-c", "configs/toy.yaml", "--wait", "120"], cwd=toy,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            line = run.stderr.readline()
            assert line == f"lamic: waiting for runs/toy_straight (in use by lamic process {holder.pid}), up to 120 s\n"
            assert run.poll() is None  # still waiting
        finally:
            release(holder)
        out, err = run.communicate(timeout=300)
    finally:
        holder.kill()
        holder.wait(timeout=30)
    assert run.returncode == 0, err
    assert err == ""  # the waiting line was said once, and nothing else
    assert "-- companion run toy_straight (1 of 1), read by report" in out
    assert "   [5/5] report       wrote runs/toy_straight/report.h5" in out
    assert (toy / "reports" / "toy" / "report.html").is_file()


def test_past_its_wait_a_run_refuses_in_one_line_and_leaves_the_companion_as_it_was(toy):
    assert lamic("run", "-q", "-c", "configs/toy_straight.yaml", "--set", "report.dpi=60").exit_code == 0  # made, then stale
    before = {k: v for k, v in tree_hashes(toy).items() if "toy_straight" in k and not k.endswith("/.lock")}
    holder = hold(toy, "toy_straight")
    try:
        result = lamic("run", "-q", "-c", "configs/toy.yaml", "--wait", "0.3")  # the wait is said even when quiet
    finally:
        release(holder)
    assert result.exit_code == 2
    waiting, refusal = result.stderr.splitlines()
    assert waiting == f"lamic: waiting for runs/toy_straight (in use by lamic process {holder.pid}), up to 0.3 s"
    assert refusal.startswith(f"lamic: error: runs/toy_straight: still in use by lamic process {holder.pid} after waiting 0.3 s; ")
    assert "Traceback" not in result.stderr
    assert {k: v for k, v in tree_hashes(toy).items() if "toy_straight" in k and not k.endswith("/.lock")} == before
    assert not (toy / "runs" / "toy" / "report.h5").exists()  # the report that reads it did not run
    # once it is free the same command finishes
    again = lamic("run", "-q", "-c", "configs/toy.yaml", "--wait", "0.3")
    assert again.exit_code == 0, again.stderr


@pytest.mark.parametrize("seconds", ["-1", "nan", "inf", "1e9"])
def test_wait_takes_a_bounded_number_of_seconds(toy, seconds):
    result = lamic("run", "-c", "configs/toy.yaml", "--wait", seconds)
    assert result.exit_code == 2 and "--wait" in result.stderr
    assert not (toy / "runs").exists()


def test_the_cli_default_wait_is_the_pipelines():
    from cli.main import run_command
    from pipeline.experiments.pipeline_run import COMPANION_WAIT

    assert inspect.signature(run_command).parameters["wait"].default == COMPANION_WAIT
