"""Typed experiment configs: safe YAML in, validated and defaulted models out.

One YAML file is one experiment. Each stage reads its own sections (see pipeline.stages); the
models below reject unknown keys, wrong types, NaN or infinity and out-of-range values, and fill
in every default, so an artifact can store exactly what its stage ran with.
"""

from __future__ import annotations

import copy
import functools
import math
import re
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from pipeline.errors import LamicError

# --------------------------------------------------------------------------------------------
# YAML


class _Loader(yaml.SafeLoader):
    """SafeLoader (no object-constructing tags) that reads 1e-3 as a float and refuses duplicates.

    PyYAML follows YAML 1.1, where a float needs a dot, so ``1e-3`` would load as the string
    "1e-3". The extra resolver accepts the YAML 1.2 forms.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def _mapping_without_duplicates(loader: _Loader, node: yaml.MappingNode) -> dict:
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text safely; a syntax error or a forbidden tag is a one-line LamicError."""
    # A config's companion runs (runner.companions) load the same file again, once per seed; the
    # pure-Python parse is ~10 ms of `lamic status` each time. A copy, as callers edit the result.
    return copy.deepcopy(_parse_yaml(text, source))


@functools.lru_cache(maxsize=64)
def _parse_yaml(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
        where = f" line {mark.line + 1} column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise LamicError(f"{source}:{where}: not valid YAML: {' '.join(str(problem).split())}") from None


# --------------------------------------------------------------------------------------------
# Models


class Section(BaseModel):
    """Base of every config model: strict types, no unknown keys, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Point = Annotated[list[float], Field(min_length=2, max_length=3)]


_RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


def _run_name(name: str) -> str:
    if not _RUN_NAME.fullmatch(name):
        raise ValueError("a run name is 1-64 letters, digits, '_' or '-', starting with a letter or digit (no '/' or '..')")
    return name


class RunSection(Section):
    """Names the experiment: its artifacts go to runs/<name>/ and its reports to reports/<name>/."""

    name: Annotated[str, AfterValidator(_run_name)]
    seed: Annotated[int, Field(ge=0)] = 0


class PointRobot(Section):
    """The toy's point robot: identity kinematics, its coordinates are the Cartesian position (m).

    With ``lower`` and ``upper`` the DMP is a constrained DMP in tanh space (21)-(22); without
    them it is a plain DMP, as in the paper's toy example.
    """

    kind: Literal["point"]
    dim: Literal[2, 3] = 2
    lower: list[float] | None = None
    upper: list[float] | None = None

    @model_validator(mode="after")
    def _limits(self):
        if (self.lower is None) != (self.upper is None):
            raise ValueError("give both lower and upper, or neither")
        if self.lower is not None:
            if len(self.lower) != self.dim or len(self.upper) != self.dim:
                raise ValueError(f"lower and upper need {self.dim} values each")
            bad = [i for i, (lo, hi) in enumerate(zip(self.lower, self.upper)) if not lo < hi]
            if bad:
                raise ValueError(f"limits inverted or empty in coordinate {bad[0]}: need lower < upper")
        return self


class Obstacle(Section):
    """A point obstacle in the world frame (m) and the distance to keep from it (m)."""

    position: Point
    safety_radius: Positive = 0.05


class ToyDemos(Section):
    """One synthetic demonstration for the toy example (paper §4.1).

    The paper gives only the start (0, 0) and the goal (1, 0). The path is a minimum-jerk motion
    from start to goal with a lateral sine bump of height ``bump`` (m) at mid-path,
    y = bump sin(pi s), s the minimum-jerk progress. A straight line aimed at the obstacle would get
    no Fajen steering at all (r = 0 in (14)), so the bump, or an obstacle moved off the straight
    path (configs/toy_straight.yaml), is what lets the two fields be compared.
    """

    kind: Literal["toy"]
    start: Point = [0.0, 0.0]
    goal: Point = [1.0, 0.0]
    bump: float = 0.05
    duration: Positive = 0.2
    dt: Positive = 1e-3

    @model_validator(mode="after")
    def _grid(self):
        if len(self.start) != len(self.goal):
            raise ValueError("start and goal need the same number of coordinates")
        if self.duration / self.dt < 2.0:
            raise ValueError(f"duration / dt must give at least 2 time steps, got {self.duration / self.dt:.3g}")
        return self

    @property
    def n_samples(self) -> int:
        return int(round(self.duration / self.dt)) + 1


class ToyScan(Section):
    """The toy's sweep (stage scan): Table 1's two ratios for every demonstration of ``bumps`` (m)
    x ``durations`` (s), each the toy path of ToyDemos with everything else as configured. Both
    lists strictly increasing."""

    bumps: Annotated[list[NonNegative], Field(min_length=1, max_length=100)] = [round(0.01 * i, 2) for i in range(12)]
    durations: Annotated[list[Positive], Field(min_length=1, max_length=100)] = [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]

    @model_validator(mode="after")
    def _increasing(self):
        for key in ("bumps", "durations"):
            values = getattr(self, key)
            if any(b <= a for a, b in zip(values, values[1:])):
                raise ValueError(f"scan.{key} must be strictly increasing")
        return self


class KhatibField(Section):
    """Khatib's potential (32): gain eta (m^4) and threshold distance rho0 (m)."""

    eta: NonNegative
    rho0: Positive


class FajenField(Section):
    """Fajen's steering field (12)-(14): strength gamma (s) and angular decay beta (1/rad).

    ``cutoff``: zero the field once the obstacle is behind the motion (phi >= pi/2). It is not in
    eq. (12), so the default is False; see core.fields.fajen.
    """

    gamma: NonNegative
    beta: Positive
    cutoff: bool = False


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
    dt: Positive = 1e-3
    damping: Positive = 1e-3

    @property
    def damping_gain(self) -> float:
        """Kv of (23); critical damping 2 sqrt(Kp) unless given."""
        return self.kv if self.kv is not None else 2.0 * math.sqrt(self.kp)


class TrainCdmp(DmpSection):
    """The toy's DMP, fitted to the demonstration and reproduced without and with each field."""

    divergence_margin: Positive = 1.0
    fields: Fields


class ArmTrainCdmp(DmpSection):
    """The arm's constrained DMP in tanh space, reproduced without and with one Cartesian field.

    ``limit_margin`` (rad): a fused trajectory closer than this to a joint limit is pulled inside,
    with a warning. ``pinv_damping`` (m): damping of the pseudo-inverse that maps the field to the
    joints.
    """

    n_basis: Annotated[int, Field(ge=2, le=500)] = 40
    kp: Positive = 1600.0
    dt: Positive = 0.04
    damping: Positive = 1e-2
    limit_margin: Positive = 0.01
    pinv_damping: Positive = 1e-3
    fields: Fields

    @model_validator(mode="after")
    def _one(self):
        if len(self.fields.items()) != 1:
            raise ValueError("the arm reproduces with one field: give fields.fajen or fields.khatib, not both")
        return self


class LearnHyper(Section):
    """CrKR learning of the Fajen field's (gamma, beta) as a function of the obstacle position.

    Paper sizes: ``initial`` samples, then ``trials`` per run, for ``runs`` runs with different
    seeds. Actions are a = (log gamma, log beta), so gamma > 0 and beta > 0 whatever a is; the
    initial actions are drawn log-uniformly from the ``gamma_range`` and ``beta_range`` boxes,
    whose centre (in log space) is the CrKR prior mean. Trial obstacles are drawn uniformly from
    the box ``obstacle.position +- region`` (m). Exploration noise has standard deviation
    ``exploration`` (in log units) times the CrKR sigma(s). The cost is the Procrustes distance of
    the Cartesian path to the fused one plus ``penalty`` * max(0, r + m - d_min) / r for a minimum
    obstacle distance d_min below the safety radius r plus the ``margin`` m (m), so that the
    optimum keeps clear of the radius instead of sitting on it. A rollout whose coupling flings the
    arm against its joint limits (core.landscape.saturated) costs penalty (r + m) / r. ``landscape``: the cost at the
    paper's obstacle is also evaluated on a log grid of landscape x landscape (gamma, beta) over
    the initial boxes, to show what learning could reach. ``heldout`` greedy rollouts at obstacles
    drawn from the same region test the final policies; every ``probe_every`` trials the greedy
    policy is also scored at the paper's obstacle, for the learning curve.
    """

    runs: Annotated[int, Field(ge=1, le=100)] = 5
    initial: Annotated[int, Field(ge=1, le=10_000)] = 20
    trials: Annotated[int, Field(ge=1, le=100_000)] = 800
    ridge: Positive = 0.5
    bandwidth: Positive = 0.02
    region: Annotated[list[NonNegative], Field(min_length=3, max_length=3)] = [0.05, 0.05, 0.05]
    gamma_range: Annotated[list[Positive], Field(min_length=2, max_length=2)] = [300.0, 30000.0]
    beta_range: Annotated[list[Positive], Field(min_length=2, max_length=2)] = [0.5, 10.0]
    exploration: Positive = 0.3
    penalty: NonNegative = 20.0
    margin: NonNegative = 0.01
    landscape: Annotated[int, Field(ge=5, le=400)] = 40
    heldout: Annotated[int, Field(ge=1, le=10_000)] = 50
    probe_every: Annotated[int, Field(ge=1)] = 20

    @model_validator(mode="after")
    def _ranges(self):
        for key in ("gamma_range", "beta_range"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                raise ValueError(f"learn_hyper.{key} needs low < high, got [{lo:g}, {hi:g}]")
        return self


class Evaluate(Section):
    """Metrics on the time-indexed paths, resampled to ``n_samples`` points each."""

    n_samples: Annotated[int, Field(ge=3, le=100_000)] = 101


class ReportSection(Section):
    """Figures and tables."""

    dpi: Annotated[int, Field(ge=50, le=600)] = 120


class ToyReport(ReportSection):
    """``setups``: other toy configs (paths relative to this config's folder) whose Table 1 this
    report shows beside its own. Each is a companion run that `lamic run` brings up to date first."""

    setups: Annotated[list[str], Field(max_length=20)] = []


class ArmReport(ReportSection):
    """``seeds``: the run seeds every verdict is computed over. Each seed other than run.seed is a
    companion run of the same config, runs/<name>-seed<k>/, which `lamic run` brings up to date
    before this run's report."""

    seeds: Annotated[list[Annotated[int, Field(ge=0)]], Field(max_length=100)] = []

    @model_validator(mode="after")
    def _unique(self):
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError("report.seeds names a seed twice")
        return self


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


class ToyConfig(Experiment):
    """The toy example (paper §4.1): one 2-D demonstration, a DMP per field, Table 1."""

    kind: ClassVar[str] = "toy"

    run: RunSection
    robot: PointRobot
    obstacle: Obstacle
    demos: ToyDemos
    train_cdmp: TrainCdmp
    evaluate: Evaluate = Evaluate()
    scan: ToyScan = ToyScan()
    report: ToyReport = ToyReport()

    @model_validator(mode="after")
    def _dimensions(self):
        dim = self.robot.dim
        if self.scan.durations[0] / self.demos.dt < 2.0:
            raise ValueError(f"scan.durations: {self.scan.durations[0]:g} s is less than 2 steps of demos.dt")
        for key, value in (
            ("obstacle.position", self.obstacle.position),
            ("demos.start", self.demos.start),
            ("demos.goal", self.demos.goal),
        ):
            if len(value) != dim:
                raise ValueError(f"{key} needs {dim} coordinates (robot.dim), got {len(value)}")
        start_gap = math.dist(self.demos.start, self.obstacle.position)
        if start_gap <= self.obstacle.safety_radius:
            raise ValueError(
                f"obstacle.position lies {start_gap:.3g} m from demos.start, inside the safety "
                f"radius {self.obstacle.safety_radius:g} m: the motion would start in collision"
            )
        return self


ICUB_RIGHT_ARM = [
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_shoulder_yaw",
    "r_elbow",
    "r_wrist_prosup",
    "r_wrist_pitch",
    "r_wrist_yaw",
]


class UrdfRobot(Section):
    """An arm from a URDF: an iCub model shipped in icub-models (``model``) or a file (``urdf``).

    The defaults are the paper's: iCubGazeboV2_5, its 7 right-arm joints and the r_hand frame.
    Every joint not in ``joints`` is locked, at ``locked[name]`` (rad) or else at 0.
    """

    kind: Literal["urdf"]
    model: str | None = "iCubGazeboV2_5"
    urdf: str | None = None
    joints: Annotated[list[str], Field(min_length=1)] = ICUB_RIGHT_ARM
    frame: str = "r_hand"
    base_xyz: Annotated[list[float], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]
    base_rpy: Annotated[list[float], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]
    locked: dict[str, float] = {}

    @model_validator(mode="after")
    def _source(self):
        explicit_model = self.model is not None and "model" in self.model_fields_set
        if self.urdf is not None and explicit_model:
            raise ValueError("give robot.model or robot.urdf, not both")
        if self.urdf is None and self.model is None:
            raise ValueError("give robot.model (an icub-models name) or robot.urdf (a file)")
        if len(set(self.joints)) != len(self.joints):
            raise ValueError("robot.joints names a joint twice")
        return self


JointVector = Annotated[list[float], Field(min_length=1)]


class SyntheticDemos(Section):
    """Kinesthetic-style demonstrations from start through via to end posture (rad).

    Each demonstration has its own duration (relative spread ``duration_spread``), its own
    smooth timing warp (``warp``, fraction of the phase), its own smooth joint deviation
    (``deviation``, rad, zero at neither end) and white sensor noise on q (``noise``, rad) and qd
    (``velocity_noise``, rad/s), all drawn from the run seed.
    """

    kind: Literal["synthetic"]
    count: Annotated[int, Field(ge=1, le=1000)] = 5
    duration: Positive = 8.0
    dt: Positive = 0.02
    start: JointVector
    via: JointVector
    end: JointVector
    via_at: Annotated[float, Field(gt=0, lt=1)] = 0.5
    deviation: NonNegative = 0.03
    duration_spread: Annotated[float, Field(ge=0, lt=0.5)] = 0.08
    warp: Annotated[float, Field(ge=0, lt=0.3)] = 0.08
    noise: NonNegative = 1e-3
    velocity_noise: NonNegative = 5e-3
    margin: NonNegative = 0.02

    @model_validator(mode="after")
    def _postures(self):
        if not len(self.start) == len(self.via) == len(self.end):
            raise ValueError("start, via and end need one value per joint each")
        if self.duration / self.dt < 2.0:
            raise ValueError(f"duration / dt must give at least 2 time steps, got {self.duration / self.dt:.3g}")
        return self


class FileDemos(Section):
    """Recorded demonstrations from a CSV or HDF5 file; see pipeline.stages.demos for the format.

    ``path`` is relative to the config file's folder. ``dt`` is the step of the common time grid
    every demonstration is resampled to.
    """

    kind: Literal["file"]
    path: str
    dt: Positive = 0.02
    margin: NonNegative = 0.0


class Fit(Section):
    """EM for a GMM of ``components`` Gaussians, eq. (1)-(3), on [t, x, xd] and on [t, q, qd]."""

    components: Annotated[int, Field(ge=1, le=1000)] = 5
    max_iter: Annotated[int, Field(ge=1, le=100_000)] = 300
    tol: Positive = 1e-7
    reg_covar: Positive = 1e-6
    init: Literal["kmeans++", "time"] = "kmeans++"


class Fuse(Section):
    """GMR (4)-(8), null-space IK (9)-(10) and the Gaussian product (11).

    ``damping`` is the largest damping of the damped least-squares pseudo-inverse, reached at a
    singularity; it fades to 0 once the smallest singular value of J exceeds ``singular_value``.
    ``feedback`` (0-1) feeds the IK's Cartesian error back: 0 is the open-loop rule (9) as
    printed, 1 corrects each step's drift. ``regularisation`` is added to every covariance before
    it is inverted.
    """

    damping: Positive = 0.02
    singular_value: Positive = 0.02
    feedback: Annotated[float, Field(ge=0, le=1)] = 1.0
    regularisation: Positive = 1e-8


class FullReading(Section):
    """Eq. (26) as printed: Q_t is the inverse of the fused [q, qd] covariance. R = control_weight I."""

    control_weight: Positive = 1e-2


class PositionReading(Section):
    """The position-only precision of Calinon et al. (2014): Q_t = blockdiag(Sigma_qq^-1,
    velocity_weight I). R = control_weight I."""

    control_weight: Positive = 1.0
    velocity_weight: NonNegative = 0.0


class Control(Section):
    """Receding-horizon batch LQT (26)-(31) on the joint double integrator (27), in two readings.

    ``track``: ``learned`` follows the CDMP avoidance trajectory of the learned field (the greedy
    policy of the median learn-hyper run), ``configured`` the one train-cdmp made with the
    configured field. Both readings of the precision (``full`` and ``position``) are computed on
    the same reference; ``precision`` names the one whose executed motion evaluate scores. The
    reference keeps the CDMP's positions and takes the velocities (27) needs for them, their
    forward differences (pipeline.stages.control). The covariance is regularised by
    ``regularisation`` * I before it is inverted.

    The push experiment: at ``pushes`` instants spread evenly over [0, T - push_window], one
    joint-velocity impulse of ``push_speed`` rad/s along the largest- and one along the
    smallest-variance eigenvector of Sigma_qq; the deviation is the mean joint-position deviation
    over the following ``push_window`` s. ``sensitivity`` lists the values of R (times I) the
    verdict statistics are recomputed at, for both readings.
    """

    horizon: Annotated[int, Field(ge=1, le=200)] = 10
    precision: Literal["full", "position"] = "full"
    full: FullReading = FullReading()
    position: PositionReading = PositionReading()
    regularisation: Positive = 1e-6
    track: Literal["learned", "configured"] = "learned"
    pushes: Annotated[int, Field(ge=3, le=1000)] = 25
    push_speed: Positive = 0.2
    push_window: Positive = 0.6
    sensitivity: Annotated[list[Positive], Field(min_length=2, max_length=50)] = [
        1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0
    ]


class ArmEvaluate(Section):
    """The arm's metrics compare the executed path with the demonstrated (fused) one, time-indexed."""


class ArmConfig(Experiment):
    """The arm experiment (paper §4.2): demonstrations, GMMs, fusion, CDMP, CrKR and control."""

    kind: ClassVar[str] = "arm"

    run: RunSection
    robot: UrdfRobot
    obstacle: Obstacle
    demos: Annotated[SyntheticDemos | FileDemos, Field(discriminator="kind")]
    fit: Fit = Fit()
    fuse: Fuse = Fuse()
    train_cdmp: ArmTrainCdmp
    learn_hyper: LearnHyper = LearnHyper()
    control: Control = Control()
    evaluate: ArmEvaluate = ArmEvaluate()
    report: ArmReport = ArmReport()

    @model_validator(mode="after")
    def _dimensions(self):
        if len(self.obstacle.position) != 3:
            raise ValueError("obstacle.position needs 3 coordinates for an arm")
        n = len(self.robot.joints)
        if isinstance(self.demos, SyntheticDemos) and len(self.demos.start) != n:
            raise ValueError(f"demos.start, via and end need {n} values, one per robot.joints")
        return self


Config = ToyConfig | ArmConfig
MODELS = {"point": ToyConfig, "urdf": ArmConfig}


# --------------------------------------------------------------------------------------------
# Loading


def apply_overrides(raw: dict, overrides: list[str], source: str) -> dict:
    """Apply ``section.key=value`` overrides to a raw config; values are parsed as YAML."""
    for item in overrides:
        key, sep, text = item.partition("=")
        path = key.strip().split(".")
        if not sep or not all(path):
            raise LamicError(f"--set {item!r}: expected section.key=value")
        node = raw
        for i, part in enumerate(path[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise LamicError(f"--set {item!r}: {'.'.join(path[: i + 1])} is not a section")
            node = child
        node[path[-1]] = parse_yaml(text, f"--set {key}")
    return raw


def _describe(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"])
    message = first["msg"].removeprefix("Value error, ")
    value = first.get("input")
    got = "" if first["type"] == "missing" or isinstance(value, dict) else f" (got {value!r})"
    more = len(err.errors()) - 1
    tail = f"; and {more} more problem{'s' * (more > 1)}" if more else ""
    return f"{source}: {loc + ': ' if loc else ''}{message}{got}{tail}"


def load_config(path: str | Path, overrides: list[str] | None = None) -> Config:
    """Read, override and validate a config file.

    Raises
    ------
    LamicError
        One line naming the file, the key path and what would be valid.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LamicError(f"{path}: config file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise LamicError(f"{path}: cannot read config: {err}") from None
    raw = parse_yaml(text, str(path))
    if raw is None:
        raise LamicError(f"{path}: the config is empty; it needs at least run, robot, obstacle, demos and train_cdmp")
    if not isinstance(raw, dict):
        raise LamicError(f"{path}: the config must be a mapping of sections, got {type(raw).__name__}")
    raw = apply_overrides(raw, overrides or [], str(path))
    kind = raw.get("robot", {}).get("kind") if isinstance(raw.get("robot"), dict) else None
    if kind not in MODELS:
        raise LamicError(f"{path}: robot.kind: expected one of {', '.join(map(repr, MODELS))} (got {kind!r})")
    _resolve_paths(raw, path.parent)
    try:
        config = MODELS[kind].model_validate(raw)
    except ValidationError as err:
        raise LamicError(_describe(err, str(path))) from None
    config._source = str(path)
    config._overrides = tuple(overrides or [])
    return config


# Config keys naming files; relative ones are resolved against the config file's folder.
PATH_KEYS = (("robot", "urdf"), ("demos", "path"))


def _resolve_paths(raw: dict, folder: Path) -> None:
    for section, key in PATH_KEYS:
        node = raw.get(section)
        if isinstance(node, dict) and isinstance(node.get(key), str):
            node[key] = str((folder / node[key]).resolve())


def section_dump(config: Config, names: tuple[str, ...]) -> dict:
    """The validated sections ``names`` as plain JSON-ready data, defaults included."""
    data = config.model_dump(mode="json")
    return {name: data[name] for name in names}
