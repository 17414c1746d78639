"""Typed configs: safe YAML, strict validation, defaults and overrides; the package's layout."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import pipeline.config
from pipeline.config import load_config
from pipeline.errors import LamicError

REPO = Path(__file__).resolve().parents[1]
TOY = REPO / "configs" / "toy.yaml"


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


# --- the package: its modules' imports and what it re-exports ---------------------------------

# The config package sits at the bottom: besides itself, it may import only these lamic modules.
BELOW_CONFIG = ("pipeline.config", "pipeline.errors", "pipeline.names", "pipeline.userfile")


def lamic_imports(source: str) -> set[str]:
    """The lamic modules (and names: ``from m import n`` gives m.n) a file imports, anywhere in it."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out |= {node.module} | {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            out.add(f"relative import, level {node.level}")  # lamic spells its imports out
    return {m for m in out if m == "pipeline" or m.startswith(("pipeline.", "relative"))}


def below_config(module: str) -> bool:
    return any(module == b or module.startswith(f"{b}.") for b in BELOW_CONFIG)


def test_lamic_imports_sees_every_import_of_a_file():
    source = "import pipeline.store, yaml\ndef f():\n    from pipeline.names import RULE\nfrom pipeline import report\n"
    assert lamic_imports(source) == {"pipeline.store", "pipeline.names", "pipeline.names.RULE", "pipeline", "pipeline.report"}
    assert lamic_imports("from . import toy") == {"relative import, level 1"}
    assert [below_config(m) for m in ("pipeline.config.toy", "pipeline.errors.LamicError", "pipeline.configs", "pipeline.store")] == [
        True, True, False, False
    ]


def test_the_config_package_imports_only_itself_errors_names_and_userfile():
    files = sorted((REPO / "pipeline" / "config").glob("*.py"))
    assert {f.name for f in files} >= {"__init__.py", "limits.py", "yaml_loader.py", "sections.py", "toy.py", "arm.py", "loading.py"}
    for path in files:
        imports = lamic_imports(path.read_text()) - {"pipeline"}  # `from pipeline import x` also gives pipeline.x
        assert sorted(m for m in imports if not below_config(m)) == [], path.name


def test_every_name_imported_from_pipeline_config_is_re_exported():
    wanted = set()
    for folder in ("pipeline", "cli", "tests", "benchmarks"):
        for path in (REPO / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and node.module == "pipeline.config":
                    wanted |= {alias.name for alias in node.names}
    assert {"Config", "load_config", "section_dump", "MODELS", "refuse_size", "ICUB_RIGHT_ARM"} <= wanted
    assert sorted(n for n in wanted if not hasattr(pipeline.config, n)) == []
    assert sorted(n for n in pipeline.config.__all__ if not hasattr(pipeline.config, n)) == []
