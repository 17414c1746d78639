"""A run's name is never a sweep's, nor the reverse (issue 26, item 3): a plain run named like a
sweep (runs/sw/ holds variants, or reports/sw/ a summary) is refused before anything is written,
a variant or sweep named like a plain run likewise; `lamic runs` and `show sw/<variant>` see the
sweep as before."""

from __future__ import annotations

import os
import shutil

import pytest

from pipeline import names
from pipeline.errors import LamicError
from pipeline.experiments import sweep
from tests.conftest import REPO, TOY_CONFIGS, lamic
from tests.test_house_export import everything

TOY = ["-c", "configs/toy.yaml", "--set", "report.setups=[]"]


def refused(root, *args) -> str:
    """A command that must be refused: one line, exit 2, nothing under root created or changed."""
    before = everything(root)
    result = lamic(*args)
    assert result.exit_code == 2 and result.stdout == "", result.stdout + result.stderr
    assert result.stderr.startswith("lamic: error: ") and result.stderr.count("\n") == 1, result.stderr
    assert everything(root) == before
    return result.stderr


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The toy's demos stage run as sweep sw's variant v1 and as plain run plain (built once)."""
    root = tmp_path_factory.mktemp("names")
    (root / "configs").mkdir()
    for name in TOY_CONFIGS:
        shutil.copy(REPO / "configs" / name, root / "configs" / name)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        for run in ("sw/v1", "plain"):
            result = lamic("demos", *TOY, "--set", f"run.name={run}")
            assert result.exit_code == 0, result.stderr
    finally:
        os.chdir(cwd)
    return root


@pytest.fixture
def tree(built, tmp_path, monkeypatch):
    """A copy of ``built`` to work in."""
    shutil.copytree(built, tmp_path / "w", symlinks=True)
    monkeypatch.chdir(tmp_path / "w")
    return tmp_path / "w"


@pytest.mark.parametrize("command", [["run"], ["run", "--until", "demos"], ["demos"], ["demos", "--no-import"], ["train-cdmp"]])
def test_a_run_named_like_a_sweep_is_refused_before_anything_is_written(tree, command):
    line = refused(tree, *command, *TOY, "--set", "run.name=sw")
    assert line == ("lamic: error: runs/sw: the folder of sweep sw (its variants sw/v1); a run cannot take a sweep's "
                    "name: give run.name another name (nothing was written)\n")


def test_a_sweep_summary_alone_marks_a_sweep_s_folder(tree):
    shutil.rmtree(tree / "runs" / "sw")
    shutil.rmtree(tree / "reports" / "sw" / "v1")
    (tree / "reports" / "sw" / "summary.csv").write_text("variant,run,seed,status,error\n")
    line = refused(tree, "run", *TOY, "--set", "run.name=sw")
    assert line.startswith("lamic: error: reports/sw: the folder of sweep sw (its summary.csv); a run cannot take")


def test_a_variant_inside_a_plain_run_is_refused(tree):
    line = refused(tree, "run", *TOY, "--set", "run.name=plain/v")
    assert line == ("lamic: error: runs/plain: the folder of run plain; a sweep cannot take a run's name: give the sweep "
                    "another name (name: in the sweep file, or --name) (nothing was written)\n")


def test_a_sweep_named_like_a_plain_run_is_refused_before_its_cluster(tree):
    before = everything(tree)
    with pytest.raises(LamicError, match=r"^runs/plain: the folder of run plain; a sweep cannot take a run's name"):
        sweep._refuse_run_folder(tree.resolve(), "plain")
    sweep._refuse_run_folder(tree.resolve(), "sw")  # a sweep's own folder: its rerun goes on
    sweep._refuse_run_folder(tree.resolve(), "new")
    for extra in (["--quiet"], [], ["--dry-run"]):  # no first line before the refusal, and the dry run refuses too
        line = refused(tree, "sweep", *TOY, "--name", "plain", "--seeds", "0,1", *extra)
        assert line.startswith("lamic: error: runs/plain: the folder of run plain; a sweep cannot take a run's name")
    assert everything(tree) == before


def test_runs_and_show_see_the_sweep_s_variant_after_the_refusal(tree):
    refused(tree, "run", *TOY, "--set", "run.name=sw")
    listed = lamic("runs", "--csv")
    assert listed.exit_code == 0, listed.stderr
    rows = [line.split(",", 1)[0] for line in listed.stdout.splitlines()[1:]]
    assert rows == ["plain", "sw/v1"]
    shown = lamic("show", "sw/v1")
    assert shown.exit_code == 0 and shown.stdout.startswith("run sw/v1\n"), shown.stderr
    assert "demos" in shown.stdout and "fresh" in shown.stdout


def test_the_rule_on_folders(tmp_path):
    (tmp_path / "runs" / "sw" / "a").mkdir(parents=True)
    assert names.conflict(tmp_path, "sw") is None  # an empty variant folder holds no run
    (tmp_path / "runs" / "sw" / "a" / "provenance.json").write_text("{}")
    assert names.conflict(tmp_path, "sw").startswith(f"{tmp_path}/runs/sw: the folder of sweep sw (its variants sw/a)")
    assert names.conflict(tmp_path, "sw/b") is None  # another variant of the sweep
    (tmp_path / "runs" / "solo").mkdir()
    (tmp_path / "runs" / "solo" / "notes.txt").write_text("a user's file makes no run\n")
    assert names.conflict(tmp_path, "solo/v") is None and names.run_names(tmp_path / "runs") == ["sw/a"]
    (tmp_path / "runs" / "solo" / "demos.h5").write_bytes(b"x")
    assert names.conflict(tmp_path, "solo/v").startswith(f"{tmp_path}/runs/solo: the folder of run solo")
    assert names.conflict(tmp_path, "solo") is None
    # a tree from before the rule, holding both, lists both
    (tmp_path / "runs" / "solo" / "v").mkdir()
    (tmp_path / "runs" / "solo" / "v" / "demos.h5").write_bytes(b"x")
    assert names.run_names(tmp_path / "runs") == ["solo", "solo/v", "sw/a"]
