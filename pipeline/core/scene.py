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


def path_size(x: np.ndarray) -> float:
    """The size of a path x (K, d), m: the largest side of its bounding box (1 m for the toy's
    path from (0, 0) to (1, 0) with its 5 cm bump)."""
    x = np.asarray(x, dtype=float)
    return float((x.max(axis=0) - x.min(axis=0)).max())


def point_on_path(x: np.ndarray, at: float, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """The point at fraction ``at`` of a polyline's arc length, moved ``offset`` along its left
    normal there.

    The polyline is x (K, d), its samples joined by straight segments (repeated samples are
    skipped). The foot is the point at arc length ``at`` times the whole length, on the segment that
    holds it (the later one at a sample); the left normal is that segment's direction turned by
    +pi/2, so a positive offset lies to the left of the motion. In 3-D a path has no one left
    normal, and ``offset`` must be 0.

    Parameters
    ----------
    x : ndarray, shape (K, d), m
    at : float
        In [0, 1].
    offset : float
        m.

    Returns
    -------
    point : ndarray, shape (d,)
        The foot moved by ``offset``, m.
    foot : ndarray, shape (d,)
        m.
    length : float
        The polyline's arc length, m.

    Raises
    ------
    ValueError
        A path of no length, ``at`` outside [0, 1], or an offset in 3-D.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"need a path of shape (K >= 2, d), got {x.shape}")
    if not 0.0 <= at <= 1.0:
        raise ValueError(f"at must lie in [0, 1], got {at:g}")
    steps = np.linalg.norm(np.diff(x, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 0])
    x, steps = x[keep], steps[steps > 0]
    if steps.size == 0:
        raise ValueError("the path has no length: it stands at one point")
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    length = float(arc[-1])
    target = at * length
    k = int(np.clip(np.searchsorted(arc, target, side="right") - 1, 0, steps.size - 1))
    direction = (x[k + 1] - x[k]) / steps[k]
    foot = x[k] + (target - arc[k]) * direction
    if offset == 0.0:
        return foot, foot, length
    if x.shape[1] != 2:
        raise ValueError("a path in 3-D has no one left normal: an offset needs a 2-D path")
    normal = np.array([-direction[1], direction[0]])
    return foot + offset * normal, foot, length
