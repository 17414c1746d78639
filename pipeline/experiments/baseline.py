"""Baselines for `lamic compare`: each metric's distribution over seeds, and its tolerance.

`lamic baseline` runs each config under N seeds (`make baseline`: 0-9) and writes reports/baseline/<run>.json:

    {"made": {configs, seeds, commit, machine: {cpu, blas}, date},
     "rule": "<the rule below, in words>",
     "metrics": {name: {mean, std, n, better, scale, deterministic, gated, tolerance, k}},
     "params": {the base run's config}}

The rule, in one place (README.md, "Baselines", says the same):

* A config is **deterministic** when none of its metrics moves over the seeds (the toy, whose seed
  draws nothing). Each metric's tolerance is then ABS + REL |mean|: the rounding of another BLAS
  kernel, far below a change in the 4th significant digit.
* Otherwise every metric is judged by its spread over the seeds, as a prediction interval for one
  new seed's value: k s sqrt(1 + 1/N), with s the sample standard deviation over the N seeds, but
  at least FLOOR |mean| (N seeds cannot show a spread below that, e.g. a share that was 1 on
  each), and k the one-sided Student-t quantile t(1 - ALPHA / M, N - 1) for the M gated metrics of
  the file (Bonferroni). A run of the same code under any seed then fails the file with
  probability at most ALPHA, if the metrics are roughly normal over the seeds.
* Errors and costs (lower is better) whose samples are all positive vary by factors, not by
  amounts, across seeds: they are judged on a **log scale** (scale "log": mean and s of ln value,
  the tolerance a distance in ln units).
* A metric is gated when it has a direction (DIRECTION, by name) and is not in UNGATED; a metric
  without a direction can change but never fail.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.stats import t as student_t

from pipeline.provenance import commit, machine, now

if TYPE_CHECKING:
    from pipeline.experiments.pipeline_run import Report

DETERMINISTIC = 1e-9
ABS, REL = 1e-9, 1e-6
FLOOR = 0.05
ALPHA = 0.05

# Which way is better, by metric name (first matching pattern wins); "none": no better way.
DIRECTION = (
    # properties of the set-up, not of the method's quality
    (r"^(learned_gamma|learned_beta|min_obstacle_distance_without_field)$|_r_ratio$|^landscape_|_unstable_steps$", "none"),
    (r"saturated", "lower"),
    (r"(min_obstacle_distance|min_distance|clearance|min_joint_limit_margin|safe_share|_ratio$|_share$|_spearman$|_minus_fixed$)", "higher"),
    (r"^mic_.*spectral_radius|(procrustes|rmse|error|cost|regret|violations)", "lower"),
)
# Reported but never gated: the spread of a spread, and copies of a gated metric.
UNGATED = {
    "final_cost_std",
    "executed_clearance",  # min_obstacle_distance minus a constant
    "mic_position_tracking_rmse",  # tracking_rmse of the executed reading
    "mic_full_tracking_rmse",
}


def direction(metric: str) -> str:
    for pattern, better in DIRECTION:
        if re.search(pattern, metric):
            return better
    return "none"


def build(samples: dict[int, dict[str, float]]) -> dict[str, dict]:
    """The baseline's metrics from each seed's metrics (seed -> name -> value).

    Every seed must have the same metrics.
    """
    seeds = sorted(samples)
    names = list(samples[seeds[0]])
    for seed in seeds:
        if set(samples[seed]) != set(names):
            raise ValueError(f"seed {seed} has other metrics than seed {seeds[0]}")
    n = len(seeds)
    values = {name: np.array([samples[s][name] for s in seeds], dtype=float) for name in names}
    deterministic = all(np.ptp(v) <= DETERMINISTIC * abs(v.mean()) for v in values.values())
    if not deterministic and n < 2:
        raise ValueError("the metrics move with the seed, but there is one seed: a spread needs two or more")
    gated = {name for name in names if name not in UNGATED and direction(name) != "none"}
    k = None if deterministic else float(student_t.ppf(1.0 - ALPHA / max(len(gated), 1), n - 1))
    out = {}
    for name in names:
        better = direction(name)
        v = values[name]
        scale = "log" if not deterministic and better == "lower" and np.all(v > 0) else "linear"
        if scale == "log":
            v = np.log(v)
        mean = float(v.mean())
        std = float(v.std(ddof=1)) if n > 1 else 0.0
        if deterministic:
            tolerance = ABS + REL * abs(mean)
        else:
            spread = max(std, FLOOR * (1.0 if scale == "log" else abs(mean)))
            tolerance = k * spread * math.sqrt(1.0 + 1.0 / n) + REL * abs(mean) + ABS
        out[name] = {
            "mean": mean,
            "std": std,
            "n": n,
            "better": better,
            "scale": scale,
            "deterministic": deterministic,
            "gated": name in gated,
            "tolerance": tolerance,
            "k": k,
        }
    return out


def rule_text(metrics: dict[str, dict]) -> str:
    """The rule as applied to one file, in words."""
    entry = next(iter(metrics.values()))
    gated = sum(e["gated"] for e in metrics.values())
    if entry["deterministic"]:
        head = f"deterministic (no metric moves over the seeds): tolerance {ABS:g} + {REL:g} |mean|"
    else:
        head = (
            f"by the spread over {entry['n']} seeds: k max(std, {FLOOR:g} |mean|) sqrt(1 + 1/n), with "
            f"k = t(1 - {ALPHA:g}/{gated}, {entry['n'] - 1}) = {entry['k']:.3g}; errors and costs with positive "
            f"samples on a log scale"
        )
    return head + "; only a gated metric worse beyond its tolerance, or a missing one, fails"


def document(samples: dict[int, dict[str, float]], configs: list[str], params: dict, made_at: str) -> dict:
    """The whole baseline file's content; ``made_at`` is the commit() from before the runs."""
    metrics = build(samples)
    return {
        "made": {
            "configs": configs,
            "seeds": sorted(samples),
            "commit": made_at,
            "machine": machine(),
            "date": now(),
        },
        "rule": rule_text(metrics),
        "metrics": metrics,
        "params": params,
    }


MAX_SEEDS = 100  # a baseline's seeds: each is a whole run of every config


def seed_list(text: str) -> list[int]:
    """The seeds of `lamic baseline --seeds`: '0-4' or '0,2,7' (or a mix), 2 to MAX_SEEDS distinct,
    through the one seed-range parser (pipeline.experiments.seed_range)."""
    from pipeline.experiments import seed_range

    return list(seed_range.parse(text, "--seeds", least=2, most=MAX_SEEDS))


def write(config_file: Path, sets: list[str], seeds: list[int], out: Path, made_at: str, *, quiet: bool,
          report: Report, root: Path = Path(".")) -> tuple[Path, dict]:
    """`lamic baseline` for one config: its run under every seed (runs <name>-seed<k>, the
    config's own seed as <name>; pipeline_run.run_pipeline, its progress through ``report``),
    then <out>/<name>.json (``document``). ``made_at`` is the commit() from before any run.
    Returns the file written and its content."""
    from pipeline import store
    from pipeline.experiments import compare, pipeline_run, runner
    from pipeline.experiments.messages import again

    base, _ = runner.load(config_file, sets, root)
    samples = {}
    for seed in seeds:
        config = runner.seed_variant(base, seed)
        paths = runner.Paths(root, config.run.name)
        report(pipeline_run.SeedStart(config.run.name, seed))
        pipeline_run.run_pipeline(config, paths, again(config.source, config.overrides), force=False, quiet=quiet, report=report)
        samples[seed] = compare.read_metrics(paths.reports / "metrics.json")
    params = store.artifact_configs(runner.Paths(root, base.run.name).runs)
    content = document(samples, [str(config_file)], params, made_at)
    target = out / f"{base.run.name}.json"
    store.write_file_atomic(target, (json.dumps(content, indent=2, sort_keys=True) + "\n").encode())
    return target, content
