"""Minimal intervention control: receding-horizon batch linear quadratic tracking, eq. (26)-(31).

The joints are a double integrator (27), tau_{t+1} = A tau_t + B u_t with tau = [q, qd], and at
each step the controller solves

    min_U  sum_{i=t}^{t+m} (tau_i - mu_i)^T Q_i (tau_i - mu_i) + sum_{i=t}^{t+m-1} u_i^T R u_i,

with Q_i the precision of the demonstrations (inverse covariance), in closed form (31), and applies
the first command. Because (31) is linear in the current state, u_t = K_t tau_t + k_t: K_t holds the
time-varying stiffness (its q columns) and damping (its qd columns). The gains do not depend on the
state, so they are computed for every step at once and the simulation only applies them.

Two readings of the precision Q_t (``full_precision``, ``position_precision``), the impedance the
gains stand for (``impedance``), the closed loop's per-step spectral radius (``spectral_radius``),
the scale of R against Q (``control_scale``) and the response to pushes (``push_response``), which
uses the loop's linearity: the gap between a pushed and the unpushed run obeys
e_{t+1} = (A + B K_t) e_t whatever the reference and feedforward.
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
    # The first command's rows of (31), H^-1 W [:n]. H is symmetric, so those rows of H^-1 are the
    # transpose of its first n columns: n right-hand sides instead of (m + 1) d.
    first = np.linalg.solve(hessian, np.broadcast_to(np.eye(horizon * n)[:, :n], (steps, horizon * n, n))).transpose(0, 2, 1) @ weighted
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


def full_precision(cov: np.ndarray, regularisation: float) -> np.ndarray:
    """Eq. (26) as printed: Q_t = (Sigma_t + regularisation I)^-1 of the whole [q, qd] covariance.

    Parameters
    ----------
    cov : ndarray, shape (T, 2n, 2n)
        Sigma_t, rad^2 | rad^2/s | rad^2/s^2.
    regularisation : float
        Added to the diagonal before inverting, in Sigma's units.

    Returns
    -------
    ndarray, shape (T, 2n, 2n)
        Symmetric positive definite.
    """
    d = cov.shape[-1]
    precision = np.linalg.inv(cov + regularisation * np.eye(d))
    return 0.5 * (precision + np.swapaxes(precision, -1, -2))


def position_precision(cov: np.ndarray, regularisation: float, velocity_weight: float) -> np.ndarray:
    """The position-only precision of Calinon et al. (2014): blockdiag(Sigma_qq^-1, w I).

    The q-qd cross-covariance is dropped, and velocities are weighed by a constant w (0 allowed:
    then only positions are tracked and R alone keeps the commands finite).

    Parameters
    ----------
    cov : ndarray, shape (T, 2n, 2n)
        The fused covariance; only its Sigma_qq block (rad^2) is used.
    regularisation : float
        rad^2, added to Sigma_qq's diagonal before inverting.
    velocity_weight : float
        w >= 0, s^2/rad^2.

    Returns
    -------
    ndarray, shape (T, 2n, 2n)
        Symmetric positive semi-definite (definite for w > 0).
    """
    steps, d = cov.shape[0], cov.shape[-1]
    n = d // 2
    inner = np.linalg.inv(cov[:, :n, :n] + regularisation * np.eye(n))
    precision = np.zeros((steps, d, d))
    precision[:, :n, :n] = 0.5 * (inner + np.swapaxes(inner, -1, -2))
    precision[:, n:, n:] = velocity_weight * np.eye(n)
    return precision


def impedance(gain: np.ndarray) -> dict[str, np.ndarray]:
    """The impedance the feedback gains stand for: stiffness -K_q and damping -K_qd.

    A diagonal entry of -K_q can be negative while the loop is stable: the blocks are not
    symmetric, and a joint's own gain may be outweighed by its coupling to other joints (or to
    velocities). The eigenvalues of the symmetric parts, (M + M^T)/2, say whether the gain does
    positive work on every displacement direction.

    Parameters
    ----------
    gain : ndarray, shape (T, n, 2n)
        K_t of ``lqt_gains``.

    Returns
    -------
    dict of ndarray
        ``stiffness``, ``damping`` (T, n): the diagonals, 1/s^2 and 1/s;
        ``stiffness_eigenvalues``, ``damping_eigenvalues`` (T, n): the eigenvalues of the
        symmetric parts in ascending order, same units.
    """
    n = gain.shape[1]
    blocks = {"stiffness": -gain[:, :, :n], "damping": -gain[:, :, n:]}
    out = {}
    for name, block in blocks.items():
        out[name] = np.diagonal(block, axis1=1, axis2=2).copy()
        out[f"{name}_eigenvalues"] = np.linalg.eigvalsh(0.5 * (block + np.swapaxes(block, 1, 2)))
    return out


def spectral_radius(gain: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per step, the largest |eigenvalue| of the closed loop A + B K_t.

    Parameters
    ----------
    gain : ndarray, shape (T, n, d)
    a, b : ndarray, shapes (d, d) and (d, n)

    Returns
    -------
    ndarray, shape (T,)
        Dimensionless; above 1 the step amplifies some disturbance.
    """
    closed = a[None] + b[None] @ gain
    return np.max(np.abs(np.linalg.eigvals(closed)), axis=1)


def control_scale(precision: np.ndarray, a: np.ndarray, b: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """What R is weighed against: two scales of the precision, per step.

    Parameters
    ----------
    precision : ndarray, shape (T, d, d)
    a, b : ndarray, shapes (d, d) and (d, n), b of eq. (27) so that dt = b[n, 0]
    horizon : int

    Returns
    -------
    simple : ndarray, shape (K,)
        The positive eigenvalues of every Q_t, times dt^2, over all steps (K <= T d). R divided by
        their median is the scale of issue 10, R / (median(Q) dt^2): dimensionless for velocity
        rows (a command u moves qd by dt u in one step), but carrying s^2 for position rows (u moves
        q by dt^2 u only after two steps, so the exact factor there is dt^4).
    exact : ndarray, shape (T, n)
        The eigenvalues of the first command's block of S_u^T Qbar S_u, the term R is added to in
        (31), with the windows of ``lqt_gains``; R over their median is dimensionless.
    """
    steps, d = precision.shape[0], precision.shape[1]
    n = b.shape[1]
    dt = float(b[n, 0])
    eigenvalues = np.linalg.eigvalsh(precision)
    positive = eigenvalues[eigenvalues > 1e-12 * np.max(np.abs(eigenvalues))]
    _, su = lifted(a, b, horizon)
    first = su.reshape(horizon + 1, d, horizon * n)[:, :, :n]  # (m+1, d, n)
    window = np.minimum(np.arange(steps)[:, None] + np.arange(horizon + 1)[None, :], steps - 1)
    block = np.einsum("idk,tide,iel->tkl", first, precision[window], first)
    return positive * dt**2, np.linalg.eigvalsh(block)


def push_response(
    gain: np.ndarray, a: np.ndarray, b: np.ndarray, steps: np.ndarray, pushes: np.ndarray, window: int
) -> np.ndarray:
    """The gap between pushed and unpushed closed loops over the steps after each push, batched.

    The loop tau_{t+1} = (A + B K_t) tau_t + B k_t is affine, so a jump e added to the state at
    step s leaves e_{s+i} = (A + B K_{s+i-1}) ... (A + B K_s) e, the same as ``simulate`` with and
    without the push, whatever the reference.

    Parameters
    ----------
    gain : ndarray, shape (T, n, d)
    a, b : ndarray, shapes (d, d) and (d, n)
    steps : ndarray of int, shape (P,)
        The step each push is added before; steps + window <= T - 1.
    pushes : ndarray, shape (P, d)
        The state jumps, e.g. [0, dv] for a joint-velocity impulse (rad/s).
    window : int
        Number of steps after the push, W >= 1.

    Returns
    -------
    ndarray, shape (P, W, d)
        e_{s+1} .. e_{s+W}, in the state's units.
    """
    steps = np.asarray(steps, dtype=int)
    if steps.size and steps.max() + window > gain.shape[0] - 1:
        raise ValueError(f"a push at step {steps.max()} with a window of {window} runs past the last step {gain.shape[0] - 1}")
    closed = a[None] + b[None] @ gain  # (T, d, d)
    gap = np.asarray(pushes, dtype=float).copy()
    out = np.empty((gap.shape[0], window, gap.shape[1]))
    for i in range(window):
        gap = np.einsum("pij,pj->pi", closed[steps + i], gap)
        out[:, i] = gap
    return out


def consistent_reference(q: np.ndarray, dt: float) -> np.ndarray:
    """The reference [q, qd] that is a trajectory of (27) through the positions q.

    (27) moves q_{t+1} = q_t + dt qd_t, so a reference whose velocities are not the forward
    differences of its positions asks for a motion that does not exist, and a tracker weighing
    both settles on a compromise that drifts. Here qd_t = (q_{t+1} - q_t) / dt, and qd_{T-1} = 0:
    at rest at the end, so windows that repeat the last sample (``lqt_gains``) hold a motion too.

    Parameters
    ----------
    q : ndarray, shape (T, n)
        Joint positions, rad.
    dt : float
        s.

    Returns
    -------
    ndarray, shape (T, 2n)
        [q, qd], rad and rad/s.
    """
    q = np.asarray(q, dtype=float)
    qd = np.zeros_like(q)
    qd[:-1] = np.diff(q, axis=0) / dt
    return np.concatenate([q, qd], axis=1)


def transition_norm(gain: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|Phi(t, 0)|_2 per step: how much the time-varying closed loop can have amplified a
    disturbance at the start by step t, Phi(t, 0) = (A + B K_{t-1}) ... (A + B K_0).

    The per-step spectral radius is a local view; this is the loop's actual growth over the
    movement (a per-step radius above 1 need not make it grow, nor one below 1 keep it small).

    Parameters
    ----------
    gain : ndarray, shape (T, n, d)
    a, b : ndarray, shapes (d, d) and (d, n)

    Returns
    -------
    ndarray, shape (T,)
        Dimensionless; 1 at t = 0.
    """
    closed = a[None] + b[None] @ gain
    phi = np.eye(a.shape[0])
    out = np.empty(gain.shape[0])
    out[0] = 1.0
    for t in range(1, gain.shape[0]):
        phi = closed[t - 1] @ phi
        out[t] = np.linalg.norm(phi, 2)
    return out
