"""`lamic export --csv DIR` touches nothing of the user's (issue 26, item 3): a DIR that holds
anything lamic export did not write is refused, --force or not; --force replaces only an earlier
export, recognised by its index.csv and README.txt; a DIR inside runs/ or reports/ is refused,
also through a symbolic link. Every refusal is one line, exit 2, and leaves every file as it was."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from pipeline.store import Data, write_artifact
from tests.conftest import lamic

DATASETS = {"t": Data(np.array([0.0, 0.5]), "s"), "rollouts/fajen/x": Data(np.arange(4.0).reshape(2, 2), "m")}


@pytest.fixture
def run(workdir):
    """runs/mine/cdmp.h5, a small train-cdmp artifact."""
    write_artifact(workdir / "runs" / "mine" / "cdmp.h5", stage="train-cdmp", config={"train_cdmp": {"kp": 1.0}},
                   inputs={}, seed=0, datasets=DATASETS, run="mine")
    return workdir


def everything(root) -> dict[str, str]:
    """Every path under ``root`` (but configs/): a file by its sha256, a folder or link by its kind."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = str(path.relative_to(root))
        if rel.startswith("configs"):
            continue
        out[rel] = "link" if path.is_symlink() else "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def refused(root, *args) -> str:
    """Run an export that must be refused: one line, exit 2, nothing created or changed; its line."""
    before = everything(root)
    result = lamic("export", "mine", "train-cdmp", *args)
    assert result.exit_code == 2 and result.stdout == "", result.stdout
    assert result.stderr.startswith("lamic: error: ") and result.stderr.count("\n") == 1, result.stderr
    assert everything(root) == before
    return result.stderr


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_a_folder_of_the_user_s_is_refused_and_left_as_it_was(run, force):
    mine = run / "mine"
    mine.mkdir()
    (mine / "README.txt").write_text("my notes\n")
    (mine / "index.csv").write_text("file,dataset,shape,dtype,unit,value\n")  # lamic's header, not lamic's README
    (mine / "t.csv").write_text("my data\n")
    line = refused(run, "--csv", "mine", *force)
    assert line == ("lamic: error: --csv mine: holds what lamic export did not write (README.txt, index.csv, t.csv); "
                    "give a new or empty folder (nothing was written)\n")


def test_an_earlier_export_needs_force_and_force_replaces_it_whole(run):
    assert lamic("export", "mine", "train-cdmp", "--csv", "out").exit_code == 0
    line = refused(run, "--csv", "out")
    assert "--csv out: holds an earlier lamic export; give --force to replace it" in line
    # the artifact changes (one dataset fewer): --force writes the new export and removes the old file it no longer writes
    write_artifact(run / "runs" / "mine" / "cdmp.h5", stage="train-cdmp", config={"train_cdmp": {"kp": 2.0}},
                   inputs={}, seed=0, datasets={"t": Data(np.array([7.0]), "s")}, run="mine")
    result = lamic("export", "mine", "train-cdmp", "--csv", "out", "--force")
    assert result.exit_code == 0, result.stderr
    assert sorted(p.name for p in (run / "out").iterdir()) == ["README.txt", "index.csv", "t.csv"]
    assert (run / "out" / "t.csv").read_text() == "t [s]\n7.0\n"
    assert lamic("export", "mine", "train-cdmp", "--csv", "out", "--force").exit_code == 0  # and again


@pytest.mark.parametrize("extra", ["notes.txt", "sub/", "link"])
def test_an_earlier_export_with_anything_else_in_it_is_refused_even_with_force(run, extra):
    assert lamic("export", "mine", "train-cdmp", "--csv", "out").exit_code == 0
    if extra == "sub/":
        (run / "out" / "sub").mkdir()
    elif extra == "link":
        (run / "out" / "link").symlink_to(run / "runs" / "mine" / "cdmp.h5")
    else:
        (run / "out" / extra).write_text("mine\n")
    line = refused(run, "--csv", "out", "--force")
    assert f"holds what lamic export did not write ({extra.rstrip('/')})" in line


def test_a_listed_name_that_is_a_folder_is_no_export_of_lamic_s(run):
    assert lamic("export", "mine", "train-cdmp", "--csv", "out").exit_code == 0
    (run / "out" / "t.csv").unlink()
    (run / "out" / "t.csv").mkdir()  # listed in the index, but not a file lamic wrote
    assert "(t.csv)" in refused(run, "--csv", "out", "--force")


@pytest.mark.parametrize("where", ["runs", "runs/mine/csv", "reports", "reports/mine", "link-to-runs/x", "runs/../runs/y"])
def test_a_folder_inside_runs_or_reports_is_refused(run, where):
    (run / "reports").mkdir(exist_ok=True)
    (run / "link-to-runs").symlink_to(run / "runs", target_is_directory=True)
    line = refused(run, "--csv", where, "--force")
    assert line.startswith(f"lamic: error: --csv {where}: inside ")
    assert "where lamic keeps its runs and reports; export to a folder of your own (nothing was written)" in line


def test_an_empty_or_new_folder_is_written(run):
    (run / "empty").mkdir()
    assert lamic("export", "mine", "train-cdmp", "--csv", "empty").exit_code == 0
    assert lamic("export", "mine", "train-cdmp", "--csv", "deep/new/out").exit_code == 0
    assert sorted(p.name for p in (run / "deep" / "new" / "out").iterdir()) == [
        "README.txt", "index.csv", "rollouts.fajen.x.csv", "t.csv"]


def test_a_file_in_place_of_the_folder_is_refused(run):
    (run / "out").write_text("a file\n")
    assert "--csv out: not a folder" in refused(run, "--csv", "out")
