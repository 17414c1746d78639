"""`lamic clean` removes only what holds lamic's own marks (issue 26, item 3), and a refused clean
leaves nothing behind, its locks included (item 9)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.errors import LamicError
from pipeline.experiments import clean, marks, runner
from pipeline.store import Data, write_artifact
from tests.conftest import lamic
from tests.test_house_export import everything


def provenance(folder):
    """runs/<run>/provenance.json as the runner writes it (its keys that mark it lamic's)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "provenance.json").write_text(json.dumps({"lamic": "0.x", "resolved": {}, "config": "c.yaml"}))


def users(root):
    """A user's folders under runs/ and reports/: files named like lamic's, but none of its marks."""
    mine = root / "runs" / "mine"
    mine.mkdir(parents=True)
    (mine / "notes.txt").write_text("my notes\n")
    (mine / "demos.h5").write_bytes(b"\x89HDF\r\n\x1a\n my own recording")  # HDF5, but not sealed by lamic
    (mine / "provenance.json").write_text('{"source": "my lab"}\n')
    (mine / ".lock").write_text("not a pid\n")
    (root / "reports" / "notes").mkdir(parents=True)
    (root / "reports" / "notes" / "metrics.json").write_text('{"accuracy": 1}\n')
    (root / "reports" / "notes" / "report.md").write_text("# my report\n")
    (root / "runs" / "empty").mkdir()


@pytest.fixture
def tree(workdir):
    """Two lamic runs (a provenance, a sealed artifact alone), a sweep, and a user's folders."""
    provenance(workdir / "runs" / "toy")
    (workdir / "reports" / "toy").mkdir(parents=True)
    write_artifact(workdir / "runs" / "sealed" / "demos.h5", stage="demos", config={}, inputs={}, seed=0,
                   datasets={"t": Data(np.array([0.0]), "s")}, run="sealed")
    provenance(workdir / "runs" / "sw" / "a")
    (workdir / "reports" / "sw").mkdir(parents=True)
    (workdir / "reports" / "sw" / "summary.csv").write_text("variant,run,seed,status,error\n")
    users(workdir)
    return workdir


def test_the_marks_are_lamic_s_files_by_content_not_name(tree):
    for name in ("toy", "sealed", "sw"):
        assert marks.lamic_folder(tree / "runs" / name), name
    assert marks.lamic_folder(tree / "reports" / "sw")  # its summary.csv
    for folder in ("runs/mine", "runs/empty", "reports/notes", "reports/toy"):
        assert not marks.lamic_folder(tree / folder), folder


def test_a_summary_as_lamic_writes_it_marks_a_sweeps_folder(workdir):
    """The mark read from the summary's writer itself, whose header cells are quoted."""
    from pipeline.experiments import summary

    summary.write(workdir, "sw", [{"name": "a", "run": "sw/a", "seed": 0, "error": "refused", "values": {"k": 1}}])
    assert marks.lamic_folder(workdir / "reports" / "sw")
    (workdir / "reports" / "sw" / "summary.csv").write_text("variants,run,seed\n")
    assert not marks.lamic_folder(workdir / "reports" / "sw")


def test_clean_all_keeps_a_user_s_folders_and_says_so(tree):
    before = everything(tree)
    result = lamic("clean", "--all")
    assert result.exit_code == 0, result.stderr
    assert result.stdout.splitlines() == [
        "removed runs/sealed/",
        "removed runs/sw/ and reports/sw/",
        "removed runs/toy/ and reports/toy/",  # reports/toy/ goes with its run
        "kept runs/empty/: it holds nothing lamic writes (" + marks.WHAT + ")",
        "kept runs/mine/: it holds nothing lamic writes (" + marks.WHAT + ")",
        "kept reports/notes/: it holds nothing lamic writes (" + marks.WHAT + ")",
    ]
    users_before = {k: v for k, v in before.items() if k.split("/")[1:2] in (["mine"], ["empty"], ["notes"])}
    assert everything(tree) == {"runs": "dir", "reports": "dir", **users_before}


@pytest.mark.parametrize("name", ["mine", "empty", "notes"])
def test_clean_of_a_user_s_folder_by_name_is_refused_in_one_line(tree, name):
    before = everything(tree)
    result = lamic("clean", "toy", name)
    assert result.exit_code == 2 and result.stdout == ""
    folder = "reports/notes" if name == "notes" else f"runs/{name}"
    assert result.stderr == (f"lamic: error: {folder}: holds nothing lamic writes ({marks.WHAT}), so it is no run "
                             f"folder of lamic's; remove it yourself (nothing was removed)\n")
    assert everything(tree) == before


def test_a_dry_run_says_what_it_would_keep(tree):
    before = everything(tree)
    lines = lamic("clean", "--all", "--dry-run").stdout.splitlines()
    assert "would remove runs/toy/ and reports/toy/" in lines and f"kept runs/mine/: it holds nothing lamic writes ({marks.WHAT})" in lines
    assert everything(tree) == before


# --------------------------------------------------------------------------------------------
# Item 9: a refused clean leaves nothing behind, the locks it created included.


def test_a_refused_clean_removes_the_locks_it_created(tree):
    """runs/toy/ has no lock: clean creates one to hold it, then finds runs/zz busy and is refused."""
    provenance(tree / "runs" / "zz")
    with runner.locked(runner.Paths(tree, "zz")):  # another open file description: flock conflicts
        before = everything(tree)
        result = lamic("clean", "toy", "zz")
    assert result.exit_code == 2 and result.stderr.startswith("lamic: error: runs/zz: in use by lamic process ")
    assert result.stderr.count("\n") == 1
    assert not (tree / "runs" / "toy" / ".lock").exists()
    after = everything(tree)
    del after["runs/zz/.lock"], before["runs/zz/.lock"]  # the holder's own, which it removes as it ends
    assert after == before


def test_a_refused_clean_of_a_busy_sweep_leaves_no_lock_in_its_folder(tree):
    provenance(tree / "runs" / "sw" / "b")
    with runner.locked(runner.Paths(tree, "sw/b")):
        before = everything(tree)
        with pytest.raises(LamicError, match=r"sw/b: in use by lamic process \d+; wait for it to finish \(nothing was removed\)$"):
            clean.clean(["sw"], False, dry_run=False, say=print, root=tree)
        assert everything(tree) == before  # no runs/sw/.lock
    assert not (tree / "runs" / "sw" / ".lock").exists()


def test_a_clean_that_goes_through_removes_the_locks_with_the_runs(tree):
    assert lamic("clean", "toy", "sw").exit_code == 0
    assert not (tree / "runs" / "toy").exists() and not (tree / "runs" / "sw").exists()
