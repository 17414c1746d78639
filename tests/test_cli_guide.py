"""A CLI that guides (issue 15, item 4): help that renders every bracket and lists the commands in
pipeline order with toy and arm texts labelled, plain metavars, the --until choices, completion,
`lamic run` numbering its stages, and every suggested command repeating the user's own flags."""

from __future__ import annotations

import re
import shutil

import pytest

from cli.help import COMMAND_ORDER
from cli.main import app
from pipeline.stages import PIPELINES
from tests.conftest import REPO, lamic

COMMANDS = [info.name for info in app.registered_commands]


def _commands_listed(text: str) -> list[str]:
    block = text.split("Commands:", 1)[1]
    return [m.group(1) for m in re.finditer(r"^  (\S+)  ", block, re.M)]


def test_the_commands_are_listed_in_pipeline_order_then_the_others():
    listed = _commands_listed(lamic("--help").stdout)
    assert listed == ["demos", "fit", "fuse", "train-cdmp", "learn-hyper", "control", "simulate", "evaluate", "scan", "report",
                      "run", "status", "sweep", "runs", "show", "compare", "baseline", "export", "clean", "gc"]
    assert listed == list(COMMAND_ORDER)
    # each pipeline's stages keep their own order in that list
    for stages in PIPELINES.values():
        names = [s.name for s in stages]
        assert [n for n in listed if n in names] == names


def test_every_bracket_of_the_help_text_is_rendered():
    top = lamic("--help").stdout
    assert "GMMs over [t, x, xd] and [t, q, qd] (gmm.h5)" in top
    fit = lamic("fit", "--help").stdout
    assert "GMMs over [t, x, xd] and [t, q, qd]" in " ".join(fit.split())
    for stages in PIPELINES.values():  # every stage's reads/writes text, brackets and all, in its help
        for stage in stages:
            shown = " ".join(lamic(stage.name, "--help").stdout.split())
            assert " ".join(stage.writes.split()) in shown, stage.name


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_s_help_has_plain_metavars(command):
    result = lamic(command, "--help")
    assert result.exit_code == 0 and result.stdout.startswith(f"Usage: lamic {command} ")
    for odd in ("<bool>", "<list[str]>", "<list[Path]>", "<str>", "<path>"):
        if command == "demos" and odd == "<path>":
            continue  # --from's metavar belongs to demos_command (the lead's)
        assert odd not in result.stdout, (command, odd)
    usage = result.stdout.splitlines()[0]
    assert "{" not in usage and "]...]" not in usage  # typer's {RUN} and [[RUN]...]...


def test_stage_help_labels_the_toy_example_and_the_arm():
    text = lamic("train-cdmp", "--help").stdout
    assert "(toy example stage 2 of 5; arm stage 4 of 9)" in text
    toy, arm = text.split("Toy example: ", 1)[1].split("\n\n  Arm: ", 1)
    assert "Reads demos.h5" in toy and "Reads fused.h5" in arm
    assert "(arm stage 2 of 9)" in lamic("fit", "--help").stdout
    assert "(toy example stage 4 of 5)" in lamic("scan", "--help").stdout
    listed = lamic("--help").stdout
    assert "train-cdmp   Toy and arm:" in listed and "fit          Arm only:" in listed and "scan         Toy only:" in listed


def test_until_lists_the_stages_and_refuses_another_name_naming_them(workdir):
    text = " ".join(lamic("run", "--help").stdout.split())
    assert "--until STAGE Stop after STAGE. Toy example: demos, train-cdmp, evaluate, scan, report." in text
    assert "Arm: demos, fit, fuse, train-cdmp, learn-hyper, control, simulate, evaluate, report." in text
    bad = lamic("run", "--config", "configs/toy.yaml", "--until", "nope")
    assert bad.exit_code == 2 and "'nope' is not one of 'demos', 'fit', 'fuse'" in bad.stderr
    assert not (workdir / "runs").exists()
    other = lamic("run", "--config", "configs/toy.yaml", "--until", "fit")
    assert other.exit_code == 2
    assert other.stderr == ("lamic: error: --until fit: not a stage of the toy pipeline; "
                            "its stages are demos, train-cdmp, evaluate, scan, report\n")


def test_shell_completion_is_offered():
    text = lamic("--help").stdout
    assert "--install-completion" in text and "--show-completion" in text


def test_run_numbers_its_stages_with_their_times_and_a_companion_run_on_its_own(workdir):
    first = lamic("run", "--config", "configs/toy.yaml", "--until", "train-cdmp")
    assert first.exit_code == 0, first.stderr
    lines = first.stdout.splitlines()
    assert re.fullmatch(r"\[1/2\] demos        wrote runs/toy/demos\.h5 \(\d+\.\d\d s\)", lines[0])
    assert re.fullmatch(r"\[2/2\] train-cdmp   wrote runs/toy/cdmp\.h5 \(\d+\.\d\d s\)", lines[1])
    assert re.fullmatch(r"done up to train-cdmp \(\d+\.\d s\)", lines[-1])
    second = lamic("run", "--config", "configs/toy.yaml")
    assert second.exit_code == 0, second.stderr
    out = second.stdout
    assert "[1/5] demos        fresh, skipped" in out and "[2/5] train-cdmp   fresh, skipped" in out
    assert re.search(r"^\[3/5\] evaluate     wrote runs/toy/metrics\.h5 \(", out, re.M)
    # the companion set-up (report.setups) is numbered on its own, indented, before the report
    assert "-- companion run toy_straight (1 of 1), read by report\n   [1/5] demos        wrote" in out
    assert re.search(r"^   \[5/5\] report       wrote runs/toy_straight/report\.h5", out, re.M)
    assert re.search(r"^-- run toy\n\[5/5\] report       wrote runs/toy/report\.h5", out, re.M)
    assert re.fullmatch(r"reports in reports/toy/ \(\d+\.\d s\)", out.splitlines()[-1])


def _arm(workdir):
    shutil.copy(REPO / "configs" / "icub_transport.yaml", workdir / "configs")


def test_a_refusal_suggests_the_user_s_own_config_and_overrides(workdir):
    _arm(workdir)
    result = lamic("fuse", "--config", "configs/icub_transport.yaml", "--set", "run.name=foo")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.count("--set run.name=foo") == 2
    assert ("run `lamic demos --config configs/icub_transport.yaml --set run.name=foo` or "
            "`lamic run --config configs/icub_transport.yaml --set run.name=foo` first") in result.stderr


def test_a_suggested_command_quotes_what_the_shell_would_split(workdir):
    result = lamic("evaluate", "--config", "configs/toy.yaml", "--set", "obstacle.position=[0.3, 0.01]")
    assert result.exit_code == 2
    assert "`lamic demos --config configs/toy.yaml --set 'obstacle.position=[0.3, 0.01]'`" in result.stderr


def test_the_fresh_stage_message_says_the_whole_command_that_reruns_it(workdir):
    assert lamic("run", "--config", "configs/toy.yaml", "--until", "demos", "--quiet", "--set", "run.name=mine").exit_code == 0
    again = lamic("demos", "--config", "configs/toy.yaml", "--set", "run.name=mine")
    assert again.stdout == "demos        fresh, nothing to do (`lamic demos --config configs/toy.yaml --set run.name=mine --force` reruns it)\n"


def test_quiet_turns_the_progress_bar_off_and_a_plain_run_leaves_it_on(workdir, monkeypatch):
    from pipeline import progress

    monkeypatch.setattr(progress, "enabled", True)  # restored afterwards
    # learn-hyper's bar (pipeline.progress.track) shows when progress.enabled; every stage run sets it
    assert lamic("run", "--config", "configs/toy.yaml", "--until", "demos", "--quiet").exit_code == 0
    assert progress.enabled is False
    assert lamic("demos", "--config", "configs/toy.yaml", "--force").exit_code == 0
    assert progress.enabled is True
