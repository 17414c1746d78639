"""Imitation metrics: the Procrustes distance of Algorithm 1 (eq. 15-20) and the RMSE.

Curves are arrays of shape (K, d), d = 2 or 3, with sample k of one curve matched to sample k of
the other (time-indexed correspondence).
"""

from __future__ import annotations

import numpy as np


def _pair(x1: np.ndarray, x2: np.ndarray, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(x1, dtype=float)
    b = np.asarray(x2, dtype=float)
    for name, c in (("first", a), ("second", b)):
        if c.ndim != 2 or c.shape[1] not in (2, 3):
            raise ValueError(f"the {name} curve must have shape (K, d) with d = 2 or 3, got {c.shape}")
        if not np.all(np.isfinite(c)):
            k = int(np.argwhere(~np.isfinite(c))[0][0])
            raise ValueError(f"the {name} curve has a non-finite value at sample {k}")
    if a.shape != b.shape:
        raise ValueError(f"curves of different shapes cannot be compared: {a.shape} and {b.shape}")
    if a.shape[0] < min_points:
        raise ValueError(f"need at least {min_points} points per curve, got {a.shape[0]}")
    return a, b


def normalise(curve: np.ndarray) -> np.ndarray:
    """Remove translation (15) and scale (16)-(17): zero mean and unit RMS distance to the origin.

    Parameters
    ----------
    curve : ndarray, shape (K, d)

    Returns
    -------
    ndarray, shape (K, d)

    Raises
    ------
    ValueError
        If the curve is collapsed to a point (zero RMS size).
    """
    centred = curve - curve.mean(axis=0)
    size = np.sqrt(np.sum(centred**2) / curve.shape[0])
    if size <= 1e-12 * max(1.0, float(np.abs(curve).max())):
        raise ValueError("a curve collapsed to a point has no shape to compare")
    return centred / size


def optimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The proper rotation W minimising sum_k |a_k - W b_k|^2, eq. (18)-(19).

    With U S V^T the SVD of M = sum_k a_k b_k^T, W = U diag(1, .., 1, sign det(U V^T)) V^T
    (Kabsch 1976; Umeyama 1991): flipping the weakest singular direction when needed excludes
    reflections, so det W = +1.

    Parameters
    ----------
    a, b : ndarray, shape (K, d)

    Returns
    -------
    ndarray, shape (d, d)
    """
    u, _, vt = np.linalg.svd(a.T @ b)
    signs = np.ones(a.shape[1])
    signs[-1] = np.sign(np.linalg.det(u @ vt)) or 1.0
    return (u * signs) @ vt


def procrustes_distance(x1: np.ndarray, x2: np.ndarray) -> float:
    """Procrustes distance of Algorithm 1: translation, scale and rotation removed, no reflection.

    d = sqrt(sum_k |x1~_k - W x2~_k|^2), eq. (20), where ~ is the normalisation of (15)-(17) and W
    the optimal proper rotation. Each normalised curve has sum_k |x~_k|^2 = K, so d lies in
    [0, 2 sqrt(K)] and grows with the number of samples K: compare distances at equal K only.

    Parameters
    ----------
    x1, x2 : ndarray, shape (K, d)
        K >= 3 samples, d = 2 or 3, both finite and not collapsed to a point.

    Returns
    -------
    float
        Dimensionless.
    """
    a, b = _pair(x1, x2, min_points=3)
    a, b = normalise(a), normalise(b)
    w = optimal_rotation(a, b)
    return float(np.sqrt(np.sum((a - b @ w.T) ** 2)))


def procrustes_distance_batch(curves: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``procrustes_distance`` of each of B curves to one reference, vectorised.

    Parameters
    ----------
    curves : ndarray, shape (B, K, d)
    reference : ndarray, shape (K, d)

    Returns
    -------
    ndarray, shape (B,)
    """
    curves = np.asarray(curves, dtype=float)
    ref = normalise(_pair(reference, reference, min_points=3)[0])
    if curves.ndim != 3 or curves.shape[1:] != ref.shape:
        raise ValueError(f"need curves of shape (B, {ref.shape[0]}, {ref.shape[1]}), got {curves.shape}")
    if not np.all(np.isfinite(curves)):
        raise ValueError("a curve has a non-finite value")
    k = curves.shape[1]
    centred = curves - curves.mean(axis=1, keepdims=True)
    size = np.sqrt(np.sum(centred**2, axis=(1, 2)) / k)
    if np.any(size <= 1e-12 * np.maximum(1.0, np.abs(curves).max(axis=(1, 2)))):
        raise ValueError("a curve collapsed to a point has no shape to compare")
    a = centred / size[:, None, None]
    # Kabsch for every curve: W = U diag(1, .., sign det(U V^T)) V^T, M = sum_k ref_k a_k^T
    u, _, vt = np.linalg.svd(np.einsum("kd,bke->bde", ref, a))
    signs = np.ones((curves.shape[0], ref.shape[1]))
    signs[:, -1] = np.where(np.linalg.det(u @ vt) < 0, -1.0, 1.0)
    w = (u * signs[:, None, :]) @ vt
    return np.sqrt(np.sum((ref[None] - a @ w.transpose(0, 2, 1)) ** 2, axis=(1, 2)))


def rmse(x1: np.ndarray, x2: np.ndarray) -> float:
    """Root mean square of the pointwise Euclidean distance, sqrt(mean_k |x1_k - x2_k|^2).

    Parameters
    ----------
    x1, x2 : ndarray, shape (K, d)

    Returns
    -------
    float
        In the curves' unit.
    """
    a, b = _pair(x1, x2, min_points=1)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def min_distance(curve: np.ndarray, point: np.ndarray) -> tuple[float, int]:
    """Smallest distance from the samples of a curve to a point, and the sample where it occurs.

    Parameters
    ----------
    curve : ndarray, shape (K, d)
    point : ndarray, shape (d,)

    Returns
    -------
    (float, int)
        The distance in the curve's unit and its sample index.
    """
    dist = np.linalg.norm(np.asarray(curve, dtype=float) - np.asarray(point, dtype=float), axis=1)
    k = int(np.argmin(dist))
    return float(dist[k]), k
