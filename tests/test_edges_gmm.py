"""Edge regimes of core.gmm: ill-conditioned data (an exactly constant dimension, an exactly
degenerate direction) where the covariance floor keeps EM alive, one component in closed form,
the reported likelihood against an independent density, time-slice initialisation, and GMR far
from every component."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from pipeline.core.gmm import Gmm, _initial_responsibilities, fit_gmm, gmr


def two_blobs(n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = np.r_[rng.normal([0.0, 0.0], [0.5, 0.3], (n // 2, 2)), rng.normal([4.0, 2.0], [0.4, 0.6], (n - n // 2, 2))]
    return x


def mixture_mean_loglik(g: Gmm, x):
    dens = sum(p * multivariate_normal(m, c).pdf(x) for p, m, c in zip(g.priors, g.means, g.covariances))
    return float(np.mean(np.log(dens)))


def test_a_constant_dimension_is_kept_alive_by_the_floor_and_nothing_else():
    x = two_blobs()
    x = np.c_[x, np.zeros(len(x))]  # exactly constant: its variance is 0, its floor reg_covar * 1
    g = fit_gmm(x, 2, rng=np.random.default_rng(1), reg_covar=1e-6)
    assert np.all(np.isfinite(g.log_likelihood)) and g.converged
    # the floor is the whole variance of that dimension, and it is decoupled from the others
    np.testing.assert_array_equal(g.covariances[:, 2, 2], 1e-6)
    np.testing.assert_array_equal(g.covariances[:, 2, :2], 0.0)
    np.testing.assert_array_equal(g.means[:, 2], 0.0)
    assert np.all(np.linalg.eigvalsh(g.covariances) > 0)
    # the reported likelihood is that of the returned mixture, which carries the floor's
    # -0.5 log(2 pi 1e-6) per sample in the constant dimension
    assert g.log_likelihood[-1] == pytest.approx(mixture_mean_loglik(g, x), rel=1e-10)
    planar = fit_gmm(x[:, :2], 2, rng=np.random.default_rng(1), reg_covar=1e-6)
    assert g.log_likelihood[-1] - planar.log_likelihood[-1] == pytest.approx(-0.5 * np.log(2 * np.pi * 1e-6), rel=1e-6)
    # without the floor the constant dimension has a singular covariance: EM cannot even start
    with pytest.raises(np.linalg.LinAlgError):
        fit_gmm(x, 2, rng=np.random.default_rng(1), reg_covar=0.0)


def test_an_exactly_degenerate_direction_gets_exactly_the_floor():
    # y = 2 x exactly: along u = (2, -1)/sqrt 5 the data have no spread, so u^T Sigma_h u is the
    # floor's (4 r0 + r1) / 5 with r = reg_covar * var, in every component
    rng = np.random.default_rng(2)
    t = np.r_[rng.normal(0.0, 1.0, 200), rng.normal(6.0, 0.5, 200)]
    x = np.c_[t, 2.0 * t, rng.normal(0.0, 1.0, 400)]
    reg = 1e-5
    g = fit_gmm(x, 2, rng=np.random.default_rng(0), reg_covar=reg)
    r = reg * x.var(axis=0)
    u = np.array([2.0, -1.0, 0.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(np.einsum("i,hij,j->h", u, g.covariances, u), (4 * r[0] + r[1]) / 5, rtol=1e-8)
    # floor respected in every direction: Sigma_h - diag(r) is positive semi-definite
    lowest = np.linalg.eigvalsh(g.covariances - np.diag(r)).min(axis=1)
    assert np.all(lowest >= -1e-12 * np.abs(g.covariances).max())
    assert np.all(np.linalg.eigvalsh(g.covariances) > 0)
    assert np.all(np.isfinite(g.log_likelihood)) and np.all(np.diff(g.log_likelihood) >= -1e-9)
    assert g.log_likelihood[-1] == pytest.approx(mixture_mean_loglik(g, x), rel=1e-10)


def test_one_component_is_the_sample_mean_and_biased_covariance_plus_the_floor():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((250, 3)) @ np.array([[1.0, 0.3, 0.0], [0.0, 0.5, 0.2], [0.0, 0.0, 2.0]])
    g = fit_gmm(x, 1, rng=np.random.default_rng(0), reg_covar=1e-3)
    np.testing.assert_array_equal(g.priors, [1.0])
    np.testing.assert_allclose(g.means[0], x.mean(axis=0), rtol=1e-13, atol=1e-15)
    expected = np.cov(x.T, bias=True) + np.diag(1e-3 * x.var(axis=0))
    np.testing.assert_allclose(g.covariances[0], expected, rtol=1e-12, atol=1e-15)
    # the first M-step is already the optimum: the second iteration changes nothing and stops EM
    assert g.converged and len(g.log_likelihood) == 2
    assert g.log_likelihood[-1] == pytest.approx(multivariate_normal(x.mean(0), expected).logpdf(x).mean(), rel=1e-12)


def test_far_apart_blobs_give_each_blobs_own_moments_exactly():
    # 1000 standard deviations apart the responsibilities are exactly 0 and 1 in floating point,
    # so EM's fixed point is each blob's sample mean, biased covariance plus the floor, and share
    rng = np.random.default_rng(4)
    blobs = [rng.normal([0.0, 0.0], [1.0, 0.5], (120, 2)), rng.normal([1000.0, -500.0], [0.3, 2.0], (80, 2))]
    x = np.concatenate(blobs)
    reg = 1e-6 * x.var(axis=0)
    g = fit_gmm(x, 2, rng=np.random.default_rng(0))
    order = np.argsort(g.means[:, 0])
    np.testing.assert_allclose(g.priors[order], [0.6, 0.4], rtol=1e-14)
    for h, blob in zip(order, blobs):
        np.testing.assert_allclose(g.means[h], blob.mean(axis=0), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(g.covariances[h], np.cov(blob.T, bias=True) + np.diag(reg), rtol=1e-10, atol=1e-12)
    assert g.converged


def test_time_initialisation_slices_time_into_equal_quantiles():
    t = np.linspace(0.0, 1.0, 12)
    x = np.c_[t, np.sin(t)]
    resp = _initial_responsibilities(x, 3, "time", np.random.default_rng(0))
    np.testing.assert_array_equal(resp.sum(axis=0), [4, 4, 4])
    np.testing.assert_array_equal(np.argmax(resp, axis=1), np.repeat([0, 1, 2], 4))
    np.testing.assert_array_equal(resp.sum(axis=1), 1.0)


def test_gmr_far_from_every_component_is_the_dominant_components_conditional():
    # equal time variances: far to the right the component with the larger time mean dominates
    # with weight 1 - exp(-huge); its conditional mean and covariance are then the answer, finite
    means = np.array([[0.0, 1.0], [2.0, -3.0]])
    covs = np.array([[[1.0, 0.5], [0.5, 2.0]], [[1.0, -0.2], [-0.2, 0.5]]])
    g = Gmm(np.array([0.9, 0.1]), means, covs, np.zeros(1), True)
    t = np.array([500.0, -500.0])
    mean, cov = gmr(g, t)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))
    np.testing.assert_allclose(mean[0, 0], -3.0 - 0.2 * (500.0 - 2.0), rtol=1e-14)
    # (8) forms the variance as E[x^2] - E[x]^2: its precision is eps mean^2
    atol = 4 * np.finfo(float).eps * mean[:, 0] ** 2
    np.testing.assert_allclose(cov[0, 0, 0], 0.5 - 0.04, rtol=0, atol=atol[0])
    np.testing.assert_allclose(mean[1, 0], 1.0 + 0.5 * (-500.0), rtol=1e-14)
    np.testing.assert_allclose(cov[1, 0, 0], 2.0 - 0.25, rtol=0, atol=atol[1])


def test_gmr_midway_between_equal_components_weighs_them_by_their_priors():
    # equal time variances, time means -1 and 1: at t = 0 both time densities are equal, so the
    # activations (5) are the priors and the mean is the prior-weighted conditional means
    means = np.array([[-1.0, 2.0], [1.0, -4.0]])
    covs = np.array([[[0.5, 0.2], [0.2, 1.0]], [[0.5, -0.1], [-0.1, 0.3]]])
    g = Gmm(np.array([0.7, 0.3]), means, covs, np.zeros(1), True)
    mean, cov = gmr(g, np.array([0.0]))
    mu = np.array([2.0 + 0.4 * 1.0, -4.0 - 0.2 * -1.0])  # mu_o + S_ot / S_tt (t - mu_t)
    var = np.array([1.0 - 0.04 / 0.5, 0.3 - 0.01 / 0.5])
    np.testing.assert_allclose(mean[0, 0], 0.7 * mu[0] + 0.3 * mu[1], rtol=1e-14)
    expected = 0.7 * var[0] + 0.3 * var[1] + 0.7 * 0.3 * (mu[0] - mu[1]) ** 2  # law of total variance
    np.testing.assert_allclose(cov[0, 0, 0], expected, rtol=1e-13)
