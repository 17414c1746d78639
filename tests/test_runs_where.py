"""`lamic runs --where EXPR` (issue 26, item 15): pipeline.experiments.query parses its own small
language and walks its own tree, so anything that is not a comparison of names and literals joined
by and/or/not (calls, attributes, subscripts, lambdas) is refused at its position and nothing is
ever run. Then the CLI over two small toy runs, one of them a sweep's variant."""

from __future__ import annotations

import io
import math

import pandas as pd
import pytest

from pipeline.experiments.query import Query, QueryError
from tests.conftest import lamic, run_shipped

ROW = {"ratio_rmse": 1.2, "min_obstacle_distance": 0.03, "learn_hyper.weights": "reward", "run.seed": 3,
       "obstacle.position": [0.3, 0.0], "robot.lower": None, "train_cdmp.fields.fajen.cutoff": False,
       "gap": math.nan, "run": "sw/a"}


@pytest.mark.parametrize(("text", "expected"), [
    ("min_obstacle_distance < 0.05 and learn_hyper.weights == 'reward'", True),
    ("min_obstacle_distance < 0.05 and learn_hyper.weights == \"cost\"", False),
    ("min_obstacle_distance >= 0.05 or run.seed == 3", True),
    ("not ratio_rmse <= 1.2", False),
    ("not (ratio_rmse > 2 or run.seed != 3)", True),
    ("0 < min_obstacle_distance < 0.05 < ratio_rmse", True),  # chained: each pair
    ("1 < ratio_rmse < 1.1", False),
    ("ratio_rmse > -1e3 and run.seed == 3.0", True),  # an int equals its float
    ("obstacle.position == [0.3, 0.0] and robot.lower == null", True),
    ("obstacle.position != [0.3, -0.0e0, 1]", True),
    ("train_cdmp.fields.fajen.cutoff == false and true", True),
    ("run == 'sw/a' and run >= 'sw'", True),
    ("learn_hyper.weights == 3", False),  # a string is no number: unequal, not an error
    ("learn_hyper.weights != 3", True),
    ("run == 'it\\'s'", False),
])
def test_a_query_evaluates_over_a_row(text, expected):
    assert Query(text).matches(ROW) is expected


@pytest.mark.parametrize("text", [
    "ratio_procrustes > 1",  # a name this row lacks (an arm metric on a toy run)
    "not ratio_procrustes > 1",  # unknown, not false: not does not make it match
    "gap < 1", "not gap < 1", "gap == gap",  # NaN has no value to compare
    "robot.lower < 1", "not robot.lower > 1",  # null has no order
    "(ratio_procrustes > 1) == false",
])
def test_a_run_lacking_a_value_matches_neither_a_condition_nor_its_negation(text):
    assert Query(text).matches(ROW) is False


def test_or_and_and_follow_three_valued_logic():
    assert Query("ratio_procrustes > 1 or ratio_rmse > 1").matches(ROW) is True  # unknown or true
    assert Query("ratio_procrustes > 1 and ratio_rmse > 5").matches(ROW) is False
    assert Query("not (ratio_procrustes > 1 and ratio_rmse > 5)").matches(ROW) is True  # unknown and false is false


@pytest.mark.parametrize(("text", "position", "says"), [
    ("__import__('os')", 11, "found '(': a query has no calls"),
    ("__import__('os').system('true') == 0", 11, "a query has no calls"),
    ("'a'.upper() == 'A'", 4, "unexpected character '.'"),
    ("ratio_rmse[0] == 1", 11, "found '[': a query has no subscripts"),
    ("lambda x: x", 8, "expected and, or, a comparison or the end, found 'x'"),
    ("lambda: 1", 7, "unexpected character ':'"),
    ("[x for x in ratio_rmse] == 1", 2, "expected a value (a number, a 'string', true, false, null, a list or a name), found 'x'"),
    ("{} == 1", 1, "unexpected character '{'"),
    ("ratio_rmse is not None", 12, "found 'is'"),
    ("ratio_rmse if 1 else 2", 12, "found 'if'"),
    ("(lambda: 1)() == 1", 8, "unexpected character ':'"),
    ("ratio_rmse = 1", 12, "a single '=': compare with '=='"),
    ("ratio_rmse > ", 14, "expected a value"),
    ("(ratio_rmse > 1", 16, "the '(' at position 1 is not closed"),
    ("ratio_rmse > 1)", 15, "found ')'"),
    ("run == 'open", 8, "has no closing '"),
    ("ratio_rmse", 1, "the query must be a condition, and ratio_rmse is a value"),
    ("ratio_rmse > 1 and 3", 20, "each side of 'and' must be a condition"),
    ("not 'x'", 5, "what 'not' negates must be a condition"),
    ("ratio_rmse > 1 ratio_procrustes < 2", 16, "join conditions with and/or"),
    ("ratio_rmse > 1e999", 14, "beyond the float range"),
    ("", 1, "empty"),
    ("  ", 1, "empty"),
    ("ratio_rmse > 1; import os", 15, "unexpected character ';'"),
    ("ratio_rmse > [1, ratio_rmse]", 18, "expected a value"),
    ("(" * 60 + "ratio_rmse > 1" + ")" * 60, 51, "nested more than 50 deep"),
    ("x" * 2001, 2001, "longer than 2000 characters"),
])
def test_anything_but_a_comparison_query_is_refused_at_its_position(text, position, says):
    with pytest.raises(QueryError) as err:
        Query(text)
    assert str(err.value).startswith(f"--where: position {position}: "), str(err.value)
    assert says in str(err.value)
    assert "\n" not in str(err.value)


def test_an_unknown_name_is_refused_with_the_nearest_names():
    known = ["ratio_rmse", "ratio_procrustes", "demos.bump", "run"]
    with pytest.raises(QueryError, match=r"^--where: position 19: no listed run has 'ratio_rmes'; did you mean ratio_rmse"):
        Query("demos.bump > 0 or ratio_rmes > 1").check(known)
    # attribute access is a dotted name like any parameter's, which no run has
    with pytest.raises(QueryError, match=r"no listed run has 'ratio_rmse.__class__'; did you mean ratio_rmse"):
        Query("ratio_rmse.__class__ == 1").check(known)
    with pytest.raises(QueryError, match=r"no listed run has 'zzz'; the names are demos.bump, ratio_procrustes, ratio_rmse, run"):
        Query("zzz == 1").check(known)
    Query("demos.bump > 0 or ratio_rmse > 1").check(known)


def test_ordering_a_number_against_a_string_names_the_run():
    with pytest.raises(QueryError, match=r"^--where: position 21: '<' orders a string \('reward'\) against a number \(3\) in run sw/a; "):
        Query("learn_hyper.weights < 3").matches(ROW, "sw/a")


# --- the CLI over real runs ----------------------------------------------------------------------

SMALL = ("--set", "scan.bumps=[0.0,0.05]", "--set", "scan.durations=[0.2]", "--set", "report.setups=[]")


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """runs/plain (the toy's bump, 0.05) and runs/sw/wide (a sweep's variant, bump 0.08)."""
    root = tmp_path_factory.mktemp("where")
    run_shipped(root, "configs/toy.yaml", "--set", "run.name=plain", *SMALL)
    run_shipped(root, "configs/toy.yaml", "--set", "run.name=sw/wide", "--set", "demos.bump=0.08", *SMALL)
    return root


def runs(root, monkeypatch, *args):
    monkeypatch.chdir(root)
    return lamic("runs", *args)


def listed(result) -> list[str]:
    assert result.exit_code == 0, result.stderr
    return [line.split()[0] for line in result.stdout.splitlines()[1:]]


def test_where_keeps_the_matching_runs_over_parameters_and_metrics(root, monkeypatch):
    assert listed(runs(root, monkeypatch)) == ["plain", "sw/wide"]
    assert listed(runs(root, monkeypatch, "--where", "demos.bump > 0.06")) == ["sw/wide"]
    assert listed(runs(root, monkeypatch, "--where", "demos.bump == 0.05 and min_obstacle_distance_fajen > 0")) == ["plain"]
    assert listed(runs(root, monkeypatch, "--where", "run == 'sw/wide' or states == 'fresh 5/5'")) == ["plain", "sw/wide"]
    assert listed(runs(root, monkeypatch, "--where", "report.setups == [] and not pipeline != 'toy'")) == ["plain", "sw/wide"]
    nothing = runs(root, monkeypatch, "--where", "demos.bump > 1")
    assert nothing.exit_code == 0 and nothing.stdout == "no run matches --where demos.bump > 1\n"
    csv = runs(root, monkeypatch, "--csv", "--where", "demos.bump < 0.06")
    frame = pd.read_csv(io.StringIO(csv.stdout))
    assert list(frame["run"]) == ["plain"] and "rmse_fajen" in frame.columns


def test_a_bad_where_is_one_line_and_exit_2(root, monkeypatch):
    result = runs(root, monkeypatch, "--where", "demos.bmp > 0.06")
    assert result.exit_code == 2
    assert result.stderr.startswith("lamic: error: --where: position 1: no listed run has 'demos.bmp'; did you mean demos.bump")
    result = runs(root, monkeypatch, "--where", "__import__('os').system('touch pwned') == 0")
    assert result.exit_code == 2 and result.stderr.count("\n") == 1
    assert "position 11" in result.stderr and not (root / "pwned").exists()
