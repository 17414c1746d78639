"""Gaussian mixture models by EM, eq. (1)-(3), and Gaussian mixture regression, eq. (4)-(8).

A GMM over samples [t, tau] (time first) is fitted by expectation-maximisation; GMR conditions it
on t and collapses the conditional mixture to one Gaussian by the law of total mean and variance
(8). Everything is vectorised over components and query times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp


class CollapseError(ValueError):
    """A component lost its support and could not be recovered."""


@dataclass(frozen=True)
class Gmm:
    """A fitted mixture.

    Attributes
    ----------
    priors : ndarray, shape (H,)
        pi_h, summing to 1.
    means : ndarray, shape (H, D)
    covariances : ndarray, shape (H, D, D)
    log_likelihood : ndarray, shape (n_iter,)
        Mean log-likelihood per sample after each EM iteration.
    converged : bool
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    log_likelihood: np.ndarray
    converged: bool


def log_gaussian(x: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """log N(x_n | mu_h, Sigma_h) for every sample and component.

    Parameters
    ----------
    x : ndarray, shape (N, D)
    means : ndarray, shape (H, D)
    covariances : ndarray, shape (H, D, D), symmetric positive definite

    Returns
    -------
    ndarray, shape (N, H)
    """
    chol = np.linalg.cholesky(covariances)  # (H, D, D)
    diff = x[None, :, :] - means[:, None, :]  # (H, N, D)
    # z = L^-1 diff^T for each component holds the Mahalanobis terms. With D << N, inverting the
    # D x D factor once and multiplying is several times faster than an N-column solve.
    z = np.linalg.inv(chol) @ diff.transpose(0, 2, 1)  # (H, D, N)
    maha = np.sum(z * z, axis=1)  # (H, N)
    log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)  # (H,)
    d = x.shape[1]
    return (-0.5 * (maha + log_det[:, None] + d * np.log(2.0 * np.pi))).T


def _kmeans_pp(x: np.ndarray, h: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding (Arthur & Vassilvitskii 2007) on standardised data; returns H centres."""
    centres = [x[rng.integers(x.shape[0])]]
    for _ in range(1, h):
        d2 = np.min(((x[:, None, :] - np.asarray(centres)[None]) ** 2).sum(-1), axis=1)
        total = d2.sum()
        probs = d2 / total if total > 0 else np.full(x.shape[0], 1.0 / x.shape[0])
        centres.append(x[rng.choice(x.shape[0], p=probs)])
    return np.asarray(centres)


def _initial_responsibilities(x: np.ndarray, h: int, init: str, rng: np.random.Generator) -> np.ndarray:
    """Hard assignments to start EM: equal time slices ("time") or k-means++ with 10 Lloyd steps."""
    n = x.shape[0]
    if init == "time":
        edges = np.quantile(x[:, 0], np.linspace(0, 1, h + 1))
        labels = np.clip(np.searchsorted(edges, x[:, 0], side="right") - 1, 0, h - 1)
    else:
        scale = x.std(axis=0)
        z = (x - x.mean(axis=0)) / np.where(scale > 0, scale, 1.0)
        centres = _kmeans_pp(z, h, rng)
        for _ in range(10):
            labels = np.argmin(((z[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
            centres = np.array([z[labels == k].mean(0) if np.any(labels == k) else centres[k] for k in range(h)])
        labels = np.argmin(((z[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
    resp = np.zeros((n, h))
    resp[np.arange(n), labels] = 1.0
    return resp


def _m_step(x: np.ndarray, resp: np.ndarray, reg: np.ndarray):
    weights = resp.sum(axis=0)  # (H,)
    means = (resp.T @ x) / weights[:, None]
    diff = x[None, :, :] - means[:, None, :]  # (H, N, D)
    cov = (resp.T[:, :, None] * diff).transpose(0, 2, 1) @ diff / weights[:, None, None]  # sum_n r_hn d d^T
    cov = 0.5 * (cov + cov.transpose(0, 2, 1)) + np.diag(reg)
    return weights / x.shape[0], means, cov


def fit_gmm(
    x: np.ndarray,
    n_components: int,
    *,
    rng: np.random.Generator,
    max_iter: int = 300,
    tol: float = 1e-7,
    reg_covar: float = 1e-6,
    init: str = "kmeans++",
) -> Gmm:
    """Fit a GMM by EM.

    Parameters
    ----------
    x : ndarray, shape (N, D)
        Samples; column 0 is time for ``init="time"``.
    n_components : int
        H.
    rng : numpy.random.Generator
        Drives the k-means++ seeding and the re-seeding of a collapsed component.
    max_iter : int
        Iteration cap.
    tol : float
        Stop when the mean log-likelihood per sample improves by less than this (or falls).
    reg_covar : float
        Fraction of each dimension's variance over all samples that is added to every
        covariance's diagonal: it keeps the covariances invertible and, being relative, treats
        dimensions in s, rad and rad/s alike.
    init : {"kmeans++", "time"}

    Returns
    -------
    Gmm

    Raises
    ------
    ValueError
        Too few samples for the dimension or the number of components, or non-finite data.
    CollapseError
        A component keeps collapsing (fewer than D + 1 effective samples) after re-seeding.
    """
    x = np.asarray(x, dtype=float)
    n, d = x.shape
    if not np.all(np.isfinite(x)):
        raise ValueError("the samples hold non-finite values")
    if n <= d:
        raise ValueError(f"{n} samples cannot fit a {d}-dimensional Gaussian: need more samples than dimensions")
    if n < n_components * (d + 1):
        raise ValueError(
            f"{n} samples are too few for {n_components} components in {d} dimensions: need at least {n_components * (d + 1)}"
        )
    spread = x.var(axis=0)
    reg = reg_covar * np.where(spread > 0, spread, 1.0)
    resp = _initial_responsibilities(x, n_components, init, rng)
    trace: list[float] = []
    sample_loglik = rng.random(n)  # before the first E-step, re-seeding picks samples at random
    reseeded = np.zeros(n_components, dtype=int)
    converged = False
    for _ in range(max_iter):
        # Re-seeding one component can starve another, so repeat until every component has
        # support; each component may be re-seeded three times in all.
        reseeded_now = False
        while (weak := np.flatnonzero(resp.sum(axis=0) < d + 1)).size:
            reseeded_now = True
            if np.any(reseeded[weak] >= 3):
                k = int(weak[np.argmax(reseeded[weak] >= 3)])
                raise CollapseError(
                    f"component {k} collapsed onto fewer than {d + 1} samples three times; "
                    "use fewer components or more data"
                )
            reseeded[weak] += 1
            # Each weak component gets its own block of the samples explained worst.
            worst = np.argsort(sample_loglik)[: weak.size * (d + 1)].reshape(weak.size, d + 1)
            resp[:, weak] = 0.0
            for k, rows in zip(weak, worst):
                resp[rows] = 0.0
                resp[rows, k] = 1.0
        priors, means, cov = _m_step(x, resp, reg)
        log_p = log_gaussian(x, means, cov) + np.log(priors)
        sample_loglik = logsumexp(log_p, axis=1)
        resp = np.exp(log_p - sample_loglik[:, None])
        trace.append(float(sample_loglik.mean()))
        # The covariance floor makes each M-step a slightly perturbed maximiser, so near the
        # optimum the likelihood may dip by a hair instead of rising: that also ends EM.
        if len(trace) > 1 and not reseeded_now and trace[-1] - trace[-2] < tol:
            converged = True
            break
    return Gmm(priors=priors, means=means, covariances=cov, log_likelihood=np.asarray(trace), converged=converged)


def gmr(gmm: Gmm, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GMR of tau given t with the unimodal approximation (4)-(8).

    Parameters
    ----------
    gmm : Gmm
        Over [t, tau], time in column 0.
    t : ndarray, shape (K,)
        Query times.

    Returns
    -------
    mean : ndarray, shape (K, D - 1)
    covariance : ndarray, shape (K, D - 1, D - 1)
    """
    t = np.asarray(t, dtype=float)
    mu_t, mu_o = gmm.means[:, 0], gmm.means[:, 1:]  # (H,), (H, O)
    s_tt = gmm.covariances[:, 0, 0]  # (H,)
    s_ot = gmm.covariances[:, 1:, 0]  # (H, O)
    s_oo = gmm.covariances[:, 1:, 1:]  # (H, O, O)
    # (5): activations from the time marginals, in the log domain for stability.
    log_w = np.log(gmm.priors) - 0.5 * ((t[:, None] - mu_t) ** 2 / s_tt + np.log(2 * np.pi * s_tt))
    w = np.exp(log_w - logsumexp(log_w, axis=1, keepdims=True))  # (K, H)
    # (6) and (7)
    mu_h = mu_o[None] + (s_ot / s_tt[:, None])[None] * (t[:, None, None] - mu_t[None, :, None])  # (K, H, O)
    sigma_h = s_oo - np.einsum("ho,hp->hop", s_ot, s_ot) / s_tt[:, None, None]  # (H, O, O)
    # (8)
    mean = np.einsum("kh,kho->ko", w, mu_h)
    second = np.einsum("kh,hop->kop", w, sigma_h) + np.einsum("kh,kho,khp->kop", w, mu_h, mu_h)
    cov = second - np.einsum("ko,kp->kop", mean, mean)
    return mean, 0.5 * (cov + cov.transpose(0, 2, 1))
