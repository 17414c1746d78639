"""Shared fixtures: a copy of the toy config in a temporary working directory, and CLI helpers."""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app

REPO = Path(__file__).resolve().parents[1]
LAMIC = [sys.executable, "-m", "cli"]
# learn-hyper, simulate's push windows and the report's figures at a test's size, and no companion
# seed runs: the paper's sizes are for `make reproduce`
SMALL = [*("--set", "learn_hyper.runs=2"), *("--set", "learn_hyper.initial=5"),
         *("--set", "learn_hyper.trials=10"), *("--set", "learn_hyper.heldout=4"),
         *("--set", "learn_hyper.landscape=6"), *("--set", "simulate.push_window=0.4"),
         *("--set", "report.seeds=[]"), *("--set", "report.dpi=50")]
TOY_CONFIGS = ("toy.yaml", "toy_straight.yaml")  # the shipped toy config names the other as a set-up


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    """A temporary working directory holding the shipped toy configs; runs/ and reports/ go there."""
    (tmp_path / "configs").mkdir()
    for name in TOY_CONFIGS:
        if (REPO / "configs" / name).exists():
            shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_shipped(root: Path, config: str, *args: str) -> Path:
    """Copy the shipped ``config`` (e.g. "configs/toy.yaml") into ``root`` and run all its stages
    there with the extra CLI ``args``; return ``root``."""
    (root / "configs").mkdir(parents=True, exist_ok=True)
    for name in {Path(config).name, *TOY_CONFIGS}:
        if (REPO / "configs" / name).exists():
            shutil.copy(REPO / "configs" / name, root / "configs" / name)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        result = lamic("run", "--config", config, "--quiet", *args)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.stderr
    return root


@pytest.fixture(scope="session")
def toy_done(tmp_path_factory):
    """The shipped toy config (with its companion set-up) run once; tests take copies (``toy_copy``)."""
    return run_shipped(tmp_path_factory.mktemp("toy_done"), "configs/toy.yaml")


def toy_copy(toy_done: Path, workdir: Path) -> Path:
    """``workdir`` holding a copy of the session's toy run (its runs/ and reports/, every stage
    fresh), as if the toy had run there."""
    for sub in ("runs", "reports"):
        shutil.copytree(toy_done / sub, workdir / sub, dirs_exist_ok=True)
    return workdir


@pytest.fixture(scope="session")
def icub_run(tmp_path_factory):
    """The shipped iCub config run once at a test's size; the tests that use it only read it."""
    return run_shipped(tmp_path_factory.mktemp("icub"), "configs/icub_transport.yaml", *SMALL)


@pytest.fixture(scope="module")
def icub_copy(icub_run, tmp_path_factory):
    """A copy of ``icub_run`` (its configs, runs and reports, every stage fresh) for one module's tests
    to change: the arm at a test's size costs one run per session, not one per module."""
    return Path(shutil.copytree(icub_run, tmp_path_factory.mktemp("icub_copy"), dirs_exist_ok=True))


def wait_for(marker: Path, proc, seconds: float = 60.0) -> None:
    """Wait until a subprocess held at a test hook creates ``marker``; fail if it dies or stalls."""
    deadline = time.monotonic() + seconds
    while not marker.exists():
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.02)


def lamic(*args: str):
    """Invoke the CLI in-process; the result has exit_code, stdout and stderr."""
    return CliRunner().invoke(app, list(args))


def tree_hashes(root: Path) -> dict[str, str]:
    """sha256 of every file under runs/ and reports/ of a working directory."""
    out = {}
    for sub in ("runs", "reports"):
        for path in sorted((root / sub).rglob("*")):
            if path.is_file():
                out[str(path.relative_to(root))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="session")
def icub():
    """The paper's arm: iCubGazeboV2_5's right arm from the icub-models wheel."""
    from pipeline.config import ICUB_RIGHT_ARM
    from pipeline.robots import UrdfArm, icub_model_file

    return UrdfArm(icub_model_file("iCubGazeboV2_5", "test"), ICUB_RIGHT_ARM, "r_hand", [0.05, 0, 0.6], [0, 0, np.pi], {}, "test")


@pytest.fixture
def no_cluster(monkeypatch):
    """Starting, connecting to or reaching a sweep's cluster fails the test: what it checks is refused before."""
    from pipeline.experiments import sweep_cluster

    def refuse(*args, **kwargs):
        raise AssertionError("a cluster was started or connected to")

    for name in ("local_cluster", "connect", "_answers"):
        monkeypatch.setattr(sweep_cluster, name, refuse)
