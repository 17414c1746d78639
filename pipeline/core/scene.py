"""Obstacle scenes as arrays: where each obstacle's centre is, and how fast it moves, at each instant.

An obstacle is a sphere of radius r (m; 0 is the paper's point). Its centre stands still, moves at
a constant velocity from its position at t = 0, or follows a path of waypoints (t_i, c_i) linearly
interpolated between them (the velocity is then piecewise constant: the slope of the segment an
instant falls in, the later segment at a waypoint). Every function is pure and vectorised over the
time grid; the fields of core.fields take the tracks these return.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def tracks(
    t: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    paths: Sequence[np.ndarray | None],
) -> tuple[np.ndarray, np.ndarray]:
    """Centres and centre velocities of M obstacles on a time grid.

    Parameters
    ----------
    t : ndarray, shape (T,)
        s.
    positions : ndarray, shape (M, d)
        Each centre at t = 0, m (ignored for an obstacle with a path).
    velocities : ndarray, shape (M, d)
        Constant velocities, m/s (0 for a static obstacle; ignored with a path).
    paths : sequence of M entries, each None or ndarray of shape (W, 1 + d), W >= 2
        Waypoints (t_i s, c_i m) with increasing t_i; the path must cover t (the config checks it).

    Returns
    -------
    centres : ndarray, shape (T, M, d)
        m.
    rates : ndarray, shape (T, M, d)
        m/s.
    """
    t = np.asarray(t, dtype=float)
    positions = np.asarray(positions, dtype=float)
    velocities = np.asarray(velocities, dtype=float)
    m, d = positions.shape
    if velocities.shape != (m, d) or len(paths) != m:
        raise ValueError(f"need positions and velocities (M, d) and M paths; got {positions.shape}, {velocities.shape}, {len(paths)}")
    centres = positions[None] + t[:, None, None] * velocities[None]
    rates = np.broadcast_to(velocities[None], (t.shape[0], m, d)).copy()
    for i, path in enumerate(paths):
        if path is None:
            continue
        path = np.asarray(path, dtype=float)
        times, points = path[:, 0], path[:, 1:]
        if points.shape[1] != d or times.shape[0] < 2 or not (np.diff(times) > 0).all():
            raise ValueError(f"path {i}: need (W >= 2, 1 + {d}) waypoints with increasing times, got shape {path.shape}")
        # segment s holds [times[s], times[s + 1]); an instant on a waypoint takes the later segment
        segment = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
        slope = np.diff(points, axis=0) / np.diff(times)[:, None]
        rates[:, i] = slope[segment]
        centres[:, i] = points[segment] + (t - times[segment])[:, None] * slope[segment]
    return centres, rates


def surface_distances(x: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Distance from points to each obstacle's surface, negative inside.

    Parameters
    ----------
    x : ndarray, shape (..., d)
        m.
    centres : ndarray, shape (..., M, d)
        m, broadcast against x's leading dimensions.
    radii : ndarray, shape (M,) or (..., M)
        m.

    Returns
    -------
    ndarray, shape (..., M)
        m.
    """
    x = np.asarray(x, dtype=float)
    return np.linalg.norm(x[..., None, :] - centres, axis=-1) - radii


def check_batch(centres, rates, radii, gamma, beta, samples: int) -> None:
    """Refuse a batch of scenes of the wrong shapes, as the rollouts take them: centres and rates
    (B, Tc, M, 3) with Tc 1 (static) or ``samples`` (n_steps + 1) and M >= 1, radii (B, M), gamma
    and beta (B,). The compiled kernel reads them without bounds checks, so both paths call this."""
    shape = np.shape(centres)
    ok = len(shape) == 4 and shape[3] == 3 and shape[1] in (1, samples) and shape[2] >= 1
    if not ok or np.shape(rates) != shape or np.shape(radii) != (shape[0], shape[2]) \
            or np.shape(gamma) != shape[:1] or np.shape(beta) != shape[:1]:
        raise ValueError(
            f"need centres and rates (B, Tc, M, 3) with Tc in (1, {samples}), radii (B, M), gamma and beta (B,); got centres "
            f"{shape}, rates {np.shape(rates)}, radii {np.shape(radii)}, gamma {np.shape(gamma)}, beta {np.shape(beta)}"
        )
