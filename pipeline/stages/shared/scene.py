"""A config's scene as the arrays core.scene and core.fields take, for every stage that needs it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.core import scene as scene_core


@dataclass(frozen=True)
class Scene:
    """M obstacles in d dimensions: centres at t = 0 (M, d) m, constant velocities (M, d) m/s,
    waypoint paths (M entries, None or (W, 1 + d)), radii (M,) m, and the one safety radius, m."""

    positions: np.ndarray
    velocities: np.ndarray
    paths: tuple[np.ndarray | None, ...]
    radii: np.ndarray
    safety: float

    @property
    def size(self) -> int:
        return int(self.radii.shape[0])

    @property
    def static(self) -> bool:
        return all(p is None for p in self.paths) and not self.velocities.any()

    def tracks(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (T, M, d) m and their velocities (T, M, d) m/s at the times t (T,) s."""
        return scene_core.tracks(t, self.positions, self.velocities, self.paths)

    def distances(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Each sample's distance to each obstacle's surface, (K, M) m, for a path x (K, d) at times t (K,) s."""
        centres, _ = self.tracks(t)
        return scene_core.surface_distances(x, centres, self.radii)


def scene_of(config, dim: int | None = None) -> Scene:
    """The config's obstacles (``obstacles``, or the ``obstacle`` shorthand) as a Scene; ``dim``
    keeps the first coordinates only (the toy's report draws in 2-D)."""
    obstacles = config.scene
    d = dim or obstacles[0].dim
    zero = [0.0] * d
    positions = np.array([(o.position or zero)[:d] for o in obstacles], dtype=float)
    velocities = np.array([(o.velocity or zero)[:d] for o in obstacles], dtype=float)
    paths = tuple(None if o.path is None else np.asarray(o.path, dtype=float)[:, : 1 + d] for o in obstacles)
    radii = np.array([o.radius for o in obstacles], dtype=float)
    return Scene(positions, velocities, paths, radii, float(config.safety_radius))
