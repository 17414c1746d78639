"""Stage learn-hyper: CrKR learning of the Fajen field's (gamma, beta) against obstacle position.

Per run (``learn_hyper.runs`` independent runs, each with its own random stream):

1. ``initial`` samples: obstacle s uniform in the region, action a = (log gamma, log beta)
   log-uniform in the configured boxes; each is rolled out and its cost stored.
2. ``trials`` trials: draw s, sample a ~ N(mean(s), (exploration sigma(s))^2 I) from the CrKR
   policy (24)-(25), roll out, store (s, a, cost).

The runs advance together, one batched rollout per trial, so their work is shared. The cost
(core.landscape.cost) is the Procrustes distance (Algorithm 1) of the end-effector path to the
fused one plus ``penalty`` max(0, r + m - d_min) / r, with r the safety radius and m
``learn_hyper.margin``: without the penalty the cheapest path would ignore the obstacle, and
without the margin the optimum sits on the radius. A *saturated* rollout, one whose coupling
term flings the arm against its joint limits (core.landscape.saturated: the xi-space coupling
alone moves xi by more than 1 in one step), is ill-conditioned in the action and gets the
documented cost of a collision, penalty (r + m) / r. The paper ends learning early once the
distance threshold is crossed; here every run has its full number of trials, so that the
learning curves are comparable.

Then, at the paper's obstacle, the cost landscape: (gamma, beta) on a log grid of
``landscape`` x ``landscape`` points over gamma_range x beta_range, its optimum c* and its valley
(cells within verdicts.REGRET of c*). Each run's greedy policy (the mean action) is rolled out
there and reported by its regret (c - c*) / c*. Held-out obstacles drawn from the region are
split into those that need avoiding (train-cdmp's rollout without a field comes within r) and
those that do not; the greedy policies are scored there beside two fixed-parameter policies:
the grid optimum and the paper's (1260, 3.2).

Artifact crkr.h5:

* trials/{state (R, N, 3) m, action (R, N, 2), gamma, beta, cost, procrustes, min_distance,
  peak_coupling (|xi-space coupling|, max over time and joints), saturated (1/0) (R, N);
  initial (N,) 1 for the initial samples};
* curves/{mean, std} (trials,) of the trial costs over runs, curves/{greedy_trial (P,),
  greedy_cost (R, P)}: the greedy policy's cost at the paper's obstacle every ``probe_every``
  trials;
* greedy/{action, gamma, beta, cost, procrustes, min_distance, regret, saturated (R,), x (R, K, 3),
  q, qd (R, K, n)} at the paper's obstacle per run;
* landscape/{gamma (G,), beta (G,), cost, procrustes, min_distance, saturated (G, G)}, cost[i, j]
  at (gamma[i], beta[j]), so that it can be rescored for another margin with no new rollout;
  landscape/valley (G, G) 1 inside the valley; landscape/margin/{margin, gamma, beta, cost,
  procrustes, min_distance (M,)}: the grid optimum when rescored with each of MARGINS;
* heldout/{state (H, 3), none_distance (H,) (d_min without a field), needy (H,) 1 if
  none_distance < r, cost, min_distance, saturated (R, H), fixed_cost, fixed_min_distance (H,)
  at the grid optimum, paper_cost, paper_min_distance (H,) at (1260, 3.2)}.

Attributes: ridge, bandwidth, prior_mean (the final policy is the CrKR over a run's trials/*);
learned_gamma(_std), learned_beta(_std), final_cost_mean/std; margin, landscape_{gamma, beta,
cost, min_distance, procrustes} (grid optimum), landscape_refined_{gamma, beta, cost},
optimum_cost (c* = the lower of the two), valley_{gamma, beta}_{min, max}; regret_median,
regret_max; paper_cost, paper_min_distance at the paper's obstacle; heldout_safe_share (all
obstacles), heldout_needy (count), heldout_needy_safe_share, heldout_clear_safe_share,
fixed_needy_safe_share, fixed_mean_cost, crkr_mean_cost, paper_needy_safe_share; saturated_share
(of the trials), saturated_rule; verdicts: JSON list of pipeline.verdicts.Verdict.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import progress
from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core import dmp as dmp_core
from pipeline.core import landscape as land
from pipeline.core.cdmp import fajen_rollouts
from pipeline.core.crkr import Crkr
from pipeline.core.metrics import procrustes_distance_batch
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages.arm import cdmp_model
from pipeline.stages.base import StageResult
from pipeline.verdicts import HELDOUT_SAFE, REGRET, judge

# Rows per batched rollout of the landscape and held-out sets: a few hundred keep numpy's loops
# long and the arrays (rows x steps x joints, several of them) at a few MB.
BATCH = 400
# Margins (m) at which the landscape is rescored to show how its optimum moves with the margin.
MARGINS = (0.0, 0.005, 0.01, 0.02)
# The paper's learned values (§4.2), scored beside ours.
PAPER = (1260.0, 3.2)


@dataclass(frozen=True)
class Scores:
    """Per rollout, each shape (B,): the cost, its parts, and the saturation rule's inputs."""

    cost: np.ndarray
    procrustes: np.ndarray
    min_distance: np.ndarray
    peak_coupling: np.ndarray
    saturated: np.ndarray

    @staticmethod
    def concat(parts: list["Scores"]) -> "Scores":
        return Scores(*(np.concatenate([getattr(p, f) for p in parts]) for f in Scores.__dataclass_fields__))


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
        self.margin = learn.margin
        self.rollouts = fajen_rollouts(
            self.model, self.bounds, self.robot.fk_jacobian_batch, self.robot.chain, cutoff=spec.fields.fajen.cutoff,
            dt=self.dt, n_steps=self.n_steps, damping=self.damping, pinv_damping=self.pinv_damping,
        )  # fmt: skip

    def __call__(self, obstacles: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Costs and minimum obstacle distances (m) of rollouts, each shape (B,)."""
        scores, _ = self.paths(obstacles, actions)
        return scores.cost, scores.min_distance

    def scores(self, obstacles: np.ndarray, actions: np.ndarray) -> Scores:
        """``paths``' scores for any number of rows, BATCH rows per rollout."""
        return Scores.concat([self.paths(obstacles[i : i + BATCH], actions[i : i + BATCH])[0] for i in range(0, len(actions), BATCH)])

    def paths(self, obstacles: np.ndarray, actions: np.ndarray):
        """Scores and the rollouts: core.dmp.Rollout and the end-effector paths x (B, K, 3) m.

        Parameters
        ----------
        obstacles : ndarray, shape (B, 3)
        actions : ndarray, shape (B, 2)
            (log gamma, log beta).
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
        # the coupling as rollout adds it to tau^2 xi'': D^+ p
        xi_coupling = dmp_core.damped_inverse(self.bounds.derivative(out.xi), self.damping) * out.coupling
        peak = np.abs(xi_coupling).max(axis=(1, 2))
        flung = land.saturated(peak, dt=self.dt, tau=self.model.tau)
        procrustes = procrustes_distance_batch(x, self.reference)
        cost = land.cost(procrustes, d_min, safety=self.safety, margin=self.margin, penalty=self.penalty, saturated=flung)
        return Scores(cost, procrustes, d_min, peak, flung), (out, x)

    def rescore(self, procrustes, min_distance, saturated, margin: float) -> np.ndarray:
        """The cost of stored rollouts with another margin."""
        return land.cost(procrustes, min_distance, safety=self.safety, margin=margin, penalty=self.penalty, saturated=saturated)


def _share(mask: np.ndarray) -> float:
    return float(np.mean(mask)) if np.size(mask) else float("nan")


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    learn = config.learn_hyper
    if config.train_cdmp.fields.fajen is None:
        raise LamicError(f"{config.source}: learn-hyper learns the Fajen field's (gamma, beta); set train_cdmp.fields.fajen")
    cdmp = inputs["train-cdmp"]
    evaluate = Evaluator(config, cdmp)
    safety = config.obstacle.safety_radius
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
    fields = ("cost", "procrustes", "min_distance", "peak_coupling", "saturated")
    trial = {f: np.empty((runs, total)) for f in fields}

    def store(index, scores: Scores, shape) -> None:
        for f in fields:
            trial[f][:, index] = getattr(scores, f).reshape(shape)

    def draw_states(count: int) -> np.ndarray:
        return np.stack([centre + g.uniform(-region, region, size=(count, 3)) for g in streams[:runs]])

    # 1. initial samples, all runs in one batch
    states[:, :n_init] = draw_states(n_init)
    actions[:, :n_init] = np.stack([g.uniform(low, high, size=(n_init, 2)) for g in streams[:runs]])
    store(slice(0, n_init), evaluate.scores(states[:, :n_init].reshape(-1, 3), actions[:, :n_init].reshape(-1, 2)), (runs, n_init))
    for r, policy in enumerate(policies):
        for i in range(n_init):
            policy.add(states[r, i], actions[r, i], trial["cost"][r, i])

    def greedy_at_centre():
        actions_now = np.stack([p.predict(centre[None])[0][0] for p in policies])
        return (actions_now, *evaluate.paths(np.tile(centre, (runs, 1)), actions_now))

    probes, probe_costs = [], []
    # 2. trials: each run asks its own policy, all runs roll out together
    for i in progress.track(range(n_init, total), n_trials, "learn-hyper trials"):
        if (i - n_init) % learn.probe_every == 0:
            probes.append(i - n_init)
            probe_costs.append(greedy_at_centre()[1].cost)
        states[:, i] = draw_states(1)[:, 0]
        for r, policy in enumerate(policies):
            mean, variance = policy.predict(states[r, i][None])
            noise = streams[r].standard_normal(2)
            actions[r, i] = mean[0] + learn.exploration * np.sqrt(variance[0]) * noise
        store(i, evaluate.paths(states[:, i], actions[:, i])[0], (runs,))
        for r, policy in enumerate(policies):
            policy.add(states[r, i], actions[r, i], trial["cost"][r, i])

    # 3. greedy policies at the paper's obstacle
    greedy, greedy_scores, (greedy_rollout, greedy_x) = greedy_at_centre()
    greedy_cost = greedy_scores.cost
    probes.append(n_trials)
    probe_costs.append(greedy_cost)
    probe_costs = np.stack(probe_costs, axis=1)  # (R, n_probes)

    # 4. the landscape at the paper's obstacle, its optimum, valley and the margin's effect
    g_axis = land.log_grid(*learn.gamma_range, learn.landscape)
    b_axis = land.log_grid(*learn.beta_range, learn.landscape)

    def at_centre(points: np.ndarray):
        s = evaluate.scores(np.tile(centre, (len(points), 1)), np.log(points))
        return s.cost, s.procrustes, s.min_distance, s.saturated

    grid_cost, grid_procrustes, grid_distance, grid_saturated = land.evaluate_grid(at_centre, g_axis, b_axis, batch=BATCH)
    best = land.optimum(grid_cost, g_axis, b_axis)
    refined = evaluate.scores(centre[None], np.log(best.refined)[None])
    optimum_cost = min(best.cost, float(refined.cost[0]))
    valley, valley_gamma, valley_beta = land.valley(grid_cost, g_axis, b_axis, REGRET)
    regret = land.regret(greedy_cost, optimum_cost)
    by_margin = []
    for m in MARGINS:
        rescored = evaluate.rescore(grid_procrustes, grid_distance, grid_saturated, m)
        o = land.optimum(rescored, g_axis, b_axis)
        i, j = o.index
        by_margin.append((m, o.point[0], o.point[1], o.cost, grid_procrustes[i, j], grid_distance[i, j]))
    by_margin = np.array(by_margin)
    paper_here = evaluate.scores(centre[None], np.log(np.array([PAPER])))

    # 5. held-out obstacles: which need avoiding, and the greedy against fixed parameters
    heldout = centre + streams[runs].uniform(-region, region, size=(learn.heldout, 3))
    x_none = cdmp.array("rollouts/none/x", (None, 3))
    none_distance = np.min(np.linalg.norm(x_none[None] - heldout[:, None], axis=2), axis=1)
    needy = none_distance < safety
    heldout_actions = np.stack([p.predict(heldout)[0] for p in policies])  # (R, H, 2)
    crkr_held = evaluate.scores(np.tile(heldout, (runs, 1)), heldout_actions.reshape(-1, 2))
    heldout_cost, heldout_distance = crkr_held.cost.reshape(runs, -1), crkr_held.min_distance.reshape(runs, -1)
    fixed = evaluate.scores(heldout, np.tile(np.log(best.point), (len(heldout), 1)))
    paper_held = evaluate.scores(heldout, np.tile(np.log(PAPER), (len(heldout), 1)))
    safe = heldout_distance >= safety
    needy_share = _share(safe[:, needy])
    clear_share = _share(safe[:, ~needy])
    fixed_needy_share = _share(fixed.min_distance[needy] >= safety)
    paper_needy_share = _share(paper_held.min_distance[needy] >= safety)
    saturated_share = float(trial["saturated"].mean())

    # 6. verdicts
    median_run = int(np.argsort(greedy_cost)[runs // 2])  # the run control tracks
    start_cost = probe_costs[:, 0]
    n_needy = int(needy.sum())
    verdicts = [
        judge("learning lowers the greedy cost at the paper's obstacle", "median over runs of 1 - c_final / c_trial0",
              float(np.median(1.0 - greedy_cost / start_cost)), ">", 0.0, runs),
        judge("the learned policy reaches the landscape's optimum", "median over runs of the regret (c - c*) / c*",
              float(np.median(regret)), "<=", REGRET, runs),
        judge("the learned policy's CDMP rollout keeps the safety radius at the paper's obstacle",
              "greedy d_min of the median-cost run", float(greedy_scores.min_distance[median_run]), ">=", safety, 1, unit="m"),
        judge("the learned policy avoids held-out obstacles that need avoiding",
              "share of greedy rollouts with d_min >= r, over runs x needy obstacles", needy_share, ">=", HELDOUT_SAFE, runs * n_needy),
        judge("the position-dependent CrKR policy beats the best fixed (gamma, beta)",
              "needy safe share, CrKR minus grid optimum", needy_share - fixed_needy_share, ">", 0.0, n_needy),
    ]

    curve = trial["cost"][:, n_init:]
    gamma, beta = np.exp(greedy[:, 0]), np.exp(greedy[:, 1])
    initial_flag = np.r_[np.ones(n_init), np.zeros(n_trials)]
    flag = lambda v: np.asarray(v, dtype=float)  # noqa: E731  1/0 datasets
    return StageResult(
        datasets={
            "trials/state": Data(states, "m"),
            "trials/action": Data(actions, "log s | log 1/rad"),
            "trials/gamma": Data(np.exp(actions[..., 0]), "s"),
            "trials/beta": Data(np.exp(actions[..., 1]), "1/rad"),
            "trials/cost": Data(trial["cost"], "1"),
            "trials/procrustes": Data(trial["procrustes"], "1"),
            "trials/min_distance": Data(trial["min_distance"], "m"),
            "trials/peak_coupling": Data(trial["peak_coupling"], "1/s^2"),
            "trials/saturated": Data(trial["saturated"], "1"),
            "trials/initial": Data(initial_flag, "1"),
            "curves/mean": Data(curve.mean(axis=0), "1"),
            "curves/std": Data(curve.std(axis=0), "1"),
            "curves/greedy_trial": Data(np.asarray(probes, dtype=float), "1"),
            "curves/greedy_cost": Data(probe_costs, "1"),
            "greedy/action": Data(greedy, "log s | log 1/rad"),
            "greedy/gamma": Data(gamma, "s"),
            "greedy/beta": Data(beta, "1/rad"),
            "greedy/cost": Data(greedy_cost, "1"),
            "greedy/procrustes": Data(greedy_scores.procrustes, "1"),
            "greedy/min_distance": Data(greedy_scores.min_distance, "m"),
            "greedy/regret": Data(regret, "1"),
            "greedy/saturated": Data(flag(greedy_scores.saturated), "1"),
            "greedy/x": Data(greedy_x, "m"),
            "greedy/q": Data(greedy_rollout.q, "rad"),
            "greedy/qd": Data(greedy_rollout.qd, "rad/s"),
            "landscape/gamma": Data(g_axis, "s"),
            "landscape/beta": Data(b_axis, "1/rad"),
            "landscape/cost": Data(grid_cost, "1"),
            "landscape/procrustes": Data(grid_procrustes, "1"),
            "landscape/min_distance": Data(grid_distance, "m"),
            "landscape/saturated": Data(flag(grid_saturated), "1"),
            "landscape/valley": Data(flag(valley), "1"),
            "landscape/margin/margin": Data(by_margin[:, 0], "m"),
            "landscape/margin/gamma": Data(by_margin[:, 1], "s"),
            "landscape/margin/beta": Data(by_margin[:, 2], "1/rad"),
            "landscape/margin/cost": Data(by_margin[:, 3], "1"),
            "landscape/margin/procrustes": Data(by_margin[:, 4], "1"),
            "landscape/margin/min_distance": Data(by_margin[:, 5], "m"),
            "heldout/state": Data(heldout, "m"),
            "heldout/none_distance": Data(none_distance, "m"),
            "heldout/needy": Data(flag(needy), "1"),
            "heldout/cost": Data(heldout_cost, "1"),
            "heldout/min_distance": Data(heldout_distance, "m"),
            "heldout/saturated": Data(flag(crkr_held.saturated.reshape(runs, -1)), "1"),
            "heldout/fixed_cost": Data(fixed.cost, "1"),
            "heldout/fixed_min_distance": Data(fixed.min_distance, "m"),
            "heldout/paper_cost": Data(paper_held.cost, "1"),
            "heldout/paper_min_distance": Data(paper_held.min_distance, "m"),
        },
        attrs={
            "ridge": learn.ridge,
            "bandwidth": learn.bandwidth,
            "prior_mean": json.dumps(prior.tolist()),
            "margin": learn.margin,
            "learned_gamma": float(gamma.mean()),
            "learned_gamma_std": float(gamma.std()),
            "learned_beta": float(beta.mean()),
            "learned_beta_std": float(beta.std()),
            "final_cost_mean": float(greedy_cost.mean()),
            "final_cost_std": float(greedy_cost.std()),
            "landscape_gamma": float(best.point[0]),
            "landscape_beta": float(best.point[1]),
            "landscape_cost": best.cost,
            "landscape_min_distance": float(grid_distance[best.index]),
            "landscape_procrustes": float(grid_procrustes[best.index]),
            "landscape_refined_gamma": float(best.refined[0]),
            "landscape_refined_beta": float(best.refined[1]),
            "landscape_refined_cost": float(refined.cost[0]),
            "optimum_cost": optimum_cost,
            "valley_gamma_min": valley_gamma[0],
            "valley_gamma_max": valley_gamma[1],
            "valley_beta_min": valley_beta[0],
            "valley_beta_max": valley_beta[1],
            "regret_median": float(np.median(regret)),
            "regret_max": float(np.max(regret)),
            "paper_cost": float(paper_here.cost[0]),
            "paper_min_distance": float(paper_here.min_distance[0]),
            "heldout_safe_share": _share(safe),
            "heldout_needy": n_needy,
            "heldout_needy_safe_share": needy_share,
            "heldout_clear_safe_share": clear_share,
            "fixed_needy_safe_share": fixed_needy_share,
            "fixed_mean_cost": float(fixed.cost.mean()),
            "crkr_mean_cost": float(heldout_cost.mean()),
            "paper_needy_safe_share": paper_needy_share,
            "saturated_share": saturated_share,
            "saturated_rule": (
                f"peak |xi-space coupling| * (dt / tau)^2 > {land.SATURATION_STEP:g}; "
                f"cost penalty (r + m) / r = {land.saturated_cost(safety=safety, margin=learn.margin, penalty=learn.penalty):.4g}"
            ),
            "verdicts": json.dumps([v.to_json() for v in verdicts], sort_keys=True),
            # the headline figures evaluate gathers into metrics.json: name -> [value, unit]
            "metrics": json.dumps({
                "regret_median": [float(np.median(regret)), "1"],
                "greedy_min_distance": [float(greedy_scores.min_distance[median_run]), "m"],
                "heldout_needy_safe_share": [needy_share, "1"],
                "fixed_needy_safe_share": [fixed_needy_share, "1"],
                "saturated_share": [saturated_share, "1"],
                "landscape_optimum_cost": [optimum_cost, "1"],
                # the farthest the field passes within the box without flinging the arm at a limit
                "landscape_best_clearance": [float(np.max(np.where(grid_saturated, -np.inf, grid_distance))), "m"],
                "landscape_gamma": [float(best.point[0]), "s"],
                "landscape_beta": [float(best.point[1]), "1/rad"],
            }, sort_keys=True),
        },
        summary=(
            f"at the paper's obstacle the greedy policies give gamma = {gamma.mean():.4g} +- {gamma.std():.3g}, "
            f"beta = {beta.mean():.3g} +- {beta.std():.2g} (paper: 1260, 3.2), cost {greedy_cost.mean():.4g} "
            f"+- {greedy_cost.std():.2g}, regret {np.median(regret):+.1%} (median) against the grid optimum "
            f"({best.point[0]:.4g}, {best.point[1]:.3g}), cost {best.cost:.4g}, valley gamma {valley_gamma[0]:.4g}-{valley_gamma[1]:.4g}, "
            f"beta {valley_beta[0]:.3g}-{valley_beta[1]:.3g}; closest approach {greedy_scores.min_distance.min():.3f} m; "
            f"held-out: {100 * needy_share:.0f} % safe of {n_needy} needing avoidance (grid optimum fixed: "
            f"{100 * fixed_needy_share:.0f} %); {100 * saturated_share:.1f} % of trials saturated"
        ),
    )
