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

Storage. The rows of L lie one after another in a 1-D buffer of capacity (capacity + 1) / 2
doubles, row i (its i + 1 entries L_i0 .. L_ii) starting at i (i + 1) / 2. Read column-major,
this is exactly the upper-packed storage of U = L^T, and its first n (n + 1) / 2 entries are the
packed U of the first n samples: a new sample is an append, and every solve L v = k, i.e.
U^T v = k, is one BLAS ``dtpsv`` (upper, transposed) on that contiguous prefix, which reads the
factor in place -- a dense (n, n) view of a (capacity, capacity) array is not contiguous and
``solve_triangular`` would copy its n^2 doubles on every call. A prediction at m > 1 states
unpacks U once (``dtpttr``, n^2) and solves all m columns together (one level-3 ``trtrs``).

Reuse. A learning trial predicts at a state s and then adds a sample at the same s, and both need
the same whitened kernel vector v = L^-1 k(s). A single-state ``predict`` keeps v with its state
and n, and any ``add`` drops it; an ``add`` at an exactly equal state with n unchanged takes v
instead of solving again. Both go through one routine on the same buffers, so the reused v has
the same bits as a fresh solve.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular
from scipy.linalg.blas import dtpsv
from scipy.linalg.lapack import dtpttr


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
        self._packed = np.zeros(capacity * (capacity + 1) // 2)  # rows of L back to back = packed L^T
        self._white = np.empty((capacity, action_dim))
        self.n = 0
        self._query = np.empty((1, state_dim))  # the state of the last _whitened call
        self._kept = None  # (n, v) of a single-state predict since the last add, at state _query

    def _whitened(self, state: np.ndarray) -> np.ndarray:
        """v = L^-1 k(state) for one state, shape (state_dim,) -> (n,); n > 0.

        ``add`` and the single-state ``predict`` both come here, with the state copied into the
        same buffer, so a kept v and a fresh one are the same computation.
        """
        n = self.n
        self._query[0] = state
        k = gaussian_kernel(self.states[:n], self._query, self.bandwidth)[:, 0]
        return dtpsv(n, self._packed[: n * (n + 1) // 2], k, lower=0, trans=1, overwrite_x=1)

    def add(self, state: np.ndarray, action: np.ndarray, cost: float) -> None:
        """Store one sample, extending the Cholesky factor by a bordered row (O(n^2))."""
        if cost <= 0 or not np.isfinite(cost):
            raise ValueError(f"CrKR needs positive finite costs, got {cost}")
        n = self.n
        if n == self.costs.shape[0]:
            raise ValueError(f"CrKR is full: capacity {n}")
        state = np.asarray(state, dtype=float)
        if n == 0:
            border = np.empty(0)
        elif self._kept is not None and self._kept[0] == n and np.array_equal(self._query[0], state):
            border = self._kept[1]
        else:
            border = self._whitened(state)
        pivot = 1.0 + self.ridge * cost - border @ border
        if pivot <= 0:
            raise ValueError("CrKR's Gram matrix lost positive definiteness; raise the ridge")
        diag = np.sqrt(pivot)
        start = n * (n + 1) // 2
        self._packed[start : start + n] = border
        self._packed[start + n] = diag
        self._white[n] = (np.asarray(action, dtype=float) - self.prior_mean - border @ self._white[:n]) / diag
        self.states[n], self.actions[n], self.costs[n] = state, action, cost
        self.n = n + 1
        self._kept = None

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
        if states.shape[0] == 1:
            v = self._whitened(states[0])
            self._kept = (n, v)
            v = v[:, None]
        else:
            k = gaussian_kernel(self.states[:n], states, self.bandwidth)  # (n, m)
            upper, _ = dtpttr(n, self._packed[: n * (n + 1) // 2])  # U = L^T, (n, n) Fortran order
            v = solve_triangular(upper, k, trans="T", lower=False, check_finite=False)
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
