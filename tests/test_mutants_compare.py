"""compare's side-by-side table (pipeline/experiments/compare.py): the change column is last minus first
whatever the files between hold, and the params table says which column is which file."""

from __future__ import annotations

from pathlib import Path

from pipeline.experiments import compare
from tests.test_contracts_compare import write


def test_the_change_is_from_the_first_file_to_the_last_even_where_a_middle_file_lacks_the_metric(tmp_path):
    a = write(tmp_path / "seed0.json", {"metrics": {"clearance": 0.048, "cost": 1.30}})
    b = write(tmp_path / "seed1.json", {"metrics": {"cost": 1.40}})  # no clearance: its stage failed
    c = write(tmp_path / "seed2.json", {"metrics": {"clearance": 0.052, "cost": 1.25}})
    d = write(tmp_path / "seed3.json", {"metrics": {"clearance": 0.050}})
    lines = compare.side_by_side([Path(a), Path(b), Path(c)]).splitlines()
    assert lines[1].split() == ["clearance", "0.048", "-", "0.052", "+0.004"]
    assert lines[2].split() == ["cost", "1.3", "1.4", "1.25", "-0.05"]
    # a metric the last file lacks has no change, though the one before the last has it
    lines = compare.side_by_side([Path(a), Path(c), Path(d)]).splitlines()
    assert lines[2].split() == ["cost", "1.3", "1.25", "-", "-"]


def test_the_params_table_names_each_files_column(tmp_path):
    a = write(tmp_path / "fast.json", {"metrics": {}, "params": {"train_cdmp": {"kp": 400.0}}})
    b = write(tmp_path / "stiff.json", {"metrics": {}, "params": {"train_cdmp": {"kp": 900.0}}})
    header, row = compare.params_diff([Path(a), Path(b)]).splitlines()
    assert header.split() == ["param", str(a), str(b)]
    assert row.split() == ["train_cdmp.kp", "400.0", "900.0"]
