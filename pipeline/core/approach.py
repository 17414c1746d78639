"""How a path passes an obstacle: the side the field steered it to, and how much reach was left.

A field that meets an obstacle almost dead ahead must choose a side, and on an arm the sides are
not alike: steering *outside* (away from the shoulder) spends reach the arm may not have, steering
*inside* folds the arm. These are read at the closest approach of the avoiding path, against the
same instant of the path without a field:

* the steering displacement d = x_avoid(k*) - x_free(k*), m, split into its vertical part (up is
  +z: *above* or *below*) and its radial part along the free path's direction from the shoulder
  (*outside* or *inside* the arm's reach);
* the reach margin, reach - |x_avoid(k*) - shoulder|, m: how far the hand still was from the arm's
  full stretch where it passed the obstacle.

Pure numerics: arrays in, arrays out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Passage:
    """An avoiding path's passage of an obstacle.

    Attributes
    ----------
    step : int
        k*, the avoiding path's closest approach.
    vertical, radial : float
        The steering displacement's upward part and its part away from the shoulder, m.
    reach_margin : float
        reach - |x_avoid(k*) - shoulder|, m.
    side : str
        "above" or "below", then "outside" or "inside", the larger part first, e.g. "below, inside".
    """

    step: int
    vertical: float
    radial: float
    reach_margin: float
    side: str


def passage(free: np.ndarray, avoiding: np.ndarray, obstacle, shoulder, reach: float) -> Passage:
    """The passage of ``avoiding`` (K, 3) m, against ``free`` (K, 3) m at the same instants, of an
    obstacle (3,) m, for an arm whose shoulder is at (3,) m and whose reach is ``reach`` m."""
    free, avoiding = np.asarray(free, dtype=float), np.asarray(avoiding, dtype=float)
    obstacle, shoulder = np.asarray(obstacle, dtype=float), np.asarray(shoulder, dtype=float)
    k = int(np.argmin(np.linalg.norm(avoiding - obstacle, axis=1)))
    shift = avoiding[k] - free[k]
    outward = free[k] - shoulder
    outward = outward / np.linalg.norm(outward)
    vertical, radial = float(shift @ UP), float(shift @ outward)
    parts = [("above" if vertical >= 0 else "below", abs(vertical)), ("outside" if radial >= 0 else "inside", abs(radial))]
    parts.sort(key=lambda p: -p[1])
    margin = float(reach - np.linalg.norm(avoiding[k] - shoulder))
    return Passage(k, vertical, radial, margin, ", ".join(name for name, _ in parts))


def reach(fk_jacobian, lower: np.ndarray, upper: np.ndarray, shoulder, rng: np.random.Generator, *,
          samples: int = 4096, starts: int = 8, steps: int = 200, rate: float = 2.0) -> float:
    """An arm's reach, m: the largest shoulder-to-hand distance within the joint limits.

    ``samples`` configurations are drawn uniformly within the limits (n,) rad; the ``starts``
    farthest are refined by ``steps`` of projected gradient ascent on |x - shoulder|^2 / 2 (step
    ``rate`` rad per m^2), clipped to the limits. ``fk_jacobian``: q (B, n) -> x (B, 3) m,
    J (B, 3, n) m/rad. A local maximum, so at most the true reach; on the iCub arm the sampled
    maximum alone (0.3218 m) is 1.6 mm short of the refined one (0.3235 m)."""
    shoulder = np.asarray(shoulder, dtype=float)
    q = rng.uniform(lower, upper, size=(samples, len(lower)))
    x, _ = fk_jacobian(q)
    q = q[np.argsort(-np.linalg.norm(x - shoulder, axis=1))[:starts]]
    for _ in range(steps):
        x, jac = fk_jacobian(q)
        q = np.clip(q + rate * np.einsum("bi,bij->bj", x - shoulder, jac), lower, upper)
    return float(np.max(np.linalg.norm(fk_jacobian(q)[0] - shoulder, axis=1)))
