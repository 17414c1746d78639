"""The simulate stage at the paper's size (issue 24: <= 1 s on one core), in-process.

    .venv/bin/python benchmarks/bench_simulate.py [--repeats 7]

Needs runs/icub_transport/{control,fused}.h5 (`make reproduce`, or `lamic run --until control`).
Rows, each the median of ``--repeats`` calls after a warm-up (numba's cache loaded):

* the issue's budget: the paper's controller (computed torque) over the 8 s motion at 1 kHz and
  every push window (25 instants x 2 directions x simulate.push_window), core.dynamics alone;
* the whole stage, simulate.run: that, the impedance law and the PD baseline alike, the half-step
  convergence check, the gravity torques of the effort measure and the artifact's arrays.

Nothing here is a test: timings never go into assertions.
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
from pipeline.core import dynamics  # noqa: E402
from pipeline.robots import make_robot  # noqa: E402
from pipeline.stages.arm import simulate  # noqa: E402
from pipeline.store import Artifact  # noqa: E402


def _median(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    config = load_config(REPO / "configs" / "icub_transport.yaml")
    runs = REPO / "runs" / "icub_transport"
    inputs = {"control": Artifact(runs / "control.h5", "control"), "fuse": Artifact(runs / "fused.h5", "fuse")}
    robot = make_robot(config)
    inertias, effort = robot.dynamics()
    control, spec = inputs["control"], config.simulate
    t = control.array("t", (None,))
    n, k = robot.n_joints, t.shape[0]
    gain, feedforward = control.array("position/gains", (k, n, 2 * n)), control.array("position/feedforward", (k, n))
    start = control.array("reference", (k, 2 * n))[0]
    steps = control.array("pushes/step", (None,)).astype(int)
    substeps = int(round((t[1] - t[0]) / spec.dt))
    window = int(round(spec.push_window / spec.dt))
    common = dict(gain=gain, feedforward=feedforward, control_dt=float(t[1] - t[0]), sim_dt=spec.dt, model_based=True,
                  effort=effort, integrator=spec.integrator)
    begin = np.r_[steps, steps] * substeps
    force = np.ones((begin.shape[0], 3)) * spec.push_force / np.sqrt(3.0)

    def paper():
        free = dynamics.simulate(robot.chain, inertias, start[:n], start[n:], steps=(k - 1) * substeps + window, **common)
        dynamics.simulate(robot.chain, inertias, free.q[0, begin], free.qd[0, begin], t0=begin * spec.dt, steps=window,
                          force=force, start=begin * spec.dt, duration=spec.push_duration, record_every=10, **common)

    budget = _median(paper, args.repeats)
    stage = _median(lambda: simulate.run(config, inputs, np.random.default_rng(0), Path("/tmp")), args.repeats)
    total = (k - 1) * substeps + window + begin.shape[0] * window
    print("| row | median (s) | target |\n|---|---|---|")
    print(f"| the paper's controller: {total:,} steps ({spec.integrator}, dt {1e3 * spec.dt:g} ms), the motion and "
          f"{begin.shape[0]} push windows of {spec.push_window:g} s | {budget:.3f} | <= 1 s |")
    print(f"| the whole stage: 3 controllers, the half-step check, effort and artifact arrays | {stage:.3f} | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
