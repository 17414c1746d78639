"""`make sensitivity`'s summary: the report module writes tables from Run records it is handed
(no artifact opened), and the reading side refuses folders that hold nothing to read."""

from __future__ import annotations

from pipeline.experiments import sensitivity as reading
from pipeline.report.sensitivity import Run, summary


def _run(setting: str, seed: int, gamma: float, ridge: float, holds: bool) -> Run:
    verdict = {"claim": "learning lowers the cost", "statistic": "s", "value": 1.0, "op": ">", "threshold": 0.0,
               "n": 5, "verdict": "holds" if holds else "fails"}
    return Run(setting=setting, seed=seed, learn={"ridge": ridge, "trials": 800}, values={"gamma": gamma, "regret": 0.1 * seed},
               verdicts=[verdict])


def test_the_summary_groups_by_setting_states_differences_means_and_seed_counts():
    runs = [_run("sens_shipped", 0, 1000.0, 0.5, True), _run("sens_shipped", 1, 3000.0, 0.5, False),
            _run("sens_ridge5", 0, 2000.0, 5.0, True), _run("sens_ridge5", 1, 2000.0, 5.0, True)]
    text = summary(runs)
    lines = text.splitlines()
    shipped = next(line for line in lines if line.startswith("| sens_shipped | (reference)"))
    ridge = next(line for line in lines if line.startswith("| sens_ridge5 | ridge=5.0"))
    assert "| 2000 ± 1400 |" in shipped and "| 1/2 |" in shipped  # mean ± sample std (2 digits); holds on 1 of 2 seeds
    assert "| 2000 ± 0 |" in ridge and "| 2/2 |" in ridge
    assert "### gamma, per seed" in text and "| sens_shipped | 1000 | 3000 |" in text
    assert "V1: learning lowers the cost" in text


def test_the_reader_refuses_when_no_folder_holds_a_learn_hyper_artifact(tmp_path, capsys):
    assert reading.main([str(tmp_path / "nothing_*")]) == 2
    (tmp_path / "sens_a_s0").mkdir()
    assert reading.main([str(tmp_path / "sens_*")]) == 2
    err = capsys.readouterr().err
    assert "skipped" in err and "no complete learn-hyper artifact" in err
