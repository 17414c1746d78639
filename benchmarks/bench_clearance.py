"""Whole-arm clearance through pinocchio + coal (issue 23 item 3): one executed motion, 1 and 3 obstacles.

    .venv/bin/python benchmarks/bench_clearance.py [--repeats 20]

The motion is the executed one of runs/icub_transport/control.h5 (its ``states``, K = 201
configurations) when `make reproduce` has made it, else the config's start, via and end postures
joined by straight lines in joint space (also K = 201). Each row is the median of ``--repeats``
calls of ArmClearance.distances over the whole motion, after one warm-up, with its cost per time
step and per coal query (K x L x M of them, L = 8 links). The issue's acceptance is a whole motion
in <= 0.2 s; the last column is the median over that. Nothing here is a test: timings never go
into assertions.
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

from pipeline.clearance import ArmClearance  # noqa: E402
from pipeline.config import load_config  # noqa: E402
from pipeline.robots import make_robot  # noqa: E402

ACCEPTANCE = 0.2  # s for a whole motion (issue 23)
STEPS = 201


def median_time(call, repeats: int) -> float:
    call()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def motion(config, n_joints: int) -> tuple[np.ndarray, str]:
    """The executed motion (K, n) rad and where it came from."""
    path = REPO / "runs" / config.run.name / "control.h5"
    if path.is_file():
        import h5py

        with h5py.File(path, "r") as f:
            return f["states"][:, :n_joints], f"{path.relative_to(REPO)} states (the executed reading)"
    demos = config.demos
    knots = np.array([demos.start, demos.via, demos.end])
    s = np.linspace(0.0, 1.0, STEPS)
    q = np.stack([np.interp(s, [0.0, demos.via_at, 1.0], knots[:, j]) for j in range(n_joints)], axis=1)
    return q, "start -> via -> end of the config's demos, straight in joint space (no control.h5)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    config = load_config(REPO / "configs" / "icub_transport.yaml")
    arm = make_robot(config)

    start = time.perf_counter()
    clearance = ArmClearance(arm)
    first = time.perf_counter() - start
    start = time.perf_counter()
    ArmClearance(make_robot(config))
    again = time.perf_counter() - start
    q, source = motion(config, arm.n_joints)
    n_steps, n_links = len(q), len(clearance.link_names)
    print(f"motion: {source}, K = {n_steps}; links (L = {n_links}): {', '.join(clearance.link_names)}")
    print(f"building ArmClearance: {first:.2f} s the first time (meshes read), {again * 1e3:.0f} ms again (cached)\n")

    paper = np.asarray(config.obstacle.position, dtype=float)
    s = np.linspace(0.0, 1.0, n_steps)[:, None]
    # a second obstacle crossing the workspace in front of the shoulder, a third 5 cm off the paper's
    moving = np.array([0.35, -0.45, 0.65]) + s * np.array([-0.1, 0.3, 0.2])
    still = np.broadcast_to(paper + [-0.05, 0.0, 0.05], (n_steps, 3))
    three = np.stack([np.broadcast_to(paper, (n_steps, 3)), moving, still], axis=1)
    hand = arm.fk(q)  # the r_hand frame's origin: 5 mm inside the hand's mesh at every step
    radius = config.obstacle.safety_radius
    cases = {
        "1 obstacle (the paper's, still)": (np.broadcast_to(paper, (n_steps, 1, 3)), [radius]),
        "3 obstacles (the paper's; one moving; one 5 cm off)": (three, [radius, 0.03, 0.0]),
        "1 obstacle riding on the hand (signed by winding numbers)": (hand[:, None], [0.0]),
    }  # fmt: skip
    print("| row | median (ms) | per step (us) | per coal query (us) | median / 0.2 s |\n|---|---|---|---|---|")
    for name, (centres, radii) in cases.items():
        centres, radii = np.ascontiguousarray(centres), np.asarray(radii, dtype=float)
        seconds = median_time(lambda: clearance.distances(q, centres, radii), args.repeats)
        queries = n_steps * n_links * len(radii)
        print(f"| {name} | {seconds * 1e3:.1f} | {seconds / n_steps * 1e6:.0f} | {seconds / queries * 1e6:.1f} "
              f"| {seconds / ACCEPTANCE:.2f} |")
    out = clearance.distances(q, *cases["1 obstacle (the paper's, still)"])
    nearest = out[:, :, 0].min(axis=0)
    print("\nclosest approach to the paper's obstacle (its 5 cm safety radius subtracted), per link, m: "
          + ", ".join(f"{link} {d:.3f}" for link, d in zip(clearance.link_names, nearest)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
