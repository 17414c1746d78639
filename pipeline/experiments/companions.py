"""Companion runs: the runs whose results a run's report shows beside its own (report.seeds of
the arm, report.setups of the toy), as loaded configs. Their freshness, as an input of the stage
that reads them, is pipeline.experiments.freshness's."""

from __future__ import annotations

from pathlib import Path

from pipeline.config import Config, load_config


def companions(config: Config) -> list[Config]:
    """The runs whose results this run's report shows beside its own, as loaded configs.

    * An arm config's ``report.seeds``: every seed k other than run.seed is the same config and
      overrides with run.seed = k, run.name = <name>-seed<k>.
    * A toy config's ``report.setups``: each named config file (relative to this one's folder).

    A companion has no companions of its own.
    """
    if config.kind == "arm":
        return [seed_variant(config, k) for k in config.report.seeds if k != config.run.seed]
    folder = Path(config.source).parent
    return [load_config(folder / name, ["report.setups=[]"]) for name in config.report.setups]


def seed_variant(config: Config, seed: int) -> Config:
    """The same experiment under another seed, as run <name>-seed<k>, without companions; the
    config itself for its own seed."""
    if seed == config.run.seed:
        return config
    alone = "report.seeds=[]" if config.kind == "arm" else "report.setups=[]"
    return load_config(config.source, [*config.overrides, f"run.seed={seed}", f"run.name={config.run.name}-seed{seed}", alone])
