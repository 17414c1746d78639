"""The synthetic demonstrations follow the random model synthetic_joint_demos documents, checked
one ingredient at a time over many draws: the durations' clipped spread, a timing warp that stays
monotone, the deviation's amplitude at the end, and white sensor noise of the stated std (the
mutation campaign's survivors in pipeline/core/demos.py). Sign flips of a symmetric draw give
the same model and are not tested."""

from __future__ import annotations

import numpy as np

from pipeline.core.demos import synthetic_joint_demos
from tests.test_edges_demos import demo_kwargs

START, VIA, END = np.array([0.0, 0.5]), np.array([1.0, 1.0]), np.array([2.0, 1.5])  # monotone in both joints


def test_durations_spread_as_documented_and_are_clipped_at_two_spreads():
    demos = synthetic_joint_demos(START, VIA, END, **demo_kwargs(count=400, duration_spread=0.1, rng=np.random.default_rng(5)))
    durations = np.array([t[-1] for t, _, _ in demos])
    # T_m = 2 (1 + 0.1 z), z ~ N(0, 1) clipped to +-2: within [1.6, 2.4], both clips reached
    assert durations.min() >= 1.6 - 1e-12 and durations.max() <= 2.4 + 1e-12
    assert np.sum(np.isclose(durations, 1.6)) >= 2 and np.sum(np.isclose(durations, 2.4)) >= 2
    assert abs(durations.mean() - 2.0) < 0.03
    assert 0.17 < durations.std() < 0.22  # 0.2 x std of a clipped normal (0.98)


def test_a_timing_warp_within_its_documented_range_keeps_the_motion_monotone():
    # |c| = |warp z| <= 2 x 0.45 < 1: the warped phase is monotone, so a monotone nominal path
    # stays monotone (a teacher does not move back and forth along the path).
    for t, q, _ in synthetic_joint_demos(START, VIA, END, **demo_kwargs(count=300, warp=0.45, rng=np.random.default_rng(6))):
        assert np.all(np.diff(q, axis=0) >= -1e-12)
    # and the warp is there: timings differ between demonstrations
    quarter = [q[50, 0] for _, q, _ in synthetic_joint_demos(START, VIA, END, **demo_kwargs(count=50, warp=0.45, rng=np.random.default_rng(6)))]
    assert np.std(quarter) > 0.01  # (at u = 1/2 the warp is 0)


def test_the_deviation_at_the_end_has_the_documented_amplitude():
    # deviation sum_k c_k sin(k pi s / 2) / k at s = 1: variance deviation^2 (1 + 0 + 1/9)
    demos = synthetic_joint_demos(START, VIA, END, **demo_kwargs(count=1000, deviation=0.1, rng=np.random.default_rng(7)))
    ends = np.array([q[-1] - END for _, q, _ in demos])
    np.testing.assert_allclose(ends.std(axis=0), 0.1 * np.sqrt(10 / 9), rtol=0.08)
    middles = np.array([q[100] - VIA for _, q, _ in demos])  # s = 1/2: sin(pi/4), 1/2 sin(pi/2), 1/3 sin(3pi/4)
    np.testing.assert_allclose(middles.std(axis=0), 0.1 * np.sqrt(0.5 + 0.25 + 0.5 / 9), rtol=0.08)


def test_sensor_noise_is_white_with_the_stated_std_on_q_and_qd():
    clean = synthetic_joint_demos(START, VIA, END, **demo_kwargs(count=20, rng=np.random.default_rng(8)))
    noisy = synthetic_joint_demos(START, VIA, END, **demo_kwargs(count=20, noise=0.01, velocity_noise=0.05,
                                                                 rng=np.random.default_rng(8)))
    dq = np.concatenate([qn - qc for (_, qc, _), (_, qn, _) in zip(clean, noisy)])
    dqd = np.concatenate([vn - vc for (_, _, vc), (_, _, vn) in zip(clean, noisy)])
    for diff, std in ((dq, 0.01), (dqd, 0.05)):
        assert abs(diff.mean()) < 0.1 * std
        np.testing.assert_allclose(diff.std(axis=0), std, rtol=0.05)
        assert np.max(np.abs(diff)) < 6 * std  # Gaussian tails, not a ratio of normals
        # white: successive samples uncorrelated (one offset per demonstration would be 1)
        assert abs(np.corrcoef(diff[:-1, 0], diff[1:, 0])[0, 1]) < 0.1
