"""lamic benchmarks: medians of repeated runs, each beside its reference measured in the same run.

    .venv/bin/python benchmarks/bench.py            # everything (about 6 minutes on 2 cores)
    .venv/bin/python benchmarks/bench.py --quick    # smaller sweeps, for a look

Prints a Markdown table: row, figure, reference, ratio. Nothing here is a test: timings never go
into assertions. See BENCHMARKS.md for the results and how to read them.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.artifacts import Artifact  # noqa: E402
from pipeline.config import load_config  # noqa: E402
from pipeline.core.cdmp import avoidance_rollouts  # noqa: E402
from pipeline.core.crkr import Crkr, dense_predict  # noqa: E402
from pipeline.core.gmm import gmr  # noqa: E402
from pipeline.core.metrics import procrustes_distance, procrustes_distance_batch  # noqa: E402
from pipeline.core.mic import double_integrator, lqt_gains, simulate  # noqa: E402
from pipeline.stages import cdmp_model, learn_hyper  # noqa: E402
from pipeline.stages.fuse import load_gmm  # noqa: E402
from pipeline.stages.learn_hyper import Evaluator  # noqa: E402

ROWS: list[tuple[str, str, str, str]] = []


def median_time(fn, repeats: int, inner: int = 1) -> float:
    """Median over ``repeats`` of the mean time of ``inner`` calls, s."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - start) / inner)
    return float(np.median(times))


def fmt(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.1f} µs"


def row(name: str, figure: str, reference: str = "", ratio: str = "") -> None:
    ROWS.append((name, figure, reference, ratio))
    print(f"  {name}: {figure}  {reference}  {ratio}", file=sys.stderr, flush=True)


def exponent(sizes, times) -> float:
    """Slope of log(time) against log(size): the growth exponent."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def prepare(workdir: Path) -> None:
    """An iCub run up to train-cdmp, in a scratch folder."""
    (workdir / "configs").mkdir()
    shutil.copy(REPO / "configs" / "icub_transport.yaml", workdir / "configs")
    subprocess.run(
        [str(REPO / ".venv" / "bin" / "lamic"), "run", "-q", "-c", "configs/icub_transport.yaml", "--until", "train-cdmp"],
        cwd=workdir,
        check=True,
    )


def bench_rollout(config, cdmp: Artifact, repeats: int) -> None:
    ev = Evaluator(config, cdmp)
    obstacle = np.asarray(config.obstacle.position)
    robot = ev.robot

    def rollouts(batch: int):
        avoidance_rollouts(
            ev.model,
            ev.bounds,
            robot.fk_jacobian_batch,
            cdmp_model.fajen_batch(np.tile(obstacle, (batch, 1)), np.full(batch, 2000.0), np.full(batch, 2.0), False),
            batch=batch,
            dt=ev.dt,
            n_steps=ev.n_steps,
            damping=ev.damping,
            pinv_damping=ev.pinv_damping,
        )

    import pinocchio as pin

    q = ev.bounds.to_bounded(ev.model.start)
    model, data, frame = robot._model, robot._data, robot._frame

    def floor():
        for _ in range(ev.n_steps):
            pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)

    t_floor = median_time(floor, repeats)
    t_one = median_time(lambda: rollouts(1), repeats)
    row(f"arm CDMP rollout + Fajen, {ev.n_steps} steps, 1 rollout", fmt(t_one),
        f"floor {ev.n_steps} × pinocchio FK+J: {fmt(t_floor)}", f"{t_one / t_floor:.1f}× floor (target ≤ 5×)")
    for batch in (5, 100):
        t = median_time(lambda b=batch: rollouts(b), max(3, repeats // 2)) / batch
        row(f"… per rollout in a batch of {batch}", fmt(t), "", f"{t / t_floor:.1f}× floor")
    try:
        import movement_primitives  # noqa: F401
    except ImportError:
        row("movement_primitives open_loop + CouplingTermObstacleAvoidance3D", "not installed (optional `bench` extra)")
    else:
        row("movement_primitives open_loop + CouplingTermObstacleAvoidance3D", *_movement_primitives(repeats))


def _movement_primitives(repeats: int) -> tuple[str, str, str]:
    from movement_primitives.dmp import DMP, CouplingTermObstacleAvoidance3D

    t = np.linspace(0, 8.0, 201)
    y = np.stack([np.sin(t / 8 * np.pi), t / 8, np.cos(t / 8)], axis=1)
    dmp = DMP(n_dims=3, execution_time=8.0, dt=0.04, n_weights_per_dim=40)
    dmp.imitate(t, y)
    coupling = CouplingTermObstacleAvoidance3D(np.array([0.5, 0.5, 0.9]))
    seconds = median_time(lambda: dmp.open_loop(coupling_term=coupling), repeats)
    return fmt(seconds), "3-D Cartesian DMP, 200 steps (no joints, no FK)", ""


def bench_crkr(repeats: int) -> None:
    rng = np.random.default_rng(0)
    sizes = [100, 200, 400, 800, 1600]
    inc, dense = [], []
    for n in sizes:
        states = rng.uniform(-0.05, 0.05, (n + 1, 3))
        actions = rng.standard_normal((n + 1, 2))
        costs = rng.uniform(0.1, 5.0, n + 1)
        policy = Crkr(3, 2, bandwidth=0.02, ridge=0.5, prior_mean=[0, 0], capacity=n + 1)
        for i in range(n):
            policy.add(states[i], actions[i], costs[i])

        def update(p=policy, s=states[n], a=actions[n], c=costs[n]):
            p.predict(s[None])
            p.add(s, a, c)
            p.n -= 1  # undo, to time the same n again

        inc.append(median_time(update, repeats, inner=20))
        dense.append(median_time(lambda: dense_predict(states[:n], actions[:n], costs[:n], states[n:], bandwidth=0.02, ridge=0.5, prior_mean=[0, 0]), repeats))
        row(f"CrKR trial update (predict + add) at n = {n}", fmt(inc[-1]), f"dense refactorisation: {fmt(dense[-1])}", f"{dense[-1] / inc[-1]:.0f}× faster")
    row("CrKR update growth exponent (100-1600)", f"{exponent(sizes, inc):.2f}", f"dense: {exponent(sizes, dense):.2f}", "target ≤ 2")


def bench_learn_hyper(config, cdmp: Artifact, sweep: list[int]) -> None:
    def run(trials: int, runs: int) -> float:
        cfg = load_config(config.source, [f"learn_hyper.trials={trials}", f"learn_hyper.runs={runs}"])
        start = time.perf_counter()
        learn_hyper.run(cfg, {"train-cdmp": cdmp}, np.random.default_rng(0), Path(tempfile.gettempdir()))
        return time.perf_counter() - start

    paper = run(800, 5)
    row("learn-hyper, paper size (5 runs × 820 rollouts), one run", fmt(paper), "naive anchor: about 4 min", f"{240 / paper:.1f}× (target ≥ 25×, ≤ 10 s)")
    times = [run(trials, 5) for trials in sweep]
    for trials, seconds in zip(sweep, times):
        row(f"learn-hyper, 5 runs × {trials} trials", fmt(seconds))
    row(f"learn-hyper growth exponent ({sweep[0]}-{sweep[-1]} trials)", f"{exponent(sweep, times):.2f}", "", "target ≤ 1.2")


def bench_core(workdir: Path, repeats: int) -> None:
    runs = workdir / "runs" / "icub_transport"
    joint = load_gmm(Artifact(runs / "gmm.h5", "fit"), "joint")
    query = np.linspace(0, 8, 200)
    row("GMR mean and covariance, 200 queries, 15-D joint GMM", fmt(median_time(lambda: gmr(joint, query), repeats, 20)), "", "target ≤ 2 ms")
    rng = np.random.default_rng(1)
    reference = np.cumsum(rng.standard_normal((201, 3)), axis=0)
    curves = reference + 0.1 * rng.standard_normal((800, 201, 3))
    pair = median_time(lambda: procrustes_distance(curves[0], reference), repeats, 50)
    batch = median_time(lambda: procrustes_distance_batch(curves, reference), repeats)
    row("Procrustes distance, one pair (201 × 3)", fmt(pair))
    row("Procrustes distance, batch of 800", fmt(batch), f"800 single pairs: {fmt(800 * pair)}", f"{800 * pair / batch:.1f}× faster")
    n, steps = 7, 201
    a, b = double_integrator(n, 0.04)
    ref = rng.standard_normal((steps, 2 * n))
    precision = np.tile(np.eye(2 * n) * 1e3, (steps, 1, 1))
    gains = median_time(lambda: lqt_gains(ref, precision, a, b, horizon=10, control_weight=0.01 * np.eye(n)), repeats)
    gain, ff = lqt_gains(ref, precision, a, b, horizon=10, control_weight=0.01 * np.eye(n))
    sim = median_time(lambda: simulate(ref[0], gain, ff, a, b), repeats)
    row("LQT gains, whole trajectory (201 steps, m = 10, 7 joints)", fmt(gains), f"per step {fmt(gains / steps)}")
    row("LQT closed-loop simulation, whole trajectory", fmt(sim), f"per step {fmt(sim / steps)}")


def bench_pipeline() -> None:
    """Every stage's wall time and the whole reproduction, from configs already installed."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copytree(REPO / "configs", work / "configs")
        lamic = str(REPO / ".venv" / "bin" / "lamic")
        start = time.perf_counter()
        lines = []
        for config in ("configs/toy.yaml", "configs/icub_transport.yaml"):
            out = subprocess.run([lamic, "run", "-c", config], cwd=work, check=True, capture_output=True, text=True)
            lines += [(config, line) for line in out.stdout.splitlines() if " wrote " in line]
        total = time.perf_counter() - start
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # KiB -> MiB
    for config, line in lines:
        stage, rest = line.split(None, 1)
        row(f"stage {stage} ({Path(config).stem})", rest.split("(")[-1].rstrip(")"))
    row("whole reproduction (both configs, after install)", fmt(total), f"peak memory {peak:.0f} MiB", "target ≤ 60 s, ≤ 1 GiB")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sweeps and fewer repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    sweep = [100, 200, 400] if args.quick else [100, 200, 400, 800, 1600]
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        prepare(workdir)
        os.chdir(workdir)
        config = load_config("configs/icub_transport.yaml")
        cdmp = Artifact(workdir / "runs" / "icub_transport" / "cdmp.h5", "train-cdmp")
        bench_rollout(config, cdmp, repeats)
        bench_crkr(repeats)
        bench_core(workdir, repeats)
        bench_learn_hyper(config, cdmp, sweep)
    bench_pipeline()
    print("| row | figure | reference (same run) | ratio / target |")
    print("|---|---|---|---|")
    for name, figure, reference, ratio in ROWS:
        print(f"| {name} | {figure} | {reference} | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
