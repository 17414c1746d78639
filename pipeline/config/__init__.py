"""Typed experiment configs: safe YAML in, validated and defaulted models out.

One YAML file is one experiment. Each stage reads its own sections (see pipeline.stages); the
models reject unknown keys, wrong types, NaN or infinity and out-of-range values, and fill in
every default, so an artifact can store exactly what its stage ran with. Every size a stage will
allocate from the config is bounded at validation, and so is the YAML itself: its size, nesting
and aliases. Every refusal is one LamicError line, values quoted in it cut short.

The package, one idea a module, from the bottom up (it imports only pipeline.errors, pipeline.names
and pipeline.userfile besides itself):

* limits: the bounds (MAX_*), the size checks stages share (check_size, refuse_size, *_bound),
  clip and echo for the messages;
* yaml_loader: the bounded, safe YAML loader and reading a config file (parse_yaml, read_config);
* sections: the Section base, the checked value types and the sections both pipelines share;
* toy, arm: each pipeline's sections and its whole config (ToyConfig, ArmConfig);
* loading: --set overrides, the model robot.kind chooses, load_config and section_dump.

Every name is re-exported here: ``from pipeline.config import Config, load_config`` is the way in.
"""

from __future__ import annotations

from pipeline.config.arm import (
    ICUB_RIGHT_ARM,
    ArmConfig,
    ArmEvaluate,
    ArmReport,
    ArmTrainCdmp,
    Control,
    FileDemos,
    Fit,
    FullReading,
    Fuse,
    JointVector,
    LearnHyper,
    PositionReading,
    SyntheticDemos,
    UrdfRobot,
)
from pipeline.config.limits import (
    CRKR_BYTES,
    GMM_BYTES,
    LQT_BYTES,
    MAX_BYTES,
    MAX_CONFIG_BYTES,
    MAX_DEPTH,
    MAX_ECHO,
    MAX_MAGNITUDE,
    MAX_NAME,
    MAX_NODES,
    MAX_PATH,
    MAX_SAMPLES,
    MAX_SEED,
    MAX_STEPS,
    MAX_TOTAL_SAMPLES,
    MIN_DURATION,
    MIN_PATH,
    ROLLOUT_BYTES,
    ROLLOUT_ROWS,
    check_bytes,
    check_size,
    clip,
    echo,
    gmm_bound,
    lqt_bound,
    refuse_size,
    rollout_bound,
    steps_bound,
)
from pipeline.config.loading import KINDS, MODELS, PATH_KEYS, Config, apply_overrides, load_config, section_dump
from pipeline.config.sections import (
    Coordinate,
    DmpSection,
    Duration,
    Experiment,
    FajenField,
    Fields,
    KhatibField,
    Length,
    Margin,
    Name,
    NonNegative,
    Obstacle,
    PathText,
    Point,
    Positive,
    ReportSection,
    RunSection,
    Section,
    Seed,
)
from pipeline.config.toy import (
    LASA_SHAPES,
    Evaluate,
    LasaDemos,
    PointRobot,
    ToyConfig,
    ToyDemos,
    ToyGmm,
    ToyObstacle,
    ToyReport,
    ToyScan,
    TrainCdmp,
)
from pipeline.config.yaml_loader import MERGE_TAG, parse_yaml, read_config

__all__ = [
    # limits
    "CRKR_BYTES", "GMM_BYTES", "LQT_BYTES", "MAX_BYTES", "MAX_CONFIG_BYTES", "MAX_DEPTH", "MAX_ECHO", "MAX_MAGNITUDE",
    "MAX_NAME", "MAX_NODES", "MAX_PATH", "MAX_SAMPLES", "MAX_SEED", "MAX_STEPS", "MAX_TOTAL_SAMPLES", "MIN_DURATION",
    "MIN_PATH", "ROLLOUT_BYTES", "ROLLOUT_ROWS", "check_bytes", "check_size", "clip", "echo", "gmm_bound", "lqt_bound",
    "refuse_size", "rollout_bound", "steps_bound",
    # yaml_loader
    "MERGE_TAG", "parse_yaml", "read_config",
    # sections
    "Coordinate", "DmpSection", "Duration", "Experiment", "FajenField", "Fields", "KhatibField", "Length", "Margin",
    "Name", "NonNegative", "Obstacle", "PathText", "Point", "Positive", "ReportSection", "RunSection", "Section", "Seed",
    # toy
    "LASA_SHAPES", "Evaluate", "LasaDemos", "PointRobot", "ToyConfig", "ToyDemos", "ToyGmm", "ToyObstacle", "ToyReport",
    "ToyScan", "TrainCdmp",
    # arm
    "ICUB_RIGHT_ARM", "ArmConfig", "ArmEvaluate", "ArmReport", "ArmTrainCdmp", "Control", "FileDemos", "Fit",
    "FullReading", "Fuse", "JointVector", "LearnHyper", "PositionReading", "SyntheticDemos", "UrdfRobot",
    # loading
    "KINDS", "MODELS", "PATH_KEYS", "Config", "apply_overrides", "load_config", "section_dump",
]
