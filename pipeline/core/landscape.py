"""The learn-hyper cost and its landscape over (gamma, beta): pure numerics, arrays in, arrays out.

The cost of a rollout (stages.arm.rollout_evaluator, for learn-hyper) is

    cost = Procrustes(x, reference) + penalty * max(0, r + m - d_min) / r          (``cost``)

with r the safety radius, m the margin and d_min the rollout's closest approach to the obstacle.
A *saturated* rollout (see ``saturated``) gets the documented constant ``saturated_cost`` instead.
Both are functions of stored quantities, so a landscape stored as (procrustes, d_min, saturated)
can be rescored for another margin without rolling anything out again.

A landscape is the cost on a grid, ``cost[i, j]`` at (axis0[i], axis1[j]); here the axes are
gamma and beta on log grids. ``optimum`` is its argmin (and a sub-cell quadratic refinement in
the log coordinates), ``valley`` the cells within a relative ``share`` of the optimum's cost.
``survey`` does all of it at one obstacle with an evaluator (core.learning: obstacles and actions
(log gamma, log beta) -> named scores), and ``margin_optima`` moves the optimum with the margin
by rescoring the stored grid.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

# A rollout is saturated when the coupling term alone, in xi-space, moves xi by more than this in
# one integration step: |p_xi| dt^2 / tau^2 > 1. Over one unit of xi, tanh's slope changes by a
# factor of up to e^2, so the explicit step no longer resolves the map q = q_e tanh(xi) + q_o; the
# arm is flung against a joint limit (on the shipped arm 97 % of such trials end with a joint at
# 1 - tanh^2 < 1e-6 of its range, and no other trial does) and the path is ill-conditioned in the
# action: a change of one ulp in log gamma can move q by a radian.
SATURATION_STEP = 1.0


def cost(procrustes, min_distance, *, safety: float, margin: float, penalty: float, saturated=None) -> np.ndarray:
    """The learn-hyper cost, elementwise over broadcastable arrays.

    Parameters
    ----------
    procrustes : array_like
        Procrustes distance of the path to the reference, dimensionless.
    min_distance : array_like
        Closest approach d_min to the obstacle, m.
    safety, margin : float
        Safety radius r > 0 and margin m >= 0, m. The penalty starts at d_min = r + m.
    penalty : float
        Cost per unit of relative shortfall (r + m - d_min) / r.
    saturated : array_like of bool, optional
        Where True, the cost is ``saturated_cost`` instead.
    """
    procrustes, min_distance = np.asarray(procrustes, dtype=float), np.asarray(min_distance, dtype=float)
    out = procrustes + penalty * np.maximum(0.0, safety + margin - min_distance) / safety
    if saturated is not None:
        out = np.where(np.asarray(saturated, dtype=bool), saturated_cost(safety=safety, margin=margin, penalty=penalty), out)
    return out


def saturated_cost(*, safety: float, margin: float, penalty: float) -> float:
    """The documented cost of a saturated rollout: that of a collision, d_min = 0, with a perfect
    shape, penalty (r + m) / r. A motion thrown against the joint limits is not a solution, and
    its computed Procrustes distance and d_min are not functions of the action at double
    precision, so they are not used."""
    return float(penalty * (safety + margin) / safety)


def saturated(peak_xi_coupling, *, dt: float, tau: float, step: float = SATURATION_STEP) -> np.ndarray:
    """The saturation rule: peak |xi-space coupling| * dt^2 / tau^2 > ``step`` (see SATURATION_STEP).

    ``peak_xi_coupling`` is max over time and joints of |D^+ p| (core.dmp.rollout adds it to
    tau^2 xi'', so dt^2 / tau^2 converts it to a change of xi per step)."""
    return np.asarray(peak_xi_coupling, dtype=float) * (dt / tau) ** 2 > step


def log_grid(low: float, high: float, n: int) -> np.ndarray:
    """n points evenly spaced in log between low and high, both included."""
    if not 0 < low < high or n < 2:
        raise ValueError(f"need 0 < low < high and n >= 2, got {low}, {high}, {n}")
    return np.exp(np.linspace(np.log(low), np.log(high), n))


def evaluate_grid(function: Callable[[np.ndarray], tuple | Mapping], axis0: np.ndarray, axis1: np.ndarray, *, batch: int):
    """Evaluate ``function`` on every (axis0[i], axis1[j]), ``batch`` rows at a time.

    Parameters
    ----------
    function : callable
        points (B, 2) -> a tuple of arrays, or a mapping of names to arrays, each shape (B,).
    axis0, axis1 : ndarray, shape (G0,), (G1,)
    batch : int
        Rows per call, >= 1.

    Returns
    -------
    tuple of ndarray, or dict of str to ndarray, each shape (G0, G1)
        As ``function`` returns them: out[k][i, j] is output k at (axis0[i], axis1[j]).
    """
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    a0, a1 = np.meshgrid(np.asarray(axis0, dtype=float), np.asarray(axis1, dtype=float), indexing="ij")
    points = np.stack([a0.ravel(), a1.ravel()], axis=1)
    parts = [function(points[i : i + batch]) for i in range(0, len(points), batch)]
    if isinstance(parts[0], Mapping):
        return {k: np.concatenate([np.asarray(p[k]) for p in parts]).reshape(a0.shape) for k in parts[0]}
    parts = [tuple(np.asarray(o) for o in p) for p in parts]
    return tuple(np.concatenate([p[k] for p in parts]).reshape(a0.shape) for k in range(len(parts[0])))


@dataclass(frozen=True)
class Optimum:
    """The grid's best cell and a sub-cell estimate.

    Attributes
    ----------
    index : (int, int)
        argmin of the cost.
    point : ndarray, shape (2,)
        (axis0, axis1) at the argmin.
    cost : float
        The grid's smallest cost.
    refined : ndarray, shape (2,)
        The vertex of the quadratic in the log coordinates fitted by least squares to the argmin's
        3 x 3 neighbourhood, kept within one cell of the argmin on each axis; the argmin itself
        on an edge of the grid or where that quadratic is not convex.
    """

    index: tuple[int, int]
    point: np.ndarray
    cost: float
    refined: np.ndarray


def optimum(cost_grid: np.ndarray, axis0: np.ndarray, axis1: np.ndarray) -> Optimum:
    """The grid optimum of ``cost_grid`` (G0, G1) over log-spaced positive axes."""
    cost_grid = np.asarray(cost_grid, dtype=float)
    if cost_grid.shape != (len(axis0), len(axis1)):
        raise ValueError(f"cost shape {cost_grid.shape} does not match the axes {len(axis0)} x {len(axis1)}")
    i, j = (int(k) for k in np.unravel_index(np.argmin(cost_grid), cost_grid.shape))
    point = np.array([axis0[i], axis1[j]], dtype=float)
    return Optimum((i, j), point, float(cost_grid[i, j]), np.exp(_refine(np.log(axis0), np.log(axis1), cost_grid, i, j)))


def _refine(u: np.ndarray, v: np.ndarray, cost_grid: np.ndarray, i: int, j: int) -> np.ndarray:
    """The vertex of c = c0 + g.d + d^T H d / 2 fitted to the 3 x 3 cells around (i, j), clamped
    to the neighbours' span; (u[i], v[j]) on an edge or where H is not positive definite."""
    here = np.array([u[i], v[j]])
    if not (0 < i < len(u) - 1 and 0 < j < len(v) - 1):
        return here
    du, dv = np.meshgrid(u[i - 1 : i + 2] - u[i], v[j - 1 : j + 2] - v[j], indexing="ij")
    du, dv = du.ravel(), dv.ravel()
    design = np.stack([np.ones(9), du, dv, 0.5 * du**2, du * dv, 0.5 * dv**2], axis=1)
    coef = np.linalg.lstsq(design, cost_grid[i - 1 : i + 2, j - 1 : j + 2].ravel(), rcond=None)[0]
    hessian = np.array([[coef[3], coef[4]], [coef[4], coef[5]]])
    if not np.all(np.isfinite(coef)) or np.any(np.linalg.eigvalsh(hessian) <= 0):
        return here
    step = -np.linalg.solve(hessian, coef[1:3])
    lo = np.array([u[i - 1] - u[i], v[j - 1] - v[j]])
    hi = np.array([u[i + 1] - u[i], v[j + 1] - v[j]])
    return here + np.clip(step, lo, hi)


def valley(cost_grid: np.ndarray, axis0: np.ndarray, axis1: np.ndarray, share: float = 0.10):
    """The cells whose cost is within ``share`` of the grid's best, c <= (1 + share) c*.

    Returns
    -------
    mask : ndarray of bool, shape (G0, G1)
    extent0, extent1 : (float, float)
        The (min, max) of axis0 and of axis1 over the valley's cells.
    """
    cost_grid = np.asarray(cost_grid, dtype=float)
    best = float(np.min(cost_grid))
    mask = cost_grid <= best + share * abs(best)
    rows, cols = np.nonzero(mask)
    axis0, axis1 = np.asarray(axis0, dtype=float), np.asarray(axis1, dtype=float)
    return mask, (float(axis0[rows].min()), float(axis0[rows].max())), (float(axis1[cols].min()), float(axis1[cols].max()))


def regret(costs, best: float) -> np.ndarray:
    """(c - c*) / c*: how much dearer than the optimum, relative; 0 at the optimum."""
    return (np.asarray(costs, dtype=float) - best) / best


@dataclass(frozen=True)
class Landscape:
    """The landscape at one obstacle: every score on the grid, its optimum and its valley.

    Attributes
    ----------
    axis0, axis1 : ndarray, shape (G0,), (G1,)
        The grid's axes (gamma s, beta 1/rad).
    grid : dict of str to ndarray, shape (G0, G1)
        Each of the evaluator's scores, grid[name][i, j] at (axis0[i], axis1[j]).
    best : Optimum
        The optimum of grid["cost"].
    refined_cost : float
        The cost evaluated at best.refined.
    optimum_cost : float
        c*, the lower of best.cost and refined_cost: what a regret is relative to.
    valley : ndarray of bool, shape (G0, G1)
        The cells within ``share`` of best.cost (``valley``).
    valley0, valley1 : (float, float)
        The valley's (min, max) on axis0 and on axis1.
    """

    axis0: np.ndarray
    axis1: np.ndarray
    grid: dict
    best: Optimum
    refined_cost: float
    optimum_cost: float
    valley: np.ndarray
    valley0: tuple[float, float]
    valley1: tuple[float, float]


def scores_at(evaluate: Callable, obstacle, axis0: np.ndarray, axis1: np.ndarray, *, batch: int) -> dict:
    """Every score of the evaluator (``survey``'s) at one obstacle (3,) m on the grid of positive
    axes (G0,), (G1,), the actions being their logs: {name: (G0, G1)}."""
    obstacle = np.asarray(obstacle, dtype=float)
    return evaluate_grid(lambda points: evaluate(np.tile(obstacle, (len(points), 1)), np.log(points)), axis0, axis1, batch=batch)


def survey(evaluate: Callable, obstacle, axis0: np.ndarray, axis1: np.ndarray, *, batch: int, share: float) -> Landscape:
    """The landscape at one obstacle: the evaluator on the grid, its optimum, the cost at the
    refined optimum and the valley.

    Parameters
    ----------
    evaluate : callable
        obstacles (B, 3) m, actions (B, 2) = (log axis0, log axis1) -> {name: (B,)} with a ``cost``
        (core.learning's evaluator).
    obstacle : array_like, shape (3,)
        m.
    axis0, axis1 : ndarray, shape (G0,), (G1,)
        Positive axes, e.g. ``log_grid``.
    batch : int
        Grid points per evaluator call.
    share : float
        The valley's relative width.
    """
    obstacle = np.asarray(obstacle, dtype=float)
    grid = scores_at(evaluate, obstacle, axis0, axis1, batch=batch)
    best = optimum(grid["cost"], axis0, axis1)
    refined_cost = float(evaluate(obstacle[None], np.log(best.refined)[None])["cost"][0])
    mask, extent0, extent1 = valley(grid["cost"], axis0, axis1, share)
    return Landscape(axis0, axis1, grid, best, refined_cost, min(best.cost, refined_cost), mask, extent0, extent1)


def margin_optima(procrustes, min_distance, saturated, axis0, axis1, margins, *, safety: float, penalty: float) -> dict:
    """The grid optimum when a stored landscape is rescored with each margin (``cost``), no new rollout.

    Parameters
    ----------
    procrustes, min_distance, saturated : ndarray, shape (G0, G1)
        The landscape's stored scores (dimensionless, m, bool).
    axis0, axis1 : ndarray, shape (G0,), (G1,)
    margins : sequence of float, length M
        m.
    safety, penalty : float
        As in ``cost``.

    Returns
    -------
    dict of str to ndarray, shape (M,)
        margin (m), gamma and beta (the optimum's axis0 and axis1), its cost, procrustes and
        min_distance (m).
    """
    rows = []
    for m in margins:
        best = optimum(cost(procrustes, min_distance, safety=safety, margin=m, penalty=penalty, saturated=saturated), axis0, axis1)
        i, j = best.index
        rows.append((m, best.point[0], best.point[1], best.cost, procrustes[i, j], min_distance[i, j]))
    table = np.array(rows)
    return {name: table[:, k] for k, name in enumerate(("margin", "gamma", "beta", "cost", "procrustes", "min_distance"))}
