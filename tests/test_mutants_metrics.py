"""The batched Procrustes distance is the scalar one, curve by curve: for the smallest curves
it accepts (3 points) and for curves of very different sizes in one batch, since the distance is
scale-invariant (the mutation campaign's survivors in pipeline/core/metrics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.metrics import procrustes_distance, procrustes_distance_batch


def test_three_point_curves_are_compared_as_the_scalar_distance_compares_them():
    rng = np.random.default_rng(0)
    reference = rng.standard_normal((3, 3))
    curves = rng.standard_normal((4, 3, 3))
    np.testing.assert_allclose(procrustes_distance_batch(curves, reference),
                               [procrustes_distance(c, reference) for c in curves], rtol=1e-12, atol=1e-14)


def test_curves_of_very_different_sizes_in_one_batch_each_get_their_scale_free_distance():
    # A 1000 km and a 1 micrometre copy of the same shape: each is as far from the reference as
    # the shape itself, and neither is taken for a collapsed point because of the other.
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 30)
    reference = np.stack([t, np.sin(3 * t), 0.2 * t**2], axis=1)
    shape = reference + 0.05 * rng.standard_normal(reference.shape)
    curves = np.stack([1e6 * shape, 1e-6 * shape + 0.3, shape])
    expected = procrustes_distance(shape, reference)
    np.testing.assert_allclose(procrustes_distance_batch(curves, reference), expected, rtol=1e-7)


def test_a_curve_collapsed_to_a_point_is_still_refused():
    reference = np.random.default_rng(2).standard_normal((10, 2))
    with pytest.raises(ValueError, match="collapsed"):
        procrustes_distance_batch(np.stack([reference, np.full((10, 2), 0.7)]), reference)
