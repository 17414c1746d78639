"""DMP of eq. (23) and the constrained DMP in tanh space (21)-(22)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.core import dmp
from pipeline.core.fields import fajen


def demonstration(n: int = 201, duration: float = 1.0):
    t = np.linspace(0.0, duration, n)
    s = t / duration
    m = s**3 * (10 - 15 * s + 6 * s**2)
    return t, np.stack([m, 0.2 * np.sin(np.pi * m), 0.5 - 0.3 * m], axis=1)


def test_a_fitted_dmp_reproduces_its_demonstration_and_reaches_the_goal():
    t, y = demonstration()
    model = dmp.fit(t, y, n_basis=30, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-8)
    out = dmp.rollout(model, dt=t[1] - t[0], n_steps=t.shape[0] - 1)
    np.testing.assert_allclose(out.q[0], y, atol=5e-3)
    np.testing.assert_allclose(out.q[0, -1], y[-1], atol=5e-3)


def test_a_smaller_step_converges_to_the_same_motion():
    t, y = demonstration()
    model = dmp.fit(t, y, n_basis=30, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-8)
    coarse = dmp.rollout(model, dt=5e-3, n_steps=200)
    fine = dmp.rollout(model, dt=5e-4, n_steps=2000)
    np.testing.assert_allclose(coarse.q[0], fine.q[0, ::10], atol=2e-3)


def test_the_tanh_transform_round_trips_and_its_derivative_matches_finite_differences():
    bounds = dmp.TanhBounds(np.array([-1.0, 0.0]), np.array([2.0, 0.5]))
    q = np.array([[0.3, 0.1], [1.9, 0.49], [-0.99, 0.01]])
    np.testing.assert_allclose(bounds.to_bounded(bounds.to_free(q)), q, rtol=1e-12)
    xi = bounds.to_free(q)
    h = 1e-6
    numeric = (bounds.to_bounded(xi + h) - bounds.to_bounded(xi - h)) / (2 * h)
    np.testing.assert_allclose(bounds.derivative(xi), numeric, rtol=1e-6)
    with pytest.raises(ValueError, match="on or beyond"):
        bounds.to_free(np.array([[2.0, 0.1]]))
    with pytest.raises(ValueError, match="lower < upper"):
        dmp.TanhBounds(np.array([1.0]), np.array([0.0]))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    gamma=st.sampled_from([1e3, 1e6]),
    width=st.floats(0.05, 3.0),
    weight_scale=st.floats(0.0, 1e4),
)
def test_a_cdmp_never_leaves_its_bounds_however_strong_the_coupling(seed, gamma, width, weight_scale):
    rng = np.random.default_rng(seed)
    lower = rng.uniform(-2, 0, size=3)
    bounds = dmp.TanhBounds(lower, lower + width)
    t, y = demonstration(101)
    q = bounds.lower + (0.05 + 0.9 * (y - y.min(0)) / np.ptp(y, axis=0)) * width
    model = dmp.fit(t, bounds.to_free(q), n_basis=15, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-6)
    model = dmp.Dmp(**{**model.__dict__, "weights": model.weights + weight_scale * rng.standard_normal(model.weights.shape)})
    obstacle = q[50] + 1e-4  # right on the path
    out = dmp.rollout(
        model,
        dt=0.01,
        n_steps=150,
        bounds=bounds,
        coupling=lambda _t, x, xd: fajen(x, xd, obstacle, gamma, 1.0),
    )
    assert np.all(np.isfinite(out.q)) and np.all(np.isfinite(out.xi))
    assert np.all(out.q >= bounds.lower) and np.all(out.q <= bounds.upper)


def test_the_enormous_coupling_really_acts():
    # Guard for the test above: gamma = 1e6 must move the path, or the bound check proves nothing.
    bounds = dmp.TanhBounds(np.full(3, -1.0), np.full(3, 1.5))
    t, y = demonstration(101)
    model = dmp.fit(t, bounds.to_free(y), n_basis=15, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-6)
    free = dmp.rollout(model, dt=0.01, n_steps=100, bounds=bounds)
    obstacle = y[40] + np.array([0.0, 0.02, 0.0])
    pushed = dmp.rollout(
        model, dt=0.01, n_steps=100, bounds=bounds, coupling=lambda _t, x, xd: fajen(x, xd, obstacle, 1e6, 1.0)
    )
    assert np.max(np.abs(pushed.q - free.q)) > 0.3
    assert np.any(np.isclose(pushed.q, bounds.upper, atol=1e-3) | np.isclose(pushed.q, bounds.lower, atol=1e-3))


def test_divergence_is_reported_with_its_step():
    t, y = demonstration(101)
    model = dmp.fit(t, y, n_basis=15, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-6)
    box = (y.min(0) - 0.1, y.max(0) + 0.1)
    with pytest.raises(dmp.DivergenceError) as err:
        dmp.rollout(model, dt=0.01, n_steps=100, box=box, coupling=lambda _t, x, xd: np.full_like(x, 1e4))
    assert err.value.step > 0 and "bounding box" in err.value.reason
    with pytest.raises(dmp.DivergenceError, match="not finite"):
        dmp.rollout(model, dt=0.01, n_steps=100, coupling=lambda _t, x, xd: np.full_like(x, np.inf))
