"""Sweep benchmarks (issue 16): a sweep of arm variants on 1 and on 2 Dask workers, and the Dask
path's cost per variant beside the same variants run directly.

    .venv/bin/python benchmarks/bench_sweep.py            # about 5 minutes on 2 cores
    .venv/bin/python benchmarks/bench_sweep.py --quick    # one repeat

Prints a Markdown table (row, figure, reference, ratio), medians over the repeats. Every sweep
runs in a fresh folder whose stage cache already holds the variants' shared stages (demos, fit,
fuse), so what is timed is the variants' own work: train-cdmp, learn-hyper at the paper's size,
control and evaluate. Nothing here is a test: timings never go into assertions.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.experiments import sweep  # noqa: E402

ARM = sweep.Sweep(
    name="bench", base=REPO / "configs" / "icub_transport.yaml",
    grid={"obstacle.position.0": [0.27, 0.29, 0.33, 0.35], "obstacle.position.2": [0.71, 0.75]},
    seeds=(0,), until="evaluate",
)
TOY = sweep.Sweep(
    name="bench", base=REPO / "configs" / "toy.yaml",
    grid={"demos.bump": [0.02, 0.04, 0.06, 0.08], "demos.duration": [0.2, 0.3]}, seeds=(0,), until="evaluate",
)


def fresh_root(plan: sweep.Sweep, warm_until: str | None) -> Path:
    """A new working folder; with ``warm_until``, its cache holds the first variant's stages up to
    that one (the stages every variant shares)."""
    root = Path(tempfile.mkdtemp(prefix="lamic-sweep-bench-"))
    if warm_until:
        first = plan.variants()[0]
        overrides = [o for o in first.overrides if not o.startswith("run.name=")] + ["run.name=warm"]
        record = sweep.run_variant(str(root), str(plan.base), tuple(overrides), warm_until)
        assert record["error"] is None, record["error"]
    return root


def timed_sweep(plan: sweep.Sweep, workers: int, warm_until: str | None) -> tuple[float, float]:
    """(wall time of sweep.run with its cluster, the part from the first variant's submission to
    the last one's result) for a fresh folder."""
    root = fresh_root(plan, warm_until)
    marks = []
    try:
        start = time.perf_counter()
        results = sweep.run(plan, root, workers=workers, on_done=lambda *args: marks.append(time.perf_counter()))
        wall = time.perf_counter() - start
        assert all(r["error"] is None for _, r in results), [r["error"] for _, r in results]
        first_start = min(marks) - min(r["seconds"] for _, r in results)
        return wall, max(marks) - first_start
    finally:
        shutil.rmtree(root, ignore_errors=True)


def cluster_start_stop(workers: int) -> float:
    """Seconds to start and stop a LocalCluster (as a sweep makes it) and its client, with no work."""
    from dask.distributed import Client

    start = time.perf_counter()
    with sweep.local_cluster(workers) as cluster:
        with Client(cluster):
            pass
    return time.perf_counter() - start


def direct(plan: sweep.Sweep, warm_until: str | None) -> float:
    """Seconds to bring every variant up to date in this process, one after another (no Dask)."""
    root = fresh_root(plan, warm_until)
    try:
        start = time.perf_counter()
        for variant in plan.variants():
            assert sweep.run_variant(str(root), str(plan.base), variant.overrides, plan.until)["error"] is None
        return time.perf_counter() - start
    finally:
        shutil.rmtree(root, ignore_errors=True)


def processes(plan: sweep.Sweep) -> float:
    """Seconds for one `lamic run` process per variant, one after another, in a fresh folder."""
    root = fresh_root(plan, None)
    try:
        shutil.copytree(REPO / "configs", root / "configs")
        start = time.perf_counter()
        for variant in plan.variants():
            sets = [a for o in variant.overrides for a in ("--set", o)]
            subprocess.run([sys.executable, "-m", "cli", "run", "--config", str(plan.base), *sets, "--until", plan.until, "--quiet"],
                           cwd=root, check=True, capture_output=True)
        return time.perf_counter() - start
    finally:
        shutil.rmtree(root, ignore_errors=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one repeat instead of three")
    repeats = 1 if parser.parse_args().quick else 3
    rows = []
    n_arm, n_toy = len(ARM.variants()), len(TOY.variants())

    walls = {w: [timed_sweep(ARM, w, "fuse") for _ in range(repeats)] for w in (1, 2)}
    wall = {w: float(np.median([t[0] for t in walls[w]])) for w in walls}
    work = {w: float(np.median([t[1] for t in walls[w]])) for w in walls}
    rows.append((f"arm sweep, {n_arm} variants, 1 worker (wall, with the cluster)", f"{wall[1]:.1f} s", "", ""))
    rows.append((f"arm sweep, {n_arm} variants, 2 workers (wall, with the cluster)", f"{wall[2]:.1f} s", f"1 worker {wall[1]:.1f} s",
                 f"{wall[1] / wall[2]:.2f}x (target >= 1.8x)"))
    rows.append(("the same, first submission to last result", f"{work[2]:.1f} s", f"1 worker {work[1]:.1f} s", f"{work[1] / work[2]:.2f}x"))
    up = float(np.median([cluster_start_stop(2) for _ in range(repeats)]))
    rows.append(("LocalCluster of 2 workers: start and stop", f"{up:.2f} s", "", ""))

    toy_dask = float(np.median([timed_sweep(TOY, 1, None)[1] for _ in range(repeats)]))
    toy_direct = float(np.median([direct(TOY, None) for _ in range(repeats)]))
    toy_procs = float(np.median([processes(TOY) for _ in range(repeats)]))
    overhead = (toy_dask - toy_direct) / n_toy
    rows.append((f"toy sweep, {n_toy} variants, 1 worker, per variant", f"{toy_dask / n_toy:.3f} s",
                 f"in-process {toy_direct / n_toy:.3f} s", f"Dask overhead {overhead:+.3f} s per variant (target <= 0.2 s)"))
    rows.append(("one `lamic run` process per variant", f"{toy_procs / n_toy:.3f} s per variant", f"Dask {toy_dask / n_toy:.3f} s",
                 f"{(toy_dask - toy_procs) / n_toy:+.3f} s per variant"))

    print("| row | figure | reference | ratio |\n|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
