"""The landscape optimum's sub-cell refinement (Optimum.refined): exact for a cost quadratic in
the log coordinates wherever the argmin has neighbours on both sides, also in the cells next to
the grid's edges, and never outside the argmin's neighbouring cells (the mutation campaign's
survivors in pipeline/core/landscape.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.landscape import log_grid, optimum

G0 = log_grid(10.0, 1e4, 7)  # gamma-like axis
G1 = log_grid(0.1, 10.0, 6)  # beta-like axis; unequal sizes catch a swapped axis


def quadratic_grid(vertex_u, vertex_v):
    """A cost quadratic (correlated, convex) in the log coordinates, vertex at (vertex_u, vertex_v)."""
    u, v = np.meshgrid(np.log(G0), np.log(G1), indexing="ij")
    du, dv = u - vertex_u, v - vertex_v
    return 1.0 + 2.0 * du**2 + 0.6 * du * dv + 1.5 * dv**2


@pytest.mark.parametrize(
    "cell, offset",
    [((3, 2), (0.3, -0.2)), ((1, 1), (-0.25, 0.35)), ((5, 4), (0.2, 0.3)), ((1, 4), (0.35, -0.3)), ((5, 1), (-0.3, 0.25))],
    ids=["middle", "next-to-low-edges", "next-to-high-edges", "low-u-high-v", "high-u-low-v"],
)
def test_the_refined_optimum_is_the_vertex_of_a_quadratic_cost_also_next_to_the_edges(cell, offset):
    # offsets in units of a cell (both axes are uniform in log)
    step_u, step_v = np.log(G0[1] / G0[0]), np.log(G1[1] / G1[0])
    vertex = np.log(G0[cell[0]]) + offset[0] * step_u, np.log(G1[cell[1]]) + offset[1] * step_v
    best = optimum(quadratic_grid(*vertex), G0, G1)
    assert best.index == cell
    np.testing.assert_allclose(np.log(best.refined), vertex, rtol=0, atol=1e-9)


def test_on_the_grid_edge_the_refined_optimum_is_the_argmin_itself():
    vertex = np.log(G0[0]) - 0.3, np.log(G1[3]) + 0.1  # beyond the low gamma edge
    best = optimum(quadratic_grid(*vertex), G0, G1)
    assert best.index[0] == 0
    np.testing.assert_array_equal(best.refined, best.point)


@pytest.mark.parametrize(
    "neighbourhood, expected_cells",
    [
        ([[0.93, 0.42, 0.39], [0.61, 0.0, 0.66], [0.08, 0.58, 0.74]], (1.0, -1.0)),
        ([[0.32, 0.48, 0.11], [0.57, 0.0, 0.14], [0.8, 0.24, 0.06]], (1.0, 1.0)),
    ],
)
def test_the_refined_optimum_never_leaves_the_argmins_neighbouring_cells(neighbourhood, expected_cells):
    # A noisy 3 x 3 neighbourhood whose least-squares quadratic has its vertex far outside: the
    # estimate must stop at the neighbouring cells, the last points the grid evaluated.
    cost = np.full((len(G0), len(G1)), 10.0)
    cost[2:5, 1:4] = neighbourhood  # argmin at (3, 2)
    best = optimum(cost, G0, G1)
    assert best.index == (3, 2)
    cells = np.log(best.refined / best.point) / np.log([G0[1] / G0[0], G1[1] / G1[0]])
    np.testing.assert_allclose(cells, expected_cells, atol=1e-12)
