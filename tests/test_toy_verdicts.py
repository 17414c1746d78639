"""Table 1's verdict rows and the words of table1.md on hand-made metrics, both ways and with ties."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.report import toy
from pipeline.verdicts.table1 import BOTH, BOTH_MAGNITUDE, MAGNITUDE_RATIO, PAPER_RATIO, claim_verdicts, together_sentence
from pipeline.verdicts import FAILS, HOLDS, MAGNITUDE, UNDECIDED

A, AM = "(a) the Procrustes distance prefers Fajen", "(a) the Procrustes distance prefers Fajen, at the paper's magnitude"
B, BM = "(b) RMSE prefers Khatib", "(b) RMSE prefers Khatib, at the paper's magnitude"


def metrics(ratio_a: float, ratio_b: float, d_khatib: float = 0.08, d_fajen: float = 0.1) -> dict[str, float]:
    """Metrics with procrustes_khatib / procrustes_fajen = ratio_a and rmse_fajen / rmse_khatib = ratio_b."""
    return {
        "procrustes_fajen": 0.5,
        "procrustes_khatib": 0.5 * ratio_a,
        "rmse_khatib": 0.04,
        "rmse_fajen": 0.04 * ratio_b,
        "min_obstacle_distance_khatib": d_khatib,
        "min_obstacle_distance_fajen": d_fajen,
    }


def verdicts(m, safety=0.05):
    return {v.claim: v for v in claim_verdicts(m, safety, 101, {"khatib": 201, "fajen": 201})}


def test_the_thresholds_are_the_papers_ratios_to_the_magnitude_power():
    assert PAPER_RATIO["procrustes"] == pytest.approx(3.06 / 0.92)
    assert PAPER_RATIO["rmse"] == pytest.approx(0.41 / 0.37)
    for key in PAPER_RATIO:
        assert math.log(MAGNITUDE_RATIO[key]) == pytest.approx(MAGNITUDE * math.log(PAPER_RATIO[key]))


def test_both_claims_at_the_papers_magnitudes_hold():
    v = verdicts(metrics(3.0, 1.2))
    assert all(v[c].verdict == HOLDS for c in (A, AM, B, BM, BOTH, BOTH_MAGNITUDE))
    assert v[A].value == pytest.approx(3.0) and v[A].n == 101 and v[A].threshold == 1.0


def test_both_claims_below_the_papers_magnitudes():
    v = verdicts(metrics(1.12, 1.14))
    assert [v[c].verdict for c in (A, AM, B, BM, BOTH, BOTH_MAGNITUDE)] == [HOLDS, FAILS, HOLDS, HOLDS, HOLDS, FAILS]
    assert v[BOTH].value == pytest.approx(1.12)
    assert v[BOTH_MAGNITUDE].value == pytest.approx(math.log(1.12) / math.log(PAPER_RATIO["procrustes"]))


def test_one_claim_fails_and_together_fails():
    v = verdicts(metrics(3.0, 0.4))
    assert [v[c].verdict for c in (A, AM, B, BM, BOTH, BOTH_MAGNITUDE)] == [HOLDS, HOLDS, FAILS, FAILS, FAILS, FAILS]
    v = verdicts(metrics(0.9, 1.5))
    assert [v[c].verdict for c in (A, B, BOTH)] == [FAILS, HOLDS, FAILS]


def test_a_tie_is_no_preference_and_the_magnitude_threshold_itself_holds():
    v = verdicts(metrics(1.0, 1.0))
    assert v[A].verdict == FAILS and v[B].verdict == FAILS and v[BOTH].verdict == FAILS
    m = {
        "procrustes_fajen": 1.0,
        "procrustes_khatib": MAGNITUDE_RATIO["procrustes"],
        "rmse_khatib": 1.0,
        "rmse_fajen": MAGNITUDE_RATIO["rmse"],
        "min_obstacle_distance_khatib": 0.05,
        "min_obstacle_distance_fajen": 0.05,
    }
    v = verdicts(m)
    assert v[AM].verdict == HOLDS and v[BM].verdict == HOLDS
    # exactly on the radius keeps it; one ulp inside does not
    assert v["the Khatib path keeps the safety radius"].verdict == HOLDS
    v = verdicts(metrics(3.0, 1.2, d_fajen=np.nextafter(0.05, 0)))
    assert v["the Fajen path keeps the safety radius"].verdict == FAILS
    assert v["the Khatib path keeps the safety radius"].verdict == HOLDS


def test_a_missing_field_leaves_the_claims_undecided():
    m = metrics(3.0, 1.2)
    for key in ("procrustes_fajen", "rmse_fajen", "min_obstacle_distance_fajen"):
        del m[key]
    v = verdicts(m)
    assert all(v[c].verdict == UNDECIDED for c in (A, AM, B, BM, BOTH, BOTH_MAGNITUDE, "the Fajen path keeps the safety radius"))
    assert v["the Khatib path keeps the safety radius"].verdict == HOLDS
    assert "cannot be judged" in together_sentence(list(v.values()))


@pytest.mark.parametrize(
    "ratio_a, ratio_b, start, absent",
    [
        (3.0, 1.2, "Both claims hold together on this set-up, and both at the paper's magnitudes", "do not hold"),
        (1.12, 1.14, "Both claims hold together on this set-up, but not at the paper's magnitudes: (a) falls short", "(b) falls"),
        (1.12, 1.01, "Both claims hold together on this set-up, but not at the paper's magnitudes: (a) and (b) fall short", "and both at"),
        (3.0, 0.4, "The two claims do not hold together on this set-up: (b) fails", "hold together on this set-up,"),
        (1.0, 1.0, "The two claims do not hold together on this set-up: (a) and (b) fail", "Both claims hold"),
    ],
)
def test_the_together_sentence_follows_the_numbers(ratio_a, ratio_b, start, absent):
    text = together_sentence(list(verdicts(metrics(ratio_a, ratio_b)).values()))
    assert text.startswith(start)
    assert absent not in text
    assert f"ratio (a) {ratio_a:.3g}" in text and f"ratio (b) {ratio_b:.3g}" in text


def _setup(run, ratio_a, ratio_b, d_fajen=0.1):
    m = metrics(ratio_a, ratio_b, d_fajen=d_fajen)
    return toy.Setup(run, {"bump": 0.0, "duration": 0.2, "start": [0, 0], "goal": [1, 0], "obstacle": [0.3, 0.001], "safety_radius": 0.05},
                     m, claim_verdicts(m, 0.05, 101, {"khatib": 201, "fajen": 201}), 101)


def test_table1_md_words_follow_the_numbers_both_ways():
    ok, short, fails = _setup("ok", 3.0, 1.2), _setup("short", 1.12, 1.14), _setup("fails", 3.0, 0.4, d_fajen=0.03)
    text = toy.table1_markdown([short, fails])
    assert "Of the 2 set-ups shown, both claims hold together in 1 (short), and together at the paper's magnitudes in 0." in text
    assert "do not hold together at the paper's magnitudes in any of the 2 set-ups shown." in text
    assert "Fajen passes 0.03 m from the obstacle (does not keep the 0.05 m radius)" in text
    assert "| the Fajen path keeps the safety radius | min_obstacle_distance_fajen | 0.03 m | >= 0.05 m | 201 | fails |" in text
    text = toy.table1_markdown([ok, fails])
    assert "together at the paper's magnitudes in 1 (ok)." in text
    assert "hold together at the paper's magnitudes in 1 of the 2 set-ups shown." in text
    assert "do not hold together at the paper's magnitudes" not in text


def test_scan_categories_and_counts_on_a_hand_made_grid():
    ma, mb = MAGNITUDE_RATIO["procrustes"], MAGNITUDE_RATIO["rmse"]
    ratio_a = np.array([[1.0, 1.5, 0.5, 1.5, ma, 2.0]])
    ratio_b = np.array([[1.0, 0.5, 1.5, 1.02, mb, 2.0]])
    valid = np.array([[1, 1, 1, 1, 1, 0]])
    safe = np.array([[True, True, True, False, True, True]])
    assert toy.scan_categories(ratio_a, ratio_b, valid).tolist() == [[0, 1, 2, 3, 4, 5]]
    c = toy.scan_counts(ratio_a, ratio_b, valid, safe)
    assert (c.total, c.valid, c.a, c.b, c.both, c.both_magnitude, c.both_safe, c.a_magnitude) == (6, 5, 3, 3, 2, 1, 1, 1)
    assert c.best_a_where_both == pytest.approx(ma) and c.best_b_where_a_magnitude == pytest.approx(mb)
    text = c.sentence(np.array([0.0]), np.arange(6) * 0.1 + 0.1)
    assert "(a) holds in 3, (b) in 3, both together in 2 (1 of them with both fields keeping the safety radius), and both at the paper's magnitudes in 1." in text
    assert "1 more having failed" in text
