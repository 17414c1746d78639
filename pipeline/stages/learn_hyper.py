"""Stage learn-hyper: CrKR learning of the Fajen field's (gamma, beta) against obstacle position.

Per run (``learn_hyper.runs`` independent runs, each with its own random stream):

1. ``initial`` samples: obstacle s uniform in the region, action a = (log gamma, log beta)
   log-uniform in the configured boxes; each is rolled out and its cost stored.
2. ``trials`` trials: draw s, sample a ~ N(mean(s), (exploration sigma(s))^2 I) from the CrKR
   policy (24)-(25), roll out, store (s, a, cost).

The runs advance together, one batched rollout per trial, so their work is shared. The cost of a
rollout is the Procrustes distance (Algorithm 1) of its end-effector path to the fused one plus
``penalty`` (r - d_min) / r when its minimum obstacle distance d_min is below the safety radius r:
without the penalty the cheapest path would ignore the obstacle. The paper ends learning early
once the distance threshold is crossed; here every run has its full number of trials, so that
the learning curves are comparable.

Finally each run's greedy policy (the mean action) is rolled out at the paper's obstacle and at
``heldout`` obstacles drawn from the region, which tests that the policy depends on position.

Artifact: trials/{state (R, N, 3) m, action (R, N, 2), gamma, beta (R, N), cost, min_distance
(R, N), initial (N,) 1 for the initial samples}; curves/{mean, std} (trials,) of the trial costs
over runs, and curves/{greedy_trial (P,), greedy_cost (R, P)}: the greedy policy's cost at the
paper's obstacle every ``probe_every`` trials;
greedy/{action, gamma, beta, cost, min_distance, x (R, K, 3), q, qd (R, K, n)} at the paper's
obstacle per run;
heldout/{state (H, 3), min_distance (R, H), cost (R, H)}. The final policy is the CrKR over a
run's trials/* with the attributes ridge, bandwidth and prior_mean.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import progress
from pipeline.artifacts import Artifact, Data
from pipeline.config import Config
from pipeline.core import dmp as dmp_core
from pipeline.core.cdmp import avoidance_rollouts
from pipeline.core.crkr import Crkr
from pipeline.core.metrics import procrustes_distance_batch
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages import cdmp_model
from pipeline.stages.base import StageResult


class Evaluator:
    """Rolls out the arm's CDMP under Fajen fields and scores the paths, a batch at a time."""

    def __init__(self, config: Config, cdmp: Artifact):
        spec, learn = config.train_cdmp, config.learn_hyper
        self.model, self.bounds = cdmp_model.load(cdmp)
        self.robot = make_robot(config)
        self.reference = cdmp.array("reference/x", (None, 3))
        self.n_steps = self.reference.shape[0] - 1
        self.dt, self.damping, self.pinv_damping = spec.dt, spec.damping, spec.pinv_damping
        self.safety = config.obstacle.safety_radius
        self.penalty = learn.penalty
        self.cutoff = spec.fields.fajen.cutoff

    def __call__(self, obstacles: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Costs and minimum obstacle distances (m) of rollouts, each shape (B,)."""
        cost, distance, _ = self.paths(obstacles, actions)
        return cost, distance

    def paths(self, obstacles: np.ndarray, actions: np.ndarray):
        """Costs (B,), minimum obstacle distances (B,) m, and the rollouts: core.dmp.Rollout and
        the end-effector paths x (B, K, 3) m.

        Parameters
        ----------
        obstacles : ndarray, shape (B, 3)
        actions : ndarray, shape (B, 2)
            (log gamma, log beta).
        """
        gamma, beta = np.exp(actions[:, 0]), np.exp(actions[:, 1])
        try:
            out, x, _ = avoidance_rollouts(
                self.model,
                self.bounds,
                self.robot.fk_jacobian_batch,
                cdmp_model.fajen_batch(obstacles, gamma, beta, self.cutoff),
                batch=obstacles.shape[0],
                dt=self.dt,
                n_steps=self.n_steps,
                damping=self.damping,
                pinv_damping=self.pinv_damping,
            )
        except dmp_core.DivergenceError as err:
            raise LamicError(
                f"learn-hyper: a rollout diverged at {err}; gamma in [{gamma.min():.4g}, {gamma.max():.4g}], "
                f"beta in [{beta.min():.4g}, {beta.max():.4g}]"
            ) from None
        d_min = np.min(np.linalg.norm(x - obstacles[:, None, :], axis=2), axis=1)
        shortfall = np.maximum(0.0, self.safety - d_min) / self.safety
        return procrustes_distance_batch(x, self.reference) + self.penalty * shortfall, d_min, (out, x)


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    learn = config.learn_hyper
    if config.train_cdmp.fields.fajen is None:
        raise LamicError(f"{config.source}: learn-hyper learns the Fajen field's (gamma, beta); set train_cdmp.fields.fajen")
    evaluate = Evaluator(config, inputs["train-cdmp"])
    centre = np.asarray(config.obstacle.position, dtype=float)
    region = np.asarray(learn.region, dtype=float)
    low = np.log([learn.gamma_range[0], learn.beta_range[0]])
    high = np.log([learn.gamma_range[1], learn.beta_range[1]])
    prior = 0.5 * (low + high)
    runs, n_init, n_trials = learn.runs, learn.initial, learn.trials
    total = n_init + n_trials
    streams = rng.spawn(runs + 1)
    policies = [
        Crkr(3, 2, bandwidth=learn.bandwidth, ridge=learn.ridge, prior_mean=prior, capacity=total) for _ in range(runs)
    ]
    states = np.empty((runs, total, 3))
    actions = np.empty((runs, total, 2))
    costs = np.empty((runs, total))
    distances = np.empty((runs, total))

    def draw_states(count: int) -> np.ndarray:
        return np.stack([centre + g.uniform(-region, region, size=(count, 3)) for g in streams[:runs]])

    # 1. initial samples, all runs in one batch
    states[:, :n_init] = draw_states(n_init)
    actions[:, :n_init] = np.stack([g.uniform(low, high, size=(n_init, 2)) for g in streams[:runs]])
    c, d = evaluate(states[:, :n_init].reshape(-1, 3), actions[:, :n_init].reshape(-1, 2))
    costs[:, :n_init], distances[:, :n_init] = c.reshape(runs, n_init), d.reshape(runs, n_init)
    for r, policy in enumerate(policies):
        for i in range(n_init):
            policy.add(states[r, i], actions[r, i], costs[r, i])

    def greedy_at_centre() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        actions_now = np.stack([p.predict(centre[None])[0][0] for p in policies])
        return (actions_now, *evaluate.paths(np.tile(centre, (runs, 1)), actions_now))

    probes, probe_costs = [], []
    # 2. trials: each run asks its own policy, all runs roll out together
    for i in progress.track(range(n_init, total), n_trials, "learn-hyper trials"):
        if (i - n_init) % learn.probe_every == 0:
            probes.append(i - n_init)
            probe_costs.append(greedy_at_centre()[1])
        states[:, i] = draw_states(1)[:, 0]
        for r, policy in enumerate(policies):
            mean, variance = policy.predict(states[r, i][None])
            noise = streams[r].standard_normal(2)
            actions[r, i] = mean[0] + learn.exploration * np.sqrt(variance[0]) * noise
        costs[:, i], distances[:, i] = evaluate(states[:, i], actions[:, i])
        for r, policy in enumerate(policies):
            policy.add(states[r, i], actions[r, i], costs[r, i])

    # 3. greedy policies at the paper's obstacle and at held-out obstacles
    greedy, greedy_cost, greedy_distance, (greedy_rollout, greedy_x) = greedy_at_centre()
    probes.append(n_trials)
    probe_costs.append(greedy_cost)
    probe_costs = np.stack(probe_costs, axis=1)  # (R, n_probes)
    heldout = centre + streams[runs].uniform(-region, region, size=(learn.heldout, 3))
    heldout_actions = np.stack([p.predict(heldout)[0] for p in policies])  # (R, H, 2)
    hc, hd = evaluate(np.tile(heldout, (runs, 1)), heldout_actions.reshape(-1, 2))
    heldout_cost, heldout_distance = hc.reshape(runs, -1), hd.reshape(runs, -1)
    safe_share = float(np.mean(heldout_distance >= config.obstacle.safety_radius))

    curve = costs[:, n_init:]
    gamma, beta = np.exp(greedy[:, 0]), np.exp(greedy[:, 1])
    initial_flag = np.r_[np.ones(n_init), np.zeros(n_trials)]
    return StageResult(
        datasets={
            "trials/state": Data(states, "m"),
            "trials/action": Data(actions, "log s | log 1/rad"),
            "trials/gamma": Data(np.exp(actions[..., 0]), "s"),
            "trials/beta": Data(np.exp(actions[..., 1]), "1/rad"),
            "trials/cost": Data(costs, "1"),
            "trials/min_distance": Data(distances, "m"),
            "trials/initial": Data(initial_flag, "1"),
            "curves/mean": Data(curve.mean(axis=0), "1"),
            "curves/std": Data(curve.std(axis=0), "1"),
            "curves/greedy_trial": Data(np.asarray(probes, dtype=float), "1"),
            "curves/greedy_cost": Data(probe_costs, "1"),
            "greedy/action": Data(greedy, "log s | log 1/rad"),
            "greedy/gamma": Data(gamma, "s"),
            "greedy/beta": Data(beta, "1/rad"),
            "greedy/cost": Data(greedy_cost, "1"),
            "greedy/min_distance": Data(greedy_distance, "m"),
            "greedy/x": Data(greedy_x, "m"),
            "greedy/q": Data(greedy_rollout.q, "rad"),
            "greedy/qd": Data(greedy_rollout.qd, "rad/s"),
            "heldout/state": Data(heldout, "m"),
            "heldout/cost": Data(heldout_cost, "1"),
            "heldout/min_distance": Data(heldout_distance, "m"),
        },
        attrs={
            "ridge": learn.ridge,
            "bandwidth": learn.bandwidth,
            "prior_mean": json.dumps(prior.tolist()),
            "learned_gamma": float(gamma.mean()),
            "learned_gamma_std": float(gamma.std()),
            "learned_beta": float(beta.mean()),
            "learned_beta_std": float(beta.std()),
            "final_cost_mean": float(greedy_cost.mean()),
            "final_cost_std": float(greedy_cost.std()),
            "heldout_safe_share": safe_share,
        },
        summary=(
            f"at the paper's obstacle the greedy policies give gamma = {gamma.mean():.4g} +- {gamma.std():.3g}, "
            f"beta = {beta.mean():.3g} +- {beta.std():.2g} (paper: 1260, 3.2), cost {greedy_cost.mean():.4g} "
            f"+- {greedy_cost.std():.2g}, closest approach {greedy_distance.min():.3f} m; "
            f"{100 * safe_share:.0f} % of {heldout_distance.size} held-out greedy rollouts keep the safety radius"
        ),
    )
