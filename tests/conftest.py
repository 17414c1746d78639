"""Shared fixtures: a copy of the toy config in a temporary working directory, and CLI helpers."""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app

REPO = Path(__file__).resolve().parents[1]
LAMIC = [sys.executable, "-m", "cli"]
# learn-hyper at a test's size: the paper's sizes are for `make reproduce`
SMALL = [*("--set", "learn_hyper.runs=2"), *("--set", "learn_hyper.initial=5"),
         *("--set", "learn_hyper.trials=10"), *("--set", "learn_hyper.heldout=4")]


@pytest.fixture
def workdir(tmp_path, monkeypatch) -> Path:
    """A temporary working directory holding configs/toy.yaml; runs/ and reports/ go there."""
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / "configs" / "toy.yaml", tmp_path / "configs" / "toy.yaml")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_shipped(root: Path, config: str, *args: str) -> Path:
    """Copy the shipped ``config`` (e.g. "configs/toy.yaml") into ``root`` and run all its stages
    there with the extra CLI ``args``; return ``root``."""
    (root / "configs").mkdir(parents=True, exist_ok=True)
    shutil.copy(REPO / config, root / config)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        result = lamic("run", "--config", config, "--quiet", *args)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.stderr
    return root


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
