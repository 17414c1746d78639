"""Contracts of the config models (pipeline/config/: sections.py, toy.py, arm.py), issue 12 class 4.

* every Field(ge/gt/le/lt, min/max length) bound: the value at the bound is accepted or refused as
  declared, and the nearest value on the other side the other way round;
* cross-field rules at their exact boundary (the safety radius from the start, at least 2 steps);
* booleans are not numbers and numbers are not booleans;
* a section or key left out validates to its documented default (README, "Config format"),
  asserted by value, including those only the shipped configs pin.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from annotated_types import Ge, Gt, Le, Lt, MaxLen, MinLen
from pydantic import BaseModel

from pipeline import config as config_module
from pipeline.config import ICUB_RIGHT_ARM, ArmConfig, ToyConfig, load_config, parse_yaml, section_dump
from pipeline.errors import LamicError

REPO = Path(__file__).resolve().parents[1]
TOY = REPO / "configs" / "toy.yaml"
ARM = REPO / "configs" / "icub_transport.yaml"
BASES = {
    "toy": (TOY, []),
    "arm": (ARM, []),
    "arm-file": (ARM, ["demos={kind: file, path: d.csv}"]),
    "arm-khatib": (ARM, ["train_cdmp.fields={khatib: {eta: 0.1, rho0: 0.1}}"]),
    "toy-file": (TOY, ["demos={kind: file, path: d.csv}"]),
    "toy-lasa": (TOY, ["demos={kind: lasa, shape: Sshape}", "obstacle={safety_radius: 0.05}"]),
}
TINY = 5e-324  # the smallest positive float
BELOW0 = -5e-324


def load(base: str, *overrides: str):
    path, pre = BASES[base]
    return load_config(path, [*pre, *overrides])


def refused(base: str, *overrides: str) -> str:
    with pytest.raises(LamicError) as err:
        load(base, *overrides)
    message = str(err.value)
    assert "\n" not in message
    return message


def items(n: int, start: float = 0.0, step: float = 0.01) -> str:
    return "[" + ", ".join(repr(round(start + step * i, 6)) for i in range(n)) + "]"


def ints(n: int, start: int = 0) -> str:
    return "[" + ", ".join(str(start + i) for i in range(n)) + "]"


GE = "Input should be greater than or equal to"
GT = "Input should be greater than"
LE = "Input should be less than or equal to"
LT = "Input should be less than"

# (base, key, a value at or inside the bound that is accepted, a value just beyond it, message)
BOUNDS = [
    ("toy", "run.seed", "0", "-1", f"run.seed: {GE} 0"),
    ("toy", "obstacle.safety_radius", repr(TINY), "0", f"obstacle.safety_radius: {GT} 0"),
    ("toy", "obstacle.radius", "0", repr(BELOW0), f"obstacle.radius: {GE} 0"),
    ("toy", "obstacle.position", None, "[0.3]", "obstacle.position: List should have at least 2 items"),
    ("toy", "obstacle.position", None, "[0.3, 0, 0, 0]", "obstacle.position: List should have at most 3 items"),
    ("toy", "demos.start", None, "[0.0]", "demos.start: List should have at least 2 items"),
    ("toy", "demos.goal", None, "[1, 0, 0, 0]", "demos.goal: List should have at most 3 items"),
    ("toy", "demos.duration", None, "0", f"demos.duration: {GT} 0"),
    ("toy", "demos.dt", None, "0", f"demos.dt: {GT} 0"),
    ("toy", "scan.bumps", "[0.0]", "[]", "scan.bumps: List should have at least 1 item"),
    ("toy", "scan.bumps", items(100), items(101), "scan.bumps: List should have at most 100 items"),
    ("toy", "scan.bumps", "[0.0, 0.01]", f"[{BELOW0}, 0.01]", f"scan.bumps.0: {GE} 0"),
    ("toy", "scan.durations", "[0.2]", "[]", "scan.durations: List should have at least 1 item"),
    ("toy", "scan.durations", items(100, 0.1), items(101, 0.1), "scan.durations: List should have at most 100 items"),
    ("toy", "scan.durations", None, "[0, 0.2]", f"scan.durations.0: {GT} 0"),
    ("toy", "train_cdmp.fields.khatib.eta", "0", repr(BELOW0), f"train_cdmp.fields.khatib.eta: {GE} 0"),
    ("toy", "train_cdmp.fields.khatib.falloff", "0", repr(BELOW0), f"train_cdmp.fields.khatib.falloff: {GE} 0"),
    ("toy", "train_cdmp.fields.khatib.rho0", repr(TINY), "0", f"train_cdmp.fields.khatib.rho0: {GT} 0"),
    ("toy", "train_cdmp.fields.fajen.gamma", "0", repr(BELOW0), f"train_cdmp.fields.fajen.gamma: {GE} 0"),
    ("toy", "train_cdmp.fields.fajen.falloff", "0", repr(BELOW0), f"train_cdmp.fields.fajen.falloff: {GE} 0"),
    ("toy", "train_cdmp.fields.fajen.beta", repr(TINY), "0", f"train_cdmp.fields.fajen.beta: {GT} 0"),
    ("toy", "train_cdmp.n_basis", "2", "1", f"train_cdmp.n_basis: {GE} 2"),
    ("toy", "train_cdmp.n_basis", "500", "501", f"train_cdmp.n_basis: {LE} 500"),
    ("toy", "train_cdmp.alpha", repr(TINY), "0", f"train_cdmp.alpha: {GT} 0"),
    ("toy", "train_cdmp.kp", repr(TINY), "0", f"train_cdmp.kp: {GT} 0"),
    ("toy", "train_cdmp.kv", repr(TINY), "0", f"train_cdmp.kv: {GT} 0"),
    ("toy", "train_cdmp.ridge", "0", repr(BELOW0), f"train_cdmp.ridge: {GE} 0"),
    ("toy", "train_cdmp.dt", None, "0", f"train_cdmp.dt: {GT} 0"),
    ("toy", "train_cdmp.damping", repr(TINY), "0", f"train_cdmp.damping: {GT} 0"),
    ("toy", "train_cdmp.divergence_margin", repr(TINY), "0", f"train_cdmp.divergence_margin: {GT} 0"),
    ("toy", "evaluate.n_samples", "3", "2", f"evaluate.n_samples: {GE} 3"),
    ("toy", "evaluate.n_samples", "100000", "100001", f"evaluate.n_samples: {LE} 100000"),
    ("toy", "train_cdmp.gmm.components", "1", "0", f"train_cdmp.gmm.components: {GE} 1"),
    ("toy", "train_cdmp.gmm.components", "100", "101", f"train_cdmp.gmm.components: {LE} 100"),
    ("toy", "train_cdmp.gmm.max_iter", "1", "0", f"train_cdmp.gmm.max_iter: {GE} 1"),
    ("toy", "train_cdmp.gmm.max_iter", "100000", "100001", f"train_cdmp.gmm.max_iter: {LE} 100000"),
    ("toy", "train_cdmp.gmm.tol", repr(TINY), "0", f"train_cdmp.gmm.tol: {GT} 0"),
    ("toy", "train_cdmp.gmm.reg_covar", repr(TINY), "0", f"train_cdmp.gmm.reg_covar: {GT} 0"),
    ("toy-file", "demos.dt", repr(TINY), "0", f"demos.dt: {GT} 0"),
    ("toy-file", "demos.margin", "0", repr(BELOW0), f"demos.margin: {GE} 0"),
    ("toy-lasa", "demos.dt", None, "0", f"demos.dt: {GT} 0"),
    ("toy-lasa", "obstacle.at", "0", repr(BELOW0), f"obstacle.at: {GE} 0"),
    ("toy-lasa", "obstacle.at", "1", repr(math.nextafter(1.0, 2.0)), f"obstacle.at: {LE} 1"),
    ("toy", "report.dpi", "50", "49", f"report.dpi: {GE} 50"),
    ("toy", "report.dpi", "600", "601", f"report.dpi: {LE} 600"),
    ("toy", "report.setups", "[" + ", ".join(f"s{i}.yaml" for i in range(20)) + "]",
     "[" + ", ".join(f"s{i}.yaml" for i in range(21)) + "]", "report.setups: List should have at most 20 items"),
    ("arm", "run.seed", "0", "-1", f"run.seed: {GE} 0"),
    ("arm", "report.dpi", "50", "49", f"report.dpi: {GE} 50"),
    ("arm", "report.dpi", "600", "601", f"report.dpi: {LE} 600"),
    ("arm", "report.seeds", ints(100), ints(101), "report.seeds: List should have at most 100 items"),
    ("arm", "report.seeds", "[0]", "[-1]", f"report.seeds.0: {GE} 0"),
    ("arm", "robot.joints", None, "[]", "robot.joints: List should have at least 1 item"),
    ("arm", "robot.base_xyz", None, "[0, 0]", "robot.base_xyz: List should have at least 3 items"),
    ("arm", "robot.base_xyz", None, "[0, 0, 0, 0]", "robot.base_xyz: List should have at most 3 items"),
    ("arm", "robot.base_rpy", None, "[0, 0]", "robot.base_rpy: List should have at least 3 items"),
    ("arm", "robot.base_rpy", None, "[0, 0, 0, 0]", "robot.base_rpy: List should have at most 3 items"),
    ("arm", "obstacle.safety_radius", repr(TINY), "0", f"obstacle.safety_radius: {GT} 0"),
    ("arm", "obstacle.radius", "0", repr(BELOW0), f"obstacle.radius: {GE} 0"),
    ("arm", "obstacle.position", None, "[0.3]", "obstacle.position: List should have at least 2 items"),
    ("arm", "obstacle.position", None, "[0.3, 0, 0, 0]", "obstacle.position: List should have at most 3 items"),
    ("arm", "demos.count", "1", "0", f"demos.synthetic.count: {GE} 1"),
    ("arm", "demos.count", "1000", "1001", f"demos.synthetic.count: {LE} 1000"),
    ("arm", "demos.duration", None, "0", f"demos.synthetic.duration: {GT} 0"),
    ("arm", "demos.dt", None, "0", f"demos.synthetic.dt: {GT} 0"),
    ("arm", "demos.start", None, "[]", "demos.synthetic.start: List should have at least 1 item"),
    ("arm", "demos.via", None, "[]", "demos.synthetic.via: List should have at least 1 item"),
    ("arm", "demos.end", None, "[]", "demos.synthetic.end: List should have at least 1 item"),
    ("arm", "demos.via_at", repr(TINY), "0", f"demos.synthetic.via_at: {GT} 0"),
    ("arm", "demos.via_at", repr(math.nextafter(1.0, 0.0)), "1", f"demos.synthetic.via_at: {LT} 1"),
    ("arm", "demos.deviation", "0", repr(BELOW0), f"demos.synthetic.deviation: {GE} 0"),
    ("arm", "demos.duration_spread", "0", repr(BELOW0), f"demos.synthetic.duration_spread: {GE} 0"),
    ("arm", "demos.duration_spread", repr(math.nextafter(0.5, 0.0)), "0.5", f"demos.synthetic.duration_spread: {LT} 0.5"),
    ("arm", "demos.warp", "0", repr(BELOW0), f"demos.synthetic.warp: {GE} 0"),
    ("arm", "demos.warp", repr(math.nextafter(0.3, 0.0)), "0.3", f"demos.synthetic.warp: {LT} 0.3"),
    ("arm", "demos.noise", "0", repr(BELOW0), f"demos.synthetic.noise: {GE} 0"),
    ("arm", "demos.velocity_noise", "0", repr(BELOW0), f"demos.synthetic.velocity_noise: {GE} 0"),
    ("arm", "demos.margin", "0", repr(BELOW0), f"demos.synthetic.margin: {GE} 0"),
    ("arm-file", "demos.dt", repr(TINY), "0", f"demos.file.dt: {GT} 0"),
    ("arm-file", "demos.margin", "0", repr(BELOW0), f"demos.file.margin: {GE} 0"),
    ("arm", "fit.components", "1", "0", f"fit.components: {GE} 1"),
    ("arm", "fit.components", "1000", "1001", f"fit.components: {LE} 1000"),
    ("arm", "fit.max_iter", "1", "0", f"fit.max_iter: {GE} 1"),
    ("arm", "fit.max_iter", "100000", "100001", f"fit.max_iter: {LE} 100000"),
    ("arm", "fit.tol", repr(TINY), "0", f"fit.tol: {GT} 0"),
    ("arm", "fit.reg_covar", repr(TINY), "0", f"fit.reg_covar: {GT} 0"),
    ("arm", "fuse.damping", repr(TINY), "0", f"fuse.damping: {GT} 0"),
    ("arm", "fuse.singular_value", repr(TINY), "0", f"fuse.singular_value: {GT} 0"),
    ("arm", "fuse.feedback", "0", repr(BELOW0), f"fuse.feedback: {GE} 0"),
    ("arm", "fuse.feedback", "1", repr(math.nextafter(1.0, 2.0)), f"fuse.feedback: {LE} 1"),
    ("arm", "fuse.regularisation", repr(TINY), "0", f"fuse.regularisation: {GT} 0"),
    ("arm", "train_cdmp.n_basis", "2", "1", f"train_cdmp.n_basis: {GE} 2"),
    ("arm", "train_cdmp.n_basis", "500", "501", f"train_cdmp.n_basis: {LE} 500"),
    ("arm", "train_cdmp.alpha", repr(TINY), "0", f"train_cdmp.alpha: {GT} 0"),
    ("arm", "train_cdmp.kp", repr(TINY), "0", f"train_cdmp.kp: {GT} 0"),
    ("arm", "train_cdmp.kv", repr(TINY), "0", f"train_cdmp.kv: {GT} 0"),
    ("arm", "train_cdmp.ridge", "0", repr(BELOW0), f"train_cdmp.ridge: {GE} 0"),
    ("arm", "train_cdmp.dt", None, "0", f"train_cdmp.dt: {GT} 0"),
    ("arm", "train_cdmp.damping", repr(TINY), "0", f"train_cdmp.damping: {GT} 0"),
    ("arm", "train_cdmp.limit_margin", repr(TINY), "0", f"train_cdmp.limit_margin: {GT} 0"),
    ("arm", "train_cdmp.pinv_damping", repr(TINY), "0", f"train_cdmp.pinv_damping: {GT} 0"),
    ("arm", "train_cdmp.tanh_pinv_damping", repr(TINY), "0", f"train_cdmp.tanh_pinv_damping: {GT} 0"),
    ("arm", "train_cdmp.fields.fajen.gamma", "0", repr(BELOW0), f"train_cdmp.fields.fajen.gamma: {GE} 0"),
    ("arm", "train_cdmp.fields.fajen.falloff", "0", repr(BELOW0), f"train_cdmp.fields.fajen.falloff: {GE} 0"),
    ("arm", "train_cdmp.fields.fajen.beta", repr(TINY), "0", f"train_cdmp.fields.fajen.beta: {GT} 0"),
    ("arm-khatib", "train_cdmp.fields.khatib.eta", "0", repr(BELOW0), f"train_cdmp.fields.khatib.eta: {GE} 0"),
    ("arm-khatib", "train_cdmp.fields.khatib.falloff", "0", repr(BELOW0), f"train_cdmp.fields.khatib.falloff: {GE} 0"),
    ("arm-khatib", "train_cdmp.fields.khatib.rho0", repr(TINY), "0", f"train_cdmp.fields.khatib.rho0: {GT} 0"),
    ("arm", "learn_hyper.runs", "1", "0", f"learn_hyper.runs: {GE} 1"),
    ("arm", "learn_hyper.runs", "100", "101", f"learn_hyper.runs: {LE} 100"),
    ("arm", "learn_hyper.initial", "1", "0", f"learn_hyper.initial: {GE} 1"),
    ("arm", "learn_hyper.initial", "10000", "10001", f"learn_hyper.initial: {LE} 10000"),
    ("arm", "learn_hyper.trials", "1", "0", f"learn_hyper.trials: {GE} 1"),
    ("arm", "learn_hyper.trials", "10000", "10001", f"learn_hyper.trials: {LE} 10000"),
    ("arm", "learn_hyper.ridge", repr(TINY), "0", f"learn_hyper.ridge: {GT} 0"),
    ("arm", "learn_hyper.bandwidth", repr(TINY), "0", f"learn_hyper.bandwidth: {GT} 0"),
    ("arm", "learn_hyper.region", "[0, 0, 0]", "[0, 0]", "learn_hyper.region: List should have at least 3 items"),
    ("arm", "learn_hyper.region", "[0, 0, 0]", "[0, 0, 0, 0]", "learn_hyper.region: List should have at most 3 items"),
    ("arm", "learn_hyper.region", "[0, 0, 0]", f"[0, {BELOW0}, 0]", f"learn_hyper.region.1: {GE} 0"),
    ("arm", "learn_hyper.gamma_range", f"[{TINY}, 1]", "[0, 1]", f"learn_hyper.gamma_range.0: {GT} 0"),
    ("arm", "learn_hyper.gamma_range", None, "[1]", "learn_hyper.gamma_range: List should have at least 2 items"),
    ("arm", "learn_hyper.gamma_range", None, "[1, 2, 3]", "learn_hyper.gamma_range: List should have at most 2 items"),
    ("arm", "learn_hyper.beta_range", f"[{TINY}, 1]", "[0, 1]", f"learn_hyper.beta_range.0: {GT} 0"),
    ("arm", "learn_hyper.beta_range", None, "[1]", "learn_hyper.beta_range: List should have at least 2 items"),
    ("arm", "learn_hyper.beta_range", None, "[1, 2, 3]", "learn_hyper.beta_range: List should have at most 2 items"),
    ("arm", "learn_hyper.exploration", repr(TINY), "0", f"learn_hyper.exploration: {GT} 0"),
    ("arm", "learn_hyper.penalty", "0", repr(BELOW0), f"learn_hyper.penalty: {GE} 0"),
    ("arm", "learn_hyper.margin", "0", repr(BELOW0), f"learn_hyper.margin: {GE} 0"),
    ("arm", "learn_hyper.landscape", "5", "4", f"learn_hyper.landscape: {GE} 5"),
    ("arm", "learn_hyper.landscape", "400", "401", f"learn_hyper.landscape: {LE} 400"),
    ("arm", "learn_hyper.heldout", "1", "0", f"learn_hyper.heldout: {GE} 1"),
    ("arm", "learn_hyper.heldout", "10000", "10001", f"learn_hyper.heldout: {LE} 10000"),
    ("arm", "learn_hyper.probe_every", "1", "0", f"learn_hyper.probe_every: {GE} 1"),
    ("arm", "learn_hyper.temperature", repr(TINY), "0", f"learn_hyper.temperature: {GT} 0"),
    ("arm", "learn_hyper.modes", "1", "0", f"learn_hyper.modes: {GE} 1"),
    ("arm", "learn_hyper.modes", "4", "5", f"learn_hyper.modes: {LE} 4"),
    ("arm", "control.horizon", "1", "0", f"control.horizon: {GE} 1"),
    ("arm", "control.horizon", "80", "81", f"control.horizon: {LE} 80"),
    ("arm", "control.full.control_weight", repr(TINY), "0", f"control.full.control_weight: {GT} 0"),
    ("arm", "control.position.control_weight", repr(TINY), "0", f"control.position.control_weight: {GT} 0"),
    ("arm", "control.position.velocity_weight", "0", repr(BELOW0), f"control.position.velocity_weight: {GE} 0"),
    ("arm", "control.regularisation", repr(TINY), "0", f"control.regularisation: {GT} 0"),
    ("arm", "control.pushes", "3", "2", f"control.pushes: {GE} 3"),
    ("arm", "control.pushes", "1000", "1001", f"control.pushes: {LE} 1000"),
    ("arm", "control.push_speed", repr(TINY), "0", f"control.push_speed: {GT} 0"),
    ("arm", "control.push_window", repr(TINY), "0", f"control.push_window: {GT} 0"),
    ("arm", "simulate.dt", "1e-4", "9e-5", f"simulate.dt: {GE} 0.0001"),
    ("arm", "simulate.dt", "0.04", "0.041", f"simulate.dt: {LE} 0.04"),
    ("arm", "simulate.push_force", repr(TINY), "0", f"simulate.push_force: {GT} 0"),
    ("arm", "simulate.push_duration", repr(TINY), "0", f"simulate.push_duration: {GT} 0"),
    ("arm", "simulate.push_window", "0.21", "0", f"simulate.push_window: {GT} 0"),
    ("arm", "simulate.recovery", repr(TINY), "0", f"simulate.recovery: {GT} 0"),
    ("arm", "simulate.effort", "[1, 1, 1, 1, 1, 1, 1]", "[]", "simulate.effort: List should have at least 1 item"),
    ("arm", "simulate.effort", f"[{TINY}, 1, 1, 1, 1, 1, 1]", "[0, 1, 1, 1, 1, 1, 1]", f"simulate.effort.0: {GT} 0"),
    ("arm", "control.sensitivity", "[1, 2]", "[1]", "control.sensitivity: List should have at least 2 items"),
    ("arm", "control.sensitivity", items(50, 1.0, 1.0), items(51, 1.0, 1.0), "control.sensitivity: List should have at most 50 items"),
    ("arm", "control.sensitivity", f"[{TINY}, 1]", "[0, 1]", f"control.sensitivity.0: {GT} 0"),
]


@pytest.mark.parametrize(("base", "key", "ok", "bad", "message"), BOUNDS, ids=[f"{b}:{k}={v}" for b, k, _, v, _ in BOUNDS])
def test_every_bound_accepts_its_side_and_refuses_the_other(base, key, ok, bad, message):
    if ok is not None:
        value = load(base, f"{key}={ok}")
        for part in key.split("."):
            value = getattr(value, part)
        assert value == parse_yaml(ok, "expected")
    got = refused(base, f"{key}={bad}")
    assert got.startswith(f"{BASES[base][0]}: {message}"), got


def _constrained(model: type[BaseModel], prefix: str):
    """(dotted key, model name) of every field of a config model that carries a numeric or length bound."""
    kinds = (Ge, Gt, Le, Lt, MinLen, MaxLen)
    for name, info in model.model_fields.items():
        key = f"{prefix}{name}"
        if any(isinstance(m, kinds) for m in info.metadata):
            yield key
        args = [info.annotation, *getattr(info.annotation, "__args__", ())]
        for arg in args:
            if isinstance(arg, type) and issubclass(arg, BaseModel):
                yield from _constrained(arg, f"{key}.")


def test_every_bounded_field_of_the_models_has_a_boundary_case_here():
    # the toy's demos of every kind, and its obstacle on the path, are the toy's keys
    covered = {(base.replace("-khatib", "").replace("toy-file", "toy").replace("toy-lasa", "toy"), key) for base, key, *_ in BOUNDS}
    wanted = {("toy", k) for k in _constrained(ToyConfig, "")}
    arm = set(_constrained(ArmConfig, ""))
    wanted |= {("arm", k) for k in arm if not k.startswith("demos.")}
    wanted |= {("arm", f"demos.{k}") for k in _constrained(config_module.SyntheticDemos, "")}
    wanted |= {("arm-file", f"demos.{k}") for k in _constrained(config_module.FileDemos, "")}
    assert len(wanted) > 80
    assert sorted(wanted - covered) == []


# --- cross-field rules at their boundary -----------------------------------------------------


@pytest.mark.parametrize(("position", "radius"), [([0.05, 0.0], 0.05), ([0.3, 0.4], 0.5), ([0.0, -0.25], 0.25)])
def test_an_obstacle_exactly_at_the_safety_radius_from_the_start_is_refused(position, radius):
    assert math.dist([0.0, 0.0], position) == radius  # the boundary itself, exactly
    message = refused("toy", f"obstacle.position={position}", f"obstacle.safety_radius={radius}")
    assert message == (
        f"{TOY}: obstacle.position lies {radius:.3g} m from demos.start, inside the safety radius {radius:g} m: "
        "the motion would start in collision"
    )
    # one ulp farther out is outside the radius
    beyond = [math.nextafter(c, math.copysign(math.inf, c)) if c else 0.0 for c in position]
    cfg = load("toy", f"obstacle.position={beyond!r}", f"obstacle.safety_radius={radius}")
    assert math.dist(cfg.demos.start, cfg.obstacle.position) > cfg.obstacle.safety_radius


def test_the_start_gap_is_measured_from_demos_start():
    cfg = load("toy", "demos.start=[0.0, 0.1]", "obstacle.position=[0.0, 0.0]", "obstacle.safety_radius=0.0999")
    assert cfg.obstacle.position == [0.0, 0.0]
    assert "inside the safety radius 0.1 m" in refused("toy", "demos.start=[0.0, 0.1]", "obstacle.position=[0.0, 0.0]", "obstacle.safety_radius=0.1")
    assert "lies 0 m from demos.start" in refused("toy", "obstacle.position=[0.0, 0.0]")


def test_a_3d_toy_needs_three_coordinates_everywhere():
    cfg = load("toy", "robot.dim=3", "demos.start=[0, 0, 0]", "demos.goal=[1, 0, 0]", "obstacle.position=[0.3, 0, 0.1]")
    assert cfg.robot.dim == 3 and cfg.obstacle.position == [0.3, 0, 0.1]
    assert "obstacle.position needs 3 coordinates (robot.dim), got 2" in refused(
        "toy", "robot.dim=3", "demos.start=[0, 0, 0]", "demos.goal=[1, 0, 0]")
    assert "demos.start needs 3 coordinates (robot.dim), got 2" in refused("toy", "robot.dim=3", "obstacle.position=[0.3, 0, 0.1]")
    assert "start and goal need the same number of coordinates" in refused("toy", "demos.goal=[1, 0, 0]")


@pytest.mark.parametrize("base", ["toy", "arm"])
def test_exactly_two_time_steps_are_enough_and_one_ulp_fewer_is_not(base):
    dt = 0.001 if base == "toy" else 0.02
    extra = ["scan.durations=[0.2]"] if base == "toy" else []
    cfg = load(base, f"demos.duration={2 * dt!r}", f"demos.dt={dt!r}", *extra)
    assert cfg.demos.duration / cfg.demos.dt == 2.0
    if base == "toy":
        assert cfg.demos.n_samples == 3
    message = refused(base, f"demos.duration={math.nextafter(2 * dt, 0.0)!r}", f"demos.dt={dt!r}", *extra)
    assert "duration / dt must give at least 2 time steps" in message


def test_the_scan_shortest_duration_needs_two_demo_steps_exactly():
    assert load("toy", "scan.durations=[0.002, 0.2]").scan.durations[0] == 0.002
    message = refused("toy", f"scan.durations=[{math.nextafter(0.002, 0.0)!r}, 0.2]")
    assert f"{TOY}: scan.durations: 0.002 s is less than 2 steps of demos.dt" in message


@pytest.mark.parametrize("key", ["bumps", "durations"])
def test_scan_lists_must_increase_strictly(key):
    assert f"scan.{key} must be strictly increasing" in refused("toy", f"scan.{key}=[0.2, 0.2]")
    assert f"scan.{key} must be strictly increasing" in refused("toy", f"scan.{key}=[0.2, 0.3, 0.25]")
    assert getattr(load("toy", f"scan.{key}=[0.2, {math.nextafter(0.2, 1.0)!r}]").scan, key)[1] > 0.2


@pytest.mark.parametrize("key", ["gamma_range", "beta_range"])
def test_a_learning_range_needs_low_below_high(key):
    assert f"learn_hyper.{key} needs low < high, got [2, 2]" in refused("arm", f"learn_hyper.{key}=[2.0, 2.0]")
    assert f"learn_hyper.{key} needs low < high, got [3, 2]" in refused("arm", f"learn_hyper.{key}=[3.0, 2.0]")
    assert getattr(load("arm", f"learn_hyper.{key}=[2.0, {math.nextafter(2.0, 3.0)!r}]").learn_hyper, key)[0] == 2.0


def test_point_robot_limits():
    cfg = load("toy", "robot.lower=[-1.0, -1.0]", "robot.upper=[2.0, 1.0]")
    assert cfg.robot.lower == [-1.0, -1.0] and cfg.robot.upper == [2.0, 1.0]
    assert "give both lower and upper, or neither" in refused("toy", "robot.lower=[-1.0, -1.0]")
    assert "give both lower and upper, or neither" in refused("toy", "robot.upper=[1.0, 1.0]")
    assert "lower and upper need 2 values each" in refused("toy", "robot.lower=[-1.0]", "robot.upper=[2.0, 1.0]")
    assert "lower and upper need 2 values each" in refused("toy", "robot.lower=[-1.0, -1.0]", "robot.upper=[2.0]")
    assert "limits inverted or empty in coordinate 1: need lower < upper" in refused("toy", "robot.lower=[-1.0, 1.0]", "robot.upper=[2.0, 1.0]")


def test_arm_rules():
    assert "give fields.fajen or fields.khatib, not both" in refused("arm", "train_cdmp.fields.khatib={eta: 0.1, rho0: 0.1}")
    assert "name at least one field: khatib or fajen" in refused("arm", "train_cdmp.fields={}")
    assert "name at least one field: khatib or fajen" in refused("toy", "train_cdmp.fields={}")
    assert load("toy", "train_cdmp.fields.khatib=null").train_cdmp.fields.items()[0][0] == "fajen"
    assert "report.seeds names a seed twice" in refused("arm", "report.seeds=[0, 1, 1]")
    assert "robot.joints names a joint twice" in refused("arm", "robot.joints=[r_elbow, r_elbow]")
    assert "give robot.model or robot.urdf, not both" in refused("arm", "robot.urdf=arm.urdf")
    assert load("arm", "robot={kind: urdf, urdf: arm.urdf}").robot.urdf == str((ARM.parent / "arm.urdf").resolve())
    assert "give robot.model (an icub-models name) or robot.urdf (a file)" in refused("arm", "robot.model=null")
    assert "obstacle.position needs 3 coordinates for an arm" in refused("arm", "obstacle.position=[0.3, 0.1]")
    assert "demos.start, via and end need 7 values, one per robot.joints" in refused(
        "arm", "demos.start=[0.0]", "demos.via=[0.0]", "demos.end=[0.0]")
    assert "start, via and end need one value per joint each" in refused("arm", "demos.via=[0.0]")


@pytest.mark.parametrize(
    ("name", "ok"),
    [("a", True), ("A" * 64, True), ("toy-2_b", True), ("9lives", True), ("A" * 65, False), ("_x", False),
     ("-x", False), ("a/b", True), ("a/b/c", False), ("/a", False), ("a/", False), ("..", False), ("", False), ("a.b", False), ("a b", False)],
)
def test_run_names(name, ok):
    if ok:
        assert load("toy", f"run.name='{name}'").run.name == name
    else:
        assert "run.name: a run name is 1-64 letters" in refused("toy", f"run.name='{name}'")


# --- booleans are no numbers ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("base", "override", "message"),
    [
        ("toy", "run.seed=true", "run.seed: Input should be a valid integer (got True)"),
        ("toy", "train_cdmp.kp=true", "train_cdmp.kp: Input should be a valid number (got True)"),
        ("toy", "train_cdmp.n_basis=true", "train_cdmp.n_basis: Input should be a valid integer (got True)"),
        ("toy", "obstacle.safety_radius=false", "obstacle.safety_radius: Input should be a valid number (got False)"),
        ("toy", "obstacle.position=[true, 0.0]", "obstacle.position.0: Input should be a valid number (got True)"),
        ("toy", "scan.bumps=[false, 0.1]", "scan.bumps.0: Input should be a valid number (got False)"),
        ("toy", "evaluate.n_samples=true", "evaluate.n_samples: Input should be a valid integer (got True)"),
        ("toy", "train_cdmp.fields.fajen.cutoff=1", "train_cdmp.fields.fajen.cutoff: Input should be a valid boolean (got 1)"),
        ("toy", "train_cdmp.fields.fajen.cutoff='true'", "train_cdmp.fields.fajen.cutoff: Input should be a valid boolean (got 'true')"),
        ("arm", "fuse.feedback=true", "fuse.feedback: Input should be a valid number (got True)"),
        ("arm", "learn_hyper.runs=true", "learn_hyper.runs: Input should be a valid integer (got True)"),
        ("arm", "report.seeds=[true]", "report.seeds.0: Input should be a valid integer (got True)"),
        ("arm", "control.horizon=true", "control.horizon: Input should be a valid integer (got True)"),
        ("arm", "learn_hyper.margin=false", "learn_hyper.margin: Input should be a valid number (got False)"),
    ],
)
def test_a_boolean_is_not_a_number_and_a_number_is_not_a_boolean(base, override, message):
    assert refused(base, override).startswith(f"{BASES[base][0]}: {message}")


def test_an_integer_is_a_valid_float_and_a_float_is_not_an_integer():
    assert load("toy", "train_cdmp.kp=400").train_cdmp.kp == 400.0
    assert "train_cdmp.n_basis: Input should be a valid integer (got 30.0)" in refused("toy", "train_cdmp.n_basis=30.0")


# --- documented defaults ----------------------------------------------------------------------


def _without(path: Path, tmp_path: Path, drop: dict[str, list[str] | None]) -> Path:
    """The config at ``path`` with sections (value None) or keys of sections left out."""
    raw = yaml.safe_load(path.read_text())
    for section, keys in drop.items():
        if keys is None:
            raw.pop(section, None)
        else:
            node = raw
            for part in section.split("."):
                node = node[part]
            for key in keys:
                del node[key]
    out = tmp_path / path.name
    out.write_text(yaml.safe_dump(raw))
    return out


ARM_DEFAULTS = {
    "fit": {"components": 5, "max_iter": 300, "tol": 1e-7, "reg_covar": 1e-6, "init": "kmeans++"},
    "fuse": {"damping": 0.02, "singular_value": 0.02, "feedback": 1.0, "regularisation": 1e-8},
    "learn_hyper": {
        "runs": 5, "initial": 20, "trials": 800, "ridge": 0.5, "bandwidth": 0.02, "region": [0.05, 0.05, 0.05],
        "gamma_range": [300.0, 30000.0], "beta_range": [0.5, 10.0], "exploration": 0.3, "penalty": 20.0,
        "margin": 0.01, "landscape": 40, "heldout": 50, "probe_every": 20, "weights": "reward", "temperature": 2.0,
        "greedy": "mean", "modes": 1,
    },
    "control": {
        "horizon": 10, "precision": "full", "full": {"control_weight": 1e-2},
        "position": {"control_weight": 1.0, "velocity_weight": 0.0}, "regularisation": 1e-6, "track": "learned",
        "pushes": 25, "push_speed": 0.2, "push_window": 0.6, "sensitivity": [1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0],
    },
    "evaluate": {},
    "report": {"dpi": 120, "seeds": []},
}


def test_arm_sections_left_out_validate_to_their_documented_defaults(tmp_path):
    path = _without(ARM, tmp_path, dict.fromkeys(ARM_DEFAULTS))
    cfg = load_config(path)
    assert section_dump(cfg, tuple(ARM_DEFAULTS)) == ARM_DEFAULTS
    assert cfg.fuse.feedback == 1.0 and cfg.control.precision == "full" and cfg.learn_hyper.margin == 0.01


def test_the_shipped_arm_config_pins_what_differs_from_the_defaults():
    cfg = load_config(ARM)
    shipped = section_dump(cfg, tuple(ARM_DEFAULTS))
    differs = {(s, k) for s in ARM_DEFAULTS for k in ARM_DEFAULTS[s] if shipped[s][k] != ARM_DEFAULTS[s][k]}
    assert differs == {("control", "precision"), ("report", "seeds")}
    assert cfg.control.precision == "position" and cfg.report.seeds == [0, 1, 2, 3, 4]


def test_arm_keys_left_out_validate_to_their_documented_defaults(tmp_path):
    drop = {
        "robot": ["model", "joints", "frame", "base_xyz", "base_rpy", "locked"],
        "demos": ["count", "duration", "dt", "via_at", "deviation", "duration_spread", "warp", "noise", "velocity_noise", "margin"],
        "train_cdmp": ["n_basis", "alpha", "kp", "ridge", "dt", "damping", "limit_margin", "pinv_damping", "field_map",
                       "tanh_pinv_damping"],
        "obstacle": ["safety_radius"],
        "run": ["seed"],
    }
    cfg = load_config(_without(ARM, tmp_path, drop))
    assert section_dump(cfg, ("robot",))["robot"] == {
        "kind": "urdf", "model": "iCubGazeboV2_5", "urdf": None, "joints": ICUB_RIGHT_ARM, "frame": "r_hand",
        "base_xyz": [0.0, 0.0, 0.0], "base_rpy": [0.0, 0.0, 0.0], "locked": {},
    }
    demos = section_dump(cfg, ("demos",))["demos"]
    assert {k: demos[k] for k in drop["demos"]} == {
        "count": 5, "duration": 8.0, "dt": 0.02, "via_at": 0.5, "deviation": 0.03, "duration_spread": 0.08,
        "warp": 0.08, "noise": 1e-3, "velocity_noise": 5e-3, "margin": 0.02,
    }
    train = section_dump(cfg, ("train_cdmp",))["train_cdmp"]
    assert {k: train[k] for k in [*drop["train_cdmp"], "kv"]} == {
        "n_basis": 40, "alpha": 4.0, "kp": 1600.0, "ridge": 1e-8, "dt": 0.04, "damping": 1e-2, "limit_margin": 0.01,
        "pinv_damping": 1e-3, "field_map": "tanh", "tanh_pinv_damping": 1e-2, "kv": None,
    }
    assert cfg.train_cdmp.damping_gain == 80.0  # critical damping 2 sqrt(1600)
    assert cfg.train_cdmp.fields.fajen.cutoff is False
    assert cfg.obstacle.safety_radius == 0.05 and cfg.run.seed == 0
    file_demos = load("arm-file").demos
    assert (file_demos.dt, file_demos.margin) == (0.02, 0.0)


def test_toy_sections_and_keys_left_out_validate_to_their_documented_defaults(tmp_path):
    drop = {"evaluate": None, "scan": None, "report": None, "demos": ["start", "goal", "bump", "duration", "dt"],
            "train_cdmp": ["n_basis", "alpha", "kp", "ridge", "dt", "damping", "divergence_margin"],
            "obstacle": ["safety_radius"], "run": ["seed"], "robot": ["dim"]}
    cfg = load_config(_without(TOY, tmp_path, drop))
    assert section_dump(cfg, ("evaluate", "report")) == {"evaluate": {"n_samples": 101}, "report": {"dpi": 120, "setups": []}}
    assert cfg.scan.bumps == [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11]
    assert cfg.scan.durations == [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
    demos = section_dump(cfg, ("demos",))["demos"]
    assert demos == {"kind": "toy", "start": [0.0, 0.0], "goal": [1.0, 0.0], "bump": 0.05, "duration": 0.2, "dt": 1e-3}
    assert cfg.demos.n_samples == 201
    train = section_dump(cfg, ("train_cdmp",))["train_cdmp"]
    assert {k: train[k] for k in [*drop["train_cdmp"], "kv"]} == {
        "n_basis": 30, "alpha": 4.0, "kp": 400.0, "ridge": 1e-8, "dt": 1e-3, "damping": 1e-3, "divergence_margin": 1.0, "kv": None,
    }
    assert cfg.train_cdmp.damping_gain == 40.0
    assert train["fields"]["fajen"]["cutoff"] is False and train["fields"]["khatib"] == {"eta": 0.12, "rho0": 0.15}
    assert cfg.obstacle.safety_radius == 0.05 and cfg.run.seed == 0 and cfg.robot.dim == 2
    assert (cfg.robot.lower, cfg.robot.upper) == (None, None)


def test_a_given_kv_overrides_critical_damping():
    assert load("toy", "train_cdmp.kv=7.5").train_cdmp.damping_gain == 7.5


def test_the_shipped_toy_pins_its_defaults_so_omitting_them_changes_no_stage(tmp_path):
    drop = {"evaluate": None, "demos": ["start", "goal", "bump", "duration", "dt"], "run": ["seed"]}
    shipped, omitted = load_config(TOY), load_config(_without(TOY, tmp_path, drop))
    names = ("run", "robot", "obstacle", "demos", "train_cdmp", "evaluate", "scan", "report")
    assert section_dump(shipped, names) == section_dump(omitted, names)


# --- loading and messages ---------------------------------------------------------------------


def test_more_problems_are_counted_in_the_one_line():
    assert refused("toy", "train_cdmp.kp=0", "train_cdmp.dt=0").endswith(
        "train_cdmp.kp: Input should be greater than 0 (got 0); and 1 more problem")
    assert refused("toy", "train_cdmp.kp=0", "train_cdmp.dt=0", "train_cdmp.alpha=0").endswith("; and 2 more problems")
    assert refused("toy", "train_cdmp.kp=0").endswith("(got 0)")


def test_a_missing_key_or_a_section_given_as_a_mapping_quotes_no_value():
    assert refused("toy", "train_cdmp.fields.fajen={gamma: 1.0}") == f"{TOY}: train_cdmp.fields.fajen.beta: Field required"
    assert refused("toy", "train_cdmp.fields.fajen={gamma: 1.0, beta: 1.0, colour: 2}") == (
        f"{TOY}: train_cdmp.fields.fajen.colour: Extra inputs are not permitted (got 2)")


def test_unreadable_config_files(tmp_path):
    with pytest.raises(LamicError) as err:
        load_config(tmp_path / "nope.yaml")
    assert str(err.value) == f"{tmp_path / 'nope.yaml'}: config file not found"
    (tmp_path / "latin1.yaml").write_bytes(b"run: {name: caf\xe9}\n")
    with pytest.raises(LamicError, match="cannot read config"):
        load_config(tmp_path / "latin1.yaml")
    with pytest.raises(LamicError, match="cannot read config"):
        load_config(tmp_path)
    (tmp_path / "robot.yaml").write_text("run: {name: a}\nrobot: point\n")
    with pytest.raises(LamicError, match=r"robot.kind: expected one of 'point', 'urdf' \(got None\)"):
        load_config(tmp_path / "robot.yaml")


@pytest.mark.parametrize("item", ["=1", "train_cdmp..kp=1", ".kp=1", "kp"])
def test_a_malformed_override_is_refused(item):
    with pytest.raises(LamicError) as err:
        load_config(TOY, [item])
    assert str(err.value) == f"--set {item!r}: expected section.key=value"


def test_overrides_apply_in_order_and_create_sections():
    cfg = load("toy", "train_cdmp.kp=100", "train_cdmp.kp=200")
    assert cfg.train_cdmp.kp == 200.0 and cfg.overrides == ("train_cdmp.kp=100", "train_cdmp.kp=200")
    assert cfg.source == str(TOY)
    assert load("toy", "evaluate.n_samples=7").evaluate.n_samples == 7


def test_section_dump_holds_only_the_named_sections_with_defaults():
    dump = section_dump(load("toy"), ("obstacle", "evaluate"))
    assert dump == {"obstacle": {"position": [0.3, 0.0], "safety_radius": 0.05}, "evaluate": {"n_samples": 101}}


def test_a_relative_path_resolves_against_the_config_folder(tmp_path):
    cfg = load("arm-file")
    assert cfg.demos.path == str((ARM.parent / "d.csv").resolve())
    absolute = tmp_path / "x.csv"
    assert load("arm", f"demos={{kind: file, path: {absolute}}}").demos.path == str(absolute)


@pytest.mark.parametrize("kind", ["[1, 2]", "{a: 1}"])
def test_a_robot_kind_that_is_no_name_is_one_line(tmp_path, kind):
    # a list or a mapping is unhashable: it must be refused, not crash the lookup of the kind
    (tmp_path / "robot.yaml").write_text(f"run: {{name: a}}\nrobot: {{kind: {kind}}}\n")
    with pytest.raises(LamicError, match=r"robot.kind: expected one of 'point', 'urdf' \(got "):
        load_config(tmp_path / "robot.yaml")
