"""learn-hyper at the paper's size with both CrKR weightings (issue 22), in-process, and its parts.

    .venv/bin/python benchmarks/bench_weightings.py [--repeats 5]

Needs runs/icub_transport/cdmp.h5 (`make reproduce` or `lamic run --until train-cdmp`). Each row
is the median of ``--repeats`` calls in this process after one warm-up (the compiled kernel and
the robot model loaded once): the whole stage (both weightings learned, the landscape under both
field maps, the damping sensitivity, the held-out scoring), one weighting's learning loop alone,
and one landscape survey alone, so that their sum can be read against the whole.

The stage runs its landscape surveys on a second thread beside the learning loop. It is also
timed with that thread replaced by an inline executor (the surveys after the loop, as before),
the two alternating call by call, with the median of the per-pair ratios: this machine is shared,
and only a ratio measured side by side says what the thread saves.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.config import load_config  # noqa: E402
from pipeline.core import landscape as land  # noqa: E402
from pipeline.core import learning  # noqa: E402
from pipeline.stages.arm import learn_hyper  # noqa: E402
from pipeline.stages.arm.rollout_evaluator import BATCH, Evaluator  # noqa: E402
from pipeline.store import Artifact  # noqa: E402


def median_time(call, repeats: int) -> float:
    call()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


class Inline:
    """A stand-in for ThreadPoolExecutor that runs each submitted call at once, in the caller."""

    def __init__(self, max_workers=None):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, call, *args):
        future = concurrent.futures.Future()
        future.set_result(call(*args))
        return future


def paired(beside, inline, repeats: int) -> tuple[float, float, float]:
    """Medians of two calls alternated ``repeats`` times after a warm-up of each, and the median
    of their per-pair ratios inline / beside."""
    beside(), inline()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        beside()
        middle = time.perf_counter()
        inline()
        times.append((middle - start, time.perf_counter() - middle))
    a, b = zip(*times)
    return statistics.median(a), statistics.median(b), statistics.median(y / x for x, y in times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    config = load_config(REPO / "configs" / "icub_transport.yaml")
    cdmp = Artifact(REPO / "runs" / "icub_transport" / "cdmp.h5", "train-cdmp")
    learn = config.learn_hyper
    evaluate = Evaluator(config, cdmp)
    centre = np.asarray(config.obstacle.position, dtype=float)
    settings = learning.Settings(
        runs=learn.runs, initial=learn.initial, trials=learn.trials, heldout=learn.heldout, probe_every=learn.probe_every,
        exploration=learn.exploration, bandwidth=learn.bandwidth, ridge=learn.ridge, centre=centre, region=learn.region,
        low=np.log([learn.gamma_range[0], learn.beta_range[0]]), high=np.log([learn.gamma_range[1], learn.beta_range[1]]),
        weights=learn.weights, temperature=learn.temperature,
    )  # fmt: skip
    axes = land.log_grid(*learn.gamma_range, learn.landscape), land.log_grid(*learn.beta_range, learn.landscape)
    rows = {
        "learn-hyper stage, paper size, both weightings (in-process)":
            lambda: learn_hyper.run(config, {"train-cdmp": cdmp}, np.random.default_rng(0), Path(tempfile.gettempdir())),
        **{f"one learning loop, {w} weights (5 runs x 820 rollouts + probes + held-out)":
           (lambda w=w: learning.learn(evaluate, replace(settings, weights=w), np.random.default_rng(0))) for w in learning.WEIGHTS},
        "both weightings in one loop (learning.learn_together, as the stage runs them)":
            lambda: learning.learn_together(evaluate, settings, np.random.default_rng(0), learning.WEIGHTS),
        f"one landscape survey ({learn.landscape} x {learn.landscape} rollouts)":
            lambda: land.survey(evaluate, centre, *axes, batch=BATCH, share=0.1),
    }  # fmt: skip
    print("| row | median (s) |\n|---|---|")
    for name, call in rows.items():
        print(f"| {name} | {median_time(call, args.repeats):.2f} |")

    def inline():
        threaded, learn_hyper.ThreadPoolExecutor = learn_hyper.ThreadPoolExecutor, Inline
        try:
            return rows_stage()
        finally:
            learn_hyper.ThreadPoolExecutor = threaded

    rows_stage = rows["learn-hyper stage, paper size, both weightings (in-process)"]
    beside, after, ratio = paired(rows_stage, inline, args.repeats)
    print(f"| the stage, surveys beside the loop / after it (alternating, {args.repeats} pairs) | {beside:.2f} / {after:.2f} |")
    print(f"| median per-pair ratio, after / beside | {ratio:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
