"""The commands' work below the CLI (pipeline.experiments: imports, export, baseline's seeds,
sweep_command, messages), called as plain functions, without typer. tests/test_clean.py and
tests/test_contracts_runner.py do the same for clean, completion, pipeline_run and status."""

from __future__ import annotations

import json
import shutil

import pytest

from pipeline.errors import LamicError
from pipeline.experiments import baseline, export, imports, messages, sweep_command
from pipeline.experiments.sweep import Variant
from tests.conftest import REPO


def test_one_line_escapes_what_is_unprintable_and_cuts_at_the_limit():
    assert messages.one_line("a\nb\tc") == "a\\nb\\tc"
    assert messages.one_line("x" * 20, 10) == "x" * 9 + "…"
    assert messages.one_line("x" * 10, 10) == "x" * 10
    assert len(messages.one_line("y" * (messages.MAX_ERROR + 5))) == messages.MAX_ERROR


def test_again_quotes_the_config_and_each_override_for_a_shell():
    assert messages.again("configs/toy.yaml", None) == "configs/toy.yaml"
    assert messages.again("my configs/t.yaml", ["run.name=a b", "x=1"]) == "'my configs/t.yaml' --set 'run.name=a b' --set x=1"


@pytest.mark.parametrize(("text", "seeds"), [("0-4", [0, 1, 2, 3, 4]), ("0,2,7", [0, 2, 7]), ("3, 0-1", [3, 0, 1])])
def test_seed_list_reads_ranges_and_lists(text, seeds):
    assert baseline.seed_list(text) == seeds


@pytest.mark.parametrize(("text", "message"), [
    ("a-b", "expected seeds such as 0-4 or 0,2,7"), ("1-", "expected seeds such as 0-4 or 0,2,7"),
    ("0", "expected 2 to 100 distinct seeds"), ("0,0", "seed 0 is given twice"), ("0-100", "expected 2 to 100 distinct seeds"),
])
def test_seed_list_refuses_what_is_no_seed_list(text, message):
    with pytest.raises(LamicError, match=rf"^--seeds {text!r}: {message}$"):
        baseline.seed_list(text)


def test_from_overrides_set_the_file_and_refuse_a_conflicting_set(tmp_path):
    arm, toy = REPO / "configs" / "icub_transport.yaml", REPO / "configs" / "toy.yaml"
    demos = tmp_path / "demos.csv"
    expected = ["demos.kind=file", f"demos.path={json.dumps(str(demos.resolve()))}"]
    assert imports.from_overrides(arm, demos, ["demos.dt=0.01"]) == expected
    with pytest.raises(LamicError, match=r"^--set 'demos.path=x' conflicts with --from .*demos.csv: --from sets demos.kind=file"):
        imports.from_overrides(arm, demos, ["demos.path=x"])
    assert imports.from_overrides(toy, demos, []) == expected  # the toy takes recorded 2-D demonstrations too (issue 25)


def test_drop_import_forgets_a_recorded_import_under_the_lock(tmp_path):
    shutil.copy(REPO / "configs" / "toy.yaml", tmp_path / "toy.yaml")
    assert imports.drop_import(tmp_path / "toy.yaml", [], tmp_path) is None
    assert not (tmp_path / "runs").exists()  # nothing to forget: nothing left behind either
    (tmp_path / "runs" / "toy").mkdir(parents=True)
    (tmp_path / "runs" / "toy" / imports.IMPORT).write_text(json.dumps({"overrides": ["demos.kind=toy"]}))
    (tmp_path / "runs" / "toy" / "demos.h5").write_bytes(b"x")
    paths = imports.drop_import(tmp_path / "toy.yaml", [], tmp_path)
    assert paths is not None and paths.runs == tmp_path / "runs" / "toy"
    assert not (paths.runs / imports.IMPORT).exists() and (paths.runs / "demos.h5").exists()


def test_export_run_refuses_a_run_or_artifact_that_is_not_there_and_writes_nothing(tmp_path):
    (tmp_path / "runs" / "toy").mkdir(parents=True)
    (tmp_path / "runs" / "toy" / "demos.h5").write_bytes(b"x")
    (tmp_path / "runs" / "toy" / "scan.h5").write_bytes(b"x")
    runs = tmp_path / "runs"
    with pytest.raises(LamicError, match=rf"^{runs / 'gone'}: no such run folder; runs/ holds toy$"):
        export.export_run("gone", "demos", tmp_path / "csv", tmp_path)
    with pytest.raises(LamicError, match=r"^run '\.\.': not a run name"):
        export.export_run("..", "demos", tmp_path / "csv", tmp_path)
    with pytest.raises(LamicError) as err:
        export.export_run("toy", "fit", tmp_path / "csv", tmp_path)
    assert str(err.value) == (f"{runs / 'toy' / 'gmm.h5'}: missing, so stage fit has no artifact in run toy to export; "
                              "its stages with one: demos, scan")  # in pipeline order
    assert not (tmp_path / "csv").exists()


def _variant(run: str = "v") -> Variant:
    return Variant("s", run, {}, 0, ())


def test_a_sweep_s_progress_line_says_what_a_variant_did_and_what_is_left():
    done = {"computed": ["demos", "fit"], "reused": ["fuse"], "fresh": [], "error": None, "seconds": 3.25}
    assert sweep_command.progress_line(_variant(), done, 3, 12, 125.4) == "[ 3/12] s/v: computed demos, fit; reused fuse (3.2 s, ETA 2 min 05 s)"
    fresh = {"computed": [], "reused": [], "fresh": ["demos"], "error": None, "seconds": 0.04}
    assert sweep_command.progress_line(_variant(), fresh, 12, 12, 0.0) == "[12/12] s/v: fresh, nothing to do (0.0 s)"
    failed = {"computed": [], "reused": [], "fresh": [], "error": "bad\nvalue " + "x" * 300, "seconds": 1.0}
    line = sweep_command.progress_line(_variant(), failed, 1, 2, 42.0)
    assert line.startswith("[1/2] s/v: FAILED: bad\\nvalue xxx") and line.endswith("… (1.0 s, ETA 42 s)") and "\n" not in line
    assert sweep_command.duration(59.6) == "1 min 00 s" and sweep_command.duration(7) == "7 s"


def test_a_sweep_is_a_file_or_options_never_both_nor_neither(tmp_path):
    config = REPO / "configs" / "toy.yaml"
    with pytest.raises(LamicError, match=r"^give a sweep file, or --config with --grid/--zip/--seeds, not both$"):
        sweep_command.plan_for(tmp_path / "s.yaml", None, [], [], "0-1", None, [], None)
    with pytest.raises(LamicError, match=r"^give a sweep file \(lamic sweep configs/sweeps/obstacles.yaml\), or --config"):
        sweep_command.plan_for(None, None, [], [], None, None, [], None)
    plan = sweep_command.plan_for(None, config, [], [], "0-1", None, ["run.name=mine"], "evaluate")
    assert (plan.name, plan.seeds, plan.sets, plan.until) == ("mine-sweep", (0, 1), ("run.name=mine",), "evaluate")
