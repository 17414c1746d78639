"""learn-hyper's evaluator: the arm's CDMP rolled out under Fajen fields and scored, as the
function core.learning and core.landscape.survey call (obstacles and (log gamma, log beta) ->
named scores).

The cost (core.landscape.cost) is the Procrustes distance (Algorithm 1) of the end-effector path
to the fused one plus ``penalty`` max(0, r + m - d_min) / r, with r the safety radius and m
``learn_hyper.margin``: without the penalty the cheapest path would ignore the obstacle, and
without the margin the optimum sits on the radius. A *saturated* rollout, one whose coupling
term flings the arm against its joint limits (core.landscape.saturated: the xi-space coupling
alone moves xi by more than 1 in one step), is ill-conditioned in the action and gets the
documented cost of a collision, penalty (r + m) / r.
"""

from __future__ import annotations

import copy

import numpy as np

from pipeline.config import Config
from pipeline.core import dmp as dmp_core
from pipeline.core import landscape as land
from pipeline.core.cdmp import fajen_rollouts
from pipeline.core.metrics import procrustes_distance_batch
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages.arm import cdmp_model
from pipeline.store import Artifact

# Rows per batched rollout: a few hundred keep numpy's loops long and the arrays (rows x steps x
# joints, several of them) at a few MB (config.limits.ROLLOUT_ROWS checks that size).
BATCH = 400
# The scores of a rollout, in the order they are returned, and their units.
UNITS = {"cost": "1", "procrustes": "1", "min_distance": "m", "peak_coupling": "1/s^2", "saturated": "1"}


class Evaluator:
    """Rolls out the arm's CDMP under Fajen fields and scores the paths, a batch at a time."""

    def __init__(self, config: Config, cdmp: Artifact):
        spec, learn = config.train_cdmp, config.learn_hyper
        self.spec = spec
        self.model, self.bounds = cdmp_model.load(cdmp)
        self.robot = make_robot(config)
        self.reference = cdmp.array("reference/x", (None, 3))
        self.n_steps = self.reference.shape[0] - 1
        self.dt, self.damping = spec.dt, spec.damping
        self.safety = config.obstacle.safety_radius
        self.penalty = learn.penalty
        self.margin = learn.margin
        self._map(spec.field_map, spec.map_damping())

    def variant(self, field_map: str | None = None, damping: float | None = None) -> Evaluator:
        """This evaluator with the field entering tanh space by another ``field_map`` (its own
        damping, config ArmTrainCdmp.map_damping, unless ``damping`` is given): the same robot,
        DMP and cost."""
        other = copy.copy(self)
        field_map = field_map or self.field_map
        other._map(field_map, self.spec.map_damping(field_map) if damping is None else damping)
        return other

    def _map(self, field_map: str, damping: float) -> None:
        self.field_map, self.pinv_damping = field_map, damping
        self.rollouts = fajen_rollouts(
            self.model, self.bounds, self.robot.fk_jacobian_batch, self.robot.chain, cutoff=self.spec.fields.fajen.cutoff,
            dt=self.dt, n_steps=self.n_steps, damping=self.damping, pinv_damping=damping, field_map=field_map,
        )  # fmt: skip

    def __call__(self, obstacles: np.ndarray, actions: np.ndarray) -> dict[str, np.ndarray]:
        """``paths``' scores for any number of rows, BATCH rows per rollout; each shape (B,)."""
        parts = [self.paths(obstacles[i : i + BATCH], actions[i : i + BATCH])[0] for i in range(0, len(actions), BATCH)]
        return {name: np.concatenate([p[name] for p in parts]) for name in UNITS}

    def paths(self, obstacles: np.ndarray, actions: np.ndarray):
        """Scores and the rollouts: core.dmp.Rollout and the end-effector paths x (B, K, 3) m.

        Parameters
        ----------
        obstacles : ndarray, shape (B, 3)
        actions : ndarray, shape (B, 2)
            (log gamma, log beta).

        Returns
        -------
        scores : dict of str to ndarray, shape (B,)
            cost, procrustes, min_distance (m), peak_coupling (peak |xi-space coupling| over time
            and joints, 1/s^2), saturated (bool).
        (rollout, x)
        """
        gamma, beta = np.exp(actions[:, 0]), np.exp(actions[:, 1])
        try:
            out, x, _ = self.rollouts(obstacles, gamma, beta)
        except dmp_core.DivergenceError as err:
            raise LamicError(
                f"learn-hyper: a rollout diverged at {err}; gamma in [{gamma.min():.4g}, {gamma.max():.4g}], "
                f"beta in [{beta.min():.4g}, {beta.max():.4g}]"
            ) from None
        d_min = np.min(np.linalg.norm(x - obstacles[:, None, :], axis=2), axis=1)
        # the coupling as rollout adds it to tau^2 xi'': D^+ p for the joint map, p itself for the tanh map
        xi_coupling = out.coupling if self.field_map == "tanh" else (
            dmp_core.damped_inverse(self.bounds.derivative(out.xi), self.damping) * out.coupling)
        peak = np.abs(xi_coupling).max(axis=(1, 2))
        flung = land.saturated(peak, dt=self.dt, tau=self.model.tau)
        procrustes = procrustes_distance_batch(x, self.reference)
        cost = land.cost(procrustes, d_min, safety=self.safety, margin=self.margin, penalty=self.penalty, saturated=flung)
        scores = {"cost": cost, "procrustes": procrustes, "min_distance": d_min, "peak_coupling": peak, "saturated": flung}
        return scores, (out, x)
