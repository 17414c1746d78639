"""Stage demos: the demonstrations every later stage learns from.

Three sources:

* ``kind: toy``: the toy example's single synthetic path (config.ToyDemos);
* ``kind: synthetic``: M kinesthetic-style joint demonstrations of an arm (config.SyntheticDemos);
* ``kind: file`` (or ``lamic demos --from FILE``): recorded demonstrations, a CSV or the demos.h5
  artifact of another run, read by demo_files (its docstring gives the formats).

Sizes are bounded: at most MAX_DEMOS demonstrations and MAX_SAMPLES samples, read, drawn or on the
common grid, checked before the grid or the drawn demonstrations are allocated.

Every demonstration must have at least 3 samples, strictly increasing time, finite values and
every joint strictly inside its limits by ``demos.margin``; a violation names the demonstration
and the sample. The demonstrations are brought onto one time grid (core.demos.to_common_grid) and
x, xd of the end effector follow by forward kinematics.

Artifact: t (K,) s; q, qd (M, K, n) rad, rad/s; x, xd (M, K, d) m, m/s; durations (M,) s; for
recorded demonstrations the attribute ``demo_labels``, their labels in order (a JSON list).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config, SyntheticDemos, ToyConfig
from pipeline.core import demos as demos_core
from pipeline.errors import LamicError
from pipeline.robots import Robot, make_robot
from pipeline.stages.base import StageResult
from pipeline.stages.shared import demo_files
from pipeline.stages.shared.demo_files import Demo, read_csv, read_h5, show_label


MIN_SAMPLES = 3
# Bounds on what an input may ask for, checked before anything of that size is allocated (with
# demo_files.MAX_DEMOS and MAX_SAMPLES, read from there so that one value holds for both).
MAX_GRID = 100_000  # samples of one demonstration on the common grid (as config.MAX_SAMPLES)


def _toy(config: ToyConfig) -> StageResult:
    spec = config.demos
    if not spec.duration / spec.dt + 1.0 <= MAX_GRID:  # as the synthetic demonstrations; the config may refuse it first
        raise LamicError(
            f"{config.source}: demos: duration / dt = {spec.duration:g} / {spec.dt:g} gives {spec.duration / spec.dt + 1:.3g} "
            f"samples; at most {MAX_GRID}: raise demos.dt or shorten demos.duration"
        )
    t, x = demos_core.toy_path(spec.start, spec.goal, spec.bump, spec.duration, spec.n_samples)
    xd = np.gradient(x, t, axis=0, edge_order=2)
    x, xd = x[None], xd[None]
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "q": Data(x, "m"),
            "qd": Data(xd, "m/s"),
            "x": Data(x, "m"),
            "xd": Data(xd, "m/s"),
            "durations": Data(np.array([spec.duration]), "s"),
        },
        attrs={"source": "toy", "joint_names": json.dumps(list("xyz"[: config.robot.dim]))},
    )


# --- checks and the common grid -----------------------------------------------------------------


def check_demos(demos: list[Demo], robot: Robot, margin: float, source: str, datasets: bool = False) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Validate demonstrations and fill in missing velocities; every error names demo and sample,
    and the CSV row, or with ``datasets`` the dataset of the HDF5 file."""
    lower = robot.limits.lower + margin
    upper = robot.limits.upper - margin
    checked = []
    for label, t, q, qd, rows in demos:
        where = f"{source}: demo {show_label(label)}"

        def at(k: int, dataset: str) -> str:
            if rows is not None:
                return f"{where}, sample {k} (row {rows[k]})"
            return f"{where}, sample {k}" + (f" (dataset {dataset!r})" if datasets else "")

        if t.shape[0] < MIN_SAMPLES:
            raise LamicError(f"{where} has {t.shape[0]} sample(s); a demonstration needs at least {MIN_SAMPLES}")
        if q.shape[1] != robot.n_joints or (qd is not None and qd.shape != q.shape):
            raise LamicError(f"{where} has {q.shape[1]} joint values per sample; robot.joints has {robot.n_joints}")
        for name, block in (("t", t[:, None]), ("q", q), ("qd", qd)):
            if block is not None and not np.all(np.isfinite(block)):
                k, j = (int(i) for i in np.argwhere(~np.isfinite(block))[0])
                column = "t" if name == "t" else (robot.joint_names[j] + ("_vel" if name == "qd" else ""))
                raise LamicError(f"{at(k, name)}: {column} is not a finite number")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0)) + 1
            raise LamicError(f"{at(k, 't')}: time {t[k]:g} s is not after the previous sample's {t[k - 1]:g} s")
        outside = (q <= lower) | (q >= upper)
        if np.any(outside):
            k, j = (int(i) for i in np.argwhere(outside)[0])
            raise LamicError(
                f"{at(k, 'q')}: joint {robot.joint_names[j]} = {q[k, j]:.4g} rad is not inside its limits "
                f"[{robot.limits.lower[j]:.4g}, {robot.limits.upper[j]:.4g}] by demos.margin = {margin:g} rad"
            )
        if qd is None:
            qd = np.gradient(q, t, axis=0, edge_order=2)
        checked.append((t, q, qd))
    return checked


def check_grid(checked: list[tuple[np.ndarray, np.ndarray, np.ndarray]], dt: float, source: str) -> None:
    """Refuse a common grid (core.demos.to_common_grid: mean duration / dt + 1 samples for each
    demonstration) of more than MAX_GRID samples a demonstration or demo_files.MAX_SAMPLES in all, before it
    is allocated."""
    mean = float(np.mean([t[-1] - t[0] for t, _, _ in checked]))
    per_demo = mean / dt + 1.0  # to_common_grid rounds it; a bound needs no more
    if not (per_demo <= MAX_GRID and per_demo * len(checked) <= demo_files.MAX_SAMPLES):
        raise LamicError(
            f"{source}: the common grid would hold {len(checked)} x {per_demo:.3g} samples (mean duration {mean:.6g} s "
            f"/ demos.dt = {dt:g} s); at most {MAX_GRID} a demonstration and {demo_files.MAX_SAMPLES} in all: are the times in s? "
            f"Otherwise raise demos.dt"
        )


def check_synthetic(spec: SyntheticDemos, source: str) -> None:
    """Refuse synthetic demonstrations of more than MAX_GRID samples each or demo_files.MAX_SAMPLES in all,
    before they are drawn (the config's validators may refuse them first)."""
    longest = spec.duration * (1.0 + 2.0 * spec.duration_spread) / spec.dt + 1.0  # durations are clipped to +-2 spreads
    if not (longest <= MAX_GRID and spec.count * longest <= demo_files.MAX_SAMPLES):
        raise LamicError(
            f"{source}: demos: count x duration / dt = {spec.count} x {spec.duration:g} / {spec.dt:g} allows up to "
            f"{spec.count} x {longest:.3g} samples; at most {MAX_GRID} a demonstration and {demo_files.MAX_SAMPLES} in all: raise "
            f"demos.dt, or lower demos.count or demos.duration"
        )


def _arm(config: Config, rng: np.random.Generator) -> StageResult:
    spec = config.demos
    if isinstance(spec, SyntheticDemos):
        check_synthetic(spec, config.source)
    robot = make_robot(config)
    labels, is_h5 = None, False
    if isinstance(spec, SyntheticDemos):
        try:
            raw = demos_core.synthetic_joint_demos(
                spec.start,
                spec.via,
                spec.end,
                via_at=spec.via_at,
                count=spec.count,
                duration=spec.duration,
                dt=spec.dt,
                deviation=spec.deviation,
                duration_spread=spec.duration_spread,
                warp=spec.warp,
                noise=spec.noise,
                velocity_noise=spec.velocity_noise,
                rng=rng,
                lower=robot.limits.lower + spec.margin,
                upper=robot.limits.upper - spec.margin,
            )
        except ValueError as err:
            raise LamicError(
                f"{config.source}: demos: {err} by demos.margin = {spec.margin:g} rad; lower demos.deviation "
                f"(now {spec.deviation:g}) or move demos.start, via and end away from the limits"
            ) from None
        labelled = [(str(m), t, q, qd, None) for m, (t, q, qd) in enumerate(raw)]
        source = f"{config.source}: demos (synthetic)"
    else:
        path = Path(spec.path)
        if not path.is_file():
            raise LamicError(f"{config.source}: demos.path: {path} does not exist")
        is_h5 = path.suffix.lower() in (".h5", ".hdf5")
        labelled = read_h5(path, robot.joint_names) if is_h5 else read_csv(path, robot.joint_names)
        labels = [label for label, *_ in labelled]
        source = str(path)
    checked = check_demos(labelled, robot, spec.margin, source, datasets=is_h5)
    check_grid(checked, spec.dt, source)
    t, q, qd, durations = demos_core.to_common_grid(checked, spec.dt)
    x, xd = robot.cartesian(q, qd)
    margin = float(np.min(np.minimum(q - robot.limits.lower, robot.limits.upper - q)))
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "q": Data(q, "rad"),
            "qd": Data(qd, "rad/s"),
            "x": Data(x, "m"),
            "xd": Data(xd, "m/s"),
            "durations": Data(durations, "s"),
        },
        attrs={
            "source": "synthetic" if isinstance(spec, SyntheticDemos) else str(spec.path),
            "joint_names": json.dumps(list(robot.joint_names)),
            "min_limit_margin": margin,
            **({"demo_labels": json.dumps(labels, ensure_ascii=False)} if labels is not None else {}),
        },
        summary=(
            f"{q.shape[0]} demonstrations, {t.shape[0]} samples each on the common grid "
            f"(durations {durations.min():.3g}-{durations.max():.3g} s); "
            f"smallest margin to a joint limit {margin:.4f} rad"
        ),
    )


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    if isinstance(config, ToyConfig):
        return _toy(config)
    return _arm(config, rng)

