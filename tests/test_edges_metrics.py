"""Edge regimes of core.metrics: identical, collinear and reversed paths, constant and nearly
constant paths, the normalisation's closed form, the batch against the single distance (with
reflections in the best orthogonal map), and RMSE and min_distance on degenerate inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.metrics import min_distance, normalise, optimal_rotation, procrustes_distance, procrustes_distance_batch, rmse


def curve(k=40, d=2, seed=0):
    s = np.linspace(0.0, 1.0, k)
    x = np.stack([s, 0.3 * s**2 + 0.1 * np.sin(5 * s), 0.2 * s**3 - 0.05 * s], axis=1)[:, :d]
    return x + 0.01 * np.random.default_rng(seed).standard_normal(x.shape)


@pytest.mark.parametrize("d", [2, 3])
def test_identical_paths_are_at_distance_zero(d):
    x = curve(d=d) * 1e3 + 5e3  # large coordinates: the translation and scale must cancel exactly enough
    assert procrustes_distance(x, x) <= 1e-12 * np.sqrt(len(x))
    assert procrustes_distance_batch(x[None], x)[0] <= 1e-12 * np.sqrt(len(x))
    assert rmse(x, x) == 0.0


def test_the_normalised_curve_has_zero_mean_and_sum_of_squares_k():
    x = curve(k=25, d=3) * 7.0 - 3.0
    n = normalise(x)
    np.testing.assert_allclose(n.mean(axis=0), 0.0, atol=1e-15)
    assert np.sum(n**2) == pytest.approx(25.0, rel=1e-14)
    np.testing.assert_allclose(n, (x - x.mean(0)) / np.sqrt(np.sum((x - x.mean(0)) ** 2) / 25), rtol=1e-14)


def test_collinear_paths_in_closed_form():
    # both curves on one line: the best proper rotation is the identity or a half turn, so
    # d^2 = 2K - 2 |a . b| with a, b the normalised 1-D coordinates
    s = np.linspace(0.0, 1.0, 30)
    direction = np.array([0.6, 0.8])
    x1 = np.outer(s, direction)
    x2 = np.outer(s**2, direction) + np.array([3.0, -1.0])
    a = (s - s.mean()) / np.sqrt(np.mean((s - s.mean()) ** 2))
    b = (s**2 - (s**2).mean()) / np.sqrt(np.mean((s**2 - (s**2).mean()) ** 2))
    expected = np.sqrt(2 * 30 - 2 * abs(a @ b))
    assert procrustes_distance(x1, x2) == pytest.approx(expected, rel=1e-10)
    assert procrustes_distance_batch(x2[None], x1)[0] == pytest.approx(expected, rel=1e-10)
    # a path and its reversal on a line are a half turn apart: distance 0
    assert procrustes_distance(x1, x1[::-1]) <= 1e-7
    # in 3-D too
    x3 = np.c_[x1, np.zeros(30)]
    assert procrustes_distance(x3, np.c_[x2, np.zeros(30)]) == pytest.approx(expected, rel=1e-10)


def test_a_reversed_chiral_curve_is_far_and_its_rotation_is_proper():
    x = curve()
    y = x[::-1]
    w = optimal_rotation(normalise(x), normalise(y))
    assert np.linalg.det(w) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(w @ w.T, np.eye(2), atol=1e-12)
    d = procrustes_distance(x, y)
    assert 0.1 * np.sqrt(len(x)) < d <= 2 * np.sqrt(len(x))


@pytest.mark.parametrize("path", [np.full((6, 2), 3.0), np.zeros((6, 3)), np.full((6, 2), 1e6) + np.arange(6)[:, None] * 1e-7])
def test_a_constant_or_numerically_constant_path_has_no_shape(path):
    with pytest.raises(ValueError, match="collapsed to a point"):
        procrustes_distance(path, curve(k=6, d=path.shape[1]))
    with pytest.raises(ValueError, match="collapsed to a point"):
        procrustes_distance_batch(path[None], curve(k=6, d=path.shape[1]))
    with pytest.raises(ValueError, match="collapsed to a point"):
        procrustes_distance_batch(curve(k=6, d=path.shape[1])[None], path)
    # RMSE has no such restriction: a constant offset is its own distance
    assert rmse(path, path + np.r_[3.0, 4.0, 0.0][: path.shape[1]]) == pytest.approx(5.0, rel=1e-9)


def test_a_tiny_but_real_path_still_has_a_shape():
    x = curve() * 1e-9
    assert procrustes_distance(x, curve() * 2.0) <= 1e-6


@pytest.mark.parametrize("d", [2, 3])
def test_the_batch_equals_the_single_distance_including_reflections(d):
    rng = np.random.default_rng(7)
    ref = curve(d=d)
    mirror = ref * np.r_[-1.0, np.ones(d - 1)]
    curves = np.stack([ref, mirror, ref[::-1], curve(d=d, seed=3) * 4 + 1, rng.standard_normal(ref.shape)])
    batch = procrustes_distance_batch(curves, ref)
    single = np.array([procrustes_distance(ref, c) for c in curves])
    np.testing.assert_allclose(batch, single, rtol=1e-12, atol=1e-12)
    assert batch[0] <= 1e-12 and batch[1] > 0.5  # a mirror image needs a reflection: far
    with pytest.raises(ValueError, match="need curves of shape"):
        procrustes_distance_batch(curves[:, :-1], ref)
    with pytest.raises(ValueError, match="non-finite"):
        procrustes_distance_batch(np.where(np.arange(len(ref))[None, :, None] == 3, np.nan, curves), ref)


def test_rmse_of_single_points_and_in_3d():
    assert rmse(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])) == 5.0
    a = np.zeros((2, 3))
    b = np.array([[1.0, 2.0, 2.0], [0.0, 0.0, 0.0]])  # distances 3 and 0
    assert rmse(a, b) == pytest.approx(np.sqrt(4.5), rel=1e-15)
    with pytest.raises(ValueError, match="at least 1 points"):
        rmse(np.zeros((0, 2)), np.zeros((0, 2)))


def test_min_distance_takes_the_first_of_equal_closest_samples():
    c = np.array([[0.0, 2.0], [1.0, 0.0], [-1.0, 0.0], [0.0, -3.0]])
    assert min_distance(c, np.zeros(2)) == (1.0, 1)
    assert min_distance(c, np.array([0.0, 2.0])) == (0.0, 0)
