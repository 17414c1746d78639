"""A config's scene as the arrays core.scene and core.fields take, for every stage that needs it.

The toy with LASA or recorded demonstrations (config.ToyConfig.resolves_scene) knows its scene only
once it has the path: train-cdmp places each obstacle given by ``at`` on it and reads the safety
radius as a fraction of its size (``resolve_scene``), records both in cdmp.h5 (``scene/*``), and
every later stage reads them there (``resolved_scene``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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
    keeps the first coordinates only (the toy's report draws in 2-D). An obstacle placed on the
    path (``at``) stands at the origin here: ``resolve_scene`` and ``resolved_scene`` place it."""
    obstacles = config.scene
    d = dim or obstacles[0].dim or config.robot.dim
    zero = [0.0] * d
    positions = np.array([(o.position or zero)[:d] for o in obstacles], dtype=float)
    velocities = np.array([(o.velocity or zero)[:d] for o in obstacles], dtype=float)
    paths = tuple(None if o.path is None else np.asarray(o.path, dtype=float)[:, : 1 + d] for o in obstacles)
    radii = np.array([o.radius for o in obstacles], dtype=float)
    return Scene(positions, velocities, paths, radii, float(config.safety_radius))


def resolve_scene(config, x: np.ndarray) -> tuple[Scene, float, float]:
    """train-cdmp's scene on the path x (K, d) m the DMP learns from, for a config that
    ``resolves_scene``: each obstacle given by ``at`` stands at that fraction of the path's arc
    length, ``offset`` m along its left normal (core.scene.point_on_path), and the safety radius is
    ``safety_radius`` times the path's size (core.scene.path_size). Returns the scene, the size and
    the arc length, m. Raises ValueError for a path of no length."""
    base = scene_of(config)
    positions = base.positions.copy()
    length = float(np.sum(np.linalg.norm(np.diff(x, axis=0), axis=1)))
    for i, obstacle in enumerate(config.scene):
        if getattr(obstacle, "on_path", False):
            positions[i], _, length = scene_core.point_on_path(x, obstacle.at, obstacle.offset)
    size = scene_core.path_size(x)
    return replace(base, positions=positions, safety=float(config.safety_radius) * size), size, length


def resolved_scene(config, cdmp, dim: int | None = None) -> Scene:
    """The scene every stage after train-cdmp uses: the config's, or, for a config that
    ``resolves_scene``, the one train-cdmp recorded in cdmp.h5 (``scene/positions`` (M, d) m and
    ``scene/safety_radius`` m); ``dim`` as for ``scene_of``."""
    base = scene_of(config, dim)
    if not getattr(config, "resolves_scene", False):
        return base
    positions = cdmp.array("scene/positions", (base.size, None))[:, : base.positions.shape[1]]
    return replace(base, positions=positions, safety=float(cdmp.array("scene/safety_radius", ())))
