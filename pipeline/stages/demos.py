"""Stage demos: the demonstrations every later stage learns from.

For the toy example this is one synthetic path (config.ToyDemos documents its shape). The artifact
holds, for M demonstrations on a common time grid of K samples:
t (K,) s; q, qd (M, K, n) in the robot's coordinates; x, xd (M, K, d) the Cartesian position, m
and m/s. For the point robot q is x.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.artifacts import Artifact, Data
from pipeline.config import Config, ToyDemos
from pipeline.stages.base import StageResult


def toy_path(spec: ToyDemos) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk motion from start to goal with a sine bump of height ``bump`` across it.

    Returns
    -------
    t : ndarray, shape (K,)
        s.
    x : ndarray, shape (K, d)
        m.
    """
    t = np.linspace(0.0, spec.duration, spec.n_samples)
    s = t / spec.duration
    progress = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
    start, goal = np.asarray(spec.start), np.asarray(spec.goal)
    chord = goal - start
    # The bump runs across the chord: along its normal in 2-D, along the part of +y orthogonal
    # to it in 3-D.
    if chord.shape[0] == 2:
        normal = np.array([-chord[1], chord[0]])
    else:
        normal = np.cross(np.cross(chord, [0.0, 1.0, 0.0]), chord)
    normal = normal / (np.linalg.norm(normal) or 1.0)
    x = start + progress[:, None] * chord + (spec.bump * np.sin(np.pi * progress))[:, None] * normal
    return t, x


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    t, x = toy_path(config.demos)
    xd = np.gradient(x, t, axis=0, edge_order=2)
    x, xd = x[None], xd[None]
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "q": Data(x, "m"),
            "qd": Data(xd, "m/s"),
            "x": Data(x, "m"),
            "xd": Data(xd, "m/s"),
        },
        attrs={"n_demos": 1, "source": "toy"},
    )
