"""Sensitivity of learn-hyper to its settings: a Markdown summary of many runs' crkr.h5.

Usage::

    python -m pipeline.report.sensitivity 'runs/sens_shipped_s*' 'runs/sens_*_s*' > sensitivity.md

Each argument is a run folder or a glob of them, in order: the first setting named is the
reference (put the shipped config's runs first). Runs are grouped by *setting*, the run name
without its ``_s<seed>`` suffix (``sens_ridge0p05_s3`` -> ``sens_ridge0p05``, seed 3). Per
setting it prints its learn_hyper values that differ from the reference's, the mean ± std over
seeds (sample std, ddof = 1) of each quantity in QUANTITIES, and on how many seeds each verdict
row of the stage holds; then each quantity per seed. The greedy d_min columns are the minimum and
median over a seed's learn-hyper runs (``learn_hyper.runs``) at the paper's obstacle. Pure
presentation: every number is read from the artifacts, nothing is recomputed or judged here.
"""

from __future__ import annotations

import glob
import json
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.store import Artifact
from pipeline.errors import StageOrderError
from pipeline.verdicts import HOLDS

SEED_SUFFIX = re.compile(r"^(?P<setting>.+)_s(?P<seed>\d+)$")


def _attr(name: str) -> Callable[[Artifact], float]:
    return lambda a: float(a.attrs[name])


def _distance(reduce) -> Callable[[Artifact], float]:
    return lambda a: float(reduce(a.array("greedy/min_distance", (None,))))


# (column, how it is read): the quantities compared across settings
QUANTITIES: tuple[tuple[str, Callable[[Artifact], float]], ...] = (
    ("gamma", _attr("learned_gamma")),
    ("beta", _attr("learned_beta")),
    ("final cost", _attr("final_cost_mean")),
    ("regret (median)", _attr("regret_median")),
    ("needy safe, CrKR", _attr("heldout_needy_safe_share")),
    ("needy safe, fixed", _attr("fixed_needy_safe_share")),
    ("saturated share", _attr("saturated_share")),
    ("greedy d_min min (m)", _distance(np.min)),
    ("greedy d_min median (m)", _distance(np.median)),
)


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
        QUANTITIES by column.
    verdicts : list[dict]
        The stage's verdict rows (claim, statistic, value, op, threshold, n, verdict).
    """

    setting: str
    seed: int
    learn: dict
    values: dict[str, float]
    verdicts: list[dict]


def load(folder: Path) -> Run:
    """Read ``folder``/crkr.h5 (raises pipeline.errors.StageOrderError if missing or incomplete)."""
    artifact = Artifact(folder / "crkr.h5", "learn-hyper")
    match = SEED_SUFFIX.match(folder.name)
    setting, seed = (match["setting"], int(match["seed"])) if match else (folder.name, int(artifact.attrs["seed"]))
    return Run(
        setting=setting,
        seed=seed,
        learn=artifact.config["learn_hyper"],
        values={column: read(artifact) for column, read in QUANTITIES},
        verdicts=json.loads(artifact.attrs["verdicts"]),
    )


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
    claims = list(dict.fromkeys(v["claim"] for run in runs for v in run.verdicts))
    changed = _differences(groups)
    overview = []
    for setting, members in groups.items():
        held = []
        for claim in claims:
            rows = [v for run in members for v in run.verdicts if v["claim"] == claim]
            held.append(f"{sum(v['verdict'] == HOLDS for v in rows)}/{len(rows)}")
        means = [_mean_std([run.values[c] for run in members]) for c, _ in QUANTITIES]
        overview.append([setting, changed[setting], str(len(members)), *means, *held])
    verdict_columns = [f"V{i + 1}" for i in range(len(claims))]
    parts = [
        "## learn-hyper sensitivity: mean ± std over seeds",
        _table(["setting", "learn_hyper", "seeds", *(c for c, _ in QUANTITIES), *verdict_columns], overview),
        "Verdicts (seeds on which the row holds / seeds): "
        + "; ".join(f"V{i + 1}: {claim}" for i, claim in enumerate(claims)) + ".",
    ]
    seeds = sorted({run.seed for run in runs})
    for column, _ in QUANTITIES:
        rows = []
        for setting, members in groups.items():
            by_seed = {run.seed: run.values[column] for run in members}
            rows.append([setting, *(_number(by_seed[s]) if s in by_seed else "" for s in seeds)])
        parts += [f"### {column}, per seed", _table(["setting", *(f"s{s}" for s in seeds)], rows)]
    return "\n\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the summary of the run folders named (or globbed) by ``argv``.

    Parameters
    ----------
    argv : list of str, optional
        Run folders or globs, the reference setting's first; defaults to ``sys.argv[1:]``.

    Returns
    -------
    int
        0, or 2 when no folder holds a complete crkr.h5. Folders without one are skipped with a
        note on stderr.
    """
    argv = sys.argv[1:] if argv is None else argv
    matched = [Path(p) for pattern in argv for p in (sorted(glob.glob(pattern)) or [pattern])]
    folders = [p for p in dict.fromkeys(matched) if p.is_dir()]
    if not folders:
        print(f"sensitivity: no run folder matches {' '.join(argv) or '(no arguments)'}", file=sys.stderr)
        return 2
    runs = []
    for folder in folders:
        try:
            runs.append(load(folder))
        except StageOrderError as err:  # a run still under way, or one that stopped before learn-hyper
            print(f"sensitivity: skipped {folder}: {err}", file=sys.stderr)
    if not runs:
        print("sensitivity: no complete learn-hyper artifact", file=sys.stderr)
        return 2
    sys.stdout.write(summary(runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
