"""lamic benchmarks: medians of repeated runs, each beside its reference measured in the same run.

    .venv/bin/python benchmarks/bench.py            # everything (about 6 minutes on 2 cores)
    .venv/bin/python benchmarks/bench.py --quick    # smaller sweeps, for a look

Prints a Markdown table: row, figure, reference, ratio. Nothing here is a test: timings never go
into assertions. See BENCHMARKS.md for the results and how to read them.
"""

from __future__ import annotations

import argparse
import functools
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import unittest.mock
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.store import Artifact  # noqa: E402
from pipeline.config import load_config  # noqa: E402
from pipeline.core.cdmp import fajen_rollouts  # noqa: E402
from pipeline.core.crkr import Crkr, dense_predict  # noqa: E402
from pipeline.core.gmm import gmr  # noqa: E402
from pipeline.core.metrics import procrustes_distance, procrustes_distance_batch  # noqa: E402
from pipeline.core.mic import double_integrator, lqt_gains, simulate  # noqa: E402
from pipeline.stages.arm import learn_hyper, rollout_evaluator  # noqa: E402
from pipeline.stages.arm.fuse import load_gmm  # noqa: E402
from pipeline.stages.arm.rollout_evaluator import Evaluator  # noqa: E402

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
    """Per rollout, compiled and numpy paths, against the floor of 200 pinocchio FK+J calls."""
    ev = Evaluator(config, cdmp)
    obstacle = np.asarray(config.obstacle.position)
    robot = ev.robot
    paths = {
        compiled: fajen_rollouts(ev.model, ev.bounds, robot.fk_jacobian_batch, robot.chain, cutoff=False, dt=ev.dt,
                                 n_steps=ev.n_steps, damping=ev.damping, pinv_damping=ev.pinv_damping, compiled=compiled)
        for compiled in (True, False)
    }  # fmt: skip

    def rollouts(batch: int, compiled: bool):
        paths[compiled](np.tile(obstacle, (batch, 1)), np.full(batch, 2000.0), np.full(batch, 2.0))

    import pinocchio as pin

    q = ev.bounds.to_bounded(ev.model.start)
    model, data, frame = robot._model, robot._data, robot._frame

    def floor():
        for _ in range(ev.n_steps):
            pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)

    t_floor = median_time(floor, repeats)
    row(f"floor: {ev.n_steps} × pinocchio computeFrameJacobian (FK+J), one configuration", fmt(t_floor))
    for batch, target in ((1, ""), (5, " (target ≤ 1.5×, stretch ≤ 1×)"), (100, "")):
        reps = repeats if batch < 100 else max(3, repeats // 2)
        compiled = median_time(lambda b=batch: rollouts(b, True), reps) / batch
        numpy_path = median_time(lambda b=batch: rollouts(b, False), reps) / batch
        row(f"arm CDMP rollout + Fajen, {ev.n_steps} steps, per rollout in a batch of {batch}: compiled kernel", fmt(compiled),
            f"numpy path {fmt(numpy_path)} ({numpy_path / compiled:.1f}×)", f"{compiled / t_floor:.2f}× floor{target}")
    try:
        import movement_primitives  # noqa: F401
    except ImportError:
        row("movement_primitives open_loop + CouplingTermObstacleAvoidance3D", "not installed (optional `bench` extra)")
    else:
        row("movement_primitives open_loop + CouplingTermObstacleAvoidance3D", *_movement_primitives(repeats))


# A fresh process that loads the kernel and runs one small batch, printing the seconds it took.
_KERNEL_PROBE = """
import time, sys
start = time.perf_counter()
import numpy as np
from pipeline.core import rollout_kernel
from pipeline.core.chain import Chain
loaded = time.perf_counter()
chain = Chain(np.array([-1, 0]), np.tile(np.eye(3), (2, 1, 1)), np.array([[0, 0, 0.1], [0, 0, 0.3]]),
              np.array([[0, 0, 1.0], [0, 1.0, 0]]), np.array([0, 1]), 1, np.array([0, 0, 0.2]))
rollout_kernel.fk_jacobian_batch(chain.parents, chain.rotations, chain.translations, chain.axes, chain.columns,
                                 chain.tip_joint, chain.tip_offset, np.zeros((1, 2)))
from pipeline.core import dmp
model = dmp.Dmp(np.zeros((2, 3)), np.zeros(2), np.ones(2), np.zeros(2), 1.0, 100.0, 20.0, 4.0, *dmp.basis(3, 4.0))
rollout_kernel.Rollouts(model, dmp.TanhBounds(-np.ones(2), np.ones(2)), chain, cutoff=False, dt=0.01, n_steps=5,
                        damping=1e-3, pinv_damping=1e-3)(np.ones((1, 3)), np.ones(1), np.ones(1))
print(loaded - start, time.perf_counter() - loaded)
"""


def bench_compile(repeats: int) -> None:
    """Cold compile of every kernel (an empty numba cache) and the cached load, fresh processes."""

    def probe(cache: str) -> tuple[float, float]:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(REPO))
        out = subprocess.run([sys.executable, "-c", _KERNEL_PROBE], env=env, check=True, capture_output=True, text=True)
        imported, ran = (float(v) for v in out.stdout.split())
        return imported, ran

    cold, warm, imports = [], [], []
    for _ in range(max(3, repeats // 2)):
        with tempfile.TemporaryDirectory() as cache:
            imported, ran = probe(cache)
            cold.append(ran)
            imports.append(imported)
            for _ in range(2):
                warm.append(probe(cache)[1])
    row("kernels: cold compile of every kernel (empty cache, fresh process)", fmt(float(np.median(cold))),
        f"cached load {fmt(float(np.median(warm)))}; import of numpy + numba + the module {fmt(float(np.median(imports)))}",
        "target ≤ 6 s, once per machine")  # fmt: skip


def bench_startup(workdir: Path, repeats: int) -> None:
    """CLI start-up as processes, beside the bare interpreter."""
    lamic = str(REPO / ".venv" / "bin" / "lamic")

    def wall(*args: str) -> float:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            subprocess.run(list(args), cwd=workdir, check=True, capture_output=True)
            times.append(time.perf_counter() - start)
        return float(np.median(times))

    bare = wall(sys.executable, "-c", "pass")
    for args in (("--help",), ("status", "-c", "configs/icub_transport.yaml"), ("run", "--help")):
        seconds = wall(lamic, *args)
        target = " (target ≤ 0.3 s)" if args[0] != "run" else ""
        row(f"`lamic {' '.join(args)}`", fmt(seconds), f"bare `python -c pass`: {fmt(bare)}", f"{seconds / bare:.1f}× bare{target}")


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
    """CrKR's incremental update against a dense solve, both on one BLAS thread: on a shared
    2-core machine a second OpenBLAS thread makes the dense reference's times swing 10-fold."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        _bench_crkr(repeats)


def _bench_crkr(repeats: int) -> None:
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


def bench_learn_hyper(config, cdmp: Artifact, workdir: Path, sweep: list[int], repeats: int) -> None:
    """learn-hyper at the paper's size in-process (compiled and, once, the numpy path) and as a
    process, then its growth with the number of trials."""

    def run(trials: int = 800, runs: int = 5, compiled: bool = True) -> float:
        cfg = load_config(config.source, [f"learn_hyper.trials={trials}", f"learn_hyper.runs={runs}"])
        chosen = functools.partial(fajen_rollouts, compiled=compiled)
        with unittest.mock.patch.object(rollout_evaluator, "fajen_rollouts", chosen):  # the evaluator builds them
            start = time.perf_counter()
            learn_hyper.run(cfg, {"train-cdmp": cdmp}, np.random.default_rng(0), Path(tempfile.gettempdir()))
            return time.perf_counter() - start

    paper = float(np.median([run() for _ in range(3)]))
    numpy_path = run(compiled=False)
    row("learn-hyper, paper size (5 runs × 820 rollouts + landscape + held-out), in-process", fmt(paper),
        f"numpy path (one run): {fmt(numpy_path)}", f"{numpy_path / paper:.1f}× faster (target ≤ 5 s, stretch ≤ 3 s)")  # fmt: skip
    lamic = str(REPO / ".venv" / "bin" / "lamic")
    process = []
    for _ in range(3):
        start = time.perf_counter()
        subprocess.run([lamic, "learn-hyper", "-q", "--force", "-c", "configs/icub_transport.yaml"], cwd=workdir, check=True)
        process.append(time.perf_counter() - start)
    row("learn-hyper, paper size, as a `lamic learn-hyper` process", fmt(float(np.median(process))),
        f"in-process: {fmt(paper)}", f"start-up and publication: {fmt(float(np.median(process)) - paper)}")  # fmt: skip
    times = [run(trials) for trials in sweep]
    for trials, seconds in zip(sweep, times):
        row(f"learn-hyper, 5 runs × {trials} trials", fmt(seconds))
    row(f"learn-hyper growth exponent ({sweep[0]}-{sweep[-1]} trials)", f"{exponent(sweep, times):.2f}", "", "target ≤ 1.2")


def bench_report(workdir: Path, repeats: int) -> None:
    """The arm report stage as a process, beside the floor of any figure-writing process."""
    lamic = str(REPO / ".venv" / "bin" / "lamic")
    subprocess.run([lamic, "run", "-q", "-c", "configs/icub_transport.yaml", "--set", "report.seeds=[0]"], cwd=workdir, check=True)
    floor_code = "import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt; plt.figure().savefig('/dev/null', format='png')"
    times, floor = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([lamic, "report", "-q", "--force", "-c", "configs/icub_transport.yaml", "--set", "report.seeds=[0]"],
                       cwd=workdir, check=True)  # fmt: skip
        times.append(time.perf_counter() - start)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", floor_code], check=True)
        floor.append(time.perf_counter() - start)
    seconds = float(np.median(times))
    row("arm report stage, as a `lamic report` process (seed 0 only)", fmt(seconds),
        f"floor: a process that imports matplotlib and saves one figure {fmt(float(np.median(floor)))}", "target ≤ 2 s")  # fmt: skip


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
    companions = 0.0
    for config, line in lines:
        stage, rest = line.split(None, 1)
        run = rest.split()[1].split("/")[1]  # "wrote runs/<run>/<artifact>.h5 (0.12 s)"
        seconds = rest.split("(")[-1].rstrip(")")
        if "-seed" in run:
            companions += float(seconds.split()[0])
        else:
            row(f"stage {stage} ({run})", seconds)
    row("companion runs (seeds 1-4), every stage", fmt(companions))
    row("whole reproduction (both configs, after install)", fmt(total), f"peak memory {peak:.0f} MiB", "target ≤ 30 s (stretch ≤ 20 s), ≤ 1 GiB")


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
        bench_compile(repeats)
        bench_startup(workdir, repeats)
        bench_crkr(repeats)
        bench_core(workdir, repeats)
        bench_learn_hyper(config, cdmp, workdir, sweep, repeats)
        bench_report(workdir, repeats)
    bench_pipeline()
    print("| row | figure | reference (same run) | ratio / target |")
    print("|---|---|---|---|")
    for name, figure, reference, ratio in ROWS:
        print(f"| {name} | {figure} | {reference} | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
