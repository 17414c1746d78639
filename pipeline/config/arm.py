"""The arm pipeline's config (paper §4.2): an iCub arm from a URDF, its demonstrations, the GMMs,
the fusion, the CDMP, CrKR learning (learn-hyper), minimal intervention control and the report.

Its sizes (samples, integration steps, EM, LQT and rollout working sets) are bounded at validation
with pipeline.config.limits, where the demonstrations are synthetic and so known in advance.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, model_validator

from pipeline.config.limits import (
    CRKR_BYTES,
    MAX_SAMPLES,
    MAX_TOTAL_SAMPLES,
    MIN_PATH,
    _count,
    check_bytes,
    check_size,
    gmm_bound,
    lqt_bound,
    rollout_bound,
    simulation_bound,
    steps_bound,
)
from pipeline.config.sections import (
    Coordinate,
    DmpSection,
    Extended,
    Duration,
    Experiment,
    Fields,
    Length,
    Margin,
    Name,
    NonNegative,
    Obstacle,
    SceneList,
    PathText,
    Positive,
    ReportSection,
    RunSection,
    Section,
    Seed,
)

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


class ControlPoint(Section):
    """A point on a link where the obstacle field acts beside the hand: ``offset`` (m) in the frame
    ``frame`` of the robot model (a link's or joint's frame; it must move with an active joint)."""

    frame: Name
    offset: Annotated[list[Coordinate], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]


MAX_CONTROL_POINTS = 20  # each costs an FK point, a Jacobian and a pseudo-inverse per step and row


class ArmTrainCdmp(DmpSection, Extended):
    """The arm's constrained DMP in tanh space, reproduced without and with one Cartesian field.

    ``limit_margin`` (rad): a fused trajectory closer than this to a joint limit is pulled inside,
    with a warning. ``field_map``: how the Cartesian field reaches tanh space (core.cdmp): ``tanh``
    is (J D)^+ p_x, the pseudo-inverse of the tanh coordinates' Jacobian J_xi = J D, damped by
    ``tanh_pinv_damping`` (m per unit xi); ``joint`` is D^+ J^+ p_x, with J^+ damped by
    ``pinv_damping`` (m). Each map has its own damping, so that both can be computed side by side.

    ``control_points``: where on the arm the field acts beside the hand (issue 23), each through its
    own point Jacobian and the same map, the mapped terms summed. Left out, the robot model's default
    (pipeline.robots.DEFAULT_CONTROL_POINTS: on iCub the elbow, mid-forearm and palm); ``[]`` is the
    hand alone, the paper's (and is left out of the config hash, so such configs hash as before).
    """

    NEW_DEFAULTS: ClassVar[dict] = {"control_points": []}

    n_basis: Annotated[int, Field(ge=2, le=500)] = 40
    kp: Positive = 1600.0
    dt: Length = 0.04
    damping: Positive = 1e-2
    limit_margin: Length = 0.01
    field_map: Literal["joint", "tanh"] = "tanh"
    pinv_damping: Positive = 1e-3
    tanh_pinv_damping: Positive = 1e-2
    control_points: Annotated[list[ControlPoint], Field(max_length=MAX_CONTROL_POINTS)] | None = None

    def map_damping(self, field_map: str | None = None) -> float:
        """The damping of the pseudo-inverse of ``field_map`` (this section's own by default)."""
        return self.tanh_pinv_damping if (field_map or self.field_map) == "tanh" else self.pinv_damping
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
    policy is also scored at the paper's obstacle, for the learning curve. ``weights``: how a
    sample's cost c enters CrKR's C = diag(w) (core.learning.sample_weights): ``cost`` is eq. (25) as
    printed, w = c; ``reward`` is w = exp(c / ``temperature``) (Kober et al. 2012). Both are
    learned on the same draws and reported; ``weights`` is the one control executes. ``greedy``:
    the executed policy, CrKR's ``mean`` or the ``local_best`` stored sample (core.learning.greedy_actions).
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
    weights: Literal["cost", "reward"] = "reward"
    temperature: Positive = 2.0
    greedy: Literal["mean", "local_best"] = "mean"
    modes: Annotated[int, Field(ge=1, le=4)] = 1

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


class Simulate(Section):
    """Execution under rigid-body dynamics (issue 24): the reduced arm of robot.* with the URDF's
    inertias, gravity and torque limits, integrated by ``integrator`` at ``dt`` (s): ``euler``,
    semi-implicit (symplectic) Euler, or ``rk4``; under the control stage's executed reading. The controller's gains and feedforward update at the LQT's
    step and are held between updates; the torque law runs at every simulation step.

    ``controller`` names the law evaluate scores: ``computed_torque`` (the paper's reading:
    tau = M(q) u + h(q, qd), which makes the arm the double integrator (27) the LQT assumed) or
    ``impedance`` (tau = g(q) + M_bar u, without the model's configuration dependence, as a
    torque-controlled robot runs it). Both run, and a constant-gain PD beside them.

    The pushes: a force of ``push_force`` N on the hand for ``push_duration`` s at each of the
    control stage's push instants, along the largest- and the smallest-variance direction of the
    hand's Cartesian covariance there; each is followed for ``push_window`` s from its start, and
    has recovered once the hand stays within ``recovery`` m of its unpushed path.

    ``effort``: the torque limits, N m per joint of robot.joints; left out, the URDF's ``effort``
    (iCubGazeboV2_5 gives 50000 N m, a simulator's placeholder, so nothing saturates there).
    """

    dt: Annotated[float, Field(ge=1e-4, le=0.04)] = 1e-3
    integrator: Literal["euler", "rk4"] = "rk4"
    controller: Literal["computed_torque", "impedance"] = "computed_torque"
    push_force: Positive = 5.0
    push_duration: Length = 0.2
    push_window: Length = 1.0
    recovery: Length = 1e-3
    effort: Annotated[list[Positive], Field(min_length=1)] | None = None  # one per joint: checked below

    @model_validator(mode="after")
    def _window(self):
        if not self.push_duration < self.push_window:
            raise ValueError(f"simulate.push_duration ({self.push_duration:g} s) must be shorter than simulate.push_window "
                             f"({self.push_window:g} s): a push is followed after it ends")
        return self


class ArmEvaluate(Section):
    """The arm's metrics compare the executed path with the demonstrated (fused) one, time-indexed."""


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


class ArmConfig(Experiment):
    """The arm experiment (paper §4.2): demonstrations, GMMs, fusion, CDMP, CrKR and control."""

    kind: ClassVar[str] = "arm"

    run: RunSection
    robot: UrdfRobot
    obstacle: Obstacle | None = None
    obstacles: SceneList | None = None
    demos: Annotated[SyntheticDemos | FileDemos, Field(discriminator="kind")]
    fit: Fit = Fit()
    fuse: Fuse = Fuse()
    train_cdmp: ArmTrainCdmp
    learn_hyper: LearnHyper = LearnHyper()
    control: Control = Control()
    simulate: Simulate = Simulate()
    evaluate: ArmEvaluate = ArmEvaluate()
    report: ArmReport = ArmReport()

    @model_validator(mode="after")
    def _dimensions(self):
        # the hand's start and goal, and a recording's duration, are known only to the stages,
        # which check them (stages.arm.scene); a path must cover the synthetic demos' longest
        longest = self.demos.longest if isinstance(self.demos, SyntheticDemos) else 0.0
        self.check_scene(3, longest, " for an arm")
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
        simulation_bound(demos.longest, self.simulate.push_window, self.control.pushes, self.simulate.dt, n)
        return self

    @model_validator(mode="after")
    def _simulation_step(self):
        # the controller updates every train_cdmp.dt and holds its command for whole simulation steps
        if self.simulate.effort is not None and len(self.simulate.effort) != len(self.robot.joints):
            raise ValueError(f"simulate.effort needs {len(self.robot.joints)} values (N m), one per robot.joints; "
                             f"got {len(self.simulate.effort)}")
        ratio = self.train_cdmp.dt / self.simulate.dt
        if abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(f"simulate.dt ({self.simulate.dt:g} s) must divide train_cdmp.dt ({self.train_cdmp.dt:g} s), "
                             "the controller's step, into whole steps")
        return self
