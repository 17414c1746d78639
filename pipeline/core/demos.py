"""Demonstrations: synthetic paths for the toy and for an arm, and resampling to one time grid."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress 10 s^3 - 15 s^4 + 6 s^5 on [0, 1]: starts and ends at rest."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def toy_path(start, goal, bump: float, duration: float, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """A minimum-jerk motion from start to goal with a sine bump of height ``bump`` across it.

    The bump runs along the chord's normal in 2-D, and in 3-D along the part of +y orthogonal to
    the chord.

    Returns
    -------
    t : ndarray, shape (n_samples,)
        s.
    x : ndarray, shape (n_samples, d)
        m.
    """
    t = np.linspace(0.0, duration, n_samples)
    progress = minimum_jerk(t / duration)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    chord = goal - start
    if chord.shape[0] == 2:
        normal = np.array([-chord[1], chord[0]])
    else:
        normal = np.cross(np.cross(chord, [0.0, 1.0, 0.0]), chord)
    normal = normal / (np.linalg.norm(normal) or 1.0)
    x = start + progress[:, None] * chord + (bump * np.sin(np.pi * progress))[:, None] * normal
    return t, x


def synthetic_joint_demos(
    start: np.ndarray,
    via: np.ndarray,
    end: np.ndarray,
    *,
    via_at: float,
    count: int,
    duration: float,
    dt: float,
    deviation: float,
    duration_spread: float,
    warp: float,
    noise: float,
    velocity_noise: float,
    rng: np.random.Generator,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    tries: int = 100,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Kinesthetic-style joint demonstrations, start -> via -> end.

    The nominal path is a clamped cubic spline through the three postures (at progress 0,
    ``via_at`` and 1) followed in minimum-jerk time. Demonstration m then gets:

    * its own duration T_m = duration (1 + duration_spread z), z ~ N(0, 1) clipped to +-2;
    * its own timing, the phase u = t / T_m warped to u + c sin(2 pi u) / (2 pi), c = warp z,
      which keeps both ends and stays monotone for |c| < 1;
    * its own smooth deviation, deviation * sum_k c_k sin(k pi s / 2) / k for k = 1, 2, 3 and
      each joint: zero at the start (every demonstration leaves the robot's one rest posture),
      free at the end (the teacher never puts the arm down twice in the same place);
    * white sensor noise of std ``noise`` on q and ``velocity_noise`` on qd.

    With ``lower`` and ``upper`` (rad, shape (n,)), a demonstration whose q leaves them anywhere is
    drawn again: no teacher moves a joint past its limit, so the demonstrations are draws
    conditioned on staying inside (a seed whose draws all stay inside is unchanged by this).

    Returns
    -------
    list of (t, q, qd)
        t shape (K_m,) s; q, qd shape (K_m, n) rad and rad/s. K_m differs between demonstrations.

    Raises
    ------
    ValueError
        If ``tries`` draws of one demonstration all leave the bounds.
    """
    start, via, end = (np.asarray(v, dtype=float) for v in (start, via, end))
    nominal = CubicSpline([0.0, via_at, 1.0], np.stack([start, via, end]), bc_type="clamped", axis=0)
    n = start.shape[0]
    demos = []
    for m in range(count):
        for _ in range(tries):
            demo = _draw(nominal, n, duration, dt, deviation, duration_spread, warp, noise, velocity_noise, rng)
            q = demo[1]
            if lower is None or (np.all(q > lower) and np.all(q < upper)):
                demos.append(demo)
                break
        else:
            raise ValueError(f"{tries} draws of demonstration {m} all leave the joint limits")
    return demos


def _draw(nominal, n: int, duration, dt, deviation, duration_spread, warp, noise, velocity_noise, rng):
    """One demonstration (t, q, qd) around the nominal spline; see synthetic_joint_demos."""
    t_m = duration * (1.0 + duration_spread * np.clip(rng.standard_normal(), -2, 2))
    t = np.linspace(0.0, t_m, max(3, int(round(t_m / dt)) + 1))
    u = t / t_m
    c = warp * np.clip(rng.standard_normal(), -2, 2)
    s = minimum_jerk(u + c * np.sin(2 * np.pi * u) / (2 * np.pi))
    weights = rng.standard_normal((3, n)) / np.arange(1, 4)[:, None]
    bend = deviation * np.sin(np.outer(s, np.arange(1, 4)) * np.pi / 2) @ weights
    q_true = nominal(s) + bend
    qd_true = np.gradient(q_true, t, axis=0, edge_order=2)
    q = q_true + noise * rng.standard_normal(q_true.shape)
    qd = qd_true + velocity_noise * rng.standard_normal(q_true.shape)
    return t, q, qd


def to_common_grid(
    demos: list[tuple[np.ndarray, np.ndarray, np.ndarray]], dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bring demonstrations of different lengths onto one time grid by time normalisation.

    Each demonstration's time is mapped linearly onto [0, T], T the mean duration, and its q is
    linearly interpolated at K = round(T / dt) + 1 evenly spaced instants. Stretching time by
    T / T_m divides velocities by the same factor, so qd is interpolated and scaled by T_m / T and
    stays the derivative of the resampled q.

    Parameters
    ----------
    demos : list of (t, q, qd)
        t shape (K_m,) strictly increasing; q, qd shape (K_m, n).
    dt : float
        Step of the common grid, s.

    Returns
    -------
    t : ndarray, shape (K,)
    q, qd : ndarray, shape (M, K, n)
    durations : ndarray, shape (M,)
        The original T_m, s.
    """
    durations = np.array([t[-1] - t[0] for t, _, _ in demos])
    mean = float(durations.mean())
    grid = np.linspace(0.0, mean, max(3, int(round(mean / dt)) + 1))
    u = grid / mean
    q_out, qd_out = [], []
    for (t, q, qd), t_m in zip(demos, durations):
        at = t[0] + u * t_m
        q_out.append(np.stack([np.interp(at, t, q[:, j]) for j in range(q.shape[1])], axis=1))
        qd_out.append(np.stack([np.interp(at, t, qd[:, j]) for j in range(q.shape[1])], axis=1) * t_m / mean)
    return grid, np.stack(q_out), np.stack(qd_out), durations
