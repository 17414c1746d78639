"""core.landscape: the learn-hyper cost, the saturation rule, and the grid's optimum and valley."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from pipeline.core import landscape as land


def smooth_cost(points: np.ndarray) -> tuple[np.ndarray]:
    """A smooth, anisotropic, correlated bowl in (log gamma, log beta) with its minimum at
    (gamma, beta) = (2000, 1.8): a valley tilted like the arm's."""
    u = np.log(points[:, 0]) - np.log(2000.0)
    v = np.log(points[:, 1]) - np.log(1.8)
    return (1.0 + 0.3 * u**2 + 2.0 * v**2 - 1.2 * u * v + 0.05 * u**4,)


def test_the_grid_optimum_agrees_with_a_direct_minimisation_within_a_grid_cell():
    gamma, beta = land.log_grid(300.0, 30000.0, 40), land.log_grid(0.5, 10.0, 40)
    calls = []

    def counted(points):
        calls.append(len(points))
        return smooth_cost(points)

    (grid,) = land.evaluate_grid(counted, gamma, beta, batch=300)
    assert grid.shape == (40, 40) and max(calls) <= 300 and sum(calls) == 1600
    best = land.optimum(grid, gamma, beta)
    direct = minimize(lambda a: smooth_cost(np.exp(a)[None])[0][0], x0=np.log([500.0, 5.0]), method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 5000})
    assert direct.success
    cell = np.array([np.diff(np.log(gamma))[0], np.diff(np.log(beta))[0]])
    # the argmin lies within one grid cell of the true minimum, and the refinement closer still
    error = np.abs(np.log(best.point) - direct.x)
    assert np.all(error <= cell), (best.point, np.exp(direct.x))
    assert np.all(np.abs(np.log(best.refined) - direct.x) <= error + 1e-12)
    assert best.cost >= direct.fun - 1e-12
    assert grid[best.index] == best.cost == grid.min()


def test_evaluate_grid_indexes_the_first_axis_by_row():
    a0, a1 = np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0])
    s, p = land.evaluate_grid(lambda pts: (pts[:, 0] + pts[:, 1], pts[:, 0] * pts[:, 1]), a0, a1, batch=4)
    np.testing.assert_array_equal(s, a0[:, None] + a1[None, :])
    np.testing.assert_array_equal(p, a0[:, None] * a1[None, :])


def test_the_valley_is_the_set_within_the_share_and_its_extent_is_that_of_its_cells():
    a0, a1 = np.array([1.0, 2.0, 4.0, 8.0]), np.array([0.5, 1.0, 2.0])
    grid = np.array([[5.0, 1.2, 3.0], [1.05, 1.0, 1.11], [2.0, 1.09, 9.0], [4.0, 4.0, 4.0]])
    mask, e0, e1 = land.valley(grid, a0, a1, 0.10)
    assert mask.sum() == 3 and mask[1, 0] and mask[1, 1] and mask[2, 1]
    assert e0 == (2.0, 4.0) and e1 == (0.5, 1.0)


def test_an_optimum_on_the_edge_is_not_refined_beyond_it():
    a = land.log_grid(1.0, 100.0, 9)
    grid = np.add.outer(np.log(a), np.zeros(9)) + np.add.outer(np.zeros(9), (np.log(a) - 2.0) ** 2)
    best = land.optimum(grid, a, a)
    assert best.index[0] == 0 and best.refined[0] == a[0]


def test_the_cost_starts_at_radius_plus_margin_and_rescoring_recovers_it():
    d = np.array([0.02, 0.05, 0.055, 0.06, 0.08])
    procrustes = np.full(5, 0.5)
    c = land.cost(procrustes, d, safety=0.05, margin=0.01, penalty=20.0)
    np.testing.assert_allclose(c, 0.5 + 20.0 * np.array([0.8, 0.2, 0.1, 0.0, 0.0]))
    no_margin = land.cost(procrustes, d, safety=0.05, margin=0.0, penalty=20.0)
    np.testing.assert_allclose(no_margin, 0.5 + 20.0 * np.array([0.6, 0.0, 0.0, 0.0, 0.0]))
    flung = np.array([False, True, False, False, False])
    s = land.cost(procrustes, d, safety=0.05, margin=0.01, penalty=20.0, saturated=flung)
    assert s[1] == land.saturated_cost(safety=0.05, margin=0.01, penalty=20.0) == pytest.approx(24.0)
    np.testing.assert_array_equal(s[~flung], c[~flung])


def test_the_saturation_rule_is_one_unit_of_xi_per_step():
    dt, tau = 0.04, 8.0  # the shipped arm: (tau / dt)^2 = 40000
    peaks = np.array([1.0e3, 3.9e4, 4.1e4, 1.0e6])
    np.testing.assert_array_equal(land.saturated(peaks, dt=dt, tau=tau), [False, False, True, True])


def test_regret_is_relative_to_the_optimum():
    np.testing.assert_allclose(land.regret([1.0, 1.1, 2.0], 1.0), [0.0, 0.1, 1.0])


def test_evaluate_grid_keeps_the_names_of_a_mapping():
    a0, a1 = np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0])
    out = land.evaluate_grid(lambda pts: {"sum": pts[:, 0] + pts[:, 1], "big": pts[:, 0] > 1.5}, a0, a1, batch=4)
    assert list(out) == ["sum", "big"] and out["big"].dtype == bool
    np.testing.assert_array_equal(out["sum"], a0[:, None] + a1[None, :])
    np.testing.assert_array_equal(out["big"], np.repeat(a0[:, None] > 1.5, 2, axis=1))


def bowl_evaluator(obstacle: np.ndarray):
    """The smooth bowl as an evaluator of (obstacles, log actions), recording its calls; at another
    obstacle than ``obstacle`` every cost is 100, so a wrong obstacle shows."""
    calls = []

    def evaluate(obstacles, actions):
        calls.append(len(actions))
        (cost,) = smooth_cost(np.exp(actions))
        here = np.all(obstacles == obstacle, axis=1)
        return {"cost": np.where(here, cost, 100.0), "min_distance": 0.1 / cost}

    evaluate.calls = calls
    return evaluate


def test_the_survey_is_the_grid_its_optimum_the_refined_cost_and_the_valley():
    obstacle = np.array([0.3, -0.2, 0.7])
    gamma, beta = land.log_grid(300.0, 30000.0, 12), land.log_grid(0.5, 10.0, 9)
    evaluate = bowl_evaluator(obstacle)
    scape = land.survey(evaluate, obstacle, gamma, beta, batch=50, share=0.25)  # not valley's default share
    assert scape.axis0 is gamma and scape.axis1 is beta
    (expected,) = land.evaluate_grid(smooth_cost, gamma, beta, batch=50)
    np.testing.assert_array_equal(scape.grid["cost"], expected)
    np.testing.assert_array_equal(scape.grid["min_distance"], 0.1 / expected)
    assert evaluate.calls == [50, 50, 8, 1]  # the grid in batches, then the refined optimum
    best = land.optimum(expected, gamma, beta)
    assert scape.best.index == best.index and scape.best.cost == best.cost
    np.testing.assert_array_equal(scape.best.refined, best.refined)
    assert scape.refined_cost == smooth_cost(best.refined[None])[0][0]
    assert scape.optimum_cost == min(best.cost, scape.refined_cost) and scape.refined_cost <= best.cost
    mask, e0, e1 = land.valley(expected, gamma, beta, 0.25)
    np.testing.assert_array_equal(scape.valley, mask)
    assert (scape.valley0, scape.valley1) == (e0, e1)


def test_a_larger_margin_moves_the_optimum_to_a_wider_pass():
    # one axis trades the shape against the clearance: the shape is best at gamma = 1, the
    # clearance grows with gamma; beta does nothing
    gamma, beta = land.log_grid(1.0, 100.0, 21), land.log_grid(1.0, 2.0, 3)
    g = np.repeat(gamma[:, None], 3, axis=1)
    procrustes, distance = 0.01 * np.log(g), 0.04 + 0.01 * np.log(g)
    saturated = np.zeros_like(g, dtype=bool)
    saturated[-1] = True  # the widest pass is flung against the limits
    table = land.margin_optima(procrustes, distance, saturated, gamma, beta, (0.0, 0.01, 0.02), safety=0.05, penalty=20.0)
    assert list(table) == ["margin", "gamma", "beta", "cost", "procrustes", "min_distance"]
    np.testing.assert_array_equal(table["margin"], [0.0, 0.01, 0.02])
    for k, m in enumerate((0.0, 0.01, 0.02)):
        best = land.optimum(land.cost(procrustes, distance, safety=0.05, margin=m, penalty=20.0, saturated=saturated), gamma, beta)
        assert (table["gamma"][k], table["beta"][k], table["cost"][k]) == (best.point[0], best.point[1], best.cost)
        assert (table["procrustes"][k], table["min_distance"][k]) == (procrustes[best.index], distance[best.index])
    assert np.all(np.diff(table["min_distance"]) > 0) and np.all(table["min_distance"] >= 0.05 + table["margin"] - 1e-12)
    assert np.all(table["gamma"] < gamma[-1])  # never the saturated row
    # flag each margin's optimum as flung: every rescoring must move off it, to a dearer cell
    flung = saturated.copy()
    for k in range(3):
        flung[np.flatnonzero(gamma == table["gamma"][k])[0], np.flatnonzero(beta == table["beta"][k])[0]] = True
    moved = land.margin_optima(procrustes, distance, flung, gamma, beta, (0.0, 0.01, 0.02), safety=0.05, penalty=20.0)
    for k in range(3):
        assert (moved["gamma"][k], moved["beta"][k]) != (table["gamma"][k], table["beta"][k]) and moved["cost"][k] >= table["cost"][k]
