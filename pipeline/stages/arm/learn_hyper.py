"""Stage learn-hyper: CrKR learning of the Fajen field's (gamma, beta) against obstacle position.

core.learning runs the loop (``learn_hyper.runs`` runs of ``initial`` samples and ``trials``
trials each, all runs advancing together) over the evaluator of stages.arm.rollout_evaluator,
which rolls out the arm's CDMP and scores the path by the cost of core.landscape.cost.

Then, at the paper's obstacle, the cost landscape (core.landscape.survey): (gamma, beta) on a log
grid of ``landscape`` x ``landscape`` points over gamma_range x beta_range, its optimum c* and its
valley (cells within verdicts.REGRET of c*). Each run's greedy policy (the mean action) is rolled
out there and reported by its regret (c - c*) / c*. Held-out obstacles drawn from the region are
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
(of the trials), saturated_rule; median_run (int: the run of median greedy cost,
core.learning.median_run, the one control tracks and the report names); verdicts: JSON list of
pipeline.verdicts.Verdict; metrics: JSON {name: [value, unit]} for evaluate.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import progress
from pipeline.config import Config
from pipeline.core import landscape as land
from pipeline.core import learning
from pipeline.errors import LamicError
from pipeline.verdicts.learning import verdict_rows
from pipeline.stages.arm.rollout_evaluator import BATCH, UNITS, Evaluator
from pipeline.stages.base import StageResult
from pipeline.store import Artifact, Data
from pipeline.verdicts import REGRET

# Margins (m) at which the landscape is rescored to show how its optimum moves with the margin.
MARGINS = (0.0, 0.005, 0.01, 0.02)
# The paper's learned values (§4.2), scored beside ours.
PAPER = (1260.0, 3.2)


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    learn = config.learn_hyper
    if config.train_cdmp.fields.fajen is None:
        raise LamicError(f"{config.source}: learn-hyper learns the Fajen field's (gamma, beta); set train_cdmp.fields.fajen")
    cdmp = inputs["train-cdmp"]
    evaluate = Evaluator(config, cdmp)
    safety = config.obstacle.safety_radius
    centre = np.asarray(config.obstacle.position, dtype=float)
    settings = learning.Settings(
        runs=learn.runs, initial=learn.initial, trials=learn.trials, heldout=learn.heldout, probe_every=learn.probe_every,
        exploration=learn.exploration, bandwidth=learn.bandwidth, ridge=learn.ridge, centre=centre, region=learn.region,
        low=np.log([learn.gamma_range[0], learn.beta_range[0]]), high=np.log([learn.gamma_range[1], learn.beta_range[1]]),
        weights=learn.weights, temperature=learn.temperature,
    )  # fmt: skip
    done = learning.learn(evaluate, settings, rng, track=lambda items, total: progress.track(items, total, "learn-hyper trials"))
    greedy, greedy_cost, runs, n_init = done.greedy_action, done.greedy["cost"], learn.runs, learn.initial
    _, (greedy_rollout, greedy_x) = evaluate.paths(np.tile(centre, (runs, 1)), greedy)  # the same rollouts, for their paths

    # the landscape at the paper's obstacle, its optimum, valley and the margin's effect
    g_axis, b_axis = land.log_grid(*learn.gamma_range, learn.landscape), land.log_grid(*learn.beta_range, learn.landscape)
    scape = land.survey(evaluate, centre, g_axis, b_axis, batch=BATCH, share=REGRET)
    grid, best = scape.grid, scape.best
    regret = land.regret(greedy_cost, scape.optimum_cost)
    by_margin = land.margin_optima(grid["procrustes"], grid["min_distance"], grid["saturated"], g_axis, b_axis, MARGINS,
                                   safety=safety, penalty=learn.penalty)  # fmt: skip
    paper_here = evaluate(centre[None], np.log(np.array([PAPER])))

    # held-out obstacles: which need avoiding, and the greedy policies against fixed parameters
    heldout, held = done.heldout_state, done.heldout
    none_distance = learning.closest_approach(cdmp.array("rollouts/none/x", (None, 3)), heldout)
    needy = none_distance < safety
    fixed = learning.at_fixed(evaluate, heldout, np.log(best.point))
    paper_held = learning.at_fixed(evaluate, heldout, np.log(PAPER))
    safe = held["min_distance"] >= safety
    needy_share, clear_share = learning.share(safe[:, needy]), learning.share(safe[:, ~needy])
    fixed_needy_share = learning.share(fixed["min_distance"][needy] >= safety)
    paper_needy_share = learning.share(paper_held["min_distance"][needy] >= safety)
    saturated_share = float(done.scores["saturated"].mean())
    median_run = learning.median_run(greedy_cost)  # the run control tracks
    median_distance = float(done.greedy["min_distance"][median_run])
    n_needy = int(needy.sum())
    verdicts = verdict_rows(greedy_cost=greedy_cost, start_cost=done.probe_cost[:, 0], regret=regret, median_distance=median_distance,
                            safety=safety, needy_share=needy_share, fixed_needy_share=fixed_needy_share, n_needy=n_needy)  # fmt: skip

    curve = done.scores["cost"][:, n_init:]
    gamma, beta = np.exp(greedy[:, 0]), np.exp(greedy[:, 1])
    flag = lambda v: np.asarray(v, dtype=float)  # noqa: E731  1/0 datasets
    unit = {**UNITS, "gamma": "s", "beta": "1/rad", "margin": "m"}
    return StageResult(
        datasets={
            "trials/state": Data(done.state, "m"),
            "trials/action": Data(done.action, "log s | log 1/rad"),
            "trials/gamma": Data(np.exp(done.action[..., 0]), "s"),
            "trials/beta": Data(np.exp(done.action[..., 1]), "1/rad"),
            **{f"trials/{name}": Data(values, UNITS[name]) for name, values in done.scores.items()},
            "trials/initial": Data(np.r_[np.ones(n_init), np.zeros(learn.trials)], "1"),
            "curves/mean": Data(curve.mean(axis=0), "1"),
            "curves/std": Data(curve.std(axis=0), "1"),
            "curves/greedy_trial": Data(np.asarray(done.probe_trial, dtype=float), "1"),
            "curves/greedy_cost": Data(done.probe_cost, "1"),
            "greedy/action": Data(greedy, "log s | log 1/rad"),
            "greedy/gamma": Data(gamma, "s"),
            "greedy/beta": Data(beta, "1/rad"),
            **{f"greedy/{k}": Data(flag(done.greedy[k]), UNITS[k]) for k in ("cost", "procrustes", "min_distance", "saturated")},
            "greedy/regret": Data(regret, "1"),
            "greedy/x": Data(greedy_x, "m"),
            "greedy/q": Data(greedy_rollout.q, "rad"),
            "greedy/qd": Data(greedy_rollout.qd, "rad/s"),
            "landscape/gamma": Data(g_axis, "s"),
            "landscape/beta": Data(b_axis, "1/rad"),
            **{f"landscape/{k}": Data(flag(grid[k]), UNITS[k]) for k in ("cost", "procrustes", "min_distance", "saturated")},
            "landscape/valley": Data(flag(scape.valley), "1"),
            **{f"landscape/margin/{k}": Data(values, unit[k]) for k, values in by_margin.items()},
            "heldout/state": Data(heldout, "m"),
            "heldout/none_distance": Data(none_distance, "m"),
            "heldout/needy": Data(flag(needy), "1"),
            **{f"heldout/{k}": Data(flag(held[k]), UNITS[k]) for k in ("cost", "min_distance", "saturated")},
            **{f"heldout/{who}_{k}": Data(scores[k], UNITS[k])
               for who, scores in (("fixed", fixed), ("paper", paper_held)) for k in ("cost", "min_distance")},
        },
        attrs={
            "ridge": learn.ridge,
            "bandwidth": learn.bandwidth,
            "prior_mean": json.dumps(settings.prior_mean.tolist()),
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
            "landscape_min_distance": float(grid["min_distance"][best.index]),
            "landscape_procrustes": float(grid["procrustes"][best.index]),
            "landscape_refined_gamma": float(best.refined[0]),
            "landscape_refined_beta": float(best.refined[1]),
            "landscape_refined_cost": scape.refined_cost,
            "optimum_cost": scape.optimum_cost,
            "valley_gamma_min": scape.valley0[0],
            "valley_gamma_max": scape.valley0[1],
            "valley_beta_min": scape.valley1[0],
            "valley_beta_max": scape.valley1[1],
            "regret_median": float(np.median(regret)),
            "regret_max": float(np.max(regret)),
            "paper_cost": float(paper_here["cost"][0]),
            "paper_min_distance": float(paper_here["min_distance"][0]),
            "heldout_safe_share": learning.share(safe),
            "heldout_needy": n_needy,
            "heldout_needy_safe_share": needy_share,
            "heldout_clear_safe_share": clear_share,
            "fixed_needy_safe_share": fixed_needy_share,
            "fixed_mean_cost": float(fixed["cost"].mean()),
            "crkr_mean_cost": float(held["cost"].mean()),
            "paper_needy_safe_share": paper_needy_share,
            "saturated_share": saturated_share,
            "saturated_rule": (
                f"peak |xi-space coupling| * (dt / tau)^2 > {land.SATURATION_STEP:g}; "
                f"cost penalty (r + m) / r = {land.saturated_cost(safety=safety, margin=learn.margin, penalty=learn.penalty):.4g}"
            ),
            "median_run": median_run,
            "verdicts": json.dumps([v.to_json() for v in verdicts], sort_keys=True),
            # the headline figures evaluate gathers into metrics.json: name -> [value, unit]
            "metrics": json.dumps({
                "regret_median": [float(np.median(regret)), "1"],
                "greedy_min_distance": [median_distance, "m"],
                "heldout_needy_safe_share": [needy_share, "1"],
                "fixed_needy_safe_share": [fixed_needy_share, "1"],
                "saturated_share": [saturated_share, "1"],
                "landscape_optimum_cost": [scape.optimum_cost, "1"],
                # the farthest the field passes within the box without flinging the arm at a limit
                "landscape_best_clearance": [float(np.max(np.where(grid["saturated"], -np.inf, grid["min_distance"]))), "m"],
                "landscape_gamma": [float(best.point[0]), "s"],
                "landscape_beta": [float(best.point[1]), "1/rad"],
            }, sort_keys=True),
        },
        summary=(
            f"at the paper's obstacle the greedy policies give gamma = {gamma.mean():.4g} +- {gamma.std():.3g}, "
            f"beta = {beta.mean():.3g} +- {beta.std():.2g} (paper: 1260, 3.2), cost {greedy_cost.mean():.4g} "
            f"+- {greedy_cost.std():.2g}, regret {np.median(regret):+.1%} (median) against the grid optimum "
            f"({best.point[0]:.4g}, {best.point[1]:.3g}), cost {best.cost:.4g}, valley gamma "
            f"{scape.valley0[0]:.4g}-{scape.valley0[1]:.4g}, beta {scape.valley1[0]:.3g}-{scape.valley1[1]:.3g}; "
            f"closest approach {done.greedy['min_distance'].min():.3f} m; "
            f"held-out: {100 * needy_share:.0f} % safe of {n_needy} needing avoidance (grid optimum fixed: "
            f"{100 * fixed_needy_share:.0f} %); {100 * saturated_share:.1f} % of trials saturated"
        ),
    )
