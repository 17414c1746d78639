"""The whole reproduction (`lamic run` of every shipped config, from an empty folder) timed for two
checkouts, alternating, on the same machine in the same session: the median of each and their ratio.

    python benchmarks/reproduce_paired.py OLD_CHECKOUT NEW_CHECKOUT [--rounds 3]

Each checkout is imported through PYTHONPATH (both use this venv's packages), runs in a fresh
temporary folder with its own copy of its configs, and is warmed once first (the numba kernel is
compiled once per checkout, not per run). Rounds alternate old, new, old, new, ... so that a slow
spell of a shared machine falls on both.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONFIGS = ("toy", "toy_straight", "icub_transport")


def reproduce(checkout: Path) -> float:
    """Seconds for `lamic run` of every shipped config from an empty working folder."""
    work = Path(tempfile.mkdtemp(prefix="lamic-paired-"))
    try:
        shutil.copytree(checkout / "configs", work / "configs")
        env = {**os.environ, "PYTHONPATH": str(checkout)}
        start = time.perf_counter()
        for name in CONFIGS:
            subprocess.run([sys.executable, "-m", "cli", "run", "-c", f"configs/{name}.yaml", "--quiet"],
                           cwd=work, env=env, check=True)
        return time.perf_counter() - start
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    old, new = args.old.resolve(), args.new.resolve()
    for checkout in (old, new):  # warm-up: compile each checkout's kernel once
        reproduce(checkout)
    times: dict[str, list[float]] = {"old": [], "new": []}
    for _ in range(args.rounds):
        times["old"].append(reproduce(old))
        times["new"].append(reproduce(new))
    for label in ("old", "new"):
        print(f"{label}: " + ", ".join(f"{t:.1f}" for t in times[label]) + f" s; median {statistics.median(times[label]):.1f} s")
    ratios = [n / o for o, n in zip(times["old"], times["new"])]
    print(f"new / old: median of the medians {statistics.median(times['new']) / statistics.median(times['old']):.3f}; "
          f"per round {', '.join(f'{r:.3f}' for r in ratios)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
