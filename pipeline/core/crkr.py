"""Cost-regularised kernel regression (Kober et al. 2012; paper eq. 24-25).

For stored states s_i, actions a_i and costs c_i, with K_ij = k(s_i, s_j) and C = diag(c):

    mean(s)     = a0 + k(s)^T (K + lambda C)^-1 (A - a0)                  (24)
    variance(s) = k(s, s) + lambda - k(s)^T (K + lambda C)^-1 k(s)         (25)

Costly samples are trusted less: their ridge lambda c_i is larger. ``a0`` is a prior mean (the
paper's form is a0 = 0); without it the mean would shrink towards action 0 wherever the data are
thin, which in log-action space means gamma = beta = 1.

``Crkr`` keeps the Cholesky factor L of K + lambda C and extends it by one bordered row per new
sample, with the whitened targets z = L^-1 (A - a0) extended alongside: adding a sample and
predicting cost O(n^2) each, never a refactorisation. ``dense_predict`` is the direct O(n^3)
computation, kept as the reference.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular


def gaussian_kernel(a: np.ndarray, b: np.ndarray, bandwidth: float) -> np.ndarray:
    """k(a_i, b_j) = exp(-|a_i - b_j|^2 / (2 bandwidth^2)), so k(s, s) = 1; (n, d), (m, d) -> (n, m)."""
    d2 = np.sum(a * a, axis=1)[:, None] + np.sum(b * b, axis=1)[None, :] - 2.0 * a @ b.T
    return np.exp(-np.maximum(d2, 0.0) / (2.0 * bandwidth**2))


class Crkr:
    """Incremental CrKR policy.

    Parameters
    ----------
    state_dim, action_dim : int
    bandwidth : float
        Kernel length scale, in the state's unit.
    ridge : float
        lambda, > 0.
    prior_mean : ndarray, shape (action_dim,)
        a0.
    capacity : int
        Largest number of samples it will hold.
    """

    def __init__(self, state_dim: int, action_dim: int, *, bandwidth: float, ridge: float, prior_mean, capacity: int):
        self.bandwidth = bandwidth
        self.ridge = ridge
        self.prior_mean = np.asarray(prior_mean, dtype=float)
        self.states = np.empty((capacity, state_dim))
        self.actions = np.empty((capacity, action_dim))
        self.costs = np.empty(capacity)
        self._chol = np.zeros((capacity, capacity))
        self._white = np.empty((capacity, action_dim))
        self.n = 0

    def add(self, state: np.ndarray, action: np.ndarray, cost: float) -> None:
        """Store one sample, extending the Cholesky factor by a bordered row (O(n^2))."""
        if cost <= 0 or not np.isfinite(cost):
            raise ValueError(f"CrKR needs positive finite costs, got {cost}")
        n = self.n
        if n == self.costs.shape[0]:
            raise ValueError(f"CrKR is full: capacity {n}")
        state = np.asarray(state, dtype=float)
        k = gaussian_kernel(self.states[:n], state[None], self.bandwidth)[:, 0]
        border = solve_triangular(self._chol[:n, :n], k, lower=True, check_finite=False) if n else k
        pivot = 1.0 + self.ridge * cost - border @ border
        if pivot <= 0:
            raise ValueError("CrKR's Gram matrix lost positive definiteness; raise the ridge")
        diag = np.sqrt(pivot)
        self._chol[n, :n] = border
        self._chol[n, n] = diag
        self._white[n] = (np.asarray(action, dtype=float) - self.prior_mean - border @ self._white[:n]) / diag
        self.states[n], self.actions[n], self.costs[n] = state, action, cost
        self.n = n + 1

    def predict(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean (24) and variance (25) at query states.

        Parameters
        ----------
        states : ndarray, shape (m, state_dim)

        Returns
        -------
        mean : ndarray, shape (m, action_dim)
        variance : ndarray, shape (m,)
            In kernel units: between about lambda and 1 + lambda.
        """
        states = np.atleast_2d(np.asarray(states, dtype=float))
        n = self.n
        if n == 0:
            return np.tile(self.prior_mean, (states.shape[0], 1)), np.full(states.shape[0], 1.0 + self.ridge)
        k = gaussian_kernel(self.states[:n], states, self.bandwidth)  # (n, m)
        v = solve_triangular(self._chol[:n, :n], k, lower=True, check_finite=False)
        mean = self.prior_mean + v.T @ self._white[:n]
        variance = 1.0 + self.ridge - np.sum(v * v, axis=0)
        return mean, np.maximum(variance, 0.0)


def dense_predict(
    states: np.ndarray,
    actions: np.ndarray,
    costs: np.ndarray,
    query: np.ndarray,
    *,
    bandwidth: float,
    ridge: float,
    prior_mean,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (24)-(25) computed directly with a dense solve; the reference for ``Crkr``."""
    gram = gaussian_kernel(states, states, bandwidth) + ridge * np.diag(costs)
    k = gaussian_kernel(states, query, bandwidth)
    prior = np.asarray(prior_mean, dtype=float)
    mean = prior + k.T @ np.linalg.solve(gram, actions - prior)
    variance = 1.0 + ridge - np.sum(k * np.linalg.solve(gram, k), axis=0)
    return mean, variance
