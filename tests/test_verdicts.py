"""Verdict rows: a threshold judged both ways, undecided when it cannot tell, and over seeds."""

from __future__ import annotations

import math

import pytest

from pipeline import verdicts
from pipeline.verdicts import FAILS, HOLDS, UNDECIDED, judge, over_seeds


@pytest.mark.parametrize(
    "value, op, threshold, expected",
    [
        (1.2, ">=", 1.2, HOLDS),  # on the threshold: >= holds, > does not
        (1.2, ">", 1.2, FAILS),
        (math.nextafter(1.2, 2.0), ">", 1.2, HOLDS),
        (0.05, "<=", 0.05, HOLDS),
        (math.nextafter(0.05, 1.0), "<=", 0.05, FAILS),
        (0.0, "==", 0.0, HOLDS),
        (1.0, "==", 0.0, FAILS),
        (-0.1, "<", 0.0, HOLDS),
    ],
)
def test_a_threshold_is_judged_exactly(value, op, threshold, expected):
    assert judge("claim", "statistic", value, op, threshold, 10).verdict == expected


@pytest.mark.parametrize("value, n", [(math.nan, 25), (math.inf, 25), (1.5, 3)])
def test_a_statistic_that_cannot_tell_is_undecided(value, n):
    row = judge("claim", "statistic", value, ">=", 1.2, n, min_n=25)
    assert row.verdict == UNDECIDED
    assert row.to_json()["value"] is None or math.isfinite(row.to_json()["value"])


def test_an_unknown_comparison_is_refused():
    with pytest.raises(ValueError, match="unknown comparison"):
        judge("claim", "statistic", 1.0, "=>", 1.0, 1)


def test_a_row_shows_value_threshold_and_unit_and_survives_json():
    row = judge("the field keeps the radius", "closest approach", 0.0511, ">=", 0.05, 201, unit="m")
    assert row.row() == ["the field keeps the radius", "closest approach", "0.0511 m", ">= 0.05 m", "201", HOLDS]
    assert verdicts.from_json(row.to_json()) == row
    undecided = judge("c", "s", math.nan, ">", 0.0, 1)
    back = verdicts.from_json(undecided.to_json())
    assert math.isnan(back.value) and back.verdict == UNDECIDED


def test_a_claim_holds_over_seeds_when_it_holds_on_enough_of_them():
    rows = lambda values: [judge("c", "s", v, ">", 0.0, 5) for v in values]  # noqa: E731
    assert over_seeds(rows([1, 1, 1, 1, -1])).verdict == HOLDS  # 4 of 5 = SEED_SHARE
    assert over_seeds(rows([1, 1, 1, -1, -1])).verdict == FAILS
    three_of_four = over_seeds(rows([1, 1, 1, math.nan]))  # an undecided seed does not hold
    assert three_of_four.value == 3 and three_of_four.threshold == 4 and three_of_four.verdict == FAILS and three_of_four.n == 4
    # 80 % of 15 seeds is 12, though 0.8 * 15 is 12.000000000000002 in floating point
    assert over_seeds(rows([1] * 12 + [-1] * 3)).verdict == HOLDS


def test_over_seeds_keeps_variants_apart_and_a_variant_table_pairs_them():
    row = lambda v, variant: judge("c", "s", v, ">", 0.0, 5, variant=variant)  # noqa: E731
    with pytest.raises(ValueError, match="variant"):
        over_seeds([row(1, "cost"), row(1, "reward")])
    cost, reward = over_seeds([row(1, "cost"), row(-1, "cost")]), over_seeds([row(1, "reward"), row(1, "reward")])
    assert (cost.variant, cost.verdict, reward.variant, reward.verdict) == ("cost", FAILS, "reward", HOLDS)
    header, table = verdicts.variant_table([cost, reward, judge("d", "s", 1, ">", 0, 3, variant="cost")],
                                           ("cost", "reward"), {"cost": "C"})
    assert header[-4:] == ["C: value", "C: verdict", "reward: value", "reward: verdict"]
    assert table[0][-4:] == ["1 seeds", FAILS, "2 seeds", HOLDS] and table[0][3] == "2 / 2"
    assert table[1][-2:] == ["—", "—"]  # a claim one variant does not judge


def test_over_seeds_refuses_rows_of_different_claims():
    with pytest.raises(ValueError, match="one claim"):
        over_seeds([judge("a", "s", 1, ">", 0, 1), judge("b", "s", 1, ">", 0, 1)])
    with pytest.raises(ValueError, match="at least one"):
        over_seeds([])
