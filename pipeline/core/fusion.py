"""Fusion of the Cartesian and joint constraints: null-space IK (9), the joint-space Gaussian of the
Cartesian constraint (10) and the Gaussian product (11).

Kinematics come in as a callable ``fk_jacobian(q) -> (x, J)`` with q of shape (n,), x of shape (3,)
and J of shape (3, n); everything else is arrays.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

FkJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def damped_pinv(jac: np.ndarray, damping: float, singular_value: float) -> np.ndarray:
    """Damped least-squares pseudo-inverse J^T (J J^T + lambda^2 I)^-1.

    lambda^2 = (1 - (s_min / eps)^2) damping^2 when the smallest singular value s_min of J is
    below eps = ``singular_value``, and 0 otherwise (Nakamura & Hanafusa 1986; Chiaverini 1997).
    Away from singularities this is the Moore-Penrose inverse J^T (J J^T)^-1 of (9); near them
    the damping bounds the joint step.

    Parameters
    ----------
    jac : ndarray, shape (m, n), m <= n
    damping : float
        Largest damping, reached at a singularity (J's unit).
    singular_value : float
        eps, where damping starts.

    Returns
    -------
    ndarray, shape (n, m)
    """
    s_min = np.linalg.svd(jac, compute_uv=False)[-1]
    lam2 = (1.0 - (s_min / singular_value) ** 2) * damping**2 if s_min < singular_value else 0.0
    m = jac.shape[0]
    return jac.T @ np.linalg.inv(jac @ jac.T + lam2 * np.eye(m))


def nullspace_ik(
    fk_jacobian: FkJacobian,
    x: np.ndarray,
    xd: np.ndarray,
    q_secondary: np.ndarray,
    qd_secondary: np.ndarray,
    *,
    damping: float,
    singular_value: float,
    feedback: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint trajectory meeting a Cartesian one, with a joint trajectory as secondary task, eq. (9).

    q_t = q_{t-1} + J^+ (x_t - x_{t-1} + k (x_{t-1} - FK(q_{t-1}))) + N (q2_t - q2_{t-1}),
    qd_t = J^+ xd_t + N qd2_t, with N = I - J^+ J and J taken at q_{t-1} for the position step
    and at q_t for the velocity. k = ``feedback``: with k = 0 this is (9) as printed, whose
    Cartesian error drifts with the linearisation error of every step; k = 1 (closed-loop IK)
    removes the previous step's error. The start is the secondary task's q2_0 brought onto x_0 by
    repeated closed-loop steps.

    Parameters
    ----------
    x, xd : ndarray, shape (K, 3)
        Primary task, m and m/s.
    q_secondary, qd_secondary : ndarray, shape (K, n)
        Secondary task, rad and rad/s.

    Returns
    -------
    q, qd : ndarray, shape (K, n)
    pinv : ndarray, shape (K, n, 3)
        J^+ at each q_t.
    null : ndarray, shape (K, n, n)
        N at each q_t.
    """
    k_steps, n = q_secondary.shape
    q = np.empty((k_steps, n))
    qd = np.empty((k_steps, n))
    pinvs = np.empty((k_steps, n, 3))
    nulls = np.empty((k_steps, n, n))
    current = q_secondary[0].astype(float).copy()
    for _ in range(100):
        pos, jac = fk_jacobian(current)
        err = x[0] - pos
        if np.linalg.norm(err) < 1e-9:
            break
        pinv = damped_pinv(jac, damping, singular_value)
        current = current + pinv @ err + (np.eye(n) - pinv @ jac) @ (q_secondary[0] - current)
    for t in range(k_steps):
        if t > 0:
            pos, jac = fk_jacobian(current)
            pinv = damped_pinv(jac, damping, singular_value)
            step = x[t] - x[t - 1] + feedback * (x[t - 1] - pos)
            current = current + pinv @ step + (np.eye(n) - pinv @ jac) @ (q_secondary[t] - q_secondary[t - 1])
        _, jac = fk_jacobian(current)
        pinv = damped_pinv(jac, damping, singular_value)
        null = np.eye(n) - pinv @ jac
        q[t] = current
        qd[t] = pinv @ xd[t] + null @ qd_secondary[t]
        pinvs[t], nulls[t] = pinv, null
    return q, qd, pinvs, nulls


def cartesian_to_joint_covariance(
    cov_x: np.ndarray, cov_q: np.ndarray, pinv: np.ndarray, null: np.ndarray
) -> np.ndarray:
    """Sigma^C of (10): J~^+ Sigma^x J~^+T + J~^N Sigma^j J~^NT, J~ = blockdiag(J, J).

    Parameters
    ----------
    cov_x : ndarray, shape (K, 6, 6)
        Covariance of [x, xd].
    cov_q : ndarray, shape (K, 2n, 2n)
        Covariance of [q, qd].
    pinv : ndarray, shape (K, n, 3)
    null : ndarray, shape (K, n, n)

    Returns
    -------
    ndarray, shape (K, 2n, 2n)
    """
    k, n, _ = pinv.shape
    big_pinv = np.zeros((k, 2 * n, 6))
    big_pinv[:, :n, :3] = pinv
    big_pinv[:, n:, 3:] = pinv
    big_null = np.zeros((k, 2 * n, 2 * n))
    big_null[:, :n, :n] = null
    big_null[:, n:, n:] = null
    out = big_pinv @ cov_x @ big_pinv.transpose(0, 2, 1) + big_null @ cov_q @ big_null.transpose(0, 2, 1)
    return 0.5 * (out + out.transpose(0, 2, 1))


def gaussian_product(
    mean_a: np.ndarray, cov_a: np.ndarray, mean_b: np.ndarray, cov_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Product of Gaussians (11), batched: Sigma = (A^-1 + B^-1)^-1, mu = Sigma (A^-1 a + B^-1 b).

    Computed as Sigma = A (A + B)^-1 B and mu = B (A + B)^-1 a + A (A + B)^-1 b, which is the same
    algebraically but needs only A + B to be invertible, not each factor.

    Parameters
    ----------
    mean_a, mean_b : ndarray, shape (K, D)
    cov_a, cov_b : ndarray, shape (K, D, D)

    Returns
    -------
    mean : ndarray, shape (K, D)
    cov : ndarray, shape (K, D, D)
    """
    total = cov_a + cov_b
    # X = (A + B)^-1 B and Y = (A + B)^-1 A
    x = np.linalg.solve(total, cov_b)
    y = np.linalg.solve(total, cov_a)
    cov = cov_a @ x
    mean = np.einsum("kij,kj->ki", x.transpose(0, 2, 1), mean_a) + np.einsum("kij,kj->ki", y.transpose(0, 2, 1), mean_b)
    return mean, 0.5 * (cov + cov.transpose(0, 2, 1))
