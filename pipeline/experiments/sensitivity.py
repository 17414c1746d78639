"""`make sensitivity`: learn-hyper's sensitivity to its settings, read from many runs' crkr.h5.

Usage::

    python -m pipeline.experiments.sensitivity 'runs/sens_shipped_s*' 'runs/sens_*_s*' > sensitivity.md

Each argument is a run folder or a glob of them, in order: the first setting named is the
reference (put the shipped config's runs first). Each folder's crkr.h5 becomes a
pipeline.report.sensitivity.Run, and that module writes the summary. The greedy d_min columns are
the minimum and median over a seed's learn-hyper runs (``learn_hyper.runs``) at the paper's obstacle.
"""

from __future__ import annotations

import glob
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pipeline.errors import StageOrderError
from pipeline.report.sensitivity import Run, summary
from pipeline.store import Artifact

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
