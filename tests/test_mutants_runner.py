"""A toy run's seed companions (pipeline/experiments/companions.py seed_variant): the same experiment under the
other seed, without the toy's set-ups, so `report.seeds` does not also rerun every set-up."""

from __future__ import annotations

from pipeline.experiments import runner
from pipeline.config import load_config
from tests.conftest import REPO


def test_a_toy_seed_variant_runs_alone_under_its_seed():
    toy = load_config(REPO / "configs" / "toy.yaml")
    assert toy.report.setups  # the shipped toy names toy_straight.yaml as a set-up
    variant = runner.seed_variant(toy, toy.run.seed + 3)
    assert variant.run.seed == toy.run.seed + 3
    assert variant.run.name == f"{toy.run.name}-seed{toy.run.seed + 3}"
    assert variant.report.setups == []
    # everything else is the same experiment
    assert variant.model_dump(exclude={"run", "report", "source", "overrides"}) == toy.model_dump(exclude={"run", "report", "source", "overrides"})
