"""Procrustes distance (Algorithm 1) and RMSE."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.linalg import orthogonal_procrustes
from scipy.spatial import procrustes as scipy_procrustes
from scipy.spatial.transform import Rotation

from pipeline.core.metrics import procrustes_distance, rmse


def curve(k: int = 50, d: int = 2, seed: int = 0) -> np.ndarray:
    """A smooth, chiral test curve: a spiral arc with a sideways hook, shape (k, d)."""
    s = np.linspace(0.0, 1.0, k)
    x = np.stack([s, 0.3 * s**2 + 0.1 * np.sin(5 * s), 0.2 * s**3 - 0.05 * s], axis=1)[:, :d]
    return x + 0.01 * np.random.default_rng(seed).standard_normal(x.shape)


def rotation(d: int, seed: int) -> np.ndarray:
    if d == 2:
        a = np.random.default_rng(seed).uniform(-np.pi, np.pi)
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return Rotation.random(random_state=seed).as_matrix()


@settings(max_examples=60, deadline=None)
@given(
    d=st.sampled_from([2, 3]),
    seed=st.integers(0, 10_000),
    scale=st.floats(1e-3, 1e3),
    shift=st.floats(-100, 100),
)
def test_zero_for_a_rotated_scaled_translated_copy(d, seed, scale, shift):
    x = curve(d=d, seed=seed)
    y = scale * x @ rotation(d, seed).T + shift
    assert procrustes_distance(x, y) == pytest.approx(0.0, abs=1e-6)
    assert procrustes_distance(y, x) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("d", [2, 3])
def test_a_mirror_image_is_clearly_different(d):
    x = curve(d=d)
    mirrored = x * np.r_[-1.0, np.ones(d - 1)]
    dist = procrustes_distance(x, mirrored)
    # Normalised curves have sum |x_k|^2 = K; a mirror of a chiral curve stays far from it.
    assert dist > 0.1 * np.sqrt(x.shape[0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), d=st.sampled_from([2, 3]))
def test_agrees_with_scipy_when_the_best_orthogonal_map_is_a_rotation(seed, d):
    rng = np.random.default_rng(seed)
    x = curve(d=d, seed=seed)
    y = x @ rotation(d, seed + 1).T + 0.02 * rng.standard_normal(x.shape)
    centred = [c - c.mean(axis=0) for c in (x, y)]
    best, _ = orthogonal_procrustes(centred[1], centred[0])
    assume(np.linalg.det(best) > 0)  # otherwise scipy's reflection beats every rotation
    # scipy normalises to unit Frobenius norm and also fits the best scale, so its disparity is
    # 1 - s^2 with s the sum of singular values; Algorithm 1 fixes both scales, d^2 = 2 K (1 - s).
    _, _, disparity = scipy_procrustes(x, y)
    expected = 2.0 * x.shape[0] * (1.0 - np.sqrt(1.0 - disparity))
    assert procrustes_distance(x, y) ** 2 == pytest.approx(expected, rel=1e-7, abs=1e-10)


def test_agrees_with_a_brute_force_search_over_planar_rotations():
    x = curve(d=2)
    y = x[:, ::-1] + 0.02 * np.random.default_rng(5).standard_normal(x.shape)  # needs a reflection

    def normalise(c):
        c = c - c.mean(axis=0)
        return c / np.sqrt(np.sum(c**2) / c.shape[0])

    a, b = normalise(x), normalise(y)
    angles = np.linspace(-np.pi, np.pi, 200_001)
    cos, sin = np.cos(angles), np.sin(angles)
    # |a - R b|^2 summed over samples, for every angle at once.
    rot_x = cos[:, None] * b[:, 0] - sin[:, None] * b[:, 1]
    rot_y = sin[:, None] * b[:, 0] + cos[:, None] * b[:, 1]
    brute = np.sqrt(np.min(np.sum((a[:, 0] - rot_x) ** 2 + (a[:, 1] - rot_y) ** 2, axis=1)))
    assert procrustes_distance(x, y) == pytest.approx(brute, rel=1e-6)


def test_rmse_by_hand():
    a = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    b = np.array([[0.0, 1.0], [1.0, 0.0], [3.0, 4.0]])
    # pointwise distances 1, 0 and 5
    assert rmse(a, b) == pytest.approx(np.sqrt(26.0 / 3.0))
    assert rmse(a, a) == 0.0


@pytest.mark.parametrize(
    ("a", "b", "message"),
    [
        (np.zeros((5, 2)), np.zeros((6, 2)), "different shapes"),
        (curve(k=2), curve(k=2), "at least 3 points"),
        (np.r_[curve(k=4), [[np.nan, 0.0]]], curve(k=5), "non-finite value at sample 4"),
        (np.ones((5, 2)), curve(k=5), "collapsed to a point"),
        (np.zeros((5, 4)), np.zeros((5, 4)), "d = 2 or 3"),
    ],
)
def test_curves_that_cannot_be_compared_are_refused(a, b, message):
    with pytest.raises(ValueError, match=message):
        procrustes_distance(a, b)
