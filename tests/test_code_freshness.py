"""Freshness sees code (issue 15): a stage is stale once the code it runs changes, and only then.

The code is an edited copy of the pipeline package; pipeline.codehash.ROOT is pointed at it, so
freshness is judged against the copy while the tests run the installed code.
"""

from __future__ import annotations

import shutil

import pytest
from conftest import REPO, lamic

from pipeline import codehash
from pipeline.experiments import runner
from pipeline.config import load_config
from pipeline.stages import PIPELINES

TOY_STAGES = [s.name for s in PIPELINES["toy"]]


@pytest.fixture(scope="module")
def toy_run(toy_done):
    return toy_done


@pytest.fixture
def code(tmp_path, monkeypatch):
    """A copy of the pipeline package that freshness reads as the code; returns its package folder."""
    shutil.copytree(REPO / "pipeline", tmp_path / "pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(codehash, "ROOT", tmp_path)
    return tmp_path / "pipeline"


def states(root) -> dict[str, runner.Status]:
    config = load_config(root / "configs" / "toy.yaml")
    return runner.statuses(config, runner.Paths(root, config.run.name))


def stale(root) -> list[str]:
    return [name for name, s in states(root).items() if not s.fresh]


def test_an_untouched_copy_of_the_code_leaves_every_stage_fresh(toy_run, code):
    assert stale(toy_run) == []


def test_a_behavioural_edit_to_the_fields_marks_train_cdmp_and_what_follows_stale(toy_run, code):
    fields = code / "core" / "fields.py"
    text = fields.read_text()
    fields.write_text(text.replace("return ", "return 0.0 + ", 1))
    got = states(toy_run)
    assert [n for n, s in got.items() if not s.fresh] == TOY_STAGES[TOY_STAGES.index("train-cdmp"):]
    assert got["train-cdmp"].reason == "code changed: pipeline/core/fields.py"
    assert got["evaluate"].reason == "upstream train-cdmp is stale"


def test_comments_docstrings_and_layout_change_nothing(toy_run, code):
    for rel in ("core/fields.py", "core/dmp.py", "stages/toy/report.py", "config/__init__.py"):
        path = code / rel
        text = path.read_text().replace("\ndef ", "\n# a comment added by the test\n\n\ndef ")
        path.write_text(text.replace('"""', '"""Reworded. ', 1) + "\n\n# a trailing comment\n")
    assert stale(toy_run) == []


def test_an_edit_to_report_code_marks_only_the_report_stale(toy_run, code):
    toy = code / "report" / "toy.py"
    toy.write_text(toy.read_text() + "\nLEGEND_FONT = 7\n")
    got = states(toy_run)
    assert [n for n, s in got.items() if not s.fresh] == ["report"]
    assert got["report"].reason == "code changed: pipeline/report/toy.py"


def test_status_names_the_changed_module(toy_run, code, monkeypatch):
    fields = code / "core" / "fields.py"
    fields.write_text(fields.read_text() + "\nCUTOFF_SCALE = 2.0\n")
    monkeypatch.chdir(toy_run)
    result = lamic("status", "--config", "configs/toy.yaml")
    assert result.exit_code == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.startswith("train-cdmp"))
    assert line.split()[1] == "stale"
    assert line.endswith("code changed: pipeline/core/fields.py")


def test_each_arm_stage_runs_the_code_it_imports():
    code = {stage.name: set(codehash.stage_code(stage.module)) for stage in PIPELINES["arm"]}
    assert "pipeline/core/fields.py" in code["train-cdmp"] & code["learn-hyper"]
    assert "pipeline/core/rollout_kernel.py" in code["learn-hyper"]  # imported inside a function
    assert "pipeline/core/gmm.py" in code["fit"] & code["fuse"]
    assert "pipeline/core/fields.py" not in code["fit"] | code["demos"]
    only_report = {f for f in code["report"] if f.startswith("pipeline/report/")} - {"pipeline/report/__init__.py"}
    assert only_report and not any(only_report & files for name, files in code.items() if name != "report")
    # a module imported only for type checking is not run
    assert all("pipeline/config/__init__.py" in files for files in code.values())


def test_the_hash_is_over_the_parsed_code(tmp_path):
    (tmp_path / "pipeline" / "stages").mkdir(parents=True)
    for init in ("pipeline/__init__.py", "pipeline/stages/__init__.py"):
        (tmp_path / init).write_text("")
    stage = tmp_path / "pipeline" / "stages" / "s.py"
    stage.write_text('"""Doc."""\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pipeline import hidden\nX = 1\n')
    (tmp_path / "pipeline" / "hidden.py").write_text("Y = 2\n")
    first = codehash.stage_code("s", tmp_path)
    assert "pipeline/hidden.py" not in first
    stage.write_text('"""Another doc."""\n# note\nfrom typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from pipeline import hidden\nX = (1)\n')
    assert codehash.stage_code("s", tmp_path) == first
    stage.write_text('"""Doc."""\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pipeline import hidden\nX = 2\n')
    assert codehash.changed(first, codehash.stage_code("s", tmp_path)) == ["pipeline/stages/s.py"]
