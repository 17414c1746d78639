"""EM for GMMs (1)-(3) and GMR with the unimodal approximation (4)-(8)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from pipeline.core.gmm import CollapseError, Gmm, fit_gmm, gmr, log_gaussian


def random_spd(rng, d):
    a = rng.standard_normal((d, d))
    return a @ a.T + d * np.eye(d) * 0.1


def random_gmm(rng, h, d):
    priors = rng.dirichlet(np.ones(h))
    means = rng.standard_normal((h, d)) * 2
    covs = np.stack([random_spd(rng, d) for _ in range(h)])
    return Gmm(priors, means, covs, np.zeros(1), True)


def test_log_gaussian_matches_scipy():
    rng = np.random.default_rng(0)
    g = random_gmm(rng, 3, 4)
    x = rng.standard_normal((20, 4))
    expected = np.stack([multivariate_normal(m, c).logpdf(x) for m, c in zip(g.means, g.covariances)], axis=1)
    np.testing.assert_allclose(log_gaussian(x, g.means, g.covariances), expected, rtol=1e-10)


def test_gmr_with_one_component_is_the_gaussian_conditioned_by_hand():
    rng = np.random.default_rng(1)
    g = random_gmm(rng, 1, 4)
    mu, sigma = g.means[0], g.covariances[0]
    t = np.array([-1.0, 0.3, 2.5])
    mean, cov = gmr(g, t)
    for k, tk in enumerate(t):
        # x_o | t ~ N(mu_o + S_ot S_tt^-1 (t - mu_t), S_oo - S_ot S_tt^-1 S_to)
        gain = sigma[1:, :1] / sigma[0, 0]
        np.testing.assert_allclose(mean[k], mu[1:] + gain[:, 0] * (tk - mu[0]), rtol=1e-12)
        np.testing.assert_allclose(cov[k], sigma[1:, 1:] - gain @ sigma[:1, 1:], rtol=1e-10, atol=1e-12)


def test_gmr_moments_equal_those_of_the_conditional_density_integrated_numerically():
    rng = np.random.default_rng(2)
    g = random_gmm(rng, 4, 2)  # [t, y]
    y = np.linspace(-40, 40, 400_001)
    for tk in (-1.5, 0.0, 0.7, 3.0):
        mean, cov = gmr(g, np.array([tk]))
        joint = sum(p * multivariate_normal(m, c).pdf(np.c_[np.full_like(y, tk), y]) for p, m, c in zip(g.priors, g.means, g.covariances))
        density = joint / np.trapezoid(joint, y)
        m1 = np.trapezoid(y * density, y)
        m2 = np.trapezoid((y - m1) ** 2 * density, y)
        assert mean[0, 0] == pytest.approx(m1, rel=1e-6, abs=1e-8)
        assert cov[0, 0, 0] == pytest.approx(m2, rel=1e-6)


def test_em_recovers_a_known_mixture_and_never_lowers_the_likelihood():
    rng = np.random.default_rng(3)
    truth = Gmm(
        np.array([0.3, 0.7]),
        np.array([[0.0, 0.0], [5.0, 3.0]]),
        np.stack([np.eye(2) * 0.5, np.array([[1.0, 0.4], [0.4, 0.6]])]),
        np.zeros(1),
        True,
    )
    counts = rng.multinomial(4000, truth.priors)
    x = np.concatenate([rng.multivariate_normal(m, c, n) for m, c, n in zip(truth.means, truth.covariances, counts)])
    g = fit_gmm(x, 2, rng=np.random.default_rng(0), tol=1e-10)
    order = np.argsort(g.means[:, 0])
    np.testing.assert_allclose(g.priors[order], truth.priors, atol=0.03)
    np.testing.assert_allclose(g.means[order], truth.means, atol=0.1)
    np.testing.assert_allclose(g.covariances[order], truth.covariances, atol=0.12)
    assert np.all(np.diff(g.log_likelihood) >= -1e-9) and g.converged


def test_em_is_deterministic_for_a_seed():
    x = np.random.default_rng(4).standard_normal((300, 3))
    a = fit_gmm(x, 3, rng=np.random.default_rng(7))
    b = fit_gmm(x, 3, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a.means, b.means)


def test_degenerate_inputs_are_clear_errors():
    rng = np.random.default_rng(5)
    with pytest.raises(ValueError, match="need more samples than dimensions"):
        fit_gmm(rng.standard_normal((4, 5)), 1, rng=rng)
    with pytest.raises(ValueError, match="too few for 5 components"):
        fit_gmm(rng.standard_normal((12, 2)), 5, rng=rng)
    # Two far-away samples attract a component that no 2-D Gaussian can rest on.
    x = np.r_[rng.standard_normal((200, 2)), [[50.0, 50.0], [50.01, 50.0]]]
    with pytest.raises(CollapseError, match="collapsed onto fewer than 3 samples three times"):
        fit_gmm(x, 2, rng=np.random.default_rng(0))
