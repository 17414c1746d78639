"""A stage killed half-way leaves nothing any reader accepts, and the next run redoes it."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from pipeline.artifacts import HOLD_ENV
from tests.conftest import LAMIC, lamic

CONFIG = "configs/toy.yaml"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
@pytest.mark.parametrize("stage,output", [("train-cdmp", "cdmp.h5"), ("report", "report.h5")])
def test_an_interrupted_stage_is_redone_by_the_next_run(workdir, sig, stage, output):
    assert lamic("run", "--config", CONFIG, "--quiet").exit_code == 0
    metrics_before = (workdir / "reports" / "toy" / "metrics.json").read_bytes()
    target = workdir / "runs" / "toy" / output
    target.unlink()  # the stage must run again; the writer then holds half-way

    marker = workdir / "held"
    env = {**os.environ, HOLD_ENV: str(marker)}
    proc = subprocess.Popen([*LAMIC, stage, "--config", CONFIG], env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not marker.exists():
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the stage never reached its write"
            time.sleep(0.02)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and err.strip() == "lamic: interrupted; the stage in progress wrote nothing"
    else:
        assert proc.returncode == -signal.SIGKILL
    assert not target.exists()  # the half-written temp file never takes the artifact's name

    status = lamic("status", "--config", CONFIG).stdout
    assert f"{stage:<12} missing" in status
    rerun = lamic("run", "--config", CONFIG)
    assert rerun.exit_code == 0, rerun.stderr
    assert f"{stage:<12} wrote" in rerun.stdout
    assert not [p for p in (workdir / "runs" / "toy").iterdir() if ".tmp-" in p.name]
    assert (workdir / "reports" / "toy" / "metrics.json").read_bytes() == metrics_before


def test_a_second_run_on_a_busy_run_folder_refuses_and_changes_nothing(workdir):
    marker = workdir / "held"
    env = {**os.environ, HOLD_ENV: str(marker)}
    proc = subprocess.Popen([*LAMIC, "run", "--config", CONFIG, "--quiet"], env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not marker.exists():
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.02)
        second = lamic("run", "--config", CONFIG)
        assert second.exit_code == 2
        assert f"runs/toy: in use by lamic process {proc.pid}; wait for it to finish" in second.stderr
        # the first run's temp file survives the refused second run
        assert [p.name for p in (workdir / "runs" / "toy").iterdir() if ".tmp-" in p.name]
    finally:
        proc.kill()
        proc.wait(timeout=60)
    # the killed holder's lock does not block the next run
    assert lamic("run", "--config", CONFIG, "--quiet").exit_code == 0
