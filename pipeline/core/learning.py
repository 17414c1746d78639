"""The CrKR learning loop of learn-hyper: pure numerics over an evaluator, arrays in, arrays out.

An *evaluator* is the rollout seen as a function: obstacle positions s (B, d) and actions
a = (log gamma, log beta) (B, 2) -> a mapping of named scores, each shape (B,), one of them
``cost`` (positive, finite: the CrKR cost). What else it returns (clearances, flags) is carried
along and stored per sample; the loop reads only the cost.

Per run (``runs`` independent runs, each with its own random stream spawned from the given
Generator, and one more stream for the held-out obstacles):

1. ``initial`` samples: obstacle s uniform in centre +- region, action a uniform in the box
   [low, high] (log-uniform in gamma and beta); each is evaluated and its cost stored.
2. ``trials`` trials: draw s, sample a ~ N(mean(s), (exploration sigma(s))^2 I) from the CrKR
   policy (24)-(25) (core.crkr), evaluate, store (s, a, cost).

Each stored sample enters CrKR's C = diag(w) with a weight w of its cost c (``sample_weights``):
``cost`` is eq. (25) as printed, w = c, and ``reward`` is the reward-weighted form of Kober et al.
(2012), w = exp(c / T) with temperature T: a sample's ridge lambda w grows exponentially with its
cost, so the mean follows the cheap samples instead of moving O(1/n) per sample from the prior.

The runs advance together, one evaluator call per trial with a row per run, so that a batched
rollout shares their work. The paper ends learning early once the distance threshold is crossed;
here every run has its full number of trials, so that the learning curves are comparable. Every
``probe_every`` trials and at the end, each run's greedy policy (the mean action) is evaluated at
the centre; at the end it is also predicted at ``heldout`` obstacles drawn from the region and
evaluated there.

The draws of one run come from its own stream in a fixed order (the initial states, the initial
actions, then per trial the state and the exploration noise), so a run's samples depend only on
the seed, its index and the evaluator.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from pipeline.core.crkr import Crkr, gaussian_kernel

WEIGHTS = ("cost", "reward")
GREEDY = ("mean", "local_best")
Evaluate = Callable[[np.ndarray, np.ndarray], Mapping[str, np.ndarray]]
Track = Callable[[Iterable[int], int], Iterable[int]]


@dataclass(frozen=True)
class Settings:
    """What the learning loop is asked to do.

    Attributes
    ----------
    runs, initial, trials, heldout, probe_every : int
        Independent runs R; initial samples and trials per run (N = initial + trials samples);
        held-out obstacles H; trials between two evaluations of the greedy policy. Each >= 1.
    exploration : float
        Scale of the exploration noise, in units of the policy's standard deviation sqrt(var).
    bandwidth, ridge : float
        The CrKR kernel's length scale (the state's unit, m) and its lambda (core.crkr.Crkr).
    centre, region : ndarray, shape (d,)
        The obstacles are drawn uniformly in centre +- region, m.
    low, high : ndarray, shape (2,)
        The box of the initial actions, (log gamma, log beta); its midpoint is the CrKR prior mean.
    weights : {"cost", "reward"}
        How a sample's cost enters C (``sample_weights``).
    temperature : float
        T of the ``reward`` weights, in the cost's unit; > 0.
    greedy : {"mean", "local_best"}
        The greedy policy (``greedy_actions``): CrKR's mean (24), or the cheapest stored sample
        within one bandwidth of the state.
    modes : int
        CrKR components per run, >= 1 (``learn``, "Modes"): component m's prior mean is the box's
        middle in log gamma and the middle of the m-th of ``modes`` equal slabs of log beta.
    """

    runs: int
    initial: int
    trials: int
    heldout: int
    probe_every: int
    exploration: float
    bandwidth: float
    ridge: float
    centre: np.ndarray
    region: np.ndarray
    low: np.ndarray
    high: np.ndarray
    weights: str = "cost"
    temperature: float = 1.0
    greedy: str = "mean"
    modes: int = 1

    def __post_init__(self):
        for name in ("centre", "region", "low", "high"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        for name in ("runs", "initial", "trials", "heldout", "probe_every", "modes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.weights not in WEIGHTS:
            raise ValueError(f"weights must be one of {', '.join(WEIGHTS)}, got {self.weights!r}")
        if self.greedy not in GREEDY:
            raise ValueError(f"greedy must be one of {', '.join(GREEDY)}, got {self.greedy!r}")
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0, got {self.temperature}")

    @property
    def prior_mean(self) -> np.ndarray:
        """The CrKR prior mean a0, shape (2,): the middle of the initial box."""
        return 0.5 * (self.low + self.high)

    def mode_means(self) -> np.ndarray:
        """Each component's prior mean, shape (modes, 2): the box's middle in log gamma, the middle
        of its slab of log beta (the box's middle for one mode)."""
        if self.modes == 1:
            return self.prior_mean[None]
        slab = (self.high[1] - self.low[1]) / self.modes
        return np.array([[self.prior_mean[0], self.low[1] + (m + 0.5) * slab] for m in range(self.modes)])

    def mode_of(self, actions: np.ndarray) -> np.ndarray:
        """The component whose slab of log beta holds each action (..., 2), clipped to the box."""
        slab = (self.high[1] - self.low[1]) / self.modes
        return np.clip(((actions[..., 1] - self.low[1]) // slab).astype(int), 0, self.modes - 1)


@dataclass(frozen=True)
class Learning:
    """What the learning loop did: arrays, R runs, N = initial + trials samples, P probes, H held-out.

    Attributes
    ----------
    state : ndarray, shape (R, N, d)
        Each sample's obstacle, m.
    action : ndarray, shape (R, N, 2)
        Each sample's (log gamma, log beta).
    scores : dict of str to ndarray, shape (R, N)
        Each of the evaluator's scores per sample, as float (a flag as 1/0).
    initial : int
        The first ``initial`` samples of a run are the initial ones, the rest its trials.
    probe_trial : ndarray of int, shape (P,)
        The trials after which the greedy policy was evaluated at the centre: 0, probe_every, ...
        and last ``trials`` (after the last one).
    probe_cost : ndarray, shape (R, P)
        The greedy policy's cost at the centre there.
    greedy_action : ndarray, shape (R, 2)
        Each run's final greedy action at the centre.
    greedy : dict of str to ndarray, shape (R,)
        The evaluator's scores of ``greedy_action`` at the centre, as it returned them.
    heldout_state : ndarray, shape (H, d)
        The held-out obstacles, m.
    heldout_action : ndarray, shape (R, H, 2)
        Each run's final greedy action at each of them.
    heldout : dict of str to ndarray, shape (R, H)
        The evaluator's scores there.
    """

    state: np.ndarray
    action: np.ndarray
    scores: dict
    initial: int
    probe_trial: np.ndarray
    probe_cost: np.ndarray
    greedy_action: np.ndarray
    greedy: dict
    heldout_state: np.ndarray
    heldout_action: np.ndarray
    heldout: dict


def learn(evaluate: Evaluate, settings: Settings, rng: np.random.Generator, *, track: Track | None = None) -> Learning:
    """Run the CrKR learning loop (see the module's docstring) with ``settings.weights``; the one
    weighting of ``learn_together``."""
    return learn_together(evaluate, settings, rng, (settings.weights,), track=track)[settings.weights]


def learn_together(evaluate: Evaluate, settings: Settings, rng: np.random.Generator, weightings: tuple[str, ...], *,
                   track: Track | None = None) -> dict[str, Learning]:
    """The learning loop under several weightings at once, on the same random draws.

    Run r of every weighting takes the same initial samples, the same trial obstacles and the same
    exploration noise from stream r (each weighting's policy turns the noise into its own action),
    and the same held-out obstacles, so the weightings differ by their weights alone. Each is what
    ``learn`` with that weighting returns, and one evaluator call per trial serves them all.

    Parameters
    ----------
    evaluate : callable
        obstacles (B, d) m, actions (B, 2) -> {name: (B,)} with a positive finite ``cost``. Called
        with W x R x initial rows, then W x R rows per trial and per probe, then W x R x H rows
        (W weightings, weighting-major).
    settings : Settings
        ``settings.weights`` is ignored; ``weightings`` are learned.
    rng : numpy.random.Generator
        Spawns R + 1 streams: one per run, one for the held-out obstacles.
    weightings : tuple of str
        Each one of WEIGHTS, no repeats.
    track : callable, optional
        (trial indices, count) -> the same indices; wraps the trial loop, e.g. in a progress bar.

    Returns
    -------
    dict of str to Learning, by weighting
    """
    s = settings
    if not weightings or len(set(weightings)) != len(weightings) or any(w not in WEIGHTS for w in weightings):
        raise ValueError(f"weightings must be distinct ones of {', '.join(WEIGHTS)}, got {weightings!r}")
    lanes, runs, n_init, n_trials = len(weightings), s.runs, s.initial, s.trials
    total = n_init + n_trials
    centre, region, dim = s.centre, s.region, s.centre.shape[0]
    streams = rng.spawn(runs + 1)
    policies = [
        [[Crkr(dim, 2, bandwidth=s.bandwidth, ridge=s.ridge, prior_mean=mean, capacity=total) for mean in s.mode_means()]
         for _ in range(runs)]
        for _ in weightings
    ]  # [weighting][run][mode]
    members = [[[[] for _ in range(s.modes)] for _ in range(runs)] for _ in weightings]  # sample indices per component
    states = np.empty((runs, total, dim))
    actions = np.empty((lanes, runs, total, 2))
    trial: dict[str, np.ndarray] = {}

    def store(index, scores: Mapping[str, np.ndarray], shape) -> None:
        for name, values in scores.items():
            if name not in trial:
                trial[name] = np.empty((lanes, runs, total))
            trial[name][:, :, index] = np.asarray(values).reshape((lanes, runs, *shape))

    def add(lane: int, r: int, mode: int, i: int, weight: float) -> None:
        policies[lane][r][mode].add(states[r, i], actions[lane, r, i], weight)
        members[lane][r][mode].append(i)

    def draw_states(count: int) -> np.ndarray:
        return np.stack([centre + g.uniform(-region, region, size=(count, dim)) for g in streams[:runs]])

    def weights_of(costs: np.ndarray) -> np.ndarray:  # (lanes, runs, ...) -> the C entries
        return np.stack([sample_weights(costs[lane], w, s.temperature) for lane, w in enumerate(weightings)])

    def at(obstacles: np.ndarray, chosen: np.ndarray) -> Mapping[str, np.ndarray]:
        """The evaluator on per-run obstacles (runs, ..., d), the same for every weighting, and
        actions (lanes, runs, ..., 2)."""
        tiled = np.broadcast_to(obstacles, (lanes, *obstacles.shape))
        return evaluate(tiled.reshape(-1, dim), chosen.reshape(-1, 2))

    # 1. initial samples, every weighting and run in one call
    states[:, :n_init] = draw_states(n_init)
    actions[:, :, :n_init] = np.stack([g.uniform(s.low, s.high, size=(n_init, 2)) for g in streams[:runs]])
    store(slice(0, n_init), at(states[:, :n_init], actions[:, :, :n_init]), (n_init,))
    if "cost" not in trial:
        raise ValueError(f"the evaluator returned {sorted(trial)}; it must return a 'cost'")
    weight = weights_of(trial["cost"][:, :, :n_init])
    initial_mode = s.mode_of(actions[0, :, :n_init])
    for lane in range(lanes):
        for r in range(runs):
            for i in range(n_init):
                add(lane, r, int(initial_mode[r, i]), i, weight[lane, r, i])

    def greedy_at(lane: int, r: int, query: np.ndarray) -> np.ndarray:
        """A run's greedy actions at states (m, d): each state's from the component whose own
        samples cost least there (kernel-weighted mean of their costs)."""
        if s.modes == 1:
            return greedy_actions(policies[lane][r][0], query, s.greedy)
        options = np.stack([greedy_actions(p, query, s.greedy) for p in policies[lane][r]])  # (modes, m, 2)
        costs = trial["cost"][lane, r]
        local = np.stack([local_cost(states[r, idx], costs[idx], query, s.bandwidth) for idx in members[lane][r]])
        return options[np.argmin(local, axis=0), np.arange(len(query))]

    def greedy_at_centre():
        chosen = np.array([[greedy_at(lane, r, centre[None])[0] for r in range(runs)] for lane in range(lanes)])
        scores = at(np.tile(centre, (runs, 1)), chosen)
        return chosen, {name: np.asarray(v).reshape(lanes, runs) for name, v in scores.items()}

    probes, probe_costs = [], []
    indices = range(n_init, total)
    # 2. trials: each run of each weighting asks its own policy, all are evaluated together
    for i in track(indices, n_trials) if track is not None else indices:
        if (i - n_init) % s.probe_every == 0:
            probes.append(i - n_init)
            probe_costs.append(greedy_at_centre()[1]["cost"])
        states[:, i] = draw_states(1)[:, 0]
        mode = (i - n_init) % s.modes  # the components take turns
        for r in range(runs):
            query = states[r, i][None]
            predicted = [policies[lane][r][mode].predict(query) for lane in range(lanes)]
            noise = streams[r].standard_normal(2)
            for lane, (mean, variance) in enumerate(predicted):
                actions[lane, r, i] = mean[0] + s.exploration * np.sqrt(variance[0]) * noise
        store(i, at(states[:, i], actions[:, :, i]), ())
        weight = weights_of(trial["cost"][:, :, i])
        for lane in range(lanes):
            for r in range(runs):
                add(lane, r, mode, i, weight[lane, r])

    # 3. the greedy policies at the centre, and at held-out obstacles from their own stream
    greedy, greedy_scores = greedy_at_centre()
    probes.append(n_trials)
    probe_costs.append(greedy_scores["cost"])
    heldout = centre + streams[runs].uniform(-region, region, size=(s.heldout, dim))
    heldout_actions = np.array([[greedy_at(lane, r, heldout) for r in range(runs)] for lane in range(lanes)])  # (W, R, H, 2)
    held = at(np.broadcast_to(heldout, (runs, *heldout.shape)), heldout_actions)
    held = {name: np.asarray(v).reshape(lanes, runs, -1) for name, v in held.items()}
    probe_cost = np.stack(probe_costs, axis=2)  # (W, R, P)
    return {
        w: Learning(
            state=states,
            action=actions[lane],
            scores={name: values[lane] for name, values in trial.items()},
            initial=n_init,
            probe_trial=np.asarray(probes),
            probe_cost=probe_cost[lane],
            greedy_action=greedy[lane],
            greedy={name: values[lane] for name, values in greedy_scores.items()},
            heldout_state=heldout,
            heldout_action=heldout_actions[lane],
            heldout={name: values[lane] for name, values in held.items()},
        )
        for lane, w in enumerate(weightings)
    }


def local_cost(states: np.ndarray, costs: np.ndarray, query: np.ndarray, bandwidth: float) -> np.ndarray:
    """The kernel-weighted mean cost of samples (n, d), (n,) at query states (m, d), shape (m,):
    what a component's own samples say it costs there; +inf for a component with no samples."""
    if len(costs) == 0:
        return np.full(len(query), np.inf)
    k = gaussian_kernel(states, query, bandwidth)  # (n, m)
    total = k.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (k * costs[:, None]).sum(axis=0) / total, np.inf)


def greedy_actions(policy: Crkr, states: np.ndarray, rule: str) -> np.ndarray:
    """A learned policy's greedy actions at states (m, d), shape (m, 2).

    ``mean`` is CrKR's mean (24). ``local_best`` is the action of the cheapest stored sample
    within one kernel bandwidth of each state, CrKR's mean where no sample is that near: where
    the cost landscape splits into two basins (an obstacle dead ahead, passed on either side),
    the kernel's mean averages actions across the split and may land between the basins, while
    the best nearby sample sits in one of them. A sample's C entry is a monotone function of its
    cost under either weighting, so the cheapest is the one of least entry.
    """
    mean, _ = policy.predict(states)
    if rule == "mean" or policy.n == 0:
        return mean
    n = policy.n
    distance = np.linalg.norm(np.asarray(states, dtype=float)[:, None, :] - policy.states[None, :n], axis=2)  # (m, n)
    near = distance <= policy.bandwidth
    best = np.argmin(np.where(near, policy.costs[None, :n], np.inf), axis=1)
    return np.where(near.any(axis=1)[:, None], policy.actions[best], mean)


def sample_weights(costs: np.ndarray, weights: str, temperature: float) -> np.ndarray:
    """The entries of CrKR's C = diag(w) for costs c (any shape, positive): ``cost`` gives w = c
    (eq. 25 as printed); ``reward`` gives w = exp(c / T) (Kober et al. 2012, reward-weighted).

    A weight that overflows (c / T above ~709) is a ValueError naming the cost and T: an infinite
    ridge would silently drop the sample, and a larger T is the remedy."""
    costs = np.asarray(costs, dtype=float)
    if weights == "cost":
        return costs
    with np.errstate(over="ignore"):
        out = np.exp(costs / temperature)
    if not np.all(np.isfinite(out)):
        worst = float(np.max(costs))
        raise ValueError(f"the reward weight exp(c / T) overflows at cost {worst:.6g} with T = {temperature:g}; raise the temperature")
    return out


def median_run(costs) -> int:
    """The run of median cost, argsort(costs)[R // 2] (the upper middle one for an even R): the
    run whose greedy policy control tracks and the report names."""
    costs = np.asarray(costs, dtype=float)
    return int(np.argsort(costs)[costs.shape[0] // 2])


def at_fixed(evaluate: Evaluate, obstacles: np.ndarray, action: np.ndarray) -> Mapping[str, np.ndarray]:
    """The evaluator's scores of one fixed action (2,) at every obstacle (H, d): a fixed-parameter
    policy to compare a learned one with."""
    return evaluate(obstacles, np.tile(action, (len(obstacles), 1)))


def share(mask) -> float:
    """The share of True in ``mask``, NaN for an empty one (a share of nothing is undecided)."""
    return float(np.mean(mask)) if np.size(mask) else float("nan")
