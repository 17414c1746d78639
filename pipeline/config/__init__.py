"""Typed experiment configs: safe YAML in, validated and defaulted models out.

One YAML file is one experiment. Each stage reads its own sections (see pipeline.stages); the
models below reject unknown keys, wrong types, NaN or infinity and out-of-range values, and fill
in every default, so an artifact can store exactly what its stage ran with. Every size a stage
will allocate from the config is bounded at validation (see Bounds), and so is the YAML itself:
its size, nesting and aliases. Every refusal is one LamicError line, values quoted in it cut short.
"""

from __future__ import annotations

import copy
import functools
import math
import re
import reprlib
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from pipeline.errors import LamicError
from pipeline.names import RULE, RUN_NAME

# --------------------------------------------------------------------------------------------
# Bounds
#
# Every size a stage allocates from config values, and every input the loader reads, is bounded
# here, in one place, and checked at validation, before any stage allocates anything. The bounds
# come from the problem's scales, with 100x or more of room over the shipped configs (the toy: a
# 0.2 s demonstration of 201 samples, a scan of 12 x 10 paths of at most 1001 samples, CDMP rollouts
# of 200-1000 steps; the arm: 5 demonstrations of at most 465 samples, a 200-step CDMP, GMMs of 5
# components in 15 dimensions, 5 CrKR runs of 820 samples, an LQT horizon of 10 steps for 7 joints),
# and from the machine's 24 GiB: no stage's estimated working set may exceed MAX_BYTES.

MAX_SAMPLES = 100_000  # samples of one demonstration or path: duration / dt + 1
MAX_TOTAL_SAMPLES = 1_000_000  # samples of all demonstrations together (as stages.demos.MAX_SAMPLES)
MAX_STEPS = 20_000  # integration steps of one CDMP rollout: the movement's duration / train_cdmp.dt
MAX_BYTES = 4 << 30  # 4 GiB: the largest estimated working set of one stage's arrays
# Estimates of those working sets, bytes per element of the sizes they multiply, measured:
GMM_BYTES = 24  # EM (core.gmm): three (H, N, D) double arrays
CRKR_BYTES = 8  # CrKR (core.crkr): per run, a packed Cholesky factor of n (n + 1) / 2 doubles
LQT_BYTES = 40  # batch LQT gains (core.mic.lqt_gains): ~34-40 bytes per T (m n)^2, measured
ROLLOUT_BYTES = 80  # learn-hyper's batched rollouts: ~10 (rows, T, n) double arrays
ROLLOUT_ROWS = 400  # rows of one batched rollout (stages.learn_hyper.BATCH)
MAX_MAGNITUDE = 1e6  # largest |length| (m), |angle| (rad) or time (s): 10^6 times the problem's scale
MIN_DURATION = 1e-3  # s, shortest movement: 100x below the scan's shortest 0.1 s
MIN_PATH = 1e-6  # m, shortest toy demonstration from start to goal: a path of no length has no shape
MAX_SEED = 2**63 - 1  # the largest int64: numpy arrays and HDF5 attributes of seeds hold every seed exactly
MAX_NAME = 256  # characters of a name in a config: a model, a joint, a frame
MAX_PATH = 4096  # characters of a file path in a config (Linux's PATH_MAX)
# YAML input
MAX_CONFIG_BYTES = 1 << 20  # 1 MiB; the shipped configs are ~10 KB
MAX_DEPTH = 100  # levels of nesting, aliases expanded; the shipped configs nest 5 deep
MAX_NODES = 10_000  # values in one document, aliases expanded; the shipped configs hold ~300
MAX_ECHO = 80  # characters of a value quoted in a message


def clip(text: str, limit: int = MAX_ECHO) -> str:
    """``text`` cut to ``limit`` characters, an ellipsis marking the cut."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


_ECHO = reprlib.Repr()
_ECHO.maxlevel, _ECHO.maxstring, _ECHO.maxother, _ECHO.maxlong = 3, MAX_ECHO, MAX_ECHO, MAX_ECHO


def echo(value: Any) -> str:
    """repr(value) as a message quotes it: bounded work whatever the value, at most MAX_ECHO characters."""
    try:
        return clip(_ECHO.repr(value))
    except ValueError:  # an int beyond Python's 4300 digits of str(), as YAML's 0x... forms make
        return f"an integer of {value.bit_length():,} bits" if isinstance(value, int) else type(value).__name__


def _key(part: Any) -> str:
    """A key of a location (a name, an index or a YAML key of any type) for a message."""
    return clip(part if isinstance(part, str) else echo(part), MAX_ECHO // 2)


def _count(x: float) -> str:
    """A size for a message: 12,345 or, beyond the integers one would write out, 1.23e+310 (or inf)."""
    return f"{x:,.0f}" if x < 1e7 else f"{x:.3g}"


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def check_size(what: str, size: float, limit: float, unit: str, hint: str) -> None:
    """Refuse a size beyond its bound: ``what = size unit; at most limit allowed: hint``.

    Raises ValueError (inside a model validator pydantic names the section) for the config models;
    stages that learn a size only from their input (recorded demonstrations) call it through
    ``refuse_size``.
    """
    if not size <= limit:  # also refuses nan
        raise ValueError(f"{what} = {_count(size)} {unit}; at most {_count(limit)} allowed: {hint}")


def check_bytes(what: str, n_bytes: float, hint: str) -> None:
    """Refuse an estimated working set beyond MAX_BYTES."""
    if not n_bytes <= MAX_BYTES:
        raise ValueError(f"{what} = about {_gib(n_bytes)} of arrays; at most {_gib(MAX_BYTES)} allowed: {hint}")


def refuse_size(source: str, check, *args) -> None:
    """Run ``check_size`` or ``check_bytes`` for a stage: a refusal is a LamicError naming ``source``."""
    try:
        check(*args)
    except ValueError as err:
        raise LamicError(f"{source}: {err}") from None


def steps_bound(tau: float, dt: float, key: str = "train_cdmp.dt") -> None:
    """A CDMP rollout of a ``tau`` s movement at step ``dt``: at most MAX_STEPS steps."""
    check_size(f"{key}: {tau:.4g} s / {dt:.4g} s", tau / dt, MAX_STEPS, "integration steps",
               f"raise {key} or shorten the movement")


def gmm_bound(samples: float, components: int, dim: int) -> None:
    """EM of ``components`` Gaussians on ``samples`` points in ``dim`` dimensions."""
    check_bytes(f"fit.components: EM of {components} components on {_count(samples)} samples in {dim} dimensions",
                GMM_BYTES * samples * components * dim, "lower fit.components, or record fewer samples")


def lqt_bound(steps: float, horizon: int, joints: int) -> None:
    """The batch LQT gains of ``steps`` steps, horizon m and n joints: ~LQT_BYTES T (m n)^2."""
    check_bytes(f"control.horizon: the LQT gains of {_count(steps)} steps x (horizon {horizon} x {joints} joints)^2",
                LQT_BYTES * steps * (horizon * joints) ** 2, "lower control.horizon, or raise train_cdmp.dt")


def rollout_bound(steps: float, joints: int) -> None:
    """learn-hyper's batched rollouts: ROLLOUT_ROWS rows of ``steps`` steps and ``joints`` joints."""
    check_bytes(f"train_cdmp.dt: learn-hyper's rollouts of {ROLLOUT_ROWS} x {_count(steps)} steps x {joints} joints",
                ROLLOUT_BYTES * ROLLOUT_ROWS * steps * max(joints, 3), "raise train_cdmp.dt or shorten the movement")


# --------------------------------------------------------------------------------------------
# YAML

MERGE_TAG = "tag:yaml.org,2002:merge"


class _Loader(yaml.SafeLoader):
    """SafeLoader (no object-constructing tags) that reads 1e-3 as a float and refuses duplicates.

    PyYAML follows YAML 1.1, where a float needs a dot, so ``1e-3`` would load as the string
    "1e-3". The extra resolver accepts the YAML 1.2 forms. Merge keys (``<<: *defaults``) work as
    in yaml.safe_load; an explicit key overrides a merged one, as the merge key's spec says.

    While composing, it bounds the nesting to MAX_DEPTH levels and the document to MAX_NODES
    values, both counted with every alias expanded, as pydantic and every message would see them:
    a deeply nested value cannot exhaust the stack, nor a small file of nested aliases ("billion
    laughs") the memory. An alias inside its own anchor (a cycle) is refused.
    """

    def compose_document(self):
        self._depth = 0  # levels of the nodes being composed
        self._deepest = 0  # deepest level reached, aliases expanded, within the current node
        self._nodes = 0  # values so far, aliases expanded
        self._shapes: dict[str, tuple[int, int]] = {}  # anchor -> (values, levels) of its node
        self._flat: set[int] = set()  # mapping nodes whose merge keys are resolved (and keys checked)
        return super().compose_document()

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            shape = self._shapes.get(event.anchor)
            if shape is None and event.anchor in self.anchors:
                raise yaml.composer.ComposerError(
                    None, None, f"alias *{clip(event.anchor)} lies inside its own anchor (a cycle)", event.start_mark
                )
            if shape is not None:
                self._grow(shape[0], self._depth + shape[1], event.start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        nodes, outer = self._nodes, self._deepest
        self._deepest = 0
        self._grow(1, self._depth, event.start_mark)
        node = super().compose_node(parent, index)
        if event.anchor is not None:
            self._shapes[event.anchor] = (self._nodes - nodes, self._deepest - self._depth + 1)
        self._depth -= 1
        self._deepest = max(self._deepest, outer)
        return node

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        """Resolve merge keys as the merge key's spec says: the mapping's own keys override merged
        ones, and of a list of merged mappings the earlier override the later. (PyYAML 6.0.4's own
        lets the later win unless the key's string happens to be interned.)"""
        if id(node) in self._flat:
            return
        self._flat.add(id(node))
        merged, own = [], []
        for key_node, value_node in node.value:
            if key_node.tag == MERGE_TAG:
                for source in value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]:
                    if not isinstance(source, yaml.MappingNode):
                        raise yaml.constructor.ConstructorError(
                            "while constructing a mapping", node.start_mark,
                            f"expected a mapping or list of mappings for merging, but found {source.id}", source.start_mark,
                        )
                    self.flatten_mapping(source)
                    merged.append(source.value)
            else:
                if key_node.tag == "tag:yaml.org,2002:value":
                    key_node.tag = "tag:yaml.org,2002:str"
                own.append((key_node, value_node))
        if merged:  # construct_mapping lets a later pair win
            node.value = [pair for pairs in reversed(merged) for pair in pairs] + own

    def _grow(self, nodes: int, depth: int, mark) -> None:
        self._nodes += nodes
        self._deepest = max(self._deepest, depth)
        if depth > MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"values nested more than {MAX_DEPTH} levels deep (aliases expanded)", mark
            )
        if self._nodes > MAX_NODES:
            raise yaml.composer.ComposerError(
                None, None, f"more than {MAX_NODES:,} values (aliases expanded); a config holds a few hundred", mark
            )


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def _scalar_or_refusal(construct):
    """A scalar constructor whose ValueError (an integer of more than Python's 4300 digits, a date
    such as 2001-13-45) is a YAML error at the scalar's line."""

    def constructor(loader: _Loader, node: yaml.ScalarNode):
        try:
            return construct(loader, node)
        except (ValueError, OverflowError) as err:
            problem = " ".join(str(err).split(":")[0].split(";")[0].split())
            raise yaml.constructor.ConstructorError(None, None, f"{node.tag.rsplit(':', 1)[-1]} {echo(node.value)}: {problem}", node.start_mark) from None

    return constructor


for _tag, _construct in (("int", yaml.constructor.SafeConstructor.construct_yaml_int),
                         ("float", yaml.constructor.SafeConstructor.construct_yaml_float),
                         ("timestamp", yaml.constructor.SafeConstructor.construct_yaml_timestamp)):
    _Loader.add_constructor(f"tag:yaml.org,2002:{_tag}", _scalar_or_refusal(_construct))
# YAML 1.1's "=" (the value key) is a plain string here, as a key (where SafeLoader makes it one
# too) and as a value.
_Loader.add_constructor("tag:yaml.org,2002:value", yaml.constructor.SafeConstructor.construct_yaml_str)


def _check_keys(loader: _Loader, node: yaml.MappingNode) -> None:
    """Refuse a mapping's duplicate or non-scalar keys, in it and in the mappings it merges."""
    if id(node) in loader._flat:  # checked before its merge keys were resolved
        return
    seen = set()
    for key_node, value_node in node.value:
        if key_node.tag == MERGE_TAG:  # merged keys may be overridden; construct_mapping merges
            for merged in value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]:
                if isinstance(merged, yaml.MappingNode):
                    _check_keys(loader, merged)
            continue
        if not isinstance(key_node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a plain name, not a {key_node.id}", key_node.start_mark
            )
        key = loader.construct_object(key_node)
        try:
            duplicate = key in seen
            seen.add(key)
        except TypeError:  # an unhashable scalar, such as a !!binary key
            raise yaml.constructor.ConstructorError(None, None, f"key {echo(key)} is not a name", key_node.start_mark) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {echo(key)}", key_node.start_mark)


def _mapping_without_duplicates(loader: _Loader, node: yaml.MappingNode) -> dict:
    _check_keys(loader, node)
    return loader.construct_mapping(node)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text safely; a syntax error, a forbidden tag or a bound exceeded is a one-line LamicError."""
    if len(text) > MAX_CONFIG_BYTES:
        raise LamicError(f"{source}: {len(text):,} characters of YAML; at most {MAX_CONFIG_BYTES:,} allowed")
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
        raise LamicError(f"{source}:{where}: not valid YAML: {clip(' '.join(str(problem).split()), 2 * MAX_ECHO)}") from None
    except (ValueError, OverflowError) as err:  # a scalar its constructor cannot make: 2001-13-45, a 5000-digit int
        raise LamicError(f"{source}: not valid YAML: {clip(' '.join(str(err).split()), 2 * MAX_ECHO)}") from None
    except RecursionError:  # not reached within MAX_DEPTH; kept so that no input can give a traceback
        raise LamicError(f"{source}: not valid YAML: nested too deeply") from None


# --------------------------------------------------------------------------------------------
# Models


class Section(BaseModel):
    """Base of every config model: strict types, no unknown keys, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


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


class PointRobot(Section):
    """The toy's point robot: identity kinematics, its coordinates are the Cartesian position (m).

    With ``lower`` and ``upper`` the DMP is a constrained DMP in tanh space (21)-(22); without
    them it is a plain DMP, as in the paper's toy example.
    """

    kind: Literal["point"]
    dim: Literal[2, 3] = 2
    lower: list[Coordinate] | None = None
    upper: list[Coordinate] | None = None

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
    safety_radius: Length = 0.05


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
    bump: Coordinate = 0.05
    duration: Duration = 0.2
    dt: Length = 1e-3

    @model_validator(mode="after")
    def _grid(self):
        if len(self.start) != len(self.goal):
            raise ValueError("start and goal need the same number of coordinates")
        gap = math.dist(self.start, self.goal)
        if not gap >= MIN_PATH:
            raise ValueError(
                f"goal lies {gap:.3g} m from start; at least {MIN_PATH:g} m needed: a path of no length has no shape to compare"
            )
        if self.duration / self.dt < 2.0:
            raise ValueError(f"duration / dt must give at least 2 time steps, got {self.duration / self.dt:.3g}")
        check_size("duration / dt + 1", self.duration / self.dt + 1, MAX_SAMPLES, "samples", "raise demos.dt or shorten demos.duration")
        return self

    @property
    def n_samples(self) -> int:
        return int(round(self.duration / self.dt)) + 1


class ToyScan(Section):
    """The toy's sweep (stage scan): Table 1's two ratios for every demonstration of ``bumps`` (m)
    x ``durations`` (s), each the toy path of ToyDemos with everything else as configured. Both
    lists strictly increasing."""

    bumps: Annotated[list[Margin], Field(min_length=1, max_length=100)] = [round(0.01 * i, 2) for i in range(12)]
    durations: Annotated[list[Duration], Field(min_length=1, max_length=100)] = [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]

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
    rho0: Length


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
    dt: Length = 1e-3
    damping: Positive = 1e-3

    @property
    def damping_gain(self) -> float:
        """Kv of (23); critical damping 2 sqrt(Kp) unless given."""
        return self.kv if self.kv is not None else 2.0 * math.sqrt(self.kp)


class TrainCdmp(DmpSection):
    """The toy's DMP, fitted to the demonstration and reproduced without and with each field."""

    divergence_margin: Length = 1.0
    fields: Fields


class ArmTrainCdmp(DmpSection):
    """The arm's constrained DMP in tanh space, reproduced without and with one Cartesian field.

    ``limit_margin`` (rad): a fused trajectory closer than this to a joint limit is pulled inside,
    with a warning. ``pinv_damping`` (m): damping of the pseudo-inverse that maps the field to the
    joints.
    """

    n_basis: Annotated[int, Field(ge=2, le=500)] = 40
    kp: Positive = 1600.0
    dt: Length = 0.04
    damping: Positive = 1e-2
    limit_margin: Length = 0.01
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
    trials: Annotated[int, Field(ge=1, le=10_000)] = 800
    ridge: Positive = 0.5
    bandwidth: Length = 0.02
    region: Annotated[list[Margin], Field(min_length=3, max_length=3)] = [0.05, 0.05, 0.05]
    gamma_range: Annotated[list[Positive], Field(min_length=2, max_length=2)] = [300.0, 30000.0]
    beta_range: Annotated[list[Positive], Field(min_length=2, max_length=2)] = [0.5, 10.0]
    exploration: Positive = 0.3
    penalty: NonNegative = 20.0
    margin: Margin = 0.01
    landscape: Annotated[int, Field(ge=5, le=400)] = 40
    heldout: Annotated[int, Field(ge=1, le=10_000)] = 50
    probe_every: Annotated[int, Field(ge=1, le=10_000)] = 20

    @model_validator(mode="after")
    def _ranges(self):
        for key in ("gamma_range", "beta_range"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                raise ValueError(f"learn_hyper.{key} needs low < high, got [{lo:g}, {hi:g}]")
        samples = self.initial + self.trials
        check_bytes(f"learn_hyper: the CrKR factors of {self.runs} runs x (initial + trials = {samples:,} samples)^2 / 2",
                    CRKR_BYTES * self.runs * samples * (samples + 1) / 2, "lower learn_hyper.runs, initial or trials")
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

    setups: Annotated[list[PathText], Field(max_length=20)] = []


class ArmReport(ReportSection):
    """``seeds``: the run seeds every verdict is computed over. Each seed other than run.seed is a
    companion run of the same config, runs/<name>-seed<k>/, which `lamic run` brings up to date
    before this run's report."""

    seeds: Annotated[list[Seed], Field(max_length=100)] = []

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

    @model_validator(mode="after")
    def _sizes(self):
        demos, longest = self.demos, self.scan.durations[-1]  # strictly increasing
        steps_bound(demos.duration, self.train_cdmp.dt)
        hint = "raise demos.dt or shorten scan.durations"
        check_size(f"scan.durations: {longest:g} s / demos.dt + 1", longest / demos.dt + 1, MAX_SAMPLES, "samples", hint)
        check_size(f"scan.bumps: {len(self.scan.bumps)} bumps x ({longest:g} s / demos.dt + 1)",
                   len(self.scan.bumps) * (longest / demos.dt + 1), MAX_TOTAL_SAMPLES, "samples", f"{hint}, or give fewer scan.bumps")
        steps_bound(longest, self.train_cdmp.dt, "train_cdmp.dt (scan.durations)")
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
    model: Name | None = "iCubGazeboV2_5"
    urdf: PathText | None = None
    joints: Annotated[list[Name], Field(min_length=1)] = ICUB_RIGHT_ARM
    frame: Name = "r_hand"
    base_xyz: Annotated[list[Coordinate], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]
    base_rpy: Annotated[list[Coordinate], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]
    locked: dict[Name, Coordinate] = {}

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


JointVector = Annotated[list[Coordinate], Field(min_length=1)]


class SyntheticDemos(Section):
    """Kinesthetic-style demonstrations from start through via to end posture (rad).

    Each demonstration has its own duration (relative spread ``duration_spread``), its own
    smooth timing warp (``warp``, fraction of the phase), its own smooth joint deviation
    (``deviation``, rad, zero at neither end) and white sensor noise on q (``noise``, rad) and qd
    (``velocity_noise``, rad/s), all drawn from the run seed.
    """

    kind: Literal["synthetic"]
    count: Annotated[int, Field(ge=1, le=1000)] = 5
    duration: Duration = 8.0
    dt: Length = 0.02
    start: JointVector
    via: JointVector
    end: JointVector
    via_at: Annotated[float, Field(gt=0, lt=1)] = 0.5
    deviation: NonNegative = 0.03
    duration_spread: Annotated[float, Field(ge=0, lt=0.5)] = 0.08
    warp: Annotated[float, Field(ge=0, lt=0.3)] = 0.08
    noise: NonNegative = 1e-3
    velocity_noise: NonNegative = 5e-3
    margin: Margin = 0.02

    @model_validator(mode="after")
    def _postures(self):
        if not len(self.start) == len(self.via) == len(self.end):
            raise ValueError("start, via and end need one value per joint each")
        if self.duration / self.dt < 2.0:
            raise ValueError(f"duration / dt must give at least 2 time steps, got {self.duration / self.dt:.3g}")
        hint = "raise demos.dt, or lower demos.duration or demos.duration_spread"
        check_size("duration (1 + 2 duration_spread) / dt + 1", self.longest_samples, MAX_SAMPLES, "samples per demonstration", hint)
        check_size(f"count x (duration (1 + 2 duration_spread) / dt + 1) = {self.count} x {_count(self.longest_samples)}",
                   self.count * self.longest_samples, MAX_TOTAL_SAMPLES, "samples", f"{hint}, or lower demos.count")
        return self

    @property
    def longest(self) -> float:
        """The longest a demonstration may last, s: durations are clipped to +-2 spreads."""
        return self.duration * (1.0 + 2.0 * self.duration_spread)

    @property
    def longest_samples(self) -> float:
        return self.longest / self.dt + 1.0


class FileDemos(Section):
    """Recorded demonstrations from a CSV or HDF5 file; see pipeline.stages.shared.demos for the format.

    ``path`` is relative to the config file's folder. ``dt`` is the step of the common time grid
    every demonstration is resampled to.
    """

    kind: Literal["file"]
    path: PathText
    dt: Length = 0.02
    margin: Margin = 0.0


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
    forward differences (pipeline.stages.arm.control). The covariance is regularised by
    ``regularisation`` * I before it is inverted.

    The push experiment: at ``pushes`` instants spread evenly over [0, T - push_window], one
    joint-velocity impulse of ``push_speed`` rad/s along the largest- and one along the
    smallest-variance eigenvector of Sigma_qq; the deviation is the mean joint-position deviation
    over the following ``push_window`` s. ``sensitivity`` lists the values of R (times I) the
    verdict statistics are recomputed at, for both readings.
    """

    horizon: Annotated[int, Field(ge=1, le=80)] = 10
    precision: Literal["full", "position"] = "full"
    full: FullReading = FullReading()
    position: PositionReading = PositionReading()
    regularisation: Positive = 1e-6
    track: Literal["learned", "configured"] = "learned"
    pushes: Annotated[int, Field(ge=3, le=1000)] = 25
    push_speed: Positive = 0.2
    push_window: Length = 0.6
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
        if isinstance(self.demos, SyntheticDemos):
            demos = self.demos
            if len(demos.start) != n:
                raise ValueError(f"demos.start, via and end need {n} values, one per robot.joints")
            travel = max(max(abs(v - s), abs(e - s)) for s, v, e in zip(demos.start, demos.via, demos.end))
            if not travel >= MIN_PATH:
                raise ValueError(
                    f"demos.start, via and end are one posture (within {MIN_PATH:g} rad): the demonstrations would not move"
                )
        return self

    @model_validator(mode="after")
    def _sizes(self):
        # Recorded demonstrations (demos.kind: file) tell their durations and samples only when
        # read: stages check those sizes with refuse_size and the same bounds.
        if not isinstance(self.demos, SyntheticDemos):
            return self
        demos, n = self.demos, len(self.robot.joints)
        steps = demos.longest / self.train_cdmp.dt
        steps_bound(demos.longest, self.train_cdmp.dt)
        gmm_bound(demos.count * demos.longest_samples, self.fit.components, 1 + 2 * max(n, 3))
        rollout_bound(steps + 1, n)
        lqt_bound(steps + 1, self.control.horizon, n)
        return self


Config = ToyConfig | ArmConfig
MODELS = {"point": ToyConfig, "urdf": ArmConfig}


# --------------------------------------------------------------------------------------------
# Loading


# Sections whose ``kind`` chooses their model: an override that switches the kind drops the keys
# the new kind does not have (`--set demos.kind=file --set demos.path=F` on a synthetic config),
# keeping those both kinds share (dt, margin) and those set by an override.
KINDS = {"demos": {"synthetic": SyntheticDemos, "file": FileDemos}}


def apply_overrides(raw: dict, overrides: list[str], source: str) -> dict:
    """Apply ``section.key=value`` overrides to a raw config; values are parsed as YAML. A key may
    index into a list (``obstacle.position.2=0.3``). An
    override of a KINDS section's kind to another kind keeps of the section only the keys that
    kind has, and those set by an earlier override."""
    set_by_user: set[tuple[str, ...]] = set()
    for item in overrides:
        key, sep, text = item.partition("=")
        path = key.strip().split(".")
        if not sep or not all(path):
            raise LamicError(f"--set {echo(item)}: expected section.key=value")
        if len(path) > MAX_DEPTH:
            raise LamicError(f"--set {clip(key)}: a key of {len(path)} parts; at most {MAX_DEPTH} allowed")
        node = raw
        for i, part in enumerate(path[:-1]):
            child = _element(node, part, item, path[:i]) if isinstance(node, list) else node.setdefault(part, {})
            if not isinstance(child, (dict, list)):
                raise LamicError(f"--set {echo(item)}: {clip('.'.join(path[: i + 1]))} is not a section")
            node = child
        value = parse_yaml(text, f"--set {clip(key)}")
        if isinstance(node, list):  # one element of a list: obstacle.position.0=0.3
            _element(node, path[-1], item, path[:-1])
            node[int(path[-1])] = value
            continue
        if len(path) == 2 and path[1] == "kind" and path[0] in KINDS and node.get("kind") != value:
            model = KINDS[path[0]].get(value) if isinstance(value, str) else None
            if model is not None:
                for name in [k for k in node if k not in model.model_fields and (path[0], k) not in set_by_user]:
                    del node[name]
        node[path[-1]] = value
        set_by_user.add(tuple(path))
    return raw


def _element(items: list, part: str, item: str, where: list[str]):
    """Element ``part`` (a 0-based index) of a list an override reaches into."""
    if not (part.isdigit() and int(part) < len(items)):
        raise LamicError(f"--set {echo(item)}: {clip('.'.join(where))} is a list of {len(items)}; "
                         f"index it by 0 to {len(items) - 1}")
    return items[int(part)]


def _describe(err: ValidationError, source: str) -> str:
    """The first of pydantic's errors as one line, every key and value in it cut to MAX_ECHO."""
    errors = err.errors()
    first = errors[0]
    loc = clip(".".join(_key(p) for p in first["loc"]))
    message = clip(first["msg"].removeprefix("Value error, "), 2 * MAX_ECHO)
    value = first.get("input")
    got = "" if first["type"] == "missing" or isinstance(value, dict) else f" (got {echo(value)})"
    more = len(errors) - 1
    tail = f"; and {more} more problem{'s' * (more > 1)}" if more else ""
    return f"{source}: {loc + ': ' if loc else ''}{message}{got}{tail}"


def read_config(path: Path) -> str:
    """The text of a config file: a regular file of at most MAX_CONFIG_BYTES of UTF-8.

    It is opened without blocking and checked before a byte is read, so that a FIFO, a device or
    a directory is refused at once instead of hanging or reading without end.
    """
    from pipeline.userfile import read_bounded

    data = read_bounded(path, MAX_CONFIG_BYTES, refusal="cannot read config", missing="config file not found")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise LamicError(
            f"{path}: cannot read config: not UTF-8 text (byte {data[err.start]:#04x} on line {line}); save it as UTF-8"
        ) from None


def load_config(path: str | Path, overrides: list[str] | None = None) -> Config:
    """Read, override and validate a config file.

    Raises
    ------
    LamicError
        One line naming the file, the key path and what would be valid.
    """
    path = Path(path)
    raw = parse_yaml(read_config(path), str(path))
    if raw is None:
        raise LamicError(f"{path}: the config is empty; it needs at least run, robot, obstacle, demos and train_cdmp")
    if not isinstance(raw, dict):
        raise LamicError(f"{path}: the config must be a mapping of sections, got {type(raw).__name__}")
    raw = apply_overrides(raw, overrides or [], str(path))
    kind = raw.get("robot", {}).get("kind") if isinstance(raw.get("robot"), dict) else None
    if kind not in MODELS:
        raise LamicError(f"{path}: robot.kind: expected one of {', '.join(map(repr, MODELS))} (got {echo(kind)})")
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
