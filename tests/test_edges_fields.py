"""Edge regimes of core.fields: Fajen (12)-(14) with the obstacle almost dead ahead and almost dead
behind, around and across the _PARALLEL threshold, against a closed form evaluated in exact
rational arithmetic; batched parameters and a mixed cut-off batch; Khatib's closed form at its
boundaries; both fields past the float range in the toy's rollouts (lamic's DivergenceError at its
step, never numpy's warning)."""

from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np
import pytest

from pipeline.core import dmp, fields
from pipeline.core.demos import toy_path
from pipeline.core.fields import fajen, khatib

EPS = np.finfo(float).eps


def exact_fajen(x, xd, o, gamma, beta, cutoff=False):
    """Eq. (12)-(14) evaluated from the float inputs in exact rational arithmetic, rounded once:
    p = gamma phi exp(-beta phi) (xd (xd . a) - a |xd|^2) / |a x xd|, phi = atan2(|a x xd|, a . xd).
    Returns (p, sin phi)."""
    a = [Fraction(float(oi)) - Fraction(float(xi)) for oi, xi in zip(o, x)]
    v = [Fraction(float(vi)) for vi in xd]
    along = sum(ai * vi for ai, vi in zip(a, v))
    speed2 = sum(vi * vi for vi in v)
    if len(a) == 2:
        cross2 = (a[0] * v[1] - a[1] * v[0]) ** 2
    else:
        c = (a[1] * v[2] - a[2] * v[1], a[2] * v[0] - a[0] * v[2], a[0] * v[1] - a[1] * v[0])
        cross2 = sum(ci * ci for ci in c)
    scale2 = sum(ai * ai for ai in a) * speed2
    sin = float(np.sqrt(float(cross2 / scale2)))
    if cross2 <= Fraction(fields._PARALLEL) ** 2 * scale2 or (cutoff and along <= 0):
        return np.zeros(len(a)), sin
    across = np.sqrt(float(cross2))
    phi = float(np.arctan2(across, float(along)))
    numerator = np.array([float(vi * along - ai * speed2) for vi, ai in zip(v, a)])
    return gamma * phi * np.exp(-beta * phi) * numerator / across, sin


def rotation2(angle):
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


# |sin phi| on both sides of _PARALLEL = 1e-12 and well above it
SINES = [1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-11, 3e-12, 1.05e-12, 0.95e-12, 3e-13, 1e-15]


@pytest.mark.parametrize("behind", [False, True], ids=["ahead", "behind"])
@pytest.mark.parametrize("sine", SINES)
@pytest.mark.parametrize(("beta", "unit"), [(0.5, 1.0), (20 / np.pi, 1.0), (1.8, 1e3), (1.8, 1e-3)])
def test_fajen_near_parallel_matches_the_exact_closed_form_in_2d(sine, behind, beta, unit):
    # A generic frame (turned by 0.7 rad), so no component is exactly zero and no cancellation is
    # avoided by luck; the obstacle at phi = asin(sine) or pi - asin(sine), either side. ``unit``
    # rescales distances and speeds (m -> mm or km): every threshold is relative, so nothing changes.
    turn = rotation2(0.7)
    xd = turn @ np.array([0.83 * unit, 0.0])
    x = np.array([0.11, -0.23]) * unit
    gamma = 1500.0
    for side in (1.0, -1.0):
        local = np.array([-np.sqrt(1 - sine**2) if behind else np.sqrt(1 - sine**2), side * sine])
        o = x + turn @ (0.37 * unit * local)
        expected, sin = exact_fajen(x, xd, o, gamma, beta)
        p = fajen(x, xd, o, gamma, beta)
        if sin <= 0.99e-12:
            assert np.all(p == 0.0), (sine, p)
            continue
        assert sin >= 1.01e-12  # the case is clearly on one side of the threshold
        # the magnitude stays near gamma |xd| phi exp(-beta phi): near pi it is the field's largest
        # backward value, which Lagrange's identity alone got wrong by up to a factor of 100
        phi = np.pi - np.arcsin(sin) if behind else np.arcsin(sin)
        # the float inputs carry a relative error of order eps / sin: that is the precision, and
        # where Lagrange's identity is still used (|sin phi| >= 1e-2) its eps / sin^2
        rel = 16 * EPS / sin * (1.0 / sin if sin >= 0.5 * fields._CANCELLATION else 1.0)
        assert np.linalg.norm(p) == pytest.approx(gamma * 0.83 * unit * phi * np.exp(-beta * phi), rel=rel)
        # elementwise against the exact form
        tol = rel * np.linalg.norm(expected)
        np.testing.assert_allclose(p, expected, rtol=0, atol=tol)
        # perpendicular to the motion, towards the side away from the obstacle
        assert np.dot(p, turn @ np.array([0.0, side])) == pytest.approx(-np.linalg.norm(p), rel=max(1e-12, rel**2))
        assert abs(np.dot(p, xd)) <= tol * np.linalg.norm(xd)


@pytest.mark.parametrize("sine", [1e-3, 1e-7, 1e-10, 2e-12, 0.5e-12])
@pytest.mark.parametrize("behind", [False, True], ids=["ahead", "behind"])
def test_fajen_near_parallel_matches_the_exact_closed_form_in_3d(sine, behind):
    rng = np.random.default_rng(11)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    x = np.array([0.2, -0.1, 0.4])
    xd = q[:, 0] * 0.6
    local = np.array([-np.sqrt(1 - sine**2) if behind else np.sqrt(1 - sine**2), sine, 0.0])
    o = x + 0.5 * (q @ local)
    expected, sin = exact_fajen(x, xd, o, 800.0, 1.8)
    p = fajen(x, xd, o, 800.0, 1.8)
    if sin <= 0.99e-12:
        assert np.all(p == 0.0)
        return
    assert sin >= 1.01e-12
    np.testing.assert_allclose(p, expected, rtol=0, atol=16 * EPS / sin * np.linalg.norm(expected))
    phi = np.pi - np.arcsin(sin) if behind else np.arcsin(sin)
    assert np.linalg.norm(p) == pytest.approx(800.0 * 0.6 * phi * np.exp(-1.8 * phi), rel=16 * EPS / sin)


def test_fajen_behind_flips_sign_across_the_line_of_motion_and_is_zero_on_it():
    # phi -> pi from either side: the magnitude tends to gamma |xd| pi exp(-beta pi), the turning
    # sense flips, and exactly on the line (r = 0) the field is 0 (turning sense undefined).
    xd = np.array([1.0, 0.0])
    peak_back = 100.0 * np.pi * np.exp(-0.5 * np.pi)
    up = fajen(np.zeros(2), xd, np.array([-1.0, 1e-9]), 100.0, 0.5)
    down = fajen(np.zeros(2), xd, np.array([-1.0, -1e-9]), 100.0, 0.5)
    on = fajen(np.zeros(2), xd, np.array([-1.0, 0.0]), 100.0, 0.5)
    phi = np.pi - np.arctan2(1e-9, 1.0)
    np.testing.assert_allclose(up, [0.0, -100.0 * phi * np.exp(-0.5 * phi)], rtol=1e-15, atol=1e-20)
    np.testing.assert_allclose(down, -up, rtol=0, atol=0)
    assert np.linalg.norm(up) == pytest.approx(peak_back, rel=1e-8)
    assert np.all(on == 0.0)
    # with the old cut-off, all three are zero
    for o in ([-1.0, 1e-9], [-1.0, -1e-9], [-1.0, 0.0]):
        assert np.all(fajen(np.zeros(2), xd, np.array(o), 100.0, 0.5, cutoff=True) == 0.0)


def test_fajen_closed_form_on_a_grid_of_angles_in_an_axis_frame():
    # x = 0, xd = (s, 0), o = L (cos phi, sin phi): p = (0, -sign(sin phi) gamma s phi exp(-beta phi))
    phi = np.array([0.01, 0.3, 1.0, np.pi / 2, 2.0, 3.0, 3.14])
    s, length, gamma, beta = 0.4, 2.5, 300.0, 1.3
    o = length * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    p = fajen(np.zeros(2), np.array([s, 0.0]), o, gamma, beta)
    np.testing.assert_allclose(p[:, 1], -gamma * s * phi * np.exp(-beta * phi), rtol=1e-13)
    np.testing.assert_allclose(p[:, 0], 0.0, atol=1e-13 * gamma * s)
    below = fajen(np.zeros(2), np.array([s, 0.0]), o * [1.0, -1.0], gamma, beta)
    np.testing.assert_allclose(below, p * [1.0, -1.0], rtol=1e-13, atol=1e-13 * gamma * s)
    # gamma is linear, the field scales with |xd| (speed doubles -> p doubles)
    np.testing.assert_allclose(fajen(np.zeros(2), np.array([2 * s, 0.0]), o, gamma, beta), 2 * p, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(fajen(np.zeros(2), np.array([s, 0.0]), o, 3 * gamma, beta), 3 * p, rtol=1e-13, atol=1e-13)


def test_fajen_per_row_parameters_and_obstacles_equal_row_by_row_calls():
    rng = np.random.default_rng(3)
    x, xd, o = rng.standard_normal((3, 7, 3))
    gamma = rng.uniform(10, 1000, 7)
    beta = rng.uniform(0.5, 8, 7)
    batch = fajen(x, xd, o, gamma, beta)
    rows = np.stack([fajen(x[i], xd[i], o[i], gamma[i], beta[i]) for i in range(7)])
    np.testing.assert_allclose(batch, rows, rtol=1e-14, atol=1e-14)


def test_fajen_cutoff_on_a_mixed_batch_zeroes_exactly_the_rows_behind():
    xd = np.array([[1.0, 0.0]] * 4)
    o = np.array([[1.0, 0.5], [-1.0, 0.5], [0.2, -1.0], [-0.01, -1.0]])  # ahead, behind, ahead, behind
    cut = fajen(np.zeros((4, 2)), xd, o, 50.0, 2.0, cutoff=True)
    full = fajen(np.zeros((4, 2)), xd, o, 50.0, 2.0)
    np.testing.assert_array_equal(cut[[0, 2]], full[[0, 2]])
    assert np.all(cut[[1, 3]] == 0.0) and np.all(np.linalg.norm(full[[1, 3]], axis=1) > 0.5)
    # the obstacle exactly abeam (a . xd = 0) counts as behind under the cut-off, not without it,
    # alone and beside a row that is ahead
    abeam = np.array([0.0, 1.0])
    assert np.all(fajen(np.zeros(2), np.array([1.0, 0.0]), abeam, 50.0, 2.0, cutoff=True) == 0.0)
    pair = fajen(np.zeros((2, 2)), xd[:2], np.stack([abeam, o[0]]), 50.0, 2.0, cutoff=True)
    assert np.all(pair[0] == 0.0)
    np.testing.assert_array_equal(pair[1], full[0])
    np.testing.assert_allclose(
        fajen(np.zeros(2), np.array([1.0, 0.0]), abeam, 50.0, 2.0), [0.0, -50.0 * np.pi / 2 * np.exp(-np.pi)], rtol=1e-15
    )


def test_khatib_closed_form_inside_on_and_beyond_rho0():
    o = np.array([0.3, -0.2, 0.1])
    eta, rho0 = 0.07, 0.2
    direction = np.array([2.0, -1.0, 2.0]) / 3.0
    for rho in (0.01, 0.1, 0.1999):
        x = o + rho * direction
        rho = np.linalg.norm(x - o)  # the float position's own distance
        p = khatib(x, o, eta, rho0)
        np.testing.assert_allclose(p, eta * (1 / rho - 1 / rho0) / rho**3 * (x - o), rtol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(p), eta * (1 / rho - 1 / rho0) / rho**2, rtol=1e-14)
    # on the sphere the potential's gradient is 0; just beyond it and at the obstacle, exactly 0
    assert np.linalg.norm(khatib(o + rho0 * direction, o, eta, rho0)) <= 1e-12
    assert np.all(khatib(o + 0.20001 * direction, o, eta, rho0) == 0.0)
    assert np.all(khatib(o, o, eta, rho0) == 0.0)
    # rows with their own obstacle and gain
    xs = np.stack([o + 0.05 * direction, o + 0.05 * direction])
    both = khatib(xs, np.stack([o, o]), np.array([eta, 2 * eta]), rho0)
    np.testing.assert_allclose(both[1], 2 * both[0], rtol=1e-15)


def toy_rollout(coupling, *, bump: float = 0.05, box: bool = True) -> dmp.Rollout:
    """The rollout train-cdmp runs on configs/toy.yaml (its DMP, step and 1 m divergence box), under
    ``coupling``, every RuntimeWarning made an error: none may come before lamic's own."""
    t, x = toy_path([0.0, 0.0], [1.0, 0.0], bump, 0.2, 201)
    model = dmp.fit(t, x, n_basis=30, alpha=4.0, kp=400.0, kv=40.0, ridge=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        return dmp.rollout(model, dt=1e-3, n_steps=200, coupling=coupling,
                           box=(x.min(axis=0) - 1.0, x.max(axis=0) + 1.0) if box else None)  # fmt: skip


TOY_OBSTACLE = np.array([0.3, 0.0])
BETA = 20 / np.pi
# A field past the float range, (coupling, rollout keywords, step, reason) in the toy's rollouts
FIELD_OVERFLOWS = {
    # 1e308 phi overflows from the first step
    "Fajen gamma phi (gamma = 1e308)": (
        lambda t, q, qd: fajen(q, qd, TOY_OBSTACLE, 1e308, BETA), {}, 0, "the coupling term is not finite"),
    # the obstacle comes ahead at step 3, where |a x xd| is small: gamma phi exp(-beta phi) / |a x xd|
    # overflows (at gamma = 5e306 it does not, and the state leaves the box at step 4)
    "Fajen / |a x xd| (gamma = 1e307, cut-off)": (
        lambda t, q, qd: fajen(q, qd, TOY_OBSTACLE, 1e307, BETA, cutoff=True), {}, 3, "the coupling term is not finite"),
    # no box: the state, flung past 1e284 m at step 1, overflows a . xd inside the field
    "Fajen of a diverged state (gamma = 1e300, no box)": (
        lambda t, q, qd: fajen(q, qd, TOY_OBSTACLE, 1e300, BETA), dict(box=False), 1, "the coupling term is not finite"),
    # the path enters rho0 at step 59, where eta (1/rho - 1/rho0) / rho^3 overflows
    "Khatib eta / rho^3 (eta = 1e307)": (
        lambda t, q, qd: khatib(q, TOY_OBSTACLE, 1e307, 0.15), {}, 59, "the coupling term is not finite"),
}  # fmt: skip


@pytest.mark.parametrize("case", FIELD_OVERFLOWS)
def test_a_field_past_the_float_range_is_a_divergence_error_at_its_step_not_a_warning(case):
    coupling, keywords, step, reason = FIELD_OVERFLOWS[case]
    with pytest.raises(dmp.DivergenceError) as err:
        toy_rollout(coupling, **keywords)
    assert (err.value.step, err.value.reason) == (step, reason)


@pytest.mark.parametrize(
    ("coupling", "bump"),
    [
        # the path stays beyond rho0: eta (1/rho - 1/rho0) / rho^3 overflows only where it is not used
        (lambda t, q, qd: khatib(q, np.array([0.3, 1.0]), 1e308, 0.15), 0.05),
        # a straight path aimed at the obstacle (r = 0): gamma phi overflows only where it is not used
        (lambda t, q, qd: fajen(q, qd, TOY_OBSTACLE, 1e308, BETA), 0.0),
    ],
    ids=["Khatib eta = 1e308 beyond rho0", "Fajen gamma = 1e308 with r = 0"],
)
def test_an_overflow_in_a_discarded_branch_is_no_divergence_and_no_warning(coupling, bump):
    # the field is exactly 0 there, so the rollout is the unforced one, bit for bit
    out = toy_rollout(coupling, bump=bump)
    np.testing.assert_array_equal(out.coupling, 0.0)
    np.testing.assert_array_equal(out.q, toy_rollout(None, bump=bump).q)


def test_fajen_under_the_cutoff_gives_a_row_behind_zero_whatever_the_other_rows_and_its_speed():
    # row 1 moves at 1e200 m/s away from its obstacle: |xd|^2 overflows in its unused direction, and
    # 0 * inf made it NaN beside a row ahead (row 0) but 0 alone; it is 0 either way, as in
    # core.rollout_kernel, which sees one row at a time. (Inside a rollout, which silences numpy.)
    x = np.zeros((2, 3))
    xd = np.array([[1.0, 0.0, 0.0], [-1e200, 0.0, 0.0]])
    o = np.array([[1.0, 0.2, 0.0], [1.0, 0.2, 0.0]])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        both = fajen(x, xd, o, 500.0, 2.0, cutoff=True)
        alone = fajen(x[1], xd[1], o[1], 500.0, 2.0, cutoff=True)
        ahead = fajen(x[0], xd[0], o[0], 500.0, 2.0, cutoff=True)
    np.testing.assert_array_equal(both[1], 0.0)
    np.testing.assert_array_equal(alone, 0.0)
    np.testing.assert_array_equal(both[0], ahead)
    assert np.linalg.norm(ahead) > 1.0
