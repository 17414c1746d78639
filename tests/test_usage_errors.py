"""click's usage errors as lamic's one line (issue 26, class 5): an unknown option, a stage that is
not one (`--until evaluat`), a missing option or value, an unknown command. Exit 2, one line naming
the command and its --help, never click's usage block; `lamic` alone still prints the help."""

from __future__ import annotations

import subprocess

import pytest

from tests.conftest import LAMIC, lamic

CASES = {
    "a stage that is not one": (["run", "-c", "configs/toy.yaml", "--until", "evaluat"], "lamic run: Invalid value for '--until'"),
    "an unknown option": (["run", "-c", "configs/toy.yaml", "--nosuch"], "lamic run: No such option: --nosuch"),
    "a missing option": (["status"], "lamic status: Missing option '--config'"),
    "an option without its value": (["sweep", "--scheduler"], "Option '--scheduler' requires an argument"),
    "an unknown command": (["evaluat"], "lamic: No such command 'evaluat'"),
    "a bad number": (["run", "-c", "configs/toy.yaml", "--wait", "soon"], "lamic run: Invalid value for '--wait'"),
}


@pytest.mark.parametrize("case", CASES)
def test_a_usage_error_is_one_line_exit_2(workdir, case):
    args, fragment = CASES[case]
    result = lamic(*args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("lamic: error: ") and fragment in lines[0], result.stderr
    assert "--help)" in lines[0] and "Usage:" not in result.stderr


def test_through_the_console_entry_too_and_lamic_alone_still_prints_its_help(workdir):
    bad = subprocess.run([*LAMIC, "run", "-c", "configs/toy.yaml", "--until", "evaluat"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and bad.stderr.startswith("lamic: error: lamic run:")
    alone = subprocess.run(LAMIC, capture_output=True, text=True)
    assert "Commands:" in alone.stdout + alone.stderr and "lamic: error" not in alone.stderr
