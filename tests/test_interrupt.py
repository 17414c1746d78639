"""Interruption and concurrency: every stage of both pipelines is killed half-way through writing its
artifact, by SIGINT and by SIGKILL. Nothing half-written is accepted, the next `lamic run` redoes
the stage, and the run ends with the metrics of an uninterrupted one."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from pipeline.artifacts import HOLD_ENV
from tests.conftest import LAMIC, SMALL, lamic, run_shipped, wait_for

TOY = "configs/toy.yaml"
ICUB = "configs/icub_transport.yaml"
TOY_STAGES = {"demos": "demos.h5", "train-cdmp": "cdmp.h5", "evaluate": "metrics.h5", "report": "report.h5"}
ARM_STAGES = {
    "demos": "demos.h5", "fit": "gmm.h5", "fuse": "fused.h5", "train-cdmp": "cdmp.h5",
    "learn-hyper": "crkr.h5", "control": "control.h5", "evaluate": "metrics.h5", "report": "report.h5",
}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    return {"toy": run_shipped(tmp_path_factory.mktemp("toy"), TOY), "arm": run_shipped(tmp_path_factory.mktemp("icub"), ICUB, *SMALL)}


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
