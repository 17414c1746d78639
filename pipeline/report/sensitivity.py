"""Sensitivity of learn-hyper to its settings: the Markdown summary of many runs' results.

pipeline.experiments.sensitivity reads the runs' crkr.h5 (``make sensitivity``) and hands them
here as ``Run`` records. Runs are grouped by *setting*, the run name without its ``_s<seed>``
suffix (``sens_ridge0p05_s3`` -> ``sens_ridge0p05``, seed 3). Per setting the summary gives its
learn_hyper values that differ from the reference's (the first setting), the mean ± std over seeds
(sample std, ddof = 1) of each quantity, and on how many seeds each verdict row of the stage
holds; then each quantity per seed. Pure presentation: every number is handed in, nothing is
recomputed or judged here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from pipeline.verdicts import HOLDS


@dataclass(frozen=True)
class Run:
    """One run folder's learn-hyper results.

    Attributes
    ----------
    setting : str
        The run name without its ``_s<seed>`` suffix.
    seed : int
    learn : dict
        Its learn_hyper config section.
    values : dict[str, float]
        The quantities compared across settings, by column, in the order they are shown.
    verdicts : list[dict]
        The stage's verdict rows (claim, statistic, value, op, threshold, n, verdict).
    """

    setting: str
    seed: int
    learn: dict
    values: dict[str, float]
    verdicts: list[dict]


def _number(x: float, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits, without exponent."""
    if not np.isfinite(x):
        return "nan"
    return np.format_float_positional(x, precision=digits, unique=False, fractional=False, trim="-")


def _mean_std(xs: list[float]) -> str:
    xs = np.asarray(xs, dtype=float)
    return _number(xs.mean()) if xs.size < 2 else f"{_number(xs.mean())} ± {_number(xs.std(ddof=1), 2)}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def _differences(groups: dict[str, list[Run]]) -> dict[str, str]:
    """Per setting, its learn_hyper entries that differ from the first setting's (the reference)."""
    learn = {s: runs[0].learn for s, runs in groups.items()}
    reference = next(iter(learn.values()))
    out = {}
    for setting, section in learn.items():
        keys = sorted(k for k in set(section) | set(reference) if section.get(k) != reference.get(k))
        out[setting] = ", ".join(f"{k}={json.dumps(section.get(k))}" for k in keys) or "-"
    out[next(iter(learn))] = "(reference)"
    return out


def _claim(row: dict) -> str:
    """A verdict row's claim, with the variant it was judged under (a CrKR weighting) if any."""
    return f"{row['claim']} ({row['variant']} weights)" if row.get("variant") else row["claim"]


def summary(runs: list[Run]) -> str:
    """The Markdown summary of ``runs``: one overview table, a verdict legend, per-seed tables.

    Settings appear in the order of their first run in ``runs``; the first is the reference that
    the others' learn_hyper differences are stated against.
    """
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.setting, []).append(run)
    for members in groups.values():
        members.sort(key=lambda r: r.seed)
    claims = list(dict.fromkeys(_claim(v) for run in runs for v in run.verdicts))
    columns = list(runs[0].values)
    changed = _differences(groups)
    overview = []
    for setting, members in groups.items():
        held = []
        for claim in claims:
            rows = [v for run in members for v in run.verdicts if _claim(v) == claim]
            held.append(f"{sum(v['verdict'] == HOLDS for v in rows)}/{len(rows)}")
        means = [_mean_std([run.values[c] for run in members]) for c in columns]
        overview.append([setting, changed[setting], str(len(members)), *means, *held])
    verdict_columns = [f"V{i + 1}" for i in range(len(claims))]
    parts = [
        "## learn-hyper sensitivity: mean ± std over seeds",
        _table(["setting", "learn_hyper", "seeds", *columns, *verdict_columns], overview),
        "Verdicts (seeds on which the row holds / seeds): "
        + "; ".join(f"V{i + 1}: {claim}" for i, claim in enumerate(claims)) + ".",
    ]
    seeds = sorted({run.seed for run in runs})
    for column in columns:
        rows = []
        for setting, members in groups.items():
            by_seed = {run.seed: run.values[column] for run in members}
            rows.append([setting, *(_number(by_seed[s]) if s in by_seed else "" for s in seeds)])
        parts += [f"### {column}, per seed", _table(["setting", *(f"s{s}" for s in seeds)], rows)]
    return "\n\n".join(parts) + "\n"
