"""What the models of both pipelines share: the Section base, the checked value types, the run,
the obstacle, the obstacle fields, the DMP, the report and the Experiment base.

Every model rejects unknown keys, wrong types, NaN or infinity (Section); the value types bound
lengths, angles, times, names and seeds (pipeline.config.limits).
"""

from __future__ import annotations

import functools
import math
from typing import Annotated, ClassVar, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PrivateAttr, model_serializer, model_validator

from pipeline.config.limits import MAX_MAGNITUDE, MAX_NAME, MAX_PATH, MAX_SEED, MIN_DURATION
from pipeline.names import RULE, RUN_NAME


class Section(BaseModel):
    """Base of every config model: strict types, no unknown keys, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class Extended(Section):
    """A section that gained keys after its artifacts were first published: a key left at its
    ``NEW_DEFAULTS`` value is left out of the dump, so the stages' config hash, and with it every
    artifact of a config that does not use the key, stays as it was (issue 23's scenes)."""

    NEW_DEFAULTS: ClassVar[dict] = {}

    @model_serializer(mode="wrap")
    def _compact(self, handler):
        data = handler(self)
        for key, default in self.NEW_DEFAULTS.items():
            if key in data and data[key] == default:
                del data[key]
        return data


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


def _magnitude(value: float) -> float:
    if not abs(value) <= MAX_MAGNITUDE:
        raise ValueError(f"{value:.3g} is beyond +-{MAX_MAGNITUDE:g}, the largest length (m), angle (rad) or time (s) allowed")
    return value


def _duration(value: float) -> float:
    if not value >= MIN_DURATION:
        raise ValueError(f"a movement lasts at least {MIN_DURATION:g} s, got {value:.3g} s")
    return value


def _name(value: str, limit: int = MAX_NAME) -> str:
    if len(value) > limit:
        raise ValueError(f"{len(value):,} characters; at most {limit:,} allowed")
    return value


# Lengths (m), angles (rad) and times (s): finite (Section) and within +-MAX_MAGNITUDE.
Coordinate = Annotated[float, AfterValidator(_magnitude)]
Length = Annotated[float, Field(gt=0), AfterValidator(_magnitude)]  # also a time step, s
Margin = Annotated[float, Field(ge=0), AfterValidator(_magnitude)]
Duration = Annotated[float, Field(gt=0), AfterValidator(_magnitude), AfterValidator(_duration)]
Name = Annotated[str, AfterValidator(_name)]
PathText = Annotated[str, AfterValidator(functools.partial(_name, limit=MAX_PATH))]
Seed = Annotated[int, Field(ge=0, le=MAX_SEED)]
Point = Annotated[list[Coordinate], Field(min_length=2, max_length=3)]


def _run_name(name: str) -> str:
    if not RUN_NAME.fullmatch(name):
        raise ValueError(f"a run name is {RULE}")
    return name


class RunSection(Section):
    """Names the experiment: its artifacts go to runs/<name>/ and its reports to reports/<name>/."""

    name: Annotated[str, AfterValidator(_run_name)]
    seed: Seed = 0


Waypoint = Annotated[list[Coordinate], Field(min_length=3, max_length=4)]  # [t, x, y] or [t, x, y, z]
MAX_WAYPOINTS = 1000  # a path's waypoints: a motion of 8 s at the arm's 50 Hz has 400 samples


class Obstacle(Extended):
    """An obstacle in the world frame: a sphere of ``radius`` (m; 0, the default, is the paper's
    point) and the ``safety_radius`` (m) to keep from its surface.

    Its centre stands at ``position``, moves from there at a constant ``velocity`` (m/s), or follows
    ``path``, waypoints [t, x, y(, z)] (s, m) with increasing times, linearly interpolated
    (core.scene). A path gives the position, so ``position`` is then left out. The experiment
    checks that a path covers the motion's time and that no obstacle starts on the start or sits
    on the goal.

    Its keys of issue 23 left at their defaults are left out of the stages' config hash (Extended).
    """

    NEW_DEFAULTS: ClassVar[dict] = {"radius": 0.0, "velocity": None, "path": None}

    position: Point | None = None
    safety_radius: Length = 0.05
    radius: Margin = 0.0
    velocity: Point | None = None
    path: Annotated[list[Waypoint], Field(min_length=2, max_length=MAX_WAYPOINTS)] | None = None

    @model_serializer(mode="wrap")
    def _compact(self, handler):  # Extended's, and position when a path replaces it
        data = Extended._compact(self, handler)
        if data.get("position", 0) is None:
            del data["position"]
        return data

    @model_validator(mode="after")
    def _one_motion(self):
        if self.path is None and self.position is None:
            raise ValueError("give position (or a path)")
        if self.path is not None and (self.position is not None or self.velocity is not None):
            raise ValueError("a path gives the position and the velocity: leave out position and velocity")
        if self.velocity is not None and len(self.velocity) != len(self.position):
            raise ValueError(f"velocity needs {len(self.position)} coordinates, as position has")
        if self.path is not None:
            if len({len(w) for w in self.path}) != 1:
                raise ValueError("path: every waypoint needs the same number of coordinates")
            times = [w[0] for w in self.path]
            if not all(a < b for a, b in zip(times, times[1:])):
                raise ValueError(f"path: waypoint times must increase, got {', '.join(f'{t:g}' for t in times[:6])}")
        return self

    @property
    def dim(self) -> int:
        """2 or 3: the number of coordinates of its centre."""
        return len(self.position) if self.position is not None else len(self.path[0]) - 1

    @property
    def moving(self) -> bool:
        return self.path is not None or (self.velocity is not None and any(self.velocity))

    def centre_at(self, t: float) -> list[float]:
        """The centre at time t (s), m: where a path or a velocity puts it."""
        if self.path is None:
            velocity = self.velocity or [0.0] * len(self.position)
            return [p + t * v for p, v in zip(self.position, velocity)]
        times = [w[0] for w in self.path]
        i = max(0, min(len(times) - 2, sum(1 for s in times if s <= t) - 1))
        (t0, *a), (t1, *b) = self.path[i], self.path[i + 1]
        return [p + (t - t0) * (q - p) / (t1 - t0) for p, q in zip(a, b)]

    def covers(self, duration: float) -> bool:
        """Whether its motion is defined over [0, duration] s: a path must span it."""
        return self.path is None or (self.path[0][0] <= 0.0 and self.path[-1][0] >= duration)


MAX_OBSTACLES = 20  # obstacles of a scene: each costs a field term per control point and step


def scene_checks(obstacles: list[Obstacle], key: str, dim: int, duration: float, why: str = "") -> None:
    """The refusals every experiment makes of its scene's own values: coordinates and a path's cover.

    ``key`` is the config key of the list (``obstacles``) or of the shorthand (``obstacle``); ``why``
    says where ``dim`` comes from. Raises ValueError naming the obstacle.
    """
    for i, obstacle in enumerate(obstacles):
        name = obstacle_key(key, i)
        if obstacle.safety_radius != obstacles[0].safety_radius:
            # the safety radius is the robot's margin (its tracking error and the fusion's), not the
            # obstacle's: an obstacle's size is its radius
            raise ValueError(f"{name}.safety_radius: {obstacle.safety_radius:g} m differs from {obstacle_key(key, 0)}'s"
                             f" {obstacles[0].safety_radius:g} m; a scene keeps one safety radius (give sizes as radius)")
        if obstacle.dim is not None and obstacle.dim != dim:  # None: on the demonstrated path (config.toy.ToyObstacle)
            given = "position" if obstacle.position is not None else "path"
            raise ValueError(f"{name}.{given} needs {dim} coordinates{why}, got {obstacle.dim}")
        if not obstacle.covers(duration):
            raise ValueError(f"{name}.path runs from t = {obstacle.path[0][0]:g} s to {obstacle.path[-1][0]:g} s;"
                             f" it must cover the motion, 0 to {duration:g} s")


def obstacle_key(key: str, index: int) -> str:
    """How a message names obstacle ``index``: ``obstacles.1``, or ``obstacle`` for the shorthand."""
    return f"{key}.{index}" if key == "obstacles" else key


def ends_clear(obstacles, key: str, ends: list[tuple]) -> str | None:
    """Why the motion would start or end in collision, or None.

    ``ends`` holds (point m, time s, its name, verb) for each end of the motion, e.g.
    (demos.start, 0, "demos.start", "start"): no obstacle's centre may lie within its radius plus
    its safety radius of an end at that time. The config checks the ends it knows (the toy's); the
    arm's stages check the hand's.
    """
    for i, obstacle in enumerate(obstacles):
        keep = obstacle.radius + obstacle.safety_radius
        inside = (f"inside the safety radius {keep:g} m" if not obstacle.radius else
                  f"inside its radius plus safety radius, {keep:g} m")
        for point, at, where, verb in ends:
            gap = math.dist(point, obstacle.centre_at(at))
            if gap <= keep:
                what = "position" if not obstacle.moving else f"centre at t = {at:g} s"
                return f"{obstacle_key(key, i)}.{what} lies {gap:.3g} m from {where}, {inside}: the motion would {verb} in collision"
    return None


class KhatibField(Extended):
    """Khatib's potential (32): gain eta (m^4) and threshold distance rho0 (m); ``falloff`` k (1/m)
    scales each obstacle's term by exp(-k d), d its surface distance (core.fields.distance_factor)."""

    NEW_DEFAULTS: ClassVar[dict] = {"falloff": 0.0}

    eta: NonNegative
    rho0: Length
    falloff: Margin = 0.0


class FajenField(Extended):
    """Fajen's steering field (12)-(14): strength gamma (s) and angular decay beta (1/rad).

    ``cutoff``: zero the field once the obstacle is behind the motion (phi >= pi/2). It is not in
    eq. (12), so the default is False; see core.fields.fajen. ``falloff``: as for KhatibField; 0 is
    eq. (12) exactly. ``motion``: how a moving obstacle enters; ``relative`` takes the steering angle
    against the velocity relative to it (Hoffmann et al. 2009), ``static`` the field of an obstacle
    standing at its current position (the comparison issue 23 asks for).
    """

    NEW_DEFAULTS: ClassVar[dict] = {"falloff": 0.0, "motion": "relative"}

    gamma: NonNegative
    beta: Positive
    cutoff: bool = False
    falloff: Margin = 0.0
    motion: Literal["relative", "static"] = "relative"


class Fields(Section):
    """The obstacle fields to reproduce with; each given field gets its own rollout."""

    khatib: KhatibField | None = None
    fajen: FajenField | None = None

    @model_validator(mode="after")
    def _some(self):
        if self.khatib is None and self.fajen is None:
            raise ValueError("name at least one field: khatib or fajen")
        return self

    def items(self) -> list[tuple[str, Section]]:
        return [(name, f) for name, f in (("khatib", self.khatib), ("fajen", self.fajen)) if f is not None]


class DmpSection(Section):
    """The DMP of eq. (23): basis, gains, weight ridge, integration step, tanh-space damping."""

    n_basis: Annotated[int, Field(ge=2, le=500)] = 30
    alpha: Positive = 4.0
    kp: Positive = 400.0
    kv: Positive | None = None
    ridge: NonNegative = 1e-8
    dt: Length = 1e-3
    damping: Positive = 1e-3

    @property
    def damping_gain(self) -> float:
        """Kv of (23); critical damping 2 sqrt(Kp) unless given."""
        return self.kv if self.kv is not None else 2.0 * math.sqrt(self.kp)


class ReportSection(Section):
    """Figures and tables."""

    dpi: Annotated[int, Field(ge=50, le=600)] = 120


class Experiment(Section):
    """Base of a whole experiment config; ``source`` is the file it was read from."""

    _source: str = PrivateAttr("")
    _overrides: tuple[str, ...] = PrivateAttr(())

    @property
    def source(self) -> str:
        return self._source

    @property
    def overrides(self) -> tuple[str, ...]:
        """The ``--set`` overrides it was loaded with, in order."""
        return self._overrides

    @property
    def scene(self) -> tuple[Obstacle, ...]:
        """Every obstacle: the ``obstacles`` list, or the one ``obstacle`` of the shorthand."""
        return tuple(self.obstacles) if self.obstacles is not None else (self.obstacle,)

    @property
    def safety_radius(self) -> float:
        """The distance, m, to keep from every obstacle's surface: one per scene (scene_checks)."""
        return self.scene[0].safety_radius

    @property
    def scene_key(self) -> str:
        """The config key the scene was given under, for messages."""
        return "obstacles" if self.obstacles is not None else "obstacle"

    def check_scene(self, dim: int, duration: float, why: str = "") -> None:
        """Refuse a scene given twice or not at all, then ``scene_checks`` (called by each
        experiment's validator)."""
        if (self.obstacle is None) == (self.obstacles is None):
            raise ValueError("give the obstacles as a list under obstacles, or one under obstacle; not both, not neither")
        scene_checks(list(self.scene), self.scene_key, dim, duration, why)


# The scene of a config: the ``obstacles`` list, or ``obstacle``, its one-obstacle shorthand.
SceneList = Annotated[list[Obstacle], Field(min_length=1, max_length=MAX_OBSTACLES)]
