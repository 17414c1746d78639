"""Interruption and concurrency: every stage of both pipelines is killed half-way through writing its
artifact, by SIGINT and by SIGKILL. Nothing half-written is accepted, the next `lamic run` redoes
the stage, and the run ends with the metrics of an uninterrupted one.

Publication and resources: a stage held at the start of its commit (its artifact and every report
file written as temp files, none published) and interrupted or killed leaves every file as it
was; a refused artifact publishes none of its report files; a write the disk refuses (ENOSPC,
EDQUOT, EFBIG, also under a real `ulimit -f`) is one line, exit 2, with no temp file left."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from pipeline.store import HOLD_AT_ENV, HOLD_ENV, TMP_MARK
from tests.conftest import LAMIC, SMALL, lamic, tree_hashes, wait_for

TOY = "configs/toy.yaml"
ICUB = "configs/icub_transport.yaml"
TOY_STAGES = {"demos": "demos.h5", "train-cdmp": "cdmp.h5", "evaluate": "metrics.h5", "report": "report.h5"}
ARM_STAGES = {
    "demos": "demos.h5", "fit": "gmm.h5", "fuse": "fused.h5", "train-cdmp": "cdmp.h5",
    "learn-hyper": "crkr.h5", "control": "control.h5", "evaluate": "metrics.h5", "report": "report.h5",
}


@pytest.fixture(scope="module")
def finished(toy_done, icub_copy):
    return {"toy": toy_done, "arm": icub_copy}


def hold_and_signal(args: list[str], cwd: Path, sig: int) -> tuple[int, str]:
    """Start lamic, wait until it is half-way through writing an artifact, send ``sig``."""
    marker = cwd / "held"
    marker.unlink(missing_ok=True)
    proc = subprocess.Popen([*LAMIC, *args], cwd=cwd, env={**os.environ, HOLD_ENV: str(marker)}, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(marker, proc, 120)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, err


CASES = [(kind, stage, sig) for kind, stages in (("toy", TOY_STAGES), ("arm", ARM_STAGES)) for stage in stages for sig in ("SIGINT", "SIGKILL")]


@pytest.mark.parametrize(("kind", "stage", "sig"), CASES, ids=[f"{k}-{s}-{g}" for k, s, g in CASES])
def test_an_interrupted_stage_is_redone_and_the_run_ends_as_if_uninterrupted(finished, tmp_path, kind, stage, sig):
    work = tmp_path / "work"
    shutil.copytree(finished[kind], work)
    config, extra, run = (TOY, [], "toy") if kind == "toy" else (ICUB, SMALL, "icub_transport")
    output = (TOY_STAGES if kind == "toy" else ARM_STAGES)[stage]
    target = work / "runs" / run / output
    metrics_before = (work / "reports" / run / "metrics.json").read_bytes()
    target.unlink()  # the stage must run again, so its writer reaches the hold

    code, err = hold_and_signal([stage, "--config", config, *extra], work, getattr(signal, sig))
    if sig == "SIGINT":
        assert code == 130 and err.strip() == "lamic: interrupted; the stage in progress wrote nothing"
    else:
        assert code == -signal.SIGKILL
    assert not target.exists()  # the half-written temp file never takes the artifact's name
    status = subprocess.run([*LAMIC, "status", "--config", config, *extra], cwd=work, capture_output=True, text=True)
    assert f"{stage:<12} missing" in status.stdout

    rerun = subprocess.run([*LAMIC, "run", "--config", config, *extra], cwd=work, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{stage:<12} wrote" in rerun.stdout
    assert not [p for p in (work / "runs" / run).iterdir() if ".tmp-" in p.name]
    assert (work / "reports" / run / "metrics.json").read_bytes() == metrics_before


def test_a_second_run_on_a_busy_run_folder_refuses_and_changes_nothing(finished, tmp_path, monkeypatch):
    work = tmp_path / "work"
    shutil.copytree(finished["toy"], work)
    monkeypatch.chdir(work)
    (work / "runs" / "toy" / "cdmp.h5").unlink()
    marker = work / "held"
    proc = subprocess.Popen([*LAMIC, "run", "--config", TOY, "--quiet"], env={**os.environ, HOLD_ENV: str(marker)}, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(marker, proc)
        second = lamic("run", "--config", TOY)
        assert second.exit_code == 2
        assert f"runs/toy: in use by lamic process {proc.pid}; wait for it to finish" in second.stderr
        # the first run's temp file survives the refused second run
        assert [p.name for p in (work / "runs" / "toy").iterdir() if ".tmp-" in p.name]
    finally:
        proc.kill()
        proc.wait(timeout=60)
    # the killed holder's lock does not block the next run, which clears its temp file
    assert lamic("run", "--config", TOY, "--quiet").exit_code == 0
    assert not [p for p in (work / "runs" / "toy").iterdir() if ".tmp-" in p.name]


# --------------------------------------------------------------------------------------------
# Publication: a stage's outputs (its artifact and the report files it lists) become visible
# together, once the artifact is accepted. Held at the start of the commit (every temp file
# written, none under its name), an interrupted or killed stage leaves every file as it was.

# a config change per stage, so that its new outputs differ from those on disk
CHANGED = {"evaluate": ["--set", "evaluate.n_samples=51"], "report": ["--set", "report.dpi=100"]}
RUN_RECORDS = ("config.yaml", "provenance.json")  # rewritten with every stage (pipeline.provenance)
TOY_FILES = {"evaluate": ["metrics.json"], "report": ["table1.csv", "table1.md", "fig4_toy.png", "fig_scan.png", "report.md", "report.html"]}


def outputs(root: Path) -> dict[str, str]:
    """tree_hashes but for the run lock, which holds the pid of its last holder (a subprocess), and
    the stage cache's key locks, which exist while a key is computed (pipeline.experiments.cache)."""
    return {k: v for k, v in tree_hashes(root).items() if not k.endswith("/.lock") and "/.cache/locks/" not in k}


def published(root: Path) -> dict[str, str]:
    """outputs without temp files: what a reader sees under runs/ and reports/."""
    return {k: v for k, v in outputs(root).items() if TMP_MARK not in k}


def temp_files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for sub in ("runs", "reports") for p in (root / sub).rglob(f"*{TMP_MARK}*"))


PUBLISH_CASES = [(stage, sig) for stage in CHANGED for sig in ("SIGINT", "SIGKILL")]


@pytest.mark.parametrize(("stage", "sig"), PUBLISH_CASES, ids=[f"{s}-{g}" for s, g in PUBLISH_CASES])
def test_a_stage_interrupted_at_publication_leaves_every_file_as_it_was(finished, tmp_path, stage, sig):
    work = tmp_path / "work"
    shutil.copytree(finished["toy"], work)
    before = outputs(work)
    marker = work / "held"
    env = {**os.environ, HOLD_ENV: str(marker), HOLD_AT_ENV: "publish"}
    proc = subprocess.Popen([*LAMIC, stage, "--config", TOY, *CHANGED[stage]], cwd=work, env=env, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(marker, proc, 120)
        # held: the artifact and every report file it lists are written as temp files, none published
        staged = temp_files(work)
        assert staged == sorted([f"runs/toy/{name}{TMP_MARK}{proc.pid}" for name in (TOY_STAGES[stage], *RUN_RECORDS)]
                                + [f"reports/toy/{name}{TMP_MARK}{proc.pid}" for name in TOY_FILES[stage]])
        assert published(work) == before
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    if sig == "SIGINT":
        assert proc.returncode == 130 and err.strip() == "lamic: interrupted; the stage in progress wrote nothing"
        assert outputs(work) == before and temp_files(work) == []
    else:
        assert proc.returncode == -signal.SIGKILL
        assert published(work) == before  # only temp files, which no reader takes
    status = subprocess.run([*LAMIC, "status", "--config", TOY], cwd=work, capture_output=True, text=True)
    assert status.returncode == 0 and [line.split()[1] for line in status.stdout.splitlines() if "=" not in line] == ["fresh"] * 5
    # the next locked command removes a killed writer's temp files and changes nothing else
    again = subprocess.run([*LAMIC, "run", "--config", TOY, "--quiet"], cwd=work, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert outputs(work) == before and temp_files(work) == []


def _refusing(monkeypatch, stage: str, value: float) -> None:
    """Stage ``stage`` computes a non-finite value, which its artifact's checks refuse, after it
    has produced its report files."""
    import importlib

    import numpy as np

    from pipeline.store import Data

    module = importlib.import_module(f"pipeline.stages.toy.{stage}")
    real = module.run

    def run(*args, **kwargs):
        result = real(*args, **kwargs)
        assert result.files  # report files to stage
        result.datasets["metrics/broken"] = Data(np.array([1.0, value]), "1")
        return result

    monkeypatch.setattr(module, "run", run)


REFUSED = [(stage, value) for stage in ("evaluate", "report") for value in (float("nan"), float("inf"), -float("inf"))]


@pytest.mark.parametrize(("stage", "value"), REFUSED, ids=[f"{s}-{v}" for s, v in REFUSED])
def test_a_refused_artifact_publishes_none_of_its_report_files(finished, tmp_path, monkeypatch, stage, value):
    work = tmp_path / "work"
    shutil.copytree(finished["toy"], work)
    monkeypatch.chdir(work)
    _refusing(monkeypatch, stage, value)
    before = outputs(work)
    result = lamic(stage, "--config", TOY, *CHANGED[stage])
    assert result.exit_code == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    output = TOY_STAGES[stage]
    assert lines == [f"lamic: error: {stage}: refusing to write {output}: dataset metrics/broken is not finite"]
    assert outputs(work) == before and temp_files(work) == []


# --------------------------------------------------------------------------------------------
# Resources: a write the disk refuses (full, over quota, over the file size limit), of an artifact
# or of a report file, is one line naming the file, exit 2, with no temp file left and the old
# outputs intact.

DISK_ERRORS = {"ENOSPC": "No space left on device", "EDQUOT": "Disk quota exceeded", "EFBIG": "File too large"}
TARGETS = [("evaluate", "runs/toy/metrics.h5"), ("evaluate", "reports/toy/metrics.json"),
           ("report", "reports/toy/report.html"), ("report", "runs/toy/report.h5")]
FULL = [(stage, target, code, when) for stage, target in TARGETS for code in DISK_ERRORS for when in ("write", "fsync")
        if when == "write" or code == "ENOSPC"]


def _failing_disk(monkeypatch, target: str, code: str, when: str) -> None:
    """The disk refuses the temp file of ``target`` with ``code``: at a write, or at the fsync
    (where NFS reports a full disk)."""
    import errno

    from pipeline.store import publish

    def refuse():
        raise OSError(getattr(errno, code), DISK_ERRORS[code])

    class Refusing:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            if when == "write":
                self.fh.write(bytes(data)[: len(data) // 2])  # part of it fits
                refuse()
            return self.fh.write(data)

        def fileno(self):
            return self.fh.fileno()

    real_open = open
    real_fsync = os.fsync
    ours = lambda name: os.fspath(name).startswith(target + TMP_MARK)  # noqa: E731
    fds = set()

    def opening(name, *args, **kwargs):
        fh = real_open(name, *args, **kwargs)
        if ours(name):
            fds.add(fh.fileno())
            return Refusing(fh)
        return fh

    def fsync(fd):
        if when == "fsync" and fd in fds:
            refuse()
        return real_fsync(fd)

    monkeypatch.setattr(publish, "open", opening, raising=False)
    monkeypatch.setattr(publish.os, "fsync", fsync)


@pytest.mark.parametrize(("stage", "target", "code", "when"), FULL, ids=[f"{s}-{Path(t).name}-{c}-{w}" for s, t, c, w in FULL])
def test_a_write_the_disk_refuses_is_one_line_and_leaves_no_temp_file(finished, tmp_path, monkeypatch, stage, target, code, when):
    work = tmp_path / "work"
    shutil.copytree(finished["toy"], work)
    monkeypatch.chdir(work)
    before = outputs(work)
    _failing_disk(monkeypatch, target, code, when)
    result = lamic(stage, "--config", TOY, "--force")
    assert result.exit_code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith(f"lamic: error: {target}: cannot write it ({DISK_ERRORS[code]}, {code})"), lines[0]
    assert outputs(work) == before and temp_files(work) == []


# (stage, RLIMIT_FSIZE in bytes, the file that cannot fit)
FSIZE = [("train-cdmp", 40_000, "runs/toy/cdmp.h5"), ("evaluate", 8_000, "runs/toy/metrics.h5"),
         ("report", 100_000, "reports/toy/")]


def _file_size_limit(limit: int):
    def apply():
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


@pytest.mark.parametrize(("stage", "limit", "target"), FSIZE, ids=[s for s, _, _ in FSIZE])
def test_a_file_size_limit_is_one_line_not_hdf5_errors_and_a_crash(finished, tmp_path, stage, limit, target):
    """A full disk as `ulimit -f` simulates it: HDF5 writing to the file used to print some 250
    lines of errors and then crash; the artifact is built in memory and written in checked writes."""
    work = tmp_path / "work"
    shutil.copytree(finished["toy"], work)
    before = outputs(work)
    proc = subprocess.run([*LAMIC, stage, "--config", TOY, "--force"], cwd=work, capture_output=True, text=True,
                          timeout=300, preexec_fn=_file_size_limit(limit))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"lamic: error: {target}") and "(File too large, EFBIG)" in lines[0], lines[0]
    assert outputs(work) == before and temp_files(work) == []


def _renames(monkeypatch, at: int, what: str) -> None:
    """os.replace as it is, but for the stage's publication: its rename number ``at`` (from 1)
    fails with EIO ("fail"), or once it is done a Ctrl-C arrives ("SIGINT")."""
    import errno

    real = os.replace
    count = [0]

    def replace(src, dst, *args, **kwargs):
        name = os.fspath(src)
        if f"{TMP_MARK}{os.getpid()}" not in name:  # not a staged output (a rollback, say)
            return real(src, dst, *args, **kwargs)
        count[0] += 1
        if count[0] == at and what == "fail":
            raise OSError(errno.EIO, "Input/output error")
        real(src, dst, *args, **kwargs)
        if count[0] == at and what == "SIGINT":
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(os, "replace", replace)


# (stage, rename number, what happens): evaluate publishes metrics.json and the two run records
# then metrics.h5, report its six files and the run records then report.h5; the last rename is the
# artifact's
MIDWAY = [(stage, at, what) for stage, last in (("evaluate", 4), ("report", 9)) for at in sorted({1, last - 1, last})
          for what in ("SIGINT", "fail")]


@pytest.mark.parametrize(("stage", "at", "what"), MIDWAY, ids=[f"{s}-rename{a}-{w}" for s, a, w in MIDWAY])
def test_a_publication_interrupted_or_failing_half_way_puts_back_every_file(finished, tmp_path, monkeypatch, stage, at, what):
    work = tmp_path / "work"
    shutil.copytree(finished["toy"], work)
    monkeypatch.chdir(work)
    before = tree_hashes(work)
    _renames(monkeypatch, at, what)
    result = lamic(stage, "--config", TOY, *CHANGED[stage])
    monkeypatch.undo()
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr and len(lines) == 1, result.stderr
    if what == "SIGINT":
        assert result.exit_code == 130 and lines == ["lamic: interrupted; the stage in progress wrote nothing"]
    else:
        assert result.exit_code == 2 and "cannot publish it (Input/output error, EIO)" in lines[0], lines
    assert tree_hashes(work) == before and temp_files(work) == []
