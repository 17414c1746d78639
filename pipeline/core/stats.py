"""Statistics the verdicts are computed from: rank correlation with ties, and paired comparisons.

Values that differ only in their last bits are physically equal, and their order must not decide a
statistic: both functions first round their inputs to a relative resolution, so such values tie.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata

# Relative resolution below which two values count as equal (far above rounding, far below physics).
RESOLUTION = 1e-9


def _snap(values: np.ndarray, resolution: float) -> np.ndarray:
    """Values rounded to ``resolution`` times their largest magnitude, so near-equal ones tie."""
    values = np.asarray(values, dtype=float)
    scale = np.max(np.abs(values)) if values.size else 0.0
    if scale == 0.0:
        return values.copy()
    step = resolution * scale
    return np.round(values / step) * step


def spearman(x: np.ndarray, y: np.ndarray, resolution: float = RESOLUTION) -> float:
    """Spearman's rank correlation with ties given their average rank, after snapping.

    Parameters
    ----------
    x, y : ndarray, shape (n,)

    Returns
    -------
    float
        In [-1, 1]; NaN when n < 3 or either variable is constant after snapping (no order to
        correlate).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"need two vectors of equal length, got {x.shape} and {y.shape}")
    if x.shape[0] < 3:
        return float("nan")
    rx, ry = rankdata(_snap(x, resolution)), rankdata(_snap(y, resolution))
    if np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def paired_share(a: np.ndarray, b: np.ndarray, resolution: float = RESOLUTION) -> tuple[float, int]:
    """Share of pairs where a > b, ties (within ``resolution`` of the pair's larger value) counting
    one half, and the number of pairs.

    Parameters
    ----------
    a, b : ndarray, shape (n,)

    Returns
    -------
    share : float
        In [0, 1]; NaN for n = 0.
    n : int
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"need two vectors of equal length, got {a.shape} and {b.shape}")
    n = a.shape[0]
    if n == 0:
        return float("nan"), 0
    tie = np.abs(a - b) <= resolution * np.maximum(np.abs(a), np.abs(b))
    wins = np.where(tie, 0.5, (a > b).astype(float))
    return float(wins.mean()), n


def median_ratio(a: np.ndarray, b: np.ndarray) -> float:
    """Median of a / b over pairs; NaN if any b is 0 or there are no pairs.

    Parameters
    ----------
    a, b : ndarray, shape (n,)
        Positive values.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size == 0 or np.any(b == 0):
        return float("nan")
    return float(np.median(a / b))
