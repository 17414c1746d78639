"""The compiled arm rollout under a scene (issue 23): 2 obstacles acting at 4 control points against
1 obstacle at the hand, at the batches learn-hyper rolls out per call.

    .venv/bin/python benchmarks/bench_scene_rollouts.py [--repeats 31]

Needs runs/icub_transport/cdmp.h5 (`make reproduce` or `lamic run --until train-cdmp`): the shipped
arm DMP, its step count and dampings, through the stage's own Evaluator. The batches are those of
learn-hyper's calls: a trial (every weighting's runs, learning.WEIGHTS x learn_hyper.runs rows), the
initial samples (x learn_hyper.initial) and a landscape survey (rollout_evaluator.BATCH).

Per batch, the variants are called in turn, call after call, ``--repeats`` times after a warm-up
of each: this machine is shared, so each variant's median sits beside the others' from the same
minutes, and the ratio to the baseline is the median of the per-round ratios. The baseline is
``Rollouts.__call__`` with one static point at the hand, the call learn-hyper makes today. The
issue's acceptance: 2 obstacles x 4 control points within 3x of it. Nothing here is a test.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.config import load_config  # noqa: E402
from pipeline.core import learning, scene  # noqa: E402
from pipeline.core.chain import ControlPoints  # noqa: E402
from pipeline.core.rollout_kernel import Rollouts  # noqa: E402
from pipeline.stages.arm.rollout_evaluator import BATCH, Evaluator  # noqa: E402
from pipeline.store import Artifact  # noqa: E402


def arm_points(chain) -> ControlPoints:
    """The hand, mid-forearm, the elbow and mid-upper-arm of the iCub arm (joints 6, 4, 3, 2)."""
    return ControlPoints(
        [chain.tip_joint, 4, 3, 2], [chain.tip_offset, 0.5 * chain.translations[5], np.zeros(3), 0.5 * chain.translations[3]],
        ("hand", "forearm", "elbow", "upper arm"),
    )  # fmt: skip


def rounds(calls: dict, repeats: int) -> dict[str, list[float]]:
    """Each call's times over ``repeats`` rounds, the calls in turn within a round, after a warm-up."""
    for call in calls.values():
        call()
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return times


def fmt(seconds: float) -> str:
    return f"{seconds * 1e3:.2f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:.0f} µs"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=31)
    args = parser.parse_args()
    config = load_config(REPO / "configs" / "icub_transport.yaml")
    ev = Evaluator(config, Artifact(REPO / "runs" / "icub_transport" / "cdmp.h5", "train-cdmp"))
    learn, chain = config.learn_hyper, ev.robot.chain
    common = dict(cutoff=config.train_cdmp.fields.fajen.cutoff, dt=ev.dt, n_steps=ev.n_steps, damping=ev.damping,
                  pinv_damping=ev.pinv_damping, field_map=ev.field_map)  # fmt: skip
    hand = Rollouts(ev.model, ev.bounds, chain, **common)
    four = Rollouts(ev.model, ev.bounds, chain, points=arm_points(chain), **common)
    four_falloff = Rollouts(ev.model, ev.bounds, chain, points=arm_points(chain), falloff=10.0, **common)

    trial = len(learning.WEIGHTS) * learn.runs
    batches = {"a trial": trial, "the initial samples": trial * learn.initial, "a landscape survey": BATCH}
    centre = np.asarray(config.obstacle.position, dtype=float)
    region = np.asarray(learn.region, dtype=float)
    grid = np.arange(ev.n_steps + 1) * ev.dt
    print(f"arm CDMP, {ev.n_steps} steps, {ev.field_map} map, cut-off {common['cutoff']}; medians of {args.repeats} rounds")
    print("| batch | 1 obstacle x hand (`__call__`) | same as a scene (`scene`) | 2 x 4 points | ratio | "
          "2 x 4, k = 10 /m | ratio | 2 moving x 4 | ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, rows in batches.items():
        rng = np.random.default_rng(0)
        obstacles = centre + rng.uniform(-region, region, (rows, 3))
        gamma = np.exp(rng.uniform(*np.log(learn.gamma_range), rows))
        beta = np.exp(rng.uniform(*np.log(learn.beta_range), rows))
        one = obstacles[:, None, None, :]
        # the learned obstacle and a second one 8 cm off it, a sphere of 2 cm
        second = obstacles + np.array([0.0, 0.08, 0.02])
        static = np.stack([obstacles, second], axis=1)[:, None]  # (B, 1, 2, 3)
        radii = np.column_stack([np.zeros(rows), np.full(rows, 0.02)])
        moving = np.empty((rows, ev.n_steps + 1, 2, 3))
        rates = np.empty_like(moving)
        velocities = np.array([[0.0, 0.0, 0.0], [0.0, -0.02, 0.0]])
        for b in range(rows):
            moving[b], rates[b] = scene.tracks(grid, static[b, 0], velocities, [None, None])
        calls = {
            "hand": lambda: hand(obstacles, gamma, beta),
            "hand scene": lambda: hand.scene(one, np.zeros_like(one), np.zeros((rows, 1)), gamma, beta),
            "2x4": lambda: four.scene(static, np.zeros_like(static), radii, gamma, beta),
            "2x4 falloff": lambda: four_falloff.scene(static, np.zeros_like(static), radii, gamma, beta),
            "2x4 moving": lambda: four.scene(moving, rates, radii, gamma, beta),
        }
        times = rounds(calls, args.repeats)
        median = {name: statistics.median(t) for name, t in times.items()}
        ratio = {name: statistics.median(t / h for t, h in zip(times[name], times["hand"])) for name in times}
        cells = [fmt(median["hand"]), f"{fmt(median['hand scene'])} ({ratio['hand scene']:.2f}x)"]
        cells += [c for name in ("2x4", "2x4 falloff", "2x4 moving") for c in (fmt(median[name]), f"{ratio[name]:.2f}x")]
        print(f"| {label}, {rows} rows | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
