"""Companion runs: the other seeds or set-ups a report shows beside its own run."""

from __future__ import annotations

import shutil

from conftest import REPO, lamic

from pipeline.experiments import runner
from pipeline.config import load_config


def _toy_with_setup(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / "configs" / "toy.yaml", tmp_path / "configs" / "toy.yaml")
    other = (REPO / "configs" / "toy.yaml").read_text().replace("name: toy ", "name: toy_other ").replace("bump: 0.05", "bump: 0.08")
    (tmp_path / "configs" / "other.yaml").write_text(other)
    monkeypatch.chdir(tmp_path)
    return ["-c", "configs/toy.yaml", "--set", "report.setups=[other.yaml]"]


def test_an_arm_seed_list_names_one_companion_per_other_seed():
    config = load_config(REPO / "configs" / "icub_transport.yaml", ["report.seeds=[0, 3, 5]", "run.name=arm"])
    others = runner.companions(config)
    assert [(c.run.name, c.run.seed, c.report.seeds) for c in others] == [("arm-seed3", 3, []), ("arm-seed5", 5, [])]
    # a companion keeps the user's overrides: the same experiment under another seed
    assert all(c.overrides[:2] == ("report.seeds=[0, 3, 5]", "run.name=arm") for c in others)


def test_run_brings_a_companion_up_to_date_and_the_report_records_it(tmp_path, monkeypatch):
    args = _toy_with_setup(tmp_path, monkeypatch)
    result = lamic("run", *args)
    assert result.exit_code == 0, result.stderr
    assert "-- companion run toy_other" in result.stdout
    assert (tmp_path / "runs" / "toy_other" / "metrics.h5").exists()
    config = load_config("configs/toy.yaml", ["report.setups=[other.yaml]"])
    assert all(s.fresh for s in runner.statuses(config, runner.Paths(tmp_path, "toy")).values())


def test_a_changed_or_missing_companion_makes_the_report_stale(tmp_path, monkeypatch):
    args = _toy_with_setup(tmp_path, monkeypatch)
    assert lamic("run", "-q", *args).exit_code == 0
    other = tmp_path / "configs" / "other.yaml"
    other.write_text(other.read_text().replace("bump: 0.08", "bump: 0.07"))
    status = lamic("status", *args).stdout
    assert "report       stale      companion run toy_other: evaluate is stale" in status
    assert lamic("run", "-q", *args).exit_code == 0
    shutil.rmtree(tmp_path / "runs" / "toy_other")
    assert "companion run toy_other: evaluate is missing" in lamic("status", *args).stdout
    # a single stage command does not run companions: it refuses, and says what to run
    result = lamic("report", *args)
    assert result.exit_code == 2 and "needs companion run toy_other" in result.stderr
