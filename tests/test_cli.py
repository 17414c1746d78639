"""The command line: exit codes, one-line errors, freshness and what `status` says."""

from __future__ import annotations

import os
import subprocess

import h5py
import pytest

from tests.conftest import LAMIC, lamic, toy_copy, tree_hashes

CONFIG = "configs/toy.yaml"


@pytest.fixture
def done(workdir, toy_done):
    """A working directory where the toy pipeline has run once (a copy of the session's run)."""
    return toy_copy(toy_done, workdir)


def states(*extra: str) -> dict[str, str]:
    result = lamic("status", "--config", CONFIG, *extra)
    assert result.exit_code == 0, result.stderr
    return {line.split()[0]: line.split(None, 2)[1:] for line in result.stdout.splitlines()}


def test_help_says_what_each_command_reads_and_writes():
    result = lamic("--help")
    assert result.exit_code == 0
    for name in ("demos", "train-cdmp", "evaluate", "report", "run", "status"):
        assert name in result.stdout
    stage_help = lamic("train-cdmp", "--help").stdout
    assert "Reads demos.h5" in stage_help and "cdmp.h5" in stage_help and "--set" in stage_help


def test_every_stage_is_fresh_right_after_a_run_and_a_second_run_does_nothing(done):
    assert {k: v[0] for k, v in states().items()} == dict.fromkeys(("demos", "train-cdmp", "evaluate", "scan", "report"), "fresh")
    before = tree_hashes(done)
    second = lamic("run", "--config", CONFIG)
    # the toy's five stages and its companion set-up's five (report.setups)
    assert second.exit_code == 0 and second.stdout.count("fresh, skipped") == 10
    assert tree_hashes(done) == before


def test_editing_the_fajen_gamma_marks_train_cdmp_and_everything_downstream_stale(done):
    config = done / CONFIG
    config.write_text(config.read_text().replace("gamma: 2000.0", "gamma: 1500.0"))
    got = states()
    assert got["demos"] == ["fresh"]
    assert got["train-cdmp"][0] == "stale"
    assert "train_cdmp.fields.fajen.gamma (2000.0 -> 1500.0)" in got["train-cdmp"][1]
    assert got["evaluate"] == ["stale", "upstream train-cdmp is stale"]
    assert got["report"][0] == "stale"
    rerun = lamic("run", "--config", CONFIG)
    assert rerun.exit_code == 0
    assert "demos        fresh, skipped" in rerun.stdout and "train-cdmp   wrote" in rerun.stdout
    assert all(v == ["fresh"] for v in states().values())


def test_comments_key_order_and_touch_mark_nothing(done):
    config = done / CONFIG
    text = config.read_text()
    report_block = "report:\n  dpi: 120\n  setups: [toy_straight.yaml]\n"
    assert report_block in text
    edited = report_block + "\n# a comment\n" + text.replace(report_block, "").replace("  seed: 0 ", "  seed:    0 ")
    config.write_text(edited)
    for path in (done / "runs" / "toy").iterdir():
        os.utime(path)
    assert all(v == ["fresh"] for v in states().values())


def test_a_changed_input_artifact_marks_its_consumers_stale(done):
    with h5py.File(done / "runs" / "toy" / "cdmp.h5", "r+") as f:
        f["rollouts/fajen/x"][5, 1] += 0.01
    got = states()
    assert got["train-cdmp"] == ["stale", "cdmp.h5 was modified after it was written"]
    assert got["evaluate"] == ["stale", "upstream train-cdmp is stale"]
    # An input replaced by a different valid artifact: the consumer sees the new content hash.
    config = done / CONFIG
    config.write_text(config.read_text().replace("kp: 400.0", "kp: 300.0"))
    assert lamic("train-cdmp", "--config", CONFIG, "--quiet").exit_code == 0
    assert states()["evaluate"] == ["stale", "input cdmp.h5 changed since this stage ran"]


def test_an_edited_report_file_marks_the_report_stale(done):
    (done / "reports" / "toy" / "table1.md").write_text("edited\n")
    assert states()["report"][0] == "stale"
    assert lamic("report", "--config", CONFIG, "--quiet").exit_code == 0
    assert "(a) the Procrustes distance prefers Fajen" in (done / "reports" / "toy" / "table1.md").read_text()


def test_a_stage_whose_input_is_stale_says_which_stage_to_run_first(done):
    result = lamic("evaluate", "--config", CONFIG, "--set", "train_cdmp.kp=300")
    assert result.exit_code == 2
    assert "needs train-cdmp, which is stale" in result.stderr and "lamic train-cdmp" in result.stderr


def test_a_fresh_stage_is_skipped_unless_forced(done):
    assert "nothing to do" in lamic("train-cdmp", "--config", CONFIG).stdout
    forced = lamic("train-cdmp", "--config", CONFIG, "--force")
    assert forced.exit_code == 0 and "wrote runs/toy/cdmp.h5" in forced.stdout


@pytest.mark.parametrize(
    "args",
    [
        ["--set", "train_cdmp.dt=-1"],
        ["--set", "train_cdmp.fields.fajen.beta=0"],
        ["--set", "train_cdmp.unknown=1"],
        ["--set", "run.name=a/b/c"],
        ["--set", "demos.duration=abc"],
    ],
)
def test_a_bad_config_exits_2_with_one_line_and_leaves_every_artifact_untouched(done, args):
    before = tree_hashes(done)
    for command in ("run", "train-cdmp", "status"):
        result = lamic(command, "--config", CONFIG, *args)
        assert result.exit_code == 2
        assert result.stdout == ""
        assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith(f"lamic: error: {CONFIG}: ")
    assert tree_hashes(done) == before


def test_a_diverging_integration_is_an_error_and_writes_nothing(done):
    before = tree_hashes(done)
    result = lamic("run", "--config", CONFIG, "--set", "train_cdmp.dt=0.02", "--set", "train_cdmp.kp=40000")
    assert result.exit_code == 2
    assert "train-cdmp: the none rollout diverged at step" in result.stderr and "kp=40000" in result.stderr
    assert tree_hashes(done) == before


def test_the_console_entry_point_prints_no_traceback(workdir):
    proc = subprocess.run(
        [*LAMIC, "run", "--config", "configs/missing.yaml"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert proc.stderr == "lamic: error: configs/missing.yaml: config file not found\n"


def test_an_artifact_of_another_lamic_version_is_stale(done):
    with h5py.File(done / "runs" / "toy" / "demos.h5", "r+") as f:
        f.attrs["lamic_version"] = "0.0.1"
    got = states()
    assert got["demos"][0] == "stale" and "written by lamic 0.0.1" in got["demos"][1]
    assert got["train-cdmp"] == ["stale", "upstream demos is stale"]
