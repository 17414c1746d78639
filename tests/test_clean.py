"""Housekeeping (issue 15, item 6): a refused command leaves nothing behind, and `lamic clean`
removes runs and their reports, never reports/baseline/, and never a run in use."""

from __future__ import annotations

import shutil

import pytest

from pipeline.errors import LamicError
from pipeline.experiments import clean, completion, runner
from pipeline.names import RULE
from tests.conftest import REPO, lamic, tree_hashes


@pytest.fixture
def arm(workdir):
    shutil.copy(REPO / "configs" / "icub_transport.yaml", workdir / "configs")
    return workdir


def test_a_refused_command_leaves_no_run_or_report_folder(arm):
    result = lamic("fuse", "--config", "configs/icub_transport.yaml", "--set", "run.name=empty")
    assert result.exit_code == 2 and "needs demos, which is missing" in result.stderr
    assert not (arm / "runs" / "empty").exists()
    assert not (arm / "reports" / "empty").exists()


@pytest.mark.parametrize("name", ["empty", "sweep/variant"])
def test_a_refused_command_in_a_fresh_folder_leaves_it_as_it_was(arm, name):
    shutil.rmtree(arm / "runs", ignore_errors=True)
    shutil.rmtree(arm / "reports", ignore_errors=True)
    before = sorted(p.relative_to(arm) for p in arm.rglob("*"))
    result = lamic("fuse", "--config", "configs/icub_transport.yaml", "--set", f"run.name={name}")
    assert result.exit_code == 2
    assert sorted(p.relative_to(arm) for p in arm.rglob("*")) == before  # no runs/ or reports/ either


def _runs(root, *names):
    """Run folders as lamic leaves them: an artifact, a lock, a report file."""
    for name in names:
        (root / "runs" / name).mkdir(parents=True)
        (root / "runs" / name / "demos.h5").write_bytes(b"x")
        (root / "runs" / name / ".lock").write_text("")
        (root / "reports" / name).mkdir(parents=True)
        (root / "reports" / name / "report.md").write_text("r\n")


@pytest.fixture
def several(workdir):
    _runs(workdir, "toy", "toy-seed1", "other")
    (workdir / "reports" / "baseline").mkdir()
    (workdir / "reports" / "baseline" / "toy.json").write_text("{}\n")
    (workdir / "reports" / "sensitivity.md").write_text("s\n")
    _orphan(workdir)
    return workdir


def _orphan(root):
    """A report folder whose run folder is gone, holding lamic's metrics.json (its mark)."""
    (root / "reports" / "orphan").mkdir(parents=True)
    (root / "reports" / "orphan" / "metrics.json").write_text('{"metrics": {}, "verdicts": []}\n')


def test_clean_removes_a_run_and_its_reports_only(several):
    result = lamic("clean", "toy")
    assert result.exit_code == 0, result.stderr
    assert result.stdout == "removed runs/toy/ and reports/toy/\n"
    assert not (several / "runs" / "toy").exists() and not (several / "reports" / "toy").exists()
    assert (several / "runs" / "toy-seed1").is_dir() and (several / "reports" / "other").is_dir()


def test_dry_run_says_what_would_go_and_removes_nothing(several):
    before = tree_hashes(several)
    result = lamic("clean", "--all", "--dry-run")
    assert result.exit_code == 0, result.stderr
    assert result.stdout.splitlines() == [
        "would remove reports/orphan/",
        "would remove runs/other/ and reports/other/",
        "would remove runs/toy/ and reports/toy/",
        "would remove runs/toy-seed1/ and reports/toy-seed1/",
        "kept reports/baseline/ (the committed CI baselines)",
    ]
    assert tree_hashes(several) == before


def test_clean_all_keeps_the_committed_baselines_and_plain_files(several):
    result = lamic("clean", "--all")
    assert result.exit_code == 0, result.stderr
    assert sorted(p.name for p in (several / "runs").iterdir()) == []
    assert sorted(p.name for p in (several / "reports").iterdir()) == ["baseline", "sensitivity.md"]
    assert (several / "reports" / "baseline" / "toy.json").read_text() == "{}\n"
    again = lamic("clean", "--all")
    assert again.stdout == "nothing to clean: runs/ and reports/ hold no runs\nkept reports/baseline/ (the committed CI baselines)\n"


def test_clean_refuses_a_run_another_process_holds_and_then_removes_nothing(several):
    before = tree_hashes(several)
    with runner.locked(runner.Paths(several, "toy-seed1")):  # another open file description: flock conflicts
        result = lamic("clean", "toy", "toy-seed1")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.startswith("lamic: error: runs/toy-seed1: in use by lamic process ")
    assert result.stderr.endswith("; wait for it to finish (nothing was removed)\n")
    after = tree_hashes(several)
    assert after.keys() == before.keys()  # the holder wrote its pid in its lock; nothing else changed
    assert {k: v for k, v in after.items() if not k.endswith(".lock")} == {k: v for k, v in before.items() if not k.endswith(".lock")}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["../x"], f"lamic: error: run '../x': not a run name ({RULE}); runs/ holds other, toy, toy-seed1\n"),
        (["runs/toy"], "lamic: error: run runs/toy: neither runs/runs/toy nor reports/runs/toy exists"),
        (["a/b/c"], "lamic: error: run 'a/b/c': not a run name"),
        ([".."], "lamic: error: run '..': not a run name"),
        (["missing"], "lamic: error: run missing: neither runs/missing nor reports/missing exists; runs/ holds other, toy, toy-seed1\n"),
        (["baseline"], "lamic: error: reports/baseline: the committed CI baselines (`make baseline`), which lamic clean never removes\n"),
        ([], "lamic: error: name the runs to remove (lamic clean RUN...) or give --all; runs/ holds other, toy, toy-seed1\n"),
        (["toy", "--all"], "lamic: error: name the runs to remove (lamic clean RUN...) or give --all, not both\n"),
    ],
)
def test_clean_refuses_what_is_no_run_with_one_line(several, args, message):
    before = tree_hashes(several)
    result = lamic("clean", *args)
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.startswith(message) and result.stderr.count("\n") == 1
    assert tree_hashes(several) == before


def test_clean_refuses_a_symbolic_link_in_place_of_a_run(several, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    (elsewhere / "keep.txt").write_text("k\n")
    (several / "runs" / "linked").symlink_to(elsewhere, target_is_directory=True)
    result = lamic("clean", "linked")
    assert result.exit_code == 2 and "runs/linked: a symbolic link, not a run folder lamic made" in result.stderr
    assert (elsewhere / "keep.txt").exists()
    assert "linked" not in lamic("clean", "--all", "--dry-run").stdout  # --all passes it by, too


def test_make_clean_uses_lamic_clean():
    text = (REPO / "Makefile").read_text()
    recipe = text.split("\nclean:\n", 1)[1].split("\n\n", 1)[0]
    assert "$(LAMIC) clean --all" in recipe


# --------------------------------------------------------------------------------------------
# The same, without typer: pipeline.experiments.clean and .completion on a tree of their own.


def test_the_plan_names_each_run_s_folders_and_never_the_baselines(tmp_path):
    _runs(tmp_path, "toy", "sweep/a")
    (tmp_path / "reports" / "baseline").mkdir()
    _orphan(tmp_path)
    runs, reports = tmp_path / "runs", tmp_path / "reports"
    before = tree_hashes(tmp_path)
    assert clean.targets(["toy", "toy"], False, tmp_path) == {"toy": [runs / "toy", reports / "toy"]}
    assert clean.targets([], True, tmp_path) == {
        "orphan": [reports / "orphan"], "sweep": [runs / "sweep", reports / "sweep"], "toy": [runs / "toy", reports / "toy"],
    }
    with pytest.raises(LamicError, match=rf"^{reports / 'baseline'}: the committed CI baselines"):
        clean.targets(["baseline"], False, tmp_path)
    with pytest.raises(LamicError, match=r"^run '\.\./x': not a run name .*; runs/ holds sweep/a, toy$"):
        clean.targets(["../x"], False, tmp_path)
    with pytest.raises(LamicError, match=rf"^run gone: neither {runs / 'gone'} nor {reports / 'gone'} exists"):
        clean.targets(["gone"], False, tmp_path)
    assert tree_hashes(tmp_path) == before  # a plan removes nothing


def test_clean_says_each_run_as_it_goes_and_a_dry_run_removes_nothing(tmp_path):
    _runs(tmp_path, "toy", "other")
    (tmp_path / "reports" / "baseline").mkdir()
    lines: list[str] = []
    before = tree_hashes(tmp_path)
    clean.clean([], True, dry_run=True, say=lines.append, root=tmp_path)
    assert tree_hashes(tmp_path) == before
    assert lines == [
        f"would remove {tmp_path}/runs/other/ and {tmp_path}/reports/other/",
        f"would remove {tmp_path}/runs/toy/ and {tmp_path}/reports/toy/",
        f"kept {tmp_path}/reports/baseline/ (the committed CI baselines)",
    ]
    lines.clear()
    clean.clean(["toy"], False, dry_run=False, say=lines.append, root=tmp_path)
    assert lines == [f"removed {tmp_path}/runs/toy/ and {tmp_path}/reports/toy/"]
    assert not (tmp_path / "runs" / "toy").exists() and (tmp_path / "runs" / "other" / "demos.h5").exists()


def test_clean_refuses_a_sweep_whose_variant_is_in_use(tmp_path):
    _runs(tmp_path, "sweep/a", "sweep/b")
    lines: list[str] = []
    with runner.locked(runner.Paths(tmp_path, "sweep/b")):
        with pytest.raises(LamicError, match=r"sweep/b: in use by lamic process \d+; wait for it to finish \(nothing was removed\)$"):
            clean.clean(["sweep"], False, dry_run=False, say=lines.append, root=tmp_path)
    assert lines == [] and (tmp_path / "runs" / "sweep" / "a" / "demos.h5").exists()


def test_run_name_completion_lists_runs_and_variants_but_not_the_baselines(tmp_path):
    _runs(tmp_path, "toy", "toy-seed1", "sweep/a")
    (tmp_path / "reports" / "baseline").mkdir()
    (tmp_path / "reports" / "baseline" / "toy.json").write_text("{}\n")
    (tmp_path / "reports" / "only-report").mkdir()
    (tmp_path / "reports" / "only-report" / "report.md").write_text("r\n")
    assert completion.complete("", tmp_path) == ["only-report", "sweep/a", "toy", "toy-seed1"]
    assert completion.complete("toy-", tmp_path) == ["toy-seed1"]
    assert completion.checked("sweep/a", tmp_path) == "sweep/a"
    with pytest.raises(LamicError, match=r"^run 'a/b/c': not a run name .*; runs/ holds sweep/a, toy, toy-seed1$"):
        completion.checked("a/b/c", tmp_path)
    assert completion.held([f"r{k}" for k in range(14)], "runs/") == "runs/ holds " + ", ".join(f"r{k}" for k in range(12)) + " and 2 more"
    assert completion.held([], "runs/") == "runs/ holds no runs"
