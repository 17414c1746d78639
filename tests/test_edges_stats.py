"""Edge regimes of core.stats: ties (exact and within the resolution), constant inputs, too few
pairs, NaN, and the median of ratios, all against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.core import stats


def test_spearman_with_a_tie_uses_average_ranks():
    # ranks x: 1, 2.5, 2.5, 4; y: 1, 2, 3, 4 -> r = 4.5 / sqrt(4.5 * 5) = 3 / sqrt(10)
    x, y = np.array([1.0, 2.0, 2.0, 3.0]), np.array([10.0, 20.0, 30.0, 40.0])
    assert stats.spearman(x, y) == pytest.approx(3 / math.sqrt(10), rel=1e-15)
    assert stats.spearman(y, x) == pytest.approx(3 / math.sqrt(10), rel=1e-15)
    assert stats.spearman(x, -y) == pytest.approx(-3 / math.sqrt(10), rel=1e-15)


def test_spearman_treats_values_within_the_resolution_as_tied():
    y = np.array([10.0, 20.0, 30.0, 40.0])
    near = np.array([1.0, 2.0, 2.0 + 2e-10, 3.0])  # 2e-10 / 3 < 1e-9 of the largest magnitude: a tie
    assert stats.spearman(near, y) == pytest.approx(3 / math.sqrt(10), rel=1e-15)
    apart = np.array([1.0, 2.0, 2.0 + 1e-8, 3.0])  # well above the resolution: a strict order
    assert stats.spearman(apart, y) == 1.0
    # the resolution is relative to the largest magnitude: at 1e6 a gap of 1e-4 is a tie, at 1e-12
    # a gap of 1e-13 is an order
    assert stats.spearman(1e6 + near * 5e4, y) == pytest.approx(3 / math.sqrt(10), rel=1e-15)
    assert stats.spearman(np.array([1.0, 2.0, 2.0 + 1e-4, 3.0]) * 1e6, y) == 1.0
    assert stats.spearman(np.array([1e6, 2e6, 2e6 + 1e-4, 3e6]), y) == pytest.approx(3 / math.sqrt(10), rel=1e-15)
    assert stats.spearman(np.array([1.0, 2.0, 2.1, 3.0]) * 1e-12, y) == 1.0
    # the order of last-bit noise does not decide anything
    noisy = np.array([1.0, 2.0, np.nextafter(2.0, 0.0), 3.0])
    assert stats.spearman(noisy, y) == pytest.approx(3 / math.sqrt(10), rel=1e-15)


def test_spearman_is_nan_when_there_is_no_order_to_correlate():
    y = np.array([1.0, 2.0, 3.0])
    assert math.isnan(stats.spearman(np.array([1.0, 2.0]), np.array([3.0, 4.0])))  # n < 3
    assert math.isnan(stats.spearman(np.array([5.0, 5.0, 5.0]), y))  # constant
    assert math.isnan(stats.spearman(np.array([5.0, 5.0 + 1e-12, 5.0 - 1e-12]), y))  # constant after snapping
    assert math.isnan(stats.spearman(np.zeros(3), y))  # all zero
    assert math.isnan(stats.spearman(np.array([1.0, np.nan, 3.0]), y))  # a missing value
    # three exactly ordered values are enough
    assert stats.spearman(np.array([1.0, 2.0, 3.0]), np.array([3.0, 2.0, 1.0])) == -1.0
    with pytest.raises(ValueError, match="equal length"):
        stats.spearman(np.zeros(3), np.zeros(4))


def test_paired_share_counts_ties_as_one_half():
    a = np.array([3.0, 1.0, 2.0, 2.0, 0.0])
    b = np.array([1.0, 3.0, 2.0, 2.0 * (1 + 5e-10), 0.0])  # win, loss, tie, tie within resolution, tie at 0
    share, n = stats.paired_share(a, b)
    assert share == (1 + 0 + 0.5 + 0.5 + 0.5) / 5 and n == 5
    # just above the resolution the larger wins
    assert stats.paired_share(np.array([2.0 * (1 + 2e-9)]), np.array([2.0]))[0] == 1.0
    assert stats.paired_share(np.array([2.0]), np.array([2.0 * (1 + 2e-9)]))[0] == 0.0
    # the resolution is relative to the pair's larger magnitude, also for negative values
    assert stats.paired_share(np.array([-1e6]), np.array([-1e6 - 1e-4]))[0] == 0.5
    share, n = stats.paired_share(np.array([]), np.array([]))
    assert math.isnan(share) and n == 0


def test_median_ratio_by_hand():
    assert stats.median_ratio(np.array([2.0, 9.0, 4.0]), np.array([1.0, 3.0, 1.0])) == 3.0  # ratios 2, 3, 4
    assert stats.median_ratio(np.array([2.0, 9.0, 4.0, 10.0]), np.array([1.0, 3.0, 1.0, 1.0])) == 3.5  # even: mean of 3 and 4
    assert math.isnan(stats.median_ratio(np.array([1.0, 2.0]), np.array([1.0, 0.0])))
    assert math.isnan(stats.median_ratio(np.array([]), np.array([])))
    assert math.isnan(stats.median_ratio(np.array([1.0, np.nan, 3.0]), np.ones(3)))
