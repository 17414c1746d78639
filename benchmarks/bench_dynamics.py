"""Rigid-body simulation of the iCub arm (issue 24): per-step cost of each integrator, the simulate
stage's budget run, the integrators' convergence and energy drift, and the compile time.

    .venv/bin/python benchmarks/bench_dynamics.py [--repeats 15]

The law is MIC's, u_t = K_t [q; qd] + k_t of core.mic.lqt_gains at control.dt = 0.04 s, in the
executed (``control.precision``) reading, on the shipped run's reference (train-cdmp's configured
rollout) and fused covariance, when runs/icub_transport holds cdmp.h5 and fused.h5 (`make
reproduce`); else a PD around a smooth path through the config's start, via and end postures
(Kp 50..400 1/s^2, Kd = 2 sqrt(Kp)) in the same affine form.

The budget run is what the simulate stage runs per reading: 8 s of motion at 1 kHz, then 50 push
windows of control.push_window = 0.6 s as one batch (50 x 600 steps), about 38,000 steps, a 5 N
push of 0.1 s on the hand at each window's start; its acceptance is <= 1 s on one core. The
variants run in turn within each of ``--repeats`` rounds, after a warm-up, so their medians come
from the same minutes of this shared machine. The compile is timed in child processes with an
empty numba cache (cold) and again with the cache it filled (warm). Nothing here is a test:
timings never go into assertions.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.config import load_config  # noqa: E402
from pipeline.core import dynamics as dyn  # noqa: E402
from pipeline.core import mic  # noqa: E402
from pipeline.robots import make_robot  # noqa: E402

BUDGET = 1.0  # s for the budget run (issue 24)
SIM_DT = 1e-3  # s
DURATION, WINDOWS, PUSH = 8.0, 50, (5.0, 0.1)  # s; windows; N and s


def mic_law(config, n: int):
    """(gain (Tc, n, 2n), feedforward (Tc, n), control dt s, reference start [q; qd], description)."""
    cdmp_path, fused_path = REPO / "runs" / config.run.name / "cdmp.h5", REPO / "runs" / config.run.name / "fused.h5"
    if cdmp_path.is_file() and fused_path.is_file():
        from pipeline.stages.arm import control
        from pipeline.store import Artifact

        cdmp, fused = Artifact(cdmp_path, "train-cdmp"), Artifact(fused_path, "fuse")
        t = cdmp.array("rollouts/none/t", (None,))
        q = cdmp.array(f"rollouts/{cdmp.attrs['field']}/q", (t.shape[0], n))
        dt = float(t[1] - t[0])
        reference = mic.consistent_reference(q, dt)
        t_fused = fused.array("t", (None,))
        flat = fused.array("fused/cov", (t_fused.shape[0], 2 * n, 2 * n)).reshape(t_fused.shape[0], -1)
        cov = np.stack([np.interp(t, t_fused, flat[:, j]) for j in range(flat.shape[1])], axis=1).reshape(-1, 2 * n, 2 * n)
        spec = config.control
        precision, weight = control.precisions(spec, cov)[spec.precision]
        a, b = mic.double_integrator(n, dt)
        gain, feedforward = mic.lqt_gains(reference, precision, a, b, horizon=spec.horizon, control_weight=weight * np.eye(n))
        return gain, feedforward, dt, reference[0], f"MIC, {spec.precision} reading, on train-cdmp's configured rollout ({cdmp_path.relative_to(REPO)})"
    from scipy.interpolate import CubicSpline

    demos, dt = config.demos, 0.04
    spline = CubicSpline([0.0, 0.5 * DURATION, DURATION], [demos.start, demos.via, demos.end], bc_type="clamped")
    t = np.arange(int(round(DURATION / dt)) + 1) * dt
    kp = np.linspace(50.0, 400.0, n)
    kd = 2.0 * np.sqrt(kp)
    gain = np.broadcast_to(np.concatenate([-np.diag(kp), -np.diag(kd)], axis=1), (t.shape[0], n, 2 * n)).copy()
    feedforward = spline(t, 2) + kp * spline(t) + kd * spline(t, 1)
    return gain, feedforward, dt, np.concatenate([spline(0.0), spline(0.0, 1)]), "PD around start -> via -> end (no shipped run)"


def rounds(calls: dict, repeats: int) -> dict[str, float]:
    """Each call's median time over ``repeats`` rounds, the calls in turn within a round, after a warm-up."""
    for call in calls.values():
        call()
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(ts) for name, ts in times.items()}


COMPILE_PROBE = """
import sys, time
sys.path.insert(0, {repo!r})
import numpy as np
from pipeline.config import load_config
from pipeline.core import dynamics as dyn
from pipeline.robots import make_robot
robot = make_robot(load_config({config!r}))
inertias, _ = robot.dynamics()
n = robot.n_joints
start = time.perf_counter()
dyn.simulate(robot.chain, inertias, np.zeros(n), np.zeros(n), np.zeros((1, n, 2 * n)), np.zeros((1, n)), control_dt=0.04,
             sim_dt=1e-3, steps=2, model_based=True)
print(time.perf_counter() - start)
"""


def compile_times() -> tuple[float, float]:
    """The first simulate call in a fresh process, with an empty numba cache and then with its own."""
    code = COMPILE_PROBE.format(repo=str(REPO), config=str(REPO / "configs" / "icub_transport.yaml"))
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cold, warm = (float(subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout)
                      for _ in range(2))  # fmt: skip
    return cold, warm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    config = load_config(REPO / "configs" / "icub_transport.yaml")
    robot = make_robot(config)
    chain, n = robot.chain, robot.n_joints
    inertias, effort = robot.dynamics()
    print("links (the reduced model's, fixed children lumped in):")
    print("| joint | mass (kg) | eigenvalues of I_c (kg m^2) | effort limit (N m) |\n|---|---|---|---|")
    for i in range(n):
        c = chain.columns[i]
        eig = ", ".join(f"{e:.2e}" for e in np.linalg.eigvalsh(inertias.inertia[i]))
        print(f"| {robot.joint_names[c]} | {inertias.mass[i]:.4f} | {eig} | {effort[c]:g} |")

    gain, feedforward, control_dt, start, source = mic_law(config, n)
    window = config.control.push_window
    print(f"\nlaw: {source}; control dt {control_dt} s, sim dt {SIM_DT * 1e3:g} ms")
    fixed = dyn.Dynamics(chain, inertias).mass_matrix(start[:n])  # the impedance law's M0: M at the start
    steps, window_steps = int(round(DURATION / SIM_DT)), int(round(window / SIM_DT))
    common = dict(control_dt=control_dt, sim_dt=SIM_DT, fixed_mass=fixed, effort=effort)
    nominal = dyn.simulate(chain, inertias, start[:n], start[n:], gain, feedforward, steps=steps, model_based=True, **common)
    # the windows start on the control grid along the motion, from the nominal run's state there
    t0 = np.round(np.linspace(0.2, DURATION - window, WINDOWS) / control_dt) * control_dt
    at = np.round(t0 / SIM_DT).astype(int)
    q0, qd0 = nominal.q[0, at], nominal.qd[0, at]
    directions = np.random.default_rng(0).normal(size=(WINDOWS, 3))
    force = PUSH[0] * directions / np.linalg.norm(directions, axis=1, keepdims=True)

    def budget(integrator: str, model_based: bool = True):
        def call():
            dyn.simulate(chain, inertias, start[:n], start[n:], gain, feedforward, steps=steps, model_based=model_based,
                         integrator=integrator, **common)  # fmt: skip
            dyn.simulate(chain, inertias, q0, qd0, gain, feedforward, steps=window_steps, model_based=model_based, force=force,
                         start=t0, duration=PUSH[1], t0=t0, integrator=integrator, **common)  # fmt: skip
        return call

    def reference(integrator: str):
        def call():
            dyn.reference(chain, start[:n], start[n:], gain, feedforward, control_dt=control_dt, sim_dt=SIM_DT, steps=steps,
                          integrator=integrator)  # fmt: skip
            dyn.reference(chain, q0, qd0, gain, feedforward, control_dt=control_dt, sim_dt=SIM_DT, steps=window_steps, t0=t0,
                          integrator=integrator)  # fmt: skip
        return call

    total = steps + WINDOWS * window_steps
    calls = {}
    for integrator in ("euler", "rk4"):
        calls[f"{integrator}, computed torque"] = budget(integrator, True)
        calls[f"{integrator}, impedance"] = budget(integrator, False)
        calls[f"{integrator}, double-integrator reference"] = reference(integrator)
    medians = rounds(calls, args.repeats)
    print(f"\nbudget run: {steps} + {WINDOWS} x {window_steps} = {total} steps, median of {args.repeats} rounds")
    print("| integrator, law | median (ms) | per step (us) | median / 1 s |\n|---|---|---|---|")
    for name, seconds in medians.items():
        print(f"| {name} | {seconds * 1e3:.1f} | {seconds / total * 1e6:.2f} | {seconds / BUDGET:.3f} |")

    print("\nconvergence: the largest change of the hand path (mm) when sim dt halves, the nominal 8 s and every window")
    print("| integrator, law | 1 -> 0.5 ms | 0.5 -> 0.25 ms |\n|---|---|---|")
    for integrator in ("euler", "rk4"):
        for model_based in (True, False):
            paths = []
            for halvings in range(3):
                every = 2**halvings
                kw = dict(common, sim_dt=SIM_DT / every, record_every=every, model_based=model_based, integrator=integrator)
                one = dyn.simulate(chain, inertias, start[:n], start[n:], gain, feedforward, steps=steps * every, **kw)
                pushed = dyn.simulate(chain, inertias, q0, qd0, gain, feedforward, steps=window_steps * every, force=force,
                                      start=t0, duration=PUSH[1], t0=t0, **kw)  # fmt: skip
                paths.append((one.hand, pushed.hand))
            deltas = [max(np.linalg.norm(a - b, axis=-1).max() for a, b in zip(paths[k], paths[k + 1])) * 1e3 for k in range(2)]
            law = "computed torque" if model_based else "impedance"
            print(f"| {integrator}, {law} | {deltas[0]:.2e} | {deltas[1]:.2e} |")

    print("\nenergy: unactuated, no gravity, 1 s at 1 ms from |qd| <= 1 rad/s: the largest relative change of 0.5 qd^T M qd")
    free = dyn.Dynamics(chain, inertias, gravity=np.zeros(3))
    qd_start = np.random.default_rng(1).uniform(-1.0, 1.0, n)
    for integrator in ("euler", "rk4"):
        run = dyn.simulate(chain, inertias, start[:n], qd_start, np.zeros((1, n, 2 * n)), np.zeros((1, n)), control_dt=1.0,
                           sim_dt=SIM_DT, steps=1000, model_based=False, fixed_mass=np.zeros((n, n)), gravity=np.zeros(3),
                           integrator=integrator, record_every=10)  # fmt: skip
        energy = np.array([free.kinetic_energy(q, qd) for q, qd in zip(run.q[0], run.qd[0])])
        print(f"  {integrator}: {np.abs(energy / energy[0] - 1).max():.1e} (from {energy[0]:.3f} J)")

    cold, warm = compile_times()
    print(f"\ncompile: the first simulate call {cold:.1f} s with an empty numba cache, {warm:.2f} s from the cache")
    return 0


if __name__ == "__main__":
    sys.exit(main())
