"""The joint-limit map (21)-(22) on asymmetric limits, as real arms have, and its refusal of
limits it cannot represent; a divergence says when it happened (the mutation campaign's
survivors in pipeline/core/dmp.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import dmp

from tests.test_dmp import demonstration

# iCub-like limits, rad: none is symmetric about 0, so q_o = (q_min + q_max) / 2 is not 0
LOWER = np.array([-1.658, 0.0, -0.646, 0.0959])
UPPER = np.array([0.0872, 2.80649, 1.745, 1.8500])


def test_the_map_is_centred_on_the_middle_of_asymmetric_limits_and_spans_exactly_them():
    bounds = dmp.TanhBounds(LOWER, UPPER)
    middle = 0.5 * (LOWER + UPPER)
    np.testing.assert_allclose(bounds.to_bounded(np.zeros(4)), middle, rtol=0, atol=1e-15)
    np.testing.assert_allclose(bounds.to_free(middle), 0.0, atol=1e-15)
    # xi -> +-inf reaches the limits (to the last ulp), never beyond them
    high, low = bounds.to_bounded(np.full(4, 40.0)), bounds.to_bounded(np.full(4, -40.0))
    assert np.all(high <= UPPER) and np.all(low >= LOWER)
    np.testing.assert_allclose(high, UPPER, rtol=0, atol=1e-12)
    np.testing.assert_allclose(low, LOWER, rtol=0, atol=1e-12)
    # (22) inverts (21) across the box
    q = LOWER + (UPPER - LOWER) * np.array([0.01, 0.3, 0.77, 0.995])
    np.testing.assert_allclose(bounds.to_bounded(bounds.to_free(q)), q, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "lower, upper",
    [
        ([0.0, 0.0], [1.0, 1.0, 1.0]),  # limits for different joint counts
        ([[0.0, 0.0]], [[1.0, 1.0]]),  # not vectors
        ([-np.inf, 0.0], [1.0, 1.0]),  # an unlimited joint has no tanh map
        ([0.0, 0.0], [1.0, np.inf]),
        ([0.0, 1.0], [1.0, 1.0]),  # a locked joint: q_e = 0, (22) divides by it
    ],
    ids=["lengths", "matrix", "inf-lower", "inf-upper", "locked"],
)
def test_limits_the_map_cannot_represent_are_refused(lower, upper):
    with pytest.raises(ValueError, match="bounds"):
        dmp.TanhBounds(np.asarray(lower), np.asarray(upper))


def test_a_divergence_reports_the_time_at_its_step():
    t, y = demonstration(101)
    model = dmp.fit(t, y, n_basis=15, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-6)
    box = (y.min(0) - 0.1, y.max(0) + 0.1)
    with pytest.raises(dmp.DivergenceError) as err:
        dmp.rollout(model, dt=0.01, n_steps=100, box=box, coupling=lambda _t, x, xd: np.full_like(x, 1e4))
    assert err.value.step > 0
    assert err.value.time == pytest.approx(0.01 * err.value.step, abs=1e-12)
