"""Stage demos: the demonstrations every later stage learns from.

Three sources:

* ``kind: toy``: the toy example's single synthetic path (config.ToyDemos);
* ``kind: synthetic``: M kinesthetic-style joint demonstrations of an arm (config.SyntheticDemos);
* ``kind: file`` (or ``lamic demos --from FILE``): recorded demonstrations, as
  - a CSV with one row per sample and the columns ``demo`` (any label, rows of one demonstration
    together), ``t`` (s), one column per joint named as in ``robot.joints`` (rad), and
    optionally ``<joint>_vel`` (rad/s) for every joint; without them the velocities are
    second-order finite differences of the positions;
  - or the demos.h5 artifact of another run (datasets t, q and qd).

Every demonstration must have at least 3 samples, strictly increasing time, finite values and
every joint strictly inside its limits by ``demos.margin``; a violation names the demonstration
and the sample. The demonstrations are brought onto one time grid (core.demos.to_common_grid) and
x, xd of the end effector follow by forward kinematics.

Artifact: t (K,) s; q, qd (M, K, n) rad, rad/s; x, xd (M, K, d) m, m/s; durations (M,) s.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config, SyntheticDemos, ToyConfig
from pipeline.core import demos as demos_core
from pipeline.errors import LamicError, StageOrderError
from pipeline.robots import Robot, make_robot
from pipeline.stages.base import StageResult

MIN_SAMPLES = 3


def _toy(config: ToyConfig) -> StageResult:
    spec = config.demos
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


def read_csv(path: Path, joints: tuple[str, ...]) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None, int]]:
    """Demonstrations of a CSV file as (label, t, q, qd or None, first row number)."""
    try:
        table = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise LamicError(f"{path}: the file is empty; expected a header demo,t,{','.join(joints)}") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as err:
        raise LamicError(f"{path}: not a readable CSV: {' '.join(str(err).split())}") from None
    missing = [c for c in ("demo", "t", *joints) if c not in table.columns]
    if missing:
        raise LamicError(f"{path}: missing column(s) {', '.join(missing)}; expected demo, t, then one column per joint ({', '.join(joints)})")
    if table.empty:
        raise LamicError(f"{path}: no samples below the header")
    velocities = [f"{j}_vel" for j in joints]
    has_vel = [c in table.columns for c in velocities]
    if any(has_vel) and not all(has_vel):
        absent = [c for c, ok in zip(velocities, has_vel) if not ok]
        raise LamicError(f"{path}: velocity columns are all or none; missing {', '.join(absent)}")
    numeric = ["t", *joints, *(velocities if all(has_vel) else [])]
    # A cell that is not a number becomes NaN and is reported as "not a finite number".
    values = table[numeric].apply(pd.to_numeric, errors="coerce")
    out = []
    for label, rows in table.groupby("demo", sort=False):
        block = values.loc[rows.index].to_numpy(dtype=float)
        t, q = block[:, 0], block[:, 1 : 1 + len(joints)]
        qd = block[:, 1 + len(joints) :] if all(has_vel) else None
        out.append((str(label), t, q, qd, int(rows.index[0]) + 2))
    return out


def read_h5(path: Path, n_joints: int) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None, int]]:
    """Demonstrations of another run's demos.h5 as (label, t, q, qd, 0)."""
    try:
        art = Artifact(path, "demos")
    except StageOrderError as err:
        raise LamicError(str(err).replace("; rerun stage demos", "")) from None
    t = art.array("t", (None,))
    q = art.array("q", (None, t.shape[0], n_joints))
    qd = art.array("qd", q.shape)
    return [(str(m), t, q[m], qd[m], 0) for m in range(q.shape[0])]


def check_demos(demos, robot: Robot, margin: float, source: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Validate demonstrations and fill in missing velocities; every error names demo and sample."""
    lower = robot.limits.lower + margin
    upper = robot.limits.upper - margin
    checked = []
    for label, t, q, qd, first_row in demos:
        where = f"{source}: demo {label}"

        def at(k: int) -> str:
            return f"{where}, sample {k}" + (f" (row {first_row + k})" if first_row else "")

        if t.shape[0] < MIN_SAMPLES:
            raise LamicError(f"{where} has {t.shape[0]} sample(s); a demonstration needs at least {MIN_SAMPLES}")
        if q.shape[1] != robot.n_joints or (qd is not None and qd.shape != q.shape):
            raise LamicError(f"{where} has {q.shape[1]} joint values per sample; robot.joints has {robot.n_joints}")
        for name, block in (("t", t[:, None]), ("q", q), ("qd", qd)):
            if block is not None and not np.all(np.isfinite(block)):
                k, j = (int(i) for i in np.argwhere(~np.isfinite(block))[0])
                column = "t" if name == "t" else (robot.joint_names[j] + ("_vel" if name == "qd" else ""))
                raise LamicError(f"{at(k)}: {column} is not a finite number")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0)) + 1
            raise LamicError(f"{at(k)}: time {t[k]:g} s is not after the previous sample's {t[k - 1]:g} s")
        outside = (q <= lower) | (q >= upper)
        if np.any(outside):
            k, j = (int(i) for i in np.argwhere(outside)[0])
            raise LamicError(
                f"{at(k)}: joint {robot.joint_names[j]} = {q[k, j]:.4g} rad is not inside its limits "
                f"[{robot.limits.lower[j]:.4g}, {robot.limits.upper[j]:.4g}] by demos.margin = {margin:g} rad"
            )
        if qd is None:
            qd = np.gradient(q, t, axis=0, edge_order=2)
        checked.append((t, q, qd))
    return checked


def _arm(config: Config, rng: np.random.Generator) -> StageResult:
    spec = config.demos
    robot = make_robot(config)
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
        labelled = [(str(m), t, q, qd, 0) for m, (t, q, qd) in enumerate(raw)]
        source = f"{config.source}: demos (synthetic)"
    else:
        path = Path(spec.path)
        if not path.is_file():
            raise LamicError(f"{config.source}: demos.path: {path} does not exist")
        labelled = read_h5(path, robot.n_joints) if path.suffix in (".h5", ".hdf5") else read_csv(path, robot.joint_names)
        source = str(path)
    checked = check_demos(labelled, robot, spec.margin, source)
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

