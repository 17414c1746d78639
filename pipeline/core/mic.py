"""Minimal intervention control: receding-horizon batch linear quadratic tracking, eq. (26)-(31).

The joints are a double integrator (27), tau_{t+1} = A tau_t + B u_t with tau = [q, qd], and at
each step the controller solves

    min_U  sum_{i=t}^{t+m} (tau_i - mu_i)^T Q_i (tau_i - mu_i) + sum_{i=t}^{t+m-1} u_i^T R u_i,

with Q_i the precision of the demonstrations (inverse covariance), in closed form (31), and applies
the first command. Because (31) is linear in the current state, u_t = K_t tau_t + k_t: K_t holds the
time-varying stiffness (its q columns) and damping (its qd columns). The gains do not depend on the
state, so they are computed for every step at once and the simulation only applies them.
"""

from __future__ import annotations

import numpy as np


def double_integrator(n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A (2n, 2n) and B (2n, n) of eq. (27)."""
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block([[eye, dt * eye], [zero, eye]])
    b = np.vstack([zero, dt * eye])
    return a, b


def lifted(a: np.ndarray, b: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """S_x ((m+1) d, d) and S_u ((m+1) d, m n) of eq. (28): [tau_t; ..; tau_{t+m}] = S_x tau_t + S_u U."""
    d, n = b.shape
    powers = [np.eye(d)]
    for _ in range(horizon):
        powers.append(a @ powers[-1])
    sx = np.vstack(powers)
    su = np.zeros(((horizon + 1) * d, horizon * n))
    for i in range(1, horizon + 1):
        for j in range(i):
            su[i * d : (i + 1) * d, j * n : (j + 1) * n] = powers[i - 1 - j] @ b
    return sx, su


def lqt_gains(
    reference: np.ndarray,
    precision: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    *,
    horizon: int,
    control_weight: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Feedback gains K_t and feedforward k_t of the receding-horizon LQT (31), for every step.

    Windows that run past the end repeat the last reference and precision.

    Parameters
    ----------
    reference : ndarray, shape (T, d)
        mu_t, d = 2n: [q, qd].
    precision : ndarray, shape (T, d, d)
        Q_t, symmetric positive definite.
    a, b : ndarray
        (d, d) and (d, n).
    horizon : int
        m >= 1.
    control_weight : ndarray, shape (n, n)
        R, symmetric positive definite.

    Returns
    -------
    gain : ndarray, shape (T, n, d)
        K_t, so that u_t = K_t tau_t + k_t.
    feedforward : ndarray, shape (T, n)
        k_t.
    """
    if horizon < 1:
        raise ValueError(f"the horizon needs at least one step, got {horizon}")
    steps, d = reference.shape
    n = b.shape[1]
    sx, su = lifted(a, b, horizon)
    window = np.minimum(np.arange(steps)[:, None] + np.arange(horizon + 1)[None, :], steps - 1)  # (T, m+1)
    q_blocks = precision[window]  # (T, m+1, d, d)
    su_blocks = su.reshape(horizon + 1, d, horizon * n)
    # S_u^T Qbar (T, m n, (m+1) d) and S_u^T Qbar S_u + Rbar, block by block of the
    # block-diagonal Qbar, each block a batched matrix product over all t at once
    weighted = np.empty((steps, horizon * n, (horizon + 1) * d))
    hessian = np.broadcast_to(np.kron(np.eye(horizon), control_weight), (steps, horizon * n, horizon * n)).copy()
    for i in range(horizon + 1):
        block = su_blocks[i].T @ q_blocks[:, i]  # (T, m n, d)
        weighted[:, :, i * d : (i + 1) * d] = block
        hessian += block @ su_blocks[i]
    first = np.linalg.solve(hessian, weighted)[:, :n, :]  # first command's rows of (31)
    gain = -first @ sx  # (T, n, d)
    feedforward = np.einsum("tkj,tj->tk", first, reference[window].reshape(steps, -1))
    return gain, feedforward


def simulate(
    start: np.ndarray,
    gain: np.ndarray,
    feedforward: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    pushes: dict[int, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop of (27) under u_t = K_t tau_t + k_t; pushes add a state jump before step t.

    Parameters
    ----------
    start : ndarray, shape (d,)
    gain, feedforward : from lqt_gains
    pushes : dict of step -> ndarray, shape (d,), optional
        Instantaneous disturbances, e.g. a joint-velocity impulse.

    Returns
    -------
    states : ndarray, shape (T, d)
    commands : ndarray, shape (T - 1, n)
        Joint accelerations, rad/s^2.
    """
    steps = gain.shape[0]
    states = np.empty((steps, a.shape[0]))
    commands = np.empty((steps - 1, b.shape[1]))
    state = np.asarray(start, dtype=float).copy()
    pushes = pushes or {}
    for t in range(steps):
        if t in pushes:
            state = state + pushes[t]
        states[t] = state
        if t == steps - 1:
            break
        commands[t] = gain[t] @ state + feedforward[t]
        state = a @ state + b @ commands[t]
    return states, commands
