"""Typed configs: safe YAML, strict validation, defaults and overrides."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pipeline.config import load_config
from pipeline.errors import LamicError

TOY = Path(__file__).resolve().parents[1] / "configs" / "toy.yaml"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return path


def test_the_shipped_toy_config_validates_with_defaults_filled():
    cfg = load_config(TOY)
    assert cfg.run.name == "toy"
    assert cfg.train_cdmp.fields.fajen.gamma == 2000.0
    assert cfg.train_cdmp.damping_gain == pytest.approx(40.0)  # critical damping default


def test_exponent_notation_reads_as_a_float(tmp_path):
    text = re.sub(r"(?m)^  dt: 1.0e-3 .*integration step.*$", "  dt: 1e-3", TOY.read_text())
    assert "\n  dt: 1e-3\n" in text
    cfg = load_config(write(tmp_path, text))
    assert isinstance(cfg.train_cdmp.dt, float) and cfg.train_cdmp.dt == 1e-3
    assert load_config(TOY, ["train_cdmp.ridge=2E-6"]).train_cdmp.ridge == 2e-6


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("train_cdmp.colour=1", "train_cdmp.colour: Extra inputs are not permitted"),
        ("train_cdmp.kp='400'", "train_cdmp.kp: Input should be a valid number"),
        ("train_cdmp.kp=.inf", "train_cdmp.kp: Input should be a finite number"),
        ("train_cdmp.dt=.nan", "train_cdmp.dt: Input should be a finite number"),
        ("train_cdmp.dt=0", "train_cdmp.dt: Input should be greater than 0"),
        ("demos.duration=-1", "demos.duration: Input should be greater than 0"),
        ("train_cdmp.kp=0", "train_cdmp.kp: Input should be greater than 0"),
        ("train_cdmp.fields.khatib.eta=-0.1", "train_cdmp.fields.khatib.eta: Input should be greater than or equal to 0"),
        ("train_cdmp.fields.khatib.rho0=-0.1", "train_cdmp.fields.khatib.rho0: Input should be greater than 0"),
        ("train_cdmp.fields.fajen.gamma=-5", "train_cdmp.fields.fajen.gamma: Input should be greater than or equal to 0"),
        ("demos.dt=0.5", "demos: duration / dt must give at least 2 time steps"),
        ("run.name=../elsewhere", "run.name: a run name is"),
        ("run.seed=true", "run.seed: Input should be a valid integer"),
        ("obstacle.position=[0.0, 0.01]", "inside the safety radius"),
        ("robot.dim=3", "obstacle.position needs 3 coordinates"),
    ],
)
def test_bad_values_name_the_file_and_the_key(override, fragment):
    with pytest.raises(LamicError) as err:
        load_config(TOY, [override])
    message = str(err.value)
    assert message.startswith(f"{TOY}: ") and fragment in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "the config is empty"),
        ("- 1\n- 2\n", "must be a mapping of sections"),
        ("run: {name: toy\n", "not valid YAML"),
        ("run: !!python/object/apply:os.system ['true']\n", "could not determine a constructor"),
        ("run: {name: a}\nrun: {name: b}\n", "duplicate key 'run'"),
        ("run: {name: a}\n", "robot.kind: expected one of 'point', 'urdf' (got None)"),
        ("run: {name: a}\nrobot: {kind: point}\n", "obstacle: Field required"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(LamicError) as err:
        load_config(path)
    assert fragment in str(err.value) and str(path) in str(err.value)
    assert "\n" not in str(err.value)


def test_an_override_path_through_a_value_is_refused():
    with pytest.raises(LamicError, match="run.name is not a section"):
        load_config(TOY, ["run.name.first=x"])
    with pytest.raises(LamicError, match="expected section.key=value"):
        load_config(TOY, ["train_cdmp.dt"])


def test_limits_must_not_be_inverted():
    with pytest.raises(LamicError, match="limits inverted"):
        load_config(TOY, ["robot.lower=[1.0, -1.0]", "robot.upper=[0.0, 1.0]"])
