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

Both CrKR weightings (core.learning.WEIGHTS: ``cost``, eq. (25) as printed, and ``reward``, Kober
et al. 2012) learn from the same random draws; ``learn_hyper.weights`` names the one control
executes, whose results fill the top-level groups below. The landscape is surveyed under both
field maps (core.cdmp.FIELD_MAPS), each with its own damping.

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
* weights/<w>/{greedy/{action, cost, min_distance, saturated, regret (R,), q, qd (R, K, n)},
  heldout/{cost, min_distance, saturated (R, H)}, curves/greedy_cost (R, P)} for each weighting w;
* landscape/maps/<map>/{cost, min_distance, saturated (G, G)} for each field map;
  landscape/damping/{mu (m), safe_cells, saturated_cells, best_clearance (m)} (F,): the executed
  map's damping times each of DAMPING_FACTORS, on a SENSITIVITY_GRID^2 grid over the same box;
* heldout/{state (H, 3), none_distance (H,) (d_min without a field), needy (H,) 1 if
  none_distance < r, cost, min_distance, saturated (R, H), fixed_cost, fixed_min_distance (H,)
  at the grid optimum, paper_cost, paper_min_distance (H,) at (1260, 3.2)}.

Attributes: weights (executed), temperature, greedy, field_map; by_weights: JSON {w: {median_run,
needy_safe_share, clear_safe_share, greedy_cost_mean, regret_median, greedy_min_distance,
crkr_minus_fixed, saturated_share}}; ridge, bandwidth, prior_mean (the final policy is the CrKR over a run's trials/*);
learned_gamma(_std), learned_beta(_std), final_cost_mean/std; margin, landscape_{gamma, beta,
cost, min_distance, procrustes} (grid optimum), landscape_refined_{gamma, beta, cost},
optimum_cost (c* = the lower of the two), valley_{gamma, beta}_{min, max}; regret_median,
regret_max; paper_cost, paper_min_distance at the paper's obstacle; heldout_safe_share (all
obstacles), heldout_needy (count), heldout_needy_safe_share, heldout_clear_safe_share,
fixed_needy_safe_share, fixed_mean_cost, crkr_mean_cost, paper_needy_safe_share; saturated_share
(of the trials), saturated_rule; median_run (int: the run of median greedy cost,
core.learning.median_run, the one control tracks and the report names); verdicts: JSON list of
pipeline.verdicts.Verdict, the learning claims once per weighting (its ``variant``); metrics: JSON
{name: [value, unit]} for evaluate, the executed weighting's unprefixed, each weighting's as
crkr_<w>_<name>, each map's landscape as landscape_<map>_{safe_cells, best_clearance}.
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import progress
from pipeline.config import Config
from pipeline.core import landscape as land
from pipeline.core.cdmp import FIELD_MAPS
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
# The executed map's damping mu times these factors: what the landscape keeps of the radius at
# each, on a coarser SENSITIVITY_GRID x SENSITIVITY_GRID grid over the same box (the choice of mu
# made visible, README "The field map").
DAMPING_FACTORS = (0.3, 1.0, 2.0, 3.0, 5.0)
SENSITIVITY_GRID = 20


@dataclass(frozen=True)
class Scored:
    """One weighting's learning, scored at the paper's obstacle and at the held-out ones.

    Attributes
    ----------
    done : core.learning.Learning
    rollout, x : core.dmp.Rollout, ndarray (R, K, 3)
        Each run's greedy rollout at the paper's obstacle and its hand path, m.
    regret : ndarray, shape (R,)
    safe : ndarray of bool, shape (R, H)
        Held-out greedy rollouts that keep the safety radius.
    needy_share, clear_share : float
        Their share among the held-out obstacles that need avoiding, and among the others.
    median_run : int
        The run of median greedy cost (the one control tracks).
    median_distance : float
        That run's greedy closest approach, m.
    verdicts : list of Verdict
        The learning claims, each row's variant the weighting.
    """

    done: learning.Learning
    rollout: object
    x: np.ndarray
    regret: np.ndarray
    safe: np.ndarray
    needy_share: float
    clear_share: float
    median_run: int
    median_distance: float
    verdicts: list


def score(weights: str, done: learning.Learning, evaluate: Evaluator, *, centre: np.ndarray, optimum_cost: float,
          needy: np.ndarray, fixed_needy_share: float, safety: float) -> Scored:
    """``done`` (one weighting's learning) against the landscape's optimum and the held-out obstacles."""
    runs = done.greedy_action.shape[0]
    _, (rollout, x) = evaluate.paths(np.tile(centre, (runs, 1)), done.greedy_action)  # the same rollouts, for their paths
    greedy_cost = done.greedy["cost"]
    regret = land.regret(greedy_cost, optimum_cost)
    safe = done.heldout["min_distance"] >= safety
    needy_share = learning.share(safe[:, needy])
    run = learning.median_run(greedy_cost)
    distance = float(done.greedy["min_distance"][run])
    rows = verdict_rows(greedy_cost=greedy_cost, start_cost=done.probe_cost[:, 0], regret=regret, median_distance=distance,
                        safety=safety, needy_share=needy_share, fixed_needy_share=fixed_needy_share,
                        n_needy=int(needy.sum()), variant=weights)  # fmt: skip
    return Scored(done, rollout, x, regret, safe, needy_share, learning.share(safe[:, ~needy]), run, distance, rows)


def safe_cells(grid: dict, safety: float) -> int:
    """The landscape cells whose rollout keeps the safety radius without flinging the arm at a limit."""
    return int(np.sum((grid["min_distance"] >= safety) & ~np.asarray(grid["saturated"], dtype=bool)))


def best_clearance(grid: dict) -> float:
    """The farthest the field passes on the grid without flinging the arm at a limit, m (-inf if none)."""
    return float(np.max(np.where(np.asarray(grid["saturated"], dtype=bool), -np.inf, grid["min_distance"])))


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    learn = config.learn_hyper
    if config.train_cdmp.fields.fajen is None:
        raise LamicError(f"{config.source}: learn-hyper learns the Fajen field's (gamma, beta); set train_cdmp.fields.fajen")
    cdmp = inputs["train-cdmp"]
    evaluate = Evaluator(config, cdmp)
    safety = config.safety_radius
    centre = evaluate.anchor_start  # the anchor obstacle's start (rollout_evaluator): the obstacle itself when alone
    settings = learning.Settings(
        runs=learn.runs, initial=learn.initial, trials=learn.trials, heldout=learn.heldout, probe_every=learn.probe_every,
        exploration=learn.exploration, bandwidth=learn.bandwidth, ridge=learn.ridge, centre=centre, region=learn.region,
        low=np.log([learn.gamma_range[0], learn.beta_range[0]]), high=np.log([learn.gamma_range[1], learn.beta_range[1]]),
        weights=learn.weights, temperature=learn.temperature, greedy=learn.greedy, modes=learn.modes,
    )  # fmt: skip
    # the landscape at the paper's obstacle, its optimum and valley; the same grid under the other
    # field map, to compare the maps; and coarser grids over the map's damping
    g_axis, b_axis = land.log_grid(*learn.gamma_range, learn.landscape), land.log_grid(*learn.beta_range, learn.landscape)
    mu = config.train_cdmp.map_damping()
    coarse = (land.log_grid(*learn.gamma_range, SENSITIVITY_GRID), land.log_grid(*learn.beta_range, SENSITIVITY_GRID))

    def surveys():
        scape = land.survey(evaluate, centre, g_axis, b_axis, batch=BATCH, share=REGRET)
        grids = {m: scape.grid if m == evaluate.field_map else land.scores_at(evaluate.variant(m), centre, g_axis, b_axis, batch=BATCH)
                 for m in FIELD_MAPS}
        by_damping = [land.scores_at(evaluate.variant(damping=f * mu), centre, *coarse, batch=BATCH) for f in DAMPING_FACTORS]
        return scape, grids, by_damping

    # The surveys do not depend on learning and draw nothing at random: they run on a second thread
    # while the loop runs (the compiled rollout releases the GIL), on a core the loop, mostly
    # small Python-bound steps, leaves idle. Both weightings learn together from the same random
    # draws: the initial samples, the trials' obstacles and exploration noise and the held-out
    # obstacles are the same.
    with ThreadPoolExecutor(max_workers=1) as beside:
        surveyed = beside.submit(surveys)
        learned = learning.learn_together(evaluate, settings, rng, learning.WEIGHTS,
                                          track=lambda items, total: progress.track(items, total, "learn-hyper trials"))
        scape, grids, by_damping = surveyed.result()
    done = learned[learn.weights]  # the one control executes
    grid, best = scape.grid, scape.best
    by_margin = land.margin_optima(grid["procrustes"], grid["min_distance"], grid["saturated"], g_axis, b_axis, MARGINS,
                                   safety=safety, penalty=learn.penalty)  # fmt: skip
    paper_here = evaluate(centre[None], np.log(np.array([PAPER])))

    # held-out obstacles: which need avoiding, and the greedy policies against fixed parameters
    heldout = done.heldout_state
    none_distance = evaluate.clearance(cdmp.array("rollouts/none/x", (None, 3))[None], heldout)
    needy = none_distance < safety
    fixed = learning.at_fixed(evaluate, heldout, np.log(best.point))
    paper_held = learning.at_fixed(evaluate, heldout, np.log(PAPER))
    fixed_needy_share = learning.share(fixed["min_distance"][needy] >= safety)
    paper_needy_share = learning.share(paper_held["min_distance"][needy] >= safety)
    scored = {w: score(w, learned[w], evaluate, centre=centre, optimum_cost=scape.optimum_cost, needy=needy,
                       fixed_needy_share=fixed_needy_share, safety=safety) for w in learning.WEIGHTS}  # fmt: skip
    mine = scored[learn.weights]
    greedy, greedy_cost, n_init = done.greedy_action, done.greedy["cost"], learn.initial
    regret, needy_share, median_run = mine.regret, mine.needy_share, mine.median_run
    saturated_share = float(done.scores["saturated"].mean())
    n_needy = int(needy.sum())

    curve = done.scores["cost"][:, n_init:]
    gamma, beta = np.exp(greedy[:, 0]), np.exp(greedy[:, 1])
    flag = lambda v: np.asarray(v, dtype=float)  # noqa: E731  1/0 datasets
    unit = {**UNITS, "gamma": "s", "beta": "1/rad", "margin": "m"}
    per_weighting = {}
    for w, sc in scored.items():
        per_weighting.update({
            f"weights/{w}/greedy/action": Data(sc.done.greedy_action, "log s | log 1/rad"),
            **{f"weights/{w}/greedy/{k}": Data(flag(sc.done.greedy[k]), UNITS[k]) for k in ("cost", "min_distance", "saturated")},
            f"weights/{w}/greedy/regret": Data(sc.regret, "1"),
            f"weights/{w}/greedy/q": Data(sc.rollout.q, "rad"),
            f"weights/{w}/greedy/qd": Data(sc.rollout.qd, "rad/s"),
            **{f"weights/{w}/heldout/{k}": Data(flag(sc.done.heldout[k]), UNITS[k]) for k in ("cost", "min_distance", "saturated")},
            f"weights/{w}/curves/greedy_cost": Data(sc.done.probe_cost, "1"),
        })  # fmt: skip
    by_weights = {
        w: {"median_run": sc.median_run, "needy_safe_share": sc.needy_share, "clear_safe_share": sc.clear_share,
            "greedy_cost_mean": float(sc.done.greedy["cost"].mean()), "regret_median": float(np.median(sc.regret)),
            "greedy_min_distance": sc.median_distance, "crkr_minus_fixed": sc.needy_share - fixed_needy_share,
            "saturated_share": float(sc.done.scores["saturated"].mean())}
        for w, sc in scored.items()
    }  # fmt: skip
    metrics_by_weights = {
        f"crkr_{w}_{key}": [value, "m" if key == "greedy_min_distance" else "1"]
        for w, values in by_weights.items() for key, value in values.items() if key != "median_run"
    }  # fmt: skip
    metrics_by_map = {f"landscape_{m}_{key}": value for m, g in grids.items()
                      for key, value in (("safe_cells", [safe_cells(g, safety), "1"]), ("best_clearance", [best_clearance(g), "m"]))}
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
            "greedy/x": Data(mine.x, "m"),
            "greedy/q": Data(mine.rollout.q, "rad"),
            "greedy/qd": Data(mine.rollout.qd, "rad/s"),
            **per_weighting,
            "landscape/gamma": Data(g_axis, "s"),
            "landscape/beta": Data(b_axis, "1/rad"),
            **{f"landscape/{k}": Data(flag(grid[k]), UNITS[k]) for k in ("cost", "procrustes", "min_distance", "saturated")},
            **{f"landscape/maps/{m}/{k}": Data(flag(g[k]), UNITS[k]) for m, g in grids.items() for k in ("cost", "min_distance", "saturated")},
            "landscape/valley": Data(flag(scape.valley), "1"),
            **{f"landscape/margin/{k}": Data(values, unit[k]) for k, values in by_margin.items()},
            "landscape/damping/mu": Data(mu * np.asarray(DAMPING_FACTORS), "m"),
            "landscape/damping/safe_cells": Data(np.array([safe_cells(g, safety) for g in by_damping], dtype=float), "1"),
            "landscape/damping/saturated_cells": Data(np.array([np.sum(g["saturated"]) for g in by_damping], dtype=float), "1"),
            "landscape/damping/best_clearance": Data(np.array([best_clearance(g) for g in by_damping]), "m"),
            "heldout/state": Data(heldout, "m"),
            "heldout/none_distance": Data(none_distance, "m"),
            "heldout/needy": Data(flag(needy), "1"),
            **{f"heldout/{k}": Data(flag(done.heldout[k]), UNITS[k]) for k in ("cost", "min_distance", "saturated")},
            **{f"heldout/{who}_{k}": Data(scores[k], UNITS[k])
               for who, scores in (("fixed", fixed), ("paper", paper_held)) for k in ("cost", "min_distance")},
        },
        attrs={
            "ridge": learn.ridge,
            "bandwidth": learn.bandwidth,
            "prior_mean": json.dumps(settings.prior_mean.tolist()),
            "margin": learn.margin,
            "weights": learn.weights,
            "temperature": learn.temperature,
            "greedy": learn.greedy,
            "field_map": evaluate.field_map,
            "by_weights": json.dumps(by_weights, sort_keys=True),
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
            "heldout_safe_share": learning.share(mine.safe),
            "heldout_needy": n_needy,
            "heldout_needy_safe_share": needy_share,
            "heldout_clear_safe_share": mine.clear_share,
            "fixed_needy_safe_share": fixed_needy_share,
            "fixed_mean_cost": float(fixed["cost"].mean()),
            "crkr_mean_cost": float(done.heldout["cost"].mean()),
            "paper_needy_safe_share": paper_needy_share,
            "saturated_share": saturated_share,
            "saturated_rule": (
                f"peak |xi-space coupling| * (dt / tau)^2 > {land.SATURATION_STEP:g}; "
                f"cost penalty (r + m) / r = {land.saturated_cost(safety=safety, margin=learn.margin, penalty=learn.penalty):.4g}"
            ),
            "median_run": median_run,
            "verdicts": json.dumps([v.to_json() for w in learning.WEIGHTS for v in scored[w].verdicts], sort_keys=True),
            # the headline figures evaluate gathers into metrics.json: name -> [value, unit]
            "metrics": json.dumps({
                "regret_median": [float(np.median(regret)), "1"],
                "greedy_min_distance": [mine.median_distance, "m"],
                "heldout_needy_safe_share": [needy_share, "1"],
                "fixed_needy_safe_share": [fixed_needy_share, "1"],
                "saturated_share": [saturated_share, "1"],
                "landscape_optimum_cost": [scape.optimum_cost, "1"],
                # the farthest the field passes within the box without flinging the arm at a limit
                "landscape_best_clearance": [best_clearance(grid), "m"],
                "landscape_safe_cells": [safe_cells(grid, safety), "1"],
                "landscape_gamma": [float(best.point[0]), "s"],
                "landscape_beta": [float(best.point[1]), "1/rad"],
                **metrics_by_weights,
                **metrics_by_map,
            }, sort_keys=True),
        },
        summary=(
            f"at the paper's obstacle the greedy policies ({learn.weights} weights, executed) give gamma = {gamma.mean():.4g} "
            f"+- {gamma.std():.3g}, beta = {beta.mean():.3g} +- {beta.std():.2g} (paper: 1260, 3.2), cost {greedy_cost.mean():.4g} "
            f"+- {greedy_cost.std():.2g}, regret {np.median(regret):+.1%} (median) against the grid optimum "
            f"({best.point[0]:.4g}, {best.point[1]:.3g}), cost {best.cost:.4g}, valley gamma "
            f"{scape.valley0[0]:.4g}-{scape.valley0[1]:.4g}, beta {scape.valley1[0]:.3g}-{scape.valley1[1]:.3g}; "
            f"closest approach {done.greedy['min_distance'].min():.3f} m; "
            f"held-out: {100 * needy_share:.0f} % safe of {n_needy} needing avoidance (grid optimum fixed: "
            f"{100 * fixed_needy_share:.0f} %); {100 * saturated_share:.1f} % of trials saturated; "
            + "; ".join(f"{w} weights: regret {by_weights[w]['regret_median']:+.1%}, held-out needy safe "
                        f"{100 * by_weights[w]['needy_safe_share']:.0f} %" for w in learning.WEIGHTS)
        ),
    )
