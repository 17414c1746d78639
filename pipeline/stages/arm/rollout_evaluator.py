"""learn-hyper's evaluator: the arm's CDMP rolled out under Fajen fields and scored, as the
function core.learning and core.landscape.survey call (states and (log gamma, log beta) ->
named scores).

A state is where the scene's *anchor* obstacle starts (m): the obstacle whose surface the hand's
path without a field comes nearest, the one avoidance is about. A state s stands for the config's
scene translated as a whole so that its anchor starts at s (its other obstacles, their sizes and
their motions alike): with one obstacle, s is simply the obstacle's position, as in the paper.
The field acts at the hand and at train_cdmp.control_points; the hand's closest approach to any
obstacle's surface is what the cost penalises.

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
from pipeline.core.cdmp import scene_rollouts
from pipeline.core.metrics import procrustes_distance_batch
from pipeline.errors import LamicError
from pipeline.robots import control_points, make_robot
from pipeline.stages.arm import cdmp_model
from pipeline.stages.shared.scene import scene_of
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
        self.safety = config.safety_radius
        self.penalty = learn.penalty
        self.margin = learn.margin
        self.points = control_points(config, self.robot)
        # the scene relative to its anchor's start, on the rollout's grid (one instant if static)
        scene = scene_of(config)
        centres, rates = scene.tracks(np.arange(self.n_steps + 1) * self.dt)
        if scene.static:
            centres, rates = centres[:1], rates[:1]
        none = cdmp.array("rollouts/none/x", (self.n_steps + 1, 3))
        self.anchor = int(np.argmin(scene.distances(np.arange(self.n_steps + 1) * self.dt, none).min(axis=0)))
        self.anchor_start = centres[0, self.anchor].copy()
        if spec.fields.fajen.motion == "static":  # the field of each obstacle where it is now, as if it stood
            rates = np.zeros_like(rates)
        self._relative, self._rates, self._radii = centres - self.anchor_start, rates, scene.radii
        self._map(spec.field_map, spec.map_damping())

    def scene_at(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The scene translated to each state (B, 3) m: centres and rates (B, Tc, M, 3), radii (B, M)."""
        states = np.asarray(states, dtype=float)
        centres = self._relative[None] + states[:, None, None, :]
        rates = np.broadcast_to(self._rates[None], centres.shape)
        return centres, rates, np.broadcast_to(self._radii, (states.shape[0], self._radii.shape[0]))

    def clearance(self, x: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The closest approach of paths x (B or 1, K, 3) m to any obstacle's surface of the scene at
        each state (B, 3): (B,) m."""
        centres, _, radii = self.scene_at(states)
        return np.min(np.linalg.norm(x[:, :, None, :] - centres, axis=-1) - radii[:, None, :], axis=(1, 2))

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
        fajen = self.spec.fields.fajen
        self.rollouts = scene_rollouts(
            self.model, self.bounds, self.robot.fk_jacobian_batch, self.robot.chain, points=self.points,
            cutoff=fajen.cutoff, falloff=fajen.falloff,
            dt=self.dt, n_steps=self.n_steps, damping=self.damping, pinv_damping=damping, field_map=field_map,
        )  # fmt: skip

    def __call__(self, states: np.ndarray, actions: np.ndarray) -> dict[str, np.ndarray]:
        """``paths``' scores for any number of rows, BATCH rows per rollout; each shape (B,)."""
        parts = [self.paths(states[i : i + BATCH], actions[i : i + BATCH])[0] for i in range(0, len(actions), BATCH)]
        return {name: np.concatenate([p[name] for p in parts]) for name in UNITS}

    def paths(self, states: np.ndarray, actions: np.ndarray):
        """Scores and the rollouts: core.dmp.Rollout and the end-effector paths x (B, K, 3) m.

        Parameters
        ----------
        states : ndarray, shape (B, 3)
            Where the anchor obstacle starts, m (the module's docstring).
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
            out, x, _ = self.rollouts(*self.scene_at(states), gamma, beta)
        except dmp_core.DivergenceError as err:
            raise LamicError(
                f"learn-hyper: a rollout diverged at {err}; gamma in [{gamma.min():.4g}, {gamma.max():.4g}], "
                f"beta in [{beta.min():.4g}, {beta.max():.4g}]"
            ) from None
        d_min = self.clearance(x, states)
        # the coupling as rollout adds it to tau^2 xi'': D^+ p for the joint map, p itself for the tanh map
        xi_coupling = out.coupling if self.field_map == "tanh" else (
            dmp_core.damped_inverse(self.bounds.derivative(out.xi), self.damping) * out.coupling)
        peak = np.abs(xi_coupling).max(axis=(1, 2))
        flung = land.saturated(peak, dt=self.dt, tau=self.model.tau)
        procrustes = procrustes_distance_batch(x, self.reference)
        cost = land.cost(procrustes, d_min, safety=self.safety, margin=self.margin, penalty=self.penalty, saturated=flung)
        scores = {"cost": cost, "procrustes": procrustes, "min_distance": d_min, "peak_coupling": peak, "saturated": flung}
        return scores, (out, x)
