"""Edge regimes of core.demos: the minimum-jerk profile's boundary conditions, the toy path's ends,
bump and degenerate chords, the synthetic demonstrations' fixed points, and resampling to a common
grid against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.core.demos import minimum_jerk, synthetic_joint_demos, to_common_grid, toy_path


def test_minimum_jerk_is_the_quintic_with_rest_to_rest_boundary_conditions():
    # 11 samples determine the polynomial: exactly 10 s^3 - 15 s^4 + 6 s^5, nothing else
    s = np.linspace(0.0, 1.0, 11)
    coef = np.polynomial.polynomial.polyfit(s, minimum_jerk(s), 7)
    np.testing.assert_allclose(coef, [0, 0, 0, 10, -15, 6, 0, 0], atol=1e-8)
    poly = np.polynomial.Polynomial([0, 0, 0, 10, -15, 6])
    d1, d2 = poly.deriv(1), poly.deriv(2)
    # position 0 -> 1, velocity and acceleration 0 at both ends
    assert minimum_jerk(np.array(0.0)) == 0.0 and minimum_jerk(np.array(1.0)) == 1.0
    assert d1(0.0) == d1(1.0) == d2(0.0) == d2(1.0) == 0.0
    # and the function's own derivatives, by complex step (exact to rounding) and differences
    h = 1e-20
    for end in (0.0, 1.0):
        assert abs(np.imag(minimum_jerk(np.array(end + 1j * h))) / h) <= 1e-12
        e = 1e-4
        second = (minimum_jerk(np.array(end + e)) - 2 * minimum_jerk(np.array(end)) + minimum_jerk(np.array(end - e))) / e**2
        assert abs(second) <= 1e-6
    # symmetric about the middle, peak velocity 15/8 there
    assert minimum_jerk(np.array(0.5)) == 0.5
    np.testing.assert_allclose(minimum_jerk(1 - s), 1 - minimum_jerk(s), atol=1e-15)
    assert np.imag(minimum_jerk(np.array(0.5 + 1j * h))) / h == pytest.approx(15 / 8, rel=1e-15)


@pytest.mark.parametrize("d", [2, 3])
def test_the_toy_path_starts_and_ends_at_rest_and_bumps_along_the_normal(d):
    start, goal = np.array([0.1, -0.3, 0.2])[:d], np.array([1.1, 0.2, -0.4])[:d]
    t, x = toy_path(start, goal, 0.15, 2.0, 201)
    np.testing.assert_array_equal(t, np.linspace(0.0, 2.0, 201))
    np.testing.assert_array_equal(x[0], start)
    np.testing.assert_allclose(x[-1], goal, rtol=0, atol=1e-15)
    chord = goal - start
    if d == 2:
        normal = np.array([-chord[1], chord[0]])
    else:  # the part of +y orthogonal to the chord
        normal = np.array([0.0, 1.0, 0.0]) - chord[1] / (chord @ chord) * chord
    normal /= np.linalg.norm(normal)
    # halfway in time: halfway along the chord, the full bump off it
    np.testing.assert_allclose(x[100], start + 0.5 * chord + 0.15 * normal, rtol=0, atol=1e-15)
    # rest at both ends: velocity from the quintic's first difference is O(dt^2)
    assert np.linalg.norm(x[1] - x[0]) < 1e-5 and np.linalg.norm(x[-1] - x[-2]) < 1e-5
    # the bump is orthogonal to the chord all along
    off = x - start - np.outer(minimum_jerk(t / 2.0), chord)
    np.testing.assert_allclose(off @ chord, 0.0, atol=1e-15)


def test_the_toy_path_with_a_chord_along_y_or_no_chord_has_no_bump():
    t, x = toy_path([0.0, 0.0, 0.0], [0.0, 2.0, 0.0], 0.3, 1.0, 11)
    np.testing.assert_allclose(x, np.outer(minimum_jerk(t), [0.0, 2.0, 0.0]), atol=1e-15)
    t, x = toy_path([0.5, 0.5], [0.5, 0.5], 0.3, 1.0, 11)
    np.testing.assert_array_equal(x, np.full((11, 2), 0.5))


def demo_kwargs(**over):
    kw = dict(via_at=0.5, count=3, duration=2.0, dt=0.01, deviation=0.0, duration_spread=0.0, warp=0.0,
              noise=0.0, velocity_noise=0.0, rng=np.random.default_rng(0))
    kw.update(over)
    return kw


def test_noise_free_synthetic_demos_pass_start_via_and_end_exactly():
    start, via, end = np.array([0.0, 0.5]), np.array([1.0, -0.5]), np.array([0.2, 0.3])
    demos = synthetic_joint_demos(start, via, end, **demo_kwargs())
    for t, q, qd in demos:
        assert t.shape == (201,) and t[-1] == 2.0
        np.testing.assert_allclose(q[0], start, atol=1e-15)
        np.testing.assert_allclose(q[100], via, atol=1e-15)  # minimum_jerk(1/2) = 1/2 = via_at
        np.testing.assert_allclose(q[-1], end, atol=1e-15)
        np.testing.assert_allclose(qd, np.gradient(q, t, axis=0, edge_order=2), rtol=1e-15)
    # a timing warp keeps both ends and the middle (sin(pi) = 0), a deviation keeps the start only
    for t, q, _ in synthetic_joint_demos(start, via, end, **demo_kwargs(warp=0.4, rng=np.random.default_rng(1))):
        np.testing.assert_allclose(q[[0, 100, -1]], [start, via, end], atol=1e-14)
    bent = synthetic_joint_demos(start, via, end, **demo_kwargs(deviation=0.2, rng=np.random.default_rng(2)))
    for t, q, _ in bent:
        np.testing.assert_allclose(q[0], start, atol=1e-15)
    assert max(np.abs(q[-1] - end).max() for _, q, _ in bent) > 1e-3


def test_demo_durations_stay_within_two_spreads():
    demos = synthetic_joint_demos(np.zeros(1), np.ones(1), np.zeros(1),
                                  **demo_kwargs(count=40, duration_spread=0.1, rng=np.random.default_rng(3)))
    durations = np.array([t[-1] for t, _, _ in demos])
    assert np.all(durations >= 2.0 * 0.8 - 1e-12) and np.all(durations <= 2.0 * 1.2 + 1e-12)
    for (t, q, qd), tm in zip(demos, durations):
        assert t.shape[0] == max(3, int(round(tm / 0.01)) + 1)


def test_resampling_linear_motions_to_the_mean_duration_is_exact():
    # q_m(t) = c (t - t0) / T_m over [t0, t0 + T_m] with qd = c / T_m: after resampling every
    # demonstration is c u on the common grid and its velocity c / T, T the mean duration
    c = np.array([1.0, -2.0])
    demos = []
    for t0, tm, k in ((0.0, 1.0, 11), (3.0, 2.0, 41), (-1.0, 1.5, 7)):
        t = t0 + np.linspace(0.0, tm, k)
        q = np.outer((t - t0) / tm, c)
        demos.append((t, q, np.tile(c / tm, (k, 1))))
    grid, q, qd, durations = to_common_grid(demos, 0.1)
    np.testing.assert_array_equal(durations, [1.0, 2.0, 1.5])
    np.testing.assert_allclose(grid, np.linspace(0.0, 1.5, 16), rtol=1e-15)
    for m in range(3):
        np.testing.assert_allclose(q[m], np.outer(grid / 1.5, c), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(qd[m], np.tile(c / 1.5, (16, 1)), rtol=1e-14)
    # a grid step above the duration still keeps 3 samples
    grid, *_ = to_common_grid(demos, 10.0)
    np.testing.assert_allclose(grid, [0.0, 0.75, 1.5])
