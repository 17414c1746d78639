"""Baselines for `lamic compare`: each metric's distribution over seeds, and its tolerance.

`lamic baseline` runs each config under N seeds and writes reports/baseline/<run>.json:

    {"made": {configs, seeds, commit, machine: {cpu, blas}, date},
     "rule": "<the rule below, in words>",
     "metrics": {name: {mean, std, n, better, deterministic, gated, tolerance}},
     "params": {the base run's config}}

The rule, in one place (README.md, "Baselines", says the same):

* A metric is **deterministic** when it does not move with the seed: its spread over the seeds is
  at most DETERMINISTIC of its magnitude (the toy; anything computed before randomness enters).
  Its tolerance is ABS + REL |mean|: the rounding of another BLAS kernel, far below a change in
  the 4th significant digit.
* Otherwise its tolerance is a prediction interval for one new seed's value,
  k std sqrt(1 + 1/N) + REL |mean| + ABS, with std the sample standard deviation over the N seeds
  and k the one-sided Student-t quantile t(1 - ALPHA / M, N - 1) for the M gated metrics of the
  file (Bonferroni): a run of the same code under any seed fails the file with probability at
  most ALPHA, if the metrics are roughly normal over seeds.
* Every metric is gated except those in UNGATED; a metric's direction (which way is better) is
  DIRECTION's, by name.
"""

from __future__ import annotations

import math
import platform
import re
import subprocess
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from scipy.stats import t as student_t

DETERMINISTIC = 1e-9
ABS, REL = 1e-9, 1e-6
ALPHA = 0.05

# Which way is better, by metric name (first matching pattern wins); "none": no better way.
DIRECTION = (
    (r"^(learned_gamma|learned_beta|min_obstacle_distance_without_field)$", "none"),
    (r"saturated", "lower"),
    (r"_r_ratio$|^landscape_", "none"),
    (r"(min_obstacle_distance|clearance|min_joint_limit_margin|safe_share|_ratio$|_share$|_spearman$)", "higher"),
    (r"^mic_.*spectral_radius|(procrustes|rmse|error|cost|regret|violations|saturated)", "lower"),
)
# Reported but never gated: statistics that describe the set-up rather than the method's quality.
UNGATED = {"learned_gamma", "learned_beta", "min_obstacle_distance_without_field", "final_cost_std"}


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
    gated = [name for name in names if name not in UNGATED]
    k = float(student_t.ppf(1.0 - ALPHA / max(len(gated), 1), n - 1)) if n > 1 else math.inf
    out = {}
    for name in names:
        v = values[name]
        mean = float(v.mean())
        std = float(v.std(ddof=1)) if n > 1 else 0.0
        deterministic = bool(np.ptp(v) <= DETERMINISTIC * max(abs(mean), 1e-300))
        if deterministic:
            tolerance = ABS + REL * abs(mean)
        elif n > 1:
            tolerance = k * std * math.sqrt(1.0 + 1.0 / n) + REL * abs(mean) + ABS
        else:
            raise ValueError(f"{name} moves with the seed, but there is one seed: a spread needs two or more")
        out[name] = {
            "mean": mean,
            "std": std,
            "n": n,
            "better": direction(name),
            "deterministic": deterministic,
            "gated": name not in UNGATED,
            "tolerance": tolerance,
            "k": None if deterministic else k,
        }
    return out


def rule_text(n: int, gated: int) -> str:
    k = float(student_t.ppf(1.0 - ALPHA / max(gated, 1), n - 1)) if n > 1 else math.inf
    return (
        f"deterministic (spread <= {DETERMINISTIC:g} of |mean| over the seeds): tolerance {ABS:g} + {REL:g} |mean|; "
        f"otherwise k std sqrt(1 + 1/n) + {REL:g} |mean| + {ABS:g} with k = t(1 - {ALPHA:g}/{gated}, {n - 1}) = {k:.3g}; "
        f"only a gated metric worse beyond its tolerance, or a missing one, fails"
    )


def machine() -> dict[str, str]:
    """The CPU model and the BLAS library and kernel in use."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(
            f"{i.get('internal_api')} {i.get('version')} ({i.get('architecture', '?')} kernel)"
            for i in threadpool_info()
            if i.get("user_api") == "blas"
        )
    except ImportError:
        blas = "unknown (threadpoolctl not installed)"
    return {"cpu": cpu, "blas": blas or "none found", "python": platform.python_version(), "numpy": np.__version__}


def commit() -> str:
    """The git commit of the working tree, with '+dirty' if it has changes; '' outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""
    return head + ("+dirty" if dirty else "")


def document(samples: dict[int, dict[str, float]], configs: list[str], params: dict) -> dict:
    """The whole baseline file's content."""
    metrics = build(samples)
    gated = sum(entry["gated"] for entry in metrics.values())
    return {
        "made": {
            "configs": configs,
            "seeds": sorted(samples),
            "commit": commit(),
            "machine": machine(),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        },
        "rule": rule_text(len(samples), gated),
        "metrics": metrics,
        "params": params,
    }
