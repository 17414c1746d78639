"""`make seeds`: the arm's avoidance over many seeds, under both field maps and both CrKR weightings,
in one Markdown page.

Usage::

    python -m pipeline.experiments.seeds RUN [RUN ...] > reports/icub_transport/seeds.md

Each RUN is a run name (runs/<RUN>/metrics.h5) whose config's ``report.seeds`` brought companion
runs runs/<RUN>-seed<k>/ up to date; `make seeds` runs the shipped default and the paper's reading
(configs/icub_transport_paper.yaml) over seeds 0-9 first. Per run, the page gives the per-seed
tables of the arm's report (both weightings side by side), the report's claims over the seeds with
their seed counts, and issue 22's acceptance (pipeline.verdicts.avoidance) for the weighting it
executes. Nothing is recomputed: every number is read from the evaluate artifacts.
"""

from __future__ import annotations

import sys
from pathlib import Path

from pipeline import verdicts
from pipeline.errors import LamicError
from pipeline.report import document
from pipeline.stages.arm.report import seed_tables, verdict_blocks
from pipeline.store import Artifact
from pipeline.verdicts.avoidance import acceptance_rows


def seed_artifacts(name: str, root: Path = Path("runs")) -> dict[int, Artifact]:
    """The evaluate artifacts of run ``name`` and of its companion seed runs, by seed."""
    folders = [root / name, *sorted(root.glob(f"{name}-seed*"))]
    found = {}
    for folder in folders:
        art = Artifact(folder / "metrics.h5", "evaluate")
        found[int(art.attrs["seed"])] = art
    return dict(sorted(found.items()))


def metrics_of(art: Artifact) -> dict[str, float]:
    """Every metric of an evaluate artifact, by name."""
    names = [n.removeprefix("metrics/") for n in art.dataset_names() if n.startswith("metrics/")]
    return {n: float(art.array(f"metrics/{n}", ())) for n in names}


def blocks_for(name: str, runs: dict[int, Artifact], root: Path = Path("runs")) -> list[tuple]:
    """One run's section: what it executes, the per-seed tables, the claims and the acceptance."""
    crkr = Artifact(root / name / "crkr.h5", "learn-hyper")  # what the run learned and executes
    field_map, weights = crkr.attrs["field_map"], crkr.attrs["weights"]
    safety = float(crkr.config["obstacle"]["safety_radius"])
    tables, over = seed_tables(runs)
    accepted = acceptance_rows([metrics_of(art) for art in runs.values()], safety)
    return [
        ("h", f"{name}: field map {field_map}, {weights} weights executed, seeds {', '.join(map(str, runs))}"),
        *[block for title, table in tables.items() for block in (("p", f"{title}:"), ("table", *table))],
        ("p", "The report's claims over these seeds (a claim holds when it holds on at least "
              f"{100 * verdicts.SEED_SHARE:.0f} % of them):"),
        *verdict_blocks(over, weights),
        ("p", f"Avoidance over these seeds (pipeline.verdicts.avoidance), for the executed {weights} weights:"),
        ("table", verdicts.HEADER, [v.row() for v in accepted]),
    ]


def main(names: list[str]) -> int:
    if not names:
        print("usage: python -m pipeline.experiments.seeds RUN [RUN ...]", file=sys.stderr)
        return 2
    try:
        sections = [block for name in names for block in blocks_for(name, seed_artifacts(name))]
    except LamicError as err:
        print(f"lamic: error: {err}", file=sys.stderr)
        return 2
    intro = ("p", "The arm's avoidance at the paper's obstacle over many seeds (issue 22). Each seed redraws the "
                  "demonstrations, the GMM initialisation and learning. Both CrKR weightings are learned on the same "
                  "draws in every run; cost is eq. (25) as printed, reward the reward-weighted CrKR of Kober et al. "
                  "(2012), beyond the paper. A distance is in m.")
    sys.stdout.write(document.markdown([("h", "lamic: the arm over seeds", 1), intro, *sections]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
