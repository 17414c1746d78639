"""Values that a mutation once changed unseen (issue 26, class 11): every verdict threshold, with its
reason beside it in the source, and the code part of the stage cache's key.

A threshold is fixed before any run; the tests elsewhere compare with the constant itself, so only a
pin here tells when its value moves. A deliberate change edits the pin and the reason together.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re

import pytest

from pipeline import codehash
from pipeline.experiments import cache
from tests.conftest import lamic

# module -> {constant: its value}
THRESHOLDS = {
    "pipeline.verdicts": {
        "MIC_RATIO": 1.2, "MIC_SHARE": 0.8, "MIC_MIN_INSTANTS": 25, "MIC_SPEARMAN": 0.3, "MIC_MIN_PUSHES": 50,
        "SPECTRAL_RADIUS": 1.0 + 1e-9, "SEED_SHARE": 0.8, "FUSION_ERROR_SHARE": 0.2, "REGRET": 0.10,
        "HELDOUT_SAFE": 0.8, "GOAL_SHARE": 0.5, "MAGNITUDE": 0.5,
    },
    "pipeline.verdicts.avoidance": {"KEEPS_RADIUS": 0.9, "LEARNING_SEEDS": 0.8},
    "pipeline.verdicts.scenes": {"SHARES": (
        ("holds: the field bypasses the obstacle (§4.2)", 0.8),
        ("holds: no arm link touches an obstacle (issue 23)", 0.9),
        ("holds: the goal is reached (issue 23)", 0.8),
        ("holds: no joint leaves its limits during avoidance (§4.2)", 0.8),
    )},
    "pipeline.verdicts.lasa": {"SHARE": 0.8},
    "pipeline.stages.arm.simulate": {"DECAY": 0.5, "CONVERGENCE": 1e-4},
    "pipeline.stages.arm.report": {"SIM_CONVERGENCE": 1e-4},
}


@pytest.mark.parametrize("module, name", [(m, n) for m, names in THRESHOLDS.items() for n in names])
def test_every_verdict_threshold_keeps_its_value(module, name):
    assert getattr(importlib.import_module(module), name) == THRESHOLDS[module][name]


@pytest.mark.parametrize("module, name", [(m, n) for m, names in THRESHOLDS.items() for n in names])
def test_every_verdict_threshold_states_its_reason_beside_it(module, name):
    """A comment of at least a sentence on the assignment's line or in the block right above it (above
    the constants grouped under one comment)."""
    lines = inspect.getsource(importlib.import_module(module)).splitlines()
    at = next(node.lineno - 1 for node in ast.parse("\n".join(lines)).body
              if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets))
    reason = lines[at].partition("#")[2]
    above = at - 1
    while above >= 0 and re.match(r"[A-Z_]+ = ", lines[above]):
        above -= 1
    while above >= 0 and lines[above].lstrip().startswith("#"):
        reason = lines[above].lstrip("# ") + " " + reason
        above -= 1
    assert len(reason.split()) >= 6, f"{module}.{name} has no reason beside it"


def test_the_paper_ratios_that_table1_judges_by():
    from pipeline.verdicts import table1

    assert table1.PAPER_RATIO == pytest.approx({"procrustes": 3.3261, "rmse": 1.1081}, rel=1e-4)
    assert table1.MAGNITUDE_RATIO == pytest.approx({"procrustes": 3.3261**0.5, "rmse": 1.1081**0.5}, rel=1e-4)


def test_the_stage_cache_key_holds_the_stage_code():
    from pipeline.stages import PIPELINES

    stage = PIPELINES["toy"][1]
    args = (stage, {"train_cdmp": {"n": 1}}, None, {"demos.h5": "abc"})
    assert cache.key(*args, {"pipeline/core/dmp.py": "1"}) == cache.key(*args, {"pipeline/core/dmp.py": "1"})
    assert cache.key(*args, {"pipeline/core/dmp.py": "1"}) != cache.key(*args, {"pipeline/core/dmp.py": "2"})


def test_a_cached_stage_whose_code_changed_is_computed_again_not_served(workdir, monkeypatch):
    """The runner's key takes the code the stage runs now: edited code misses the entry its old code made."""
    toy = ["run", "-c", "configs/toy.yaml", "--set", "report.setups=[]", "--until", "train-cdmp"]
    assert lamic(*toy).exit_code == 0
    same = lamic(*toy, "--set", "run.name=same")
    assert same.exit_code == 0 and same.stdout.count("reused from the stage cache") == 2, same.stdout

    real = codehash.stage_code

    def edited(module, root=None):
        code = real(module, root)
        return {**code, "pipeline/core/dmp.py": "edited"} if "pipeline/core/dmp.py" in code else code

    monkeypatch.setattr(codehash, "stage_code", edited)
    moved = lamic(*toy, "--set", "run.name=edited")
    assert moved.exit_code == 0, moved.stderr
    lines = moved.stdout.splitlines()
    cdmp = next(i for i, line in enumerate(lines) if "train-cdmp" in line)
    assert "reused from the stage cache" not in " ".join(lines[cdmp:cdmp + 2]), moved.stdout
