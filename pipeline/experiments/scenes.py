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
      ends:                    # optional: keep the motion's ends clear
        start: [x, y, z]       # m, where the hand starts (t = 0)
        goal: [x, y, z]        # m, where it ends (t = duration)
        duration: 8.0          # s
        margin: 0.04           # m, beyond radius + safety radius: the ends' spread over seeds

With ``ends``, an obstacle whose centre is within radius + safety radius + margin of the start at
t = 0, or of the goal at t = duration, is drawn again (from the same generator, so the scenes stay
a function of the seed): train-cdmp refuses a scene whose obstacle covers an end, and a case that
cannot start says nothing about avoidance. The scenes are then drawn from the distribution
conditioned on clear ends.

The scenes become the zipped key ``obstacles`` of the sweep (with ``obstacle=null`` set), so each
scene is a variant, run under each of the sweep's seeds.
"""

from __future__ import annotations

import numpy as np

from pipeline.errors import LamicError

KEYS = {"seed", "count", "obstacles", "anchors", "offset", "radius", "moving", "speed", "safety_radius"}
OPTIONAL = {"ends"}
END_KEYS = {"start", "goal", "duration", "margin"}
MAX_SCENES = 1000
MAX_DRAWS = 1000  # per obstacle: a distribution whose ends leave no room is refused, not looped on


def draw(spec: dict, where: str) -> list[list[dict]]:
    """The scenes of a ``scenes:`` section: ``count`` lists of obstacle mappings, as a config's
    ``obstacles`` takes them. Refuses a bad section with a LamicError naming ``where`` and the key."""
    if not isinstance(spec, dict):
        raise LamicError(f"{where}: expected a mapping with {', '.join(sorted(KEYS))}")
    missing, unknown = sorted(KEYS - set(spec)), sorted(set(spec) - KEYS - OPTIONAL)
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
    ends = _ends(spec.get("ends"), where, anchors.shape[1]) if "ends" in spec else None
    rng = np.random.default_rng(seed)
    # the polyline by arc length, so that a uniform draw is uniform along the path
    lengths = np.linalg.norm(np.diff(anchors, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    scenes = []
    for _ in range(count):
        scene = []
        for _ in range(int(rng.integers(fewest, most + 1))):
            for _ in range(MAX_DRAWS):
                obstacle = _obstacle(rng, anchors, arc, offset, radius, moving, speed, safety)
                if ends is None or _clear(obstacle, ends, safety):
                    break
            else:
                raise LamicError(f"{where}: ends: no obstacle of {MAX_DRAWS} drawn keeps the start and goal clear;"
                                 " move the anchors away from them or lower ends.margin")
            scene.append(obstacle)
        scenes.append(scene)
    return scenes


def _obstacle(rng, anchors, arc, offset, radius, moving, speed, safety) -> dict:
    """One obstacle: a uniform point along the anchors' polyline plus a uniform offset per axis, a
    uniform radius, and with probability ``moving`` a constant velocity of uniform speed and direction."""
    s = rng.uniform(0.0, arc[-1]) if arc[-1] > 0 else 0.0
    along = np.array([np.interp(s, arc, anchors[:, j]) for j in range(anchors.shape[1])])
    centre = along + rng.uniform(-offset, offset, anchors.shape[1])
    obstacle = {"position": _rounded(centre), "radius": round(float(rng.uniform(*radius)), 4), "safety_radius": safety}
    if rng.uniform() < moving:
        direction = rng.normal(size=anchors.shape[1])
        velocity = direction / np.linalg.norm(direction) * rng.uniform(*speed)
        obstacle["velocity"] = _rounded(velocity)
    return obstacle


def _clear(obstacle: dict, ends: dict, safety: float) -> bool:
    """Whether ``obstacle`` leaves the start (at t = 0) and the goal (at t = duration) more than
    its radius + ``safety`` + margin away."""
    position = np.asarray(obstacle["position"])
    velocity = np.asarray(obstacle.get("velocity", np.zeros_like(position)))
    reach = obstacle["radius"] + safety + ends["margin"]
    return bool(np.linalg.norm(position - ends["start"]) > reach
                and np.linalg.norm(position + ends["duration"] * velocity - ends["goal"]) > reach)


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


def _ends(value, where: str, dim: int) -> dict:
    """The ``ends`` mapping: start and goal (dim coordinates, m), duration (s) and margin (m)."""
    key = f"{where}: ends"
    if not isinstance(value, dict) or set(value) != END_KEYS:
        raise LamicError(f"{key}: expected a mapping with exactly {', '.join(sorted(END_KEYS))}")
    out = {"duration": _number(value, "duration", key, 1e-9, 1e6), "margin": _number(value, "margin", key, 0.0, 10.0)}
    for name in ("start", "goal"):
        point = value[name]
        if not (isinstance(point, list) and len(point) == dim
                and all(isinstance(c, (int, float)) and not isinstance(c, bool) and abs(c) <= 1e6 for c in point)):
            raise LamicError(f"{key}: {name}: expected a point of {dim} coordinates (m), as the anchors have")
        out[name] = np.asarray(point, dtype=float)
    return out


def _anchors(value, where: str) -> list:
    ok = (isinstance(value, list) and 1 <= len(value) <= 1000
          and all(isinstance(p, list) and len(p) in (2, 3) and len(p) == len(value[0]) for p in value)
          and all(isinstance(c, (int, float)) and not isinstance(c, bool) and abs(c) <= 1e6 for p in value for c in p))
    if not ok:
        raise LamicError(f"{where}: anchors: expected a list of 1-1000 points, each of 2 or 3 coordinates (m)")
    return value
