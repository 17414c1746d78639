"""Edge regimes of core.landscape: the optimum on every kind of grid edge, the sub-cell refinement
exact on a quadratic, clamped to one cell, and skipped where the fitted quadratic is not convex; the
cost and the saturation rule exactly at their thresholds; the valley with a negative optimum."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core import landscape as land

AXIS = land.log_grid(1.0, 16.0, 5)  # log step ln 2
CELL = np.log(2.0)


def embedded(block):
    """A 5 x 5 grid that is 5 everywhere but the 3 x 3 block around (2, 2)."""
    grid = np.full((5, 5), 5.0)
    grid[1:4, 1:4] = block
    return grid


def quadratic_vertex(block):
    """Independent least-squares fit of c0 + g.d + d^T H d / 2 to a 3 x 3 block in cell units."""
    du, dv = np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij")
    du, dv = du.ravel(), dv.ravel()
    design = np.stack([np.ones(9), du, dv, du**2 / 2, du * dv, dv**2 / 2], axis=1)
    c = np.linalg.lstsq(design, np.asarray(block).ravel(), rcond=None)[0]
    h = np.array([[c[3], c[4]], [c[4], c[5]]])
    return -np.linalg.solve(h, c[1:3]), np.linalg.eigvalsh(h)


@pytest.mark.parametrize("index", [(0, 0), (0, 2), (4, 2), (2, 0), (2, 4), (4, 4), (0, 4)])
def test_an_optimum_on_any_edge_or_corner_is_the_argmin_itself(index):
    grid = np.full((5, 5), 3.0) + np.add.outer(np.arange(5.0), np.arange(5.0)) * 0.01
    grid[index] = 0.5
    best = land.optimum(grid, AXIS, AXIS)
    assert best.index == index and best.cost == 0.5
    np.testing.assert_array_equal(best.point, [AXIS[index[0]], AXIS[index[1]]])
    np.testing.assert_allclose(best.refined, best.point, rtol=1e-15)


def test_the_refinement_is_exact_on_a_quadratic_in_the_log_coordinates():
    u, v = np.log(AXIS), np.log(AXIS)
    vertex = np.array([u[2] + 0.3 * CELL, v[2] - 0.4 * CELL])
    hess = np.array([[2.0, 0.5], [0.5, 1.0]])
    du, dv = np.meshgrid(u - vertex[0], v - vertex[1], indexing="ij")
    grid = 1.0 + 0.5 * (hess[0, 0] * du**2 + 2 * hess[0, 1] * du * dv + hess[1, 1] * dv**2)
    best = land.optimum(grid, AXIS, AXIS)
    assert best.index == (2, 2)
    np.testing.assert_allclose(np.log(best.refined), vertex, rtol=0, atol=1e-12)


def test_the_refinement_is_clamped_to_the_neighbouring_cell():
    block = [[0.8, 0.5, 2.0], [1.2, 0.0, 1.7], [1.6, 1.6, 0.4]]
    step, eig = quadratic_vertex(block)
    assert np.all(eig > 0) and step[0] < -1.0 and -1.0 < step[1] < 0.0  # the vertex lies beyond u[1]
    best = land.optimum(embedded(block), AXIS, AXIS)
    assert best.index == (2, 2)
    np.testing.assert_allclose(np.log(best.refined), np.log(AXIS[2]) + np.array([-1.0, step[1]]) * CELL, rtol=1e-13)


def test_no_refinement_where_the_fitted_quadratic_is_not_convex():
    block = [[1.9, 2.2, 1.7], [0.1, 0.0, 0.2], [2.6, 1.7, 1.0]]
    _, eig = quadratic_vertex(block)
    assert eig.min() <= 0
    best = land.optimum(embedded(block), AXIS, AXIS)
    assert best.index == (2, 2)
    np.testing.assert_allclose(best.refined, [AXIS[2], AXIS[2]], rtol=1e-15)


def test_the_cost_and_the_saturation_rule_exactly_at_their_thresholds():
    r, m, pen = 0.05, 0.01, 20.0
    # the penalty starts exactly at d_min = r + m and is linear in the shortfall below it
    c = land.cost(np.array([0.25, 0.25, 0.25]), np.array([r + m, 0.0, r]), safety=r, margin=m, penalty=pen)
    np.testing.assert_allclose(c, [0.25, 0.25 + pen * (r + m) / r, 0.25 + pen * m / r], rtol=1e-15)
    assert c[0] == 0.25
    # a collision with a perfect shape costs what a saturated rollout costs
    assert land.cost(0.0, 0.0, safety=r, margin=m, penalty=pen) == land.saturated_cost(safety=r, margin=m, penalty=pen)
    # one unit of xi per step exactly is not saturated (strict >), the next float is
    dt, tau = 0.5, 1.0  # (dt / tau)^2 = 1/4, exact
    assert not land.saturated(4.0, dt=dt, tau=tau)
    assert land.saturated(np.nextafter(4.0, 5.0), dt=dt, tau=tau)
    assert land.saturated(3.0, dt=dt, tau=tau, step=0.5) and not land.saturated(2.0, dt=dt, tau=tau, step=0.5)


def test_the_valley_with_a_negative_or_zero_optimum():
    a0, a1 = np.array([1.0, 2.0, 4.0]), np.array([1.0, 10.0])
    grid = np.array([[-1.0, -0.95], [-0.9, -0.85], [0.0, -0.91]])
    mask, e0, e1 = land.valley(grid, a0, a1, 0.10)
    # within 10 % of |c*| above c* = -1: c <= -0.9
    np.testing.assert_array_equal(mask, [[True, True], [True, False], [False, True]])
    assert e0 == (1.0, 4.0) and e1 == (1.0, 10.0)
    zero = np.array([[0.0, 1e-12], [0.0, 1.0]])
    mask, e0, e1 = land.valley(zero, a0[:2], a1, 0.10)
    np.testing.assert_array_equal(mask, [[True, False], [True, False]])
    assert e0 == (1.0, 2.0) and e1 == (1.0, 1.0)


def test_log_grid_and_evaluate_grid_edges():
    g = land.log_grid(0.5, 8.0, 5)
    np.testing.assert_allclose(g, [0.5, 1.0, 2.0, 4.0, 8.0], rtol=1e-15)
    np.testing.assert_allclose(land.log_grid(0.5, 8.0, 2), [0.5, 8.0], rtol=1e-15)  # the fewest points: both ends
    for bad in ((0.0, 1.0, 3), (2.0, 1.0, 3), (2.0, 2.0, 3), (1.0, 2.0, 1), (-1.0, 2.0, 3)):
        with pytest.raises(ValueError, match="need 0 < low < high"):
            land.log_grid(*bad)
    with pytest.raises(ValueError, match="batch must be >= 1"):
        land.evaluate_grid(lambda p: (p[:, 0],), g, g, batch=0)
    (one,) = land.evaluate_grid(lambda p: (p[:, 0] - p[:, 1],), g, g[:2], batch=1)
    np.testing.assert_array_equal(one, g[:, None] - g[None, :2])
    whole = land.evaluate_grid(lambda p: {"d": p[:, 0] - p[:, 1], "s": p[:, 0] + p[:, 1]}, g, g[:2], batch=100)  # one batch
    assert list(whole) == ["d", "s"]
    np.testing.assert_array_equal(whole["s"], g[:, None] + g[None, :2])
    np.testing.assert_allclose(land.regret(np.array([2.0, 3.0]), 2.0), [0.0, 0.5], rtol=1e-15)
