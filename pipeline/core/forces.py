"""Pushes as forces (issue 24): where to push the hand, what a push did, and what the torques cost.

A push is a constant Cartesian force on the hand for a while; its response is the gap between the
pushed and the unpushed hand path over a window that starts with the push. The directions follow
the demonstrations: the largest- and the smallest-variance eigenvector of the hand's Cartesian
covariance at the push's instant (the Cartesian GMR, eq. 4-8), so that minimal intervention's claim
reads "a push along a direction the demonstrations vary in deviates the hand more".

The constant-gain baseline: a PD with the minimal-intervention controller's mean stiffness and
damping, the mean over time of tr(K_t)/n and tr(D_t)/n times the identity, tracking the same
nominal motion: it has the same average impedance but neither its variation in time nor its shape.
"""

from __future__ import annotations

import numpy as np


def push_directions(cov: np.ndarray) -> dict[str, np.ndarray]:
    """The largest- and smallest-variance directions of Cartesian covariances.

    Parameters
    ----------
    cov : ndarray, shape (P, 3, 3)
        The hand's position covariance at each push instant, m^2.

    Returns
    -------
    dict with ``high``, ``low`` (P, 3) unit vectors and ``variance_high``, ``variance_low`` (P,) m^2,
    the variances along them.
    """
    values, vectors = np.linalg.eigh(cov)
    return {"high": vectors[:, :, -1], "low": vectors[:, :, 0], "variance_high": values[:, -1], "variance_low": values[:, 0]}


def responses(pushed: np.ndarray, free: np.ndarray, dt: float, push_steps: int, tolerance: float) -> dict[str, np.ndarray]:
    """What each push did to the hand.

    Parameters
    ----------
    pushed, free : ndarray, shape (B, K, 3)
        The hand path with and without the push over the window, sampled every ``dt`` s from the
        push's start (sample 0), m.
    push_steps : int
        Samples the force is on for.
    tolerance : float
        m: the push has recovered once the gap stays below it.

    Returns
    -------
    dict of (B,) arrays: ``gap`` (B, K) the hand's deviation, m; ``mean`` its mean over the window
    and ``peak`` its largest value, m; ``recovery`` the time from the push's end until the gap
    stays below ``tolerance`` for the rest of the window, s (0 if it never left it; NaN if it has
    not recovered by the window's last sample).
    """
    gap = np.linalg.norm(pushed - free, axis=2)
    outside = gap >= tolerance
    outside[:, :push_steps] = False  # recovery counts after the push
    k = gap.shape[1]
    # the last sample outside the tolerance; recovered at the next one
    last = np.where(outside.any(axis=1), k - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    recovery = np.where(last < 0, 0.0, (last + 1 - push_steps) * dt)
    recovery = np.where(last == k - 1, np.nan, recovery)
    return {"gap": gap, "mean": gap.mean(axis=1), "peak": gap.max(axis=1), "recovery": recovery}


def effort(torque: np.ndarray, gravity: np.ndarray, dt: float) -> np.ndarray:
    """The torque spent beyond holding the arm up, integral of ||tau - g(q)||^2 dt.

    Parameters
    ----------
    torque, gravity : ndarray, shape (..., K, n)
        The applied torques and the gravity torques of the same configurations, N m, every ``dt`` s.

    Returns
    -------
    ndarray, shape (...,), N^2 m^2 s (the rectangle rule over the K samples).
    """
    return np.sum((torque - gravity) ** 2, axis=(-2, -1)) * dt


def constant_gains(stiffness: np.ndarray, damping: np.ndarray) -> tuple[float, float]:
    """The PD baseline's scalar gains: the mean over time of tr(K_t)/n and tr(D_t)/n.

    Parameters
    ----------
    stiffness, damping : ndarray, shape (T, n, n)
        The minimal-intervention controller's K_t (1/s^2) and D_t (1/s) (core.mic.impedance).
    """
    n = stiffness.shape[1]
    return (float(np.mean(np.trace(stiffness, axis1=1, axis2=2)) / n),
            float(np.mean(np.trace(damping, axis1=1, axis2=2)) / n))


def pd_law(states: np.ndarray, commands: np.ndarray, stiffness: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """A constant-gain PD tracking a nominal motion, as the affine law u = k_t + G [q; qd].

    u = a_t + stiffness (q_t - q) + damping (qd_t - qd): on the nominal state it commands the
    nominal acceleration a_t.

    Parameters
    ----------
    states : ndarray, shape (T, 2n)
        The nominal [q, qd] at each control step, rad and rad/s.
    commands : ndarray, shape (T, n)
        The nominal acceleration there, rad/s^2.

    Returns
    -------
    gain (T, n, 2n) and feedforward (T, n), in core.mic's convention u_t = K_t tau + k_t.
    """
    steps, n = commands.shape
    gain = np.zeros((steps, n, 2 * n))
    gain[:, :, :n] = -stiffness * np.eye(n)
    gain[:, :, n:] = -damping * np.eye(n)
    feedforward = commands + stiffness * states[:, :n] + damping * states[:, n:]
    return gain, feedforward
