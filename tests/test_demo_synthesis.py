"""Synthetic demonstrations stay inside the joint limits for every seed, by construction."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.demos import synthetic_joint_demos

POSTURES = dict(start=[0.0, 0.5], via=[0.3, 0.2], end=[0.6, 0.06])  # joint 1 ends 0.06 rad above its lower bound 0
COMMON = dict(via_at=0.5, count=5, duration=2.0, dt=0.05, deviation=0.06, duration_spread=0.05, warp=0.05,
              noise=1e-3, velocity_noise=1e-3)
LOWER, UPPER = np.array([-1.0, 0.0]), np.array([1.0, 1.0])


def test_without_bounds_some_seeds_leave_the_limits_and_with_them_none_do():
    leave = 0
    for seed in range(40):
        free = synthetic_joint_demos(**POSTURES, **COMMON, rng=np.random.default_rng(seed))
        leave += any(np.any(q <= LOWER) or np.any(q >= UPPER) for _, q, _ in free)
        bounded = synthetic_joint_demos(**POSTURES, **COMMON, rng=np.random.default_rng(seed), lower=LOWER, upper=UPPER)
        assert all(np.all(q > LOWER) and np.all(q < UPPER) for _, q, _ in bounded)
    assert leave > 0  # the case is real: unbounded draws do cross the limit


def test_a_seed_whose_draws_stay_inside_is_unchanged_by_the_bounds():
    for seed in range(40):
        free = synthetic_joint_demos(**POSTURES, **COMMON, rng=np.random.default_rng(seed))
        if any(np.any(q <= LOWER) or np.any(q >= UPPER) for _, q, _ in free):
            continue
        bounded = synthetic_joint_demos(**POSTURES, **COMMON, rng=np.random.default_rng(seed), lower=LOWER, upper=UPPER)
        for (t0, q0, qd0), (t1, q1, qd1) in zip(free, bounded):
            assert np.array_equal(t0, t1) and np.array_equal(q0, q1) and np.array_equal(qd0, qd1)


def test_postures_outside_the_bounds_are_an_error_after_a_bounded_number_of_draws():
    with pytest.raises(ValueError, match="3 draws of demonstration 0 all leave the joint limits"):
        synthetic_joint_demos(**{**POSTURES, "end": [0.6, -0.1]}, **COMMON, rng=np.random.default_rng(0),
                              lower=LOWER, upper=UPPER, tries=3)
