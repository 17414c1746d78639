"""Random scenes for a sweep (issue 23): a sweep file's ``scenes:`` section, drawn once from its seed.

    scenes:
      seed: 20261222           # every scene of the sweep is drawn from this seed, in order
      count: 30                # scenes
      obstacles: [1, 3]        # obstacles per scene, uniform over the integers in between
      anchors: [[x, y, z], ...]  # a polyline the centres are drawn along (the demonstrated path)
      offset: 0.03             # m, each centre: a uniform point of the polyline + a uniform offset per axis
      radius: [0.0, 0.04]      # m, uniform
      moving: 0.3              # the probability that an obstacle moves at a constant velocity
      speed: [0.005, 0.02]     # m/s, uniform, in a uniform random direction
      safety_radius: 0.05      # m, the scene's one safety radius

The scenes become the zipped key ``obstacles`` of the sweep (with ``obstacle=null`` set), so each
scene is a variant, run under each of the sweep's seeds.
"""

from __future__ import annotations

import numpy as np

from pipeline.errors import LamicError

KEYS = {"seed", "count", "obstacles", "anchors", "offset", "radius", "moving", "speed", "safety_radius"}
MAX_SCENES = 1000


def draw(spec: dict, where: str) -> list[list[dict]]:
    """The scenes of a ``scenes:`` section: ``count`` lists of obstacle mappings, as a config's
    ``obstacles`` takes them. Refuses a bad section with a LamicError naming ``where`` and the key."""
    if not isinstance(spec, dict):
        raise LamicError(f"{where}: expected a mapping with {', '.join(sorted(KEYS))}")
    missing, unknown = sorted(KEYS - set(spec)), sorted(set(spec) - KEYS)
    if missing or unknown:
        raise LamicError(f"{where}: {'missing key ' + repr(missing[0]) if missing else 'unknown key ' + repr(unknown[0])};"
                         f" a scenes section has {', '.join(sorted(KEYS))}")
    seed, count = _integer(spec, "seed", where, 0, 2**63 - 1), _integer(spec, "count", where, 1, MAX_SCENES)
    fewest, most = _pair(spec, "obstacles", where, 1, 20, integer=True)
    radius = _pair(spec, "radius", where, 0.0, 1.0)
    speed = _pair(spec, "speed", where, 0.0, 10.0)
    offset = _number(spec, "offset", where, 0.0, 10.0)
    moving = _number(spec, "moving", where, 0.0, 1.0)
    safety = _number(spec, "safety_radius", where, 1e-9, 10.0)
    anchors = np.asarray(_anchors(spec.get("anchors"), where), dtype=float)
    rng = np.random.default_rng(seed)
    # the polyline by arc length, so that a uniform draw is uniform along the path
    lengths = np.linalg.norm(np.diff(anchors, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    scenes = []
    for _ in range(count):
        scene = []
        for _ in range(int(rng.integers(fewest, most + 1))):
            s = rng.uniform(0.0, arc[-1]) if arc[-1] > 0 else 0.0
            along = np.array([np.interp(s, arc, anchors[:, j]) for j in range(anchors.shape[1])])
            centre = along + rng.uniform(-offset, offset, anchors.shape[1])
            obstacle = {"position": _rounded(centre), "radius": round(float(rng.uniform(*radius)), 4), "safety_radius": safety}
            if rng.uniform() < moving:
                direction = rng.normal(size=anchors.shape[1])
                velocity = direction / np.linalg.norm(direction) * rng.uniform(*speed)
                obstacle["velocity"] = _rounded(velocity)
            scene.append(obstacle)
        scenes.append(scene)
    return scenes


def columns(scene: list[dict]) -> dict:
    """What a summary shows of a drawn scene: ``scene`` (its digest, the same in every seed's
    variant), the number of obstacles, of moving ones, and the largest radius (m)."""
    import hashlib
    import json

    digest = hashlib.sha256(json.dumps(scene, sort_keys=True).encode()).hexdigest()[:8]
    return {
        "scene": digest,
        "scene obstacles": len(scene),
        "scene moving": sum(1 for o in scene if any(o.get("velocity", [0.0]))),
        "scene largest radius": max(o.get("radius", 0.0) for o in scene),
    }


def _rounded(v: np.ndarray) -> list[float]:
    return [round(float(c), 4) for c in v]  # 0.1 mm: readable in the resolved config, and exact from then on


def _number(spec: dict, key: str, where: str, lo: float, hi: float) -> float:
    value = spec[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise LamicError(f"{where}: {key}: expected a number in [{lo:g}, {hi:g}], got {value!r}"[:200])
    return float(value)


def _integer(spec: dict, key: str, where: str, lo: int, hi: int) -> int:
    value = spec[key]
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise LamicError(f"{where}: {key}: expected an integer in [{lo}, {hi}], got {value!r}"[:200])
    return value


def _pair(spec: dict, key: str, where: str, lo: float, hi: float, integer: bool = False):
    value = spec[key]
    kind = int if integer else (int, float)
    if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, kind) and not isinstance(v, bool) for v in value)
            and lo <= value[0] <= value[1] <= hi):
        what = "integers" if integer else "numbers"
        raise LamicError(f"{where}: {key}: expected [low, high], {what} with {lo:g} <= low <= high <= {hi:g}, got {value!r}"[:200])
    return tuple(value)


def _anchors(value, where: str) -> list:
    ok = (isinstance(value, list) and 1 <= len(value) <= 1000
          and all(isinstance(p, list) and len(p) in (2, 3) and len(p) == len(value[0]) for p in value)
          and all(isinstance(c, (int, float)) and not isinstance(c, bool) and abs(c) <= 1e6 for p in value for c in p))
    if not ok:
        raise LamicError(f"{where}: anchors: expected a list of 1-1000 points, each of 2 or 3 coordinates (m)")
    return value
