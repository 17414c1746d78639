"""GMM fitting: the seeding finds every well-separated cluster, EM runs to the optimum under the
default stopping rule and non-convergence is reported (the mutation campaign's survivors in
pipeline/core/gmm.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.gmm import fit_gmm

# Six clusters on a 3 x 2 grid, 40 samples each; the axes' scales differ by 100 (as time in s
# and joint angles in rad do), so the seeding must work on standardised data.
CENTRES = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [0.0, 0.1], [10.0, 0.1], [20.0, 0.1]])
SPREAD = np.array([0.3, 0.003])


def clusters(seed: int, per: int = 40) -> np.ndarray:
    rng = np.random.default_rng(1000 + seed)
    return np.concatenate([c + SPREAD * rng.standard_normal((per, 2)) for c in CENTRES])


@pytest.mark.parametrize("seed", range(12))
def test_kmeans_seeding_puts_one_component_on_each_well_separated_cluster(seed):
    # Clusters 30 to 100 standard deviations apart: a fit that leaves one empty and splits another
    # is a local optimum EM cannot leave, and GMR through it would average two movements.
    x = clusters(seed)
    gmm = fit_gmm(x, 6, rng=np.random.default_rng(seed))
    scaled = (gmm.means[:, None, :] - CENTRES[None]) / SPREAD  # (H, cluster, D), in std units
    nearest = np.argmin(np.linalg.norm(scaled, axis=-1), axis=1)
    assert sorted(nearest) == list(range(6)), f"components per cluster: {np.bincount(nearest, minlength=6)}"
    assert np.all(np.min(np.linalg.norm(scaled, axis=-1), axis=1) < 1.0)  # sampling error of a 40-sample mean: ~0.16 std
    np.testing.assert_allclose(gmm.priors, 1 / 6, atol=1e-3)


def test_the_default_stopping_rule_reaches_the_likelihood_optimum():
    # EM with the default tolerance must end where EM run to a standstill ends: the fit the
    # pipeline uses is the maximum-likelihood one, not an early iterate. Two overlapping
    # clusters make EM take many iterations.
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.standard_normal((150, 2)), rng.standard_normal((150, 2)) * [1.5, 0.7] + [1.2, 0.4]])
    default = fit_gmm(x, 2, rng=np.random.default_rng(0))
    long = fit_gmm(x, 2, rng=np.random.default_rng(0), tol=-np.inf, max_iter=3000)
    assert default.converged
    assert len(default.log_likelihood) > 5  # this data does need EM to iterate
    assert default.log_likelihood[-1] == pytest.approx(long.log_likelihood[-1], abs=1e-5)
    order = np.argsort(default.means[:, 0]), np.argsort(long.means[:, 0])
    np.testing.assert_allclose(default.means[order[0]], long.means[order[1]], atol=0.02)


def test_a_fit_cut_off_by_the_iteration_cap_says_it_did_not_converge():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.standard_normal((150, 2)), rng.standard_normal((150, 2)) * [1.5, 0.7] + [1.2, 0.4]])
    cut = fit_gmm(x, 2, rng=np.random.default_rng(0), max_iter=2)
    assert len(cut.log_likelihood) == 2
    assert not cut.converged
