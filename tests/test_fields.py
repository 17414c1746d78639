"""The Fajen (12)-(14) and Khatib (32) coupling terms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pipeline.core.fields import fajen, khatib

vectors3 = st.lists(st.floats(-2, 2), min_size=3, max_size=3).map(np.array)


@settings(max_examples=100, deadline=None)
@given(x=vectors3, v=vectors3, o=vectors3)
def test_fajen_with_cutoff_is_zero_when_the_obstacle_is_behind_the_motion(x, v, o):
    # Behind by more than rounding: at phi = pi/2 the cut-off switches the field off, and the sign
    # of a . v there depends on the order of summation (np.dot against the field's own sum).
    a = o - x
    assume(np.dot(a, v) < -1e-12 * np.linalg.norm(a) * np.linalg.norm(v))
    assert np.all(fajen(x, v, o, gamma=1e6, beta=1.0, cutoff=True) == 0.0)


@settings(max_examples=100, deadline=None)
@given(x=vectors3, v=vectors3, o=vectors3, gamma=st.floats(0, 1e4), beta=st.floats(0.1, 20))
def test_fajen_cutoff_changes_nothing_ahead_of_the_motion(x, v, o, gamma, beta):
    # clearly ahead: a dot product within rounding of 0 may take either sign
    assume(np.dot(o - x, v) > 1e-9 * np.linalg.norm(o - x) * np.linalg.norm(v))
    assert np.array_equal(fajen(x, v, o, gamma, beta, cutoff=True), fajen(x, v, o, gamma, beta))


@pytest.mark.parametrize("beta", [20 / np.pi, 1.8, 0.5])
def test_fajen_as_printed_is_continuous_across_a_right_angle(beta):
    # the obstacle at angle phi from the velocity, phi swept through pi/2 in steps of 1e-7 rad
    phi = np.pi / 2 + np.linspace(-1e-6, 1e-6, 21)
    o = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    p = fajen(np.zeros(2), np.array([1.0, 0.0]), o, gamma=1000.0, beta=beta)
    peak = 1000.0 * np.exp(-1.0) / beta  # max of gamma |xd| phi exp(-beta phi), at phi = 1/beta
    assert np.abs(np.diff(p, axis=0)).max() <= 1e-5 * peak
    # and it is what (12) gives there: magnitude gamma |xd| phi exp(-beta phi), never zero
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 1000.0 * phi * np.exp(-beta * phi), rtol=1e-9)


@settings(max_examples=100, deadline=None)
@given(x=vectors3, v=vectors3, o=vectors3, gamma=st.floats(0, 1e4), beta=st.floats(0.1, 20))
def test_fajen_turns_the_velocity_away_from_the_obstacle(x, v, o, gamma, beta):
    a = o - x
    assume(np.linalg.norm(a) > 1e-3 and np.linalg.norm(v) > 1e-3)
    cos = np.dot(a, v) / (np.linalg.norm(a) * np.linalg.norm(v))
    assume(-1.0 + 1e-9 < cos < 1.0 - 1e-9)
    p = fajen(x, v, o, gamma, beta)
    phi = np.arccos(cos)
    scale = max(1.0, gamma * np.linalg.norm(v))
    assert np.linalg.norm(p) == pytest.approx(gamma * np.linalg.norm(v) * phi * np.exp(-beta * phi), rel=1e-6, abs=1e-12)
    assert abs(np.dot(p, v)) <= 1e-9 * scale * np.linalg.norm(v)  # R turns xd by pi/2
    assert np.dot(p, a) <= 1e-9 * scale * np.linalg.norm(a)  # ... away from the obstacle


def test_fajen_defines_the_degenerate_cases_as_zero():
    o = np.array([1.0, 0.0])
    # heading straight at the obstacle: r = 0, so no steering (a straight demo is never deflected)
    assert np.all(fajen(np.zeros(2), np.array([1.0, 0.0]), o, 2000.0, 6.4) == 0.0)
    # at rest, and on the obstacle itself
    assert np.all(fajen(np.zeros(2), np.zeros(2), o, 2000.0, 6.4) == 0.0)
    assert np.all(fajen(o, np.array([1.0, 1.0]), o, 2000.0, 6.4) == 0.0)


def test_fajen_in_the_plane_equals_fajen_in_space_at_z_zero():
    rng = np.random.default_rng(1)
    x, v, o = rng.standard_normal((3, 200, 2))
    o = o[0]
    planar = fajen(x, v, o, 50.0, 2.0)
    spatial = fajen(np.c_[x, np.zeros(200)], np.c_[v, np.zeros(200)], np.r_[o, 0.0], 50.0, 2.0)
    np.testing.assert_allclose(spatial[:, :2], planar, rtol=1e-12, atol=1e-12)
    assert np.all(spatial[:, 2] == 0.0)


@settings(max_examples=100, deadline=None)
@given(x=vectors3, o=vectors3, eta=st.floats(0, 10), rho0=st.floats(0.01, 1))
def test_khatib_is_zero_beyond_rho0(x, o, eta, rho0):
    assume(np.linalg.norm(x - o) > rho0)
    assert np.all(khatib(x, o, eta, rho0) == 0.0)


def test_khatib_is_minus_the_gradient_of_its_potential():
    o = np.array([0.3, 0.0])
    eta, rho0 = 0.12, 0.15

    def potential(x):
        rho = np.linalg.norm(x - o)
        return 0.5 * eta * (1 / rho - 1 / rho0) ** 2 if rho <= rho0 else 0.0

    for x in (np.array([0.25, 0.04]), np.array([0.38, -0.05]), np.array([0.3, 0.1])):
        h = 1e-7
        grad = np.array([(potential(x + h * e) - potential(x - h * e)) / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(khatib(x, o, eta, rho0), -grad, rtol=1e-5)
        assert np.dot(khatib(x, o, eta, rho0), x - o) > 0  # pushes away


def test_fields_refuse_mismatched_dimensions():
    with pytest.raises(ValueError, match="d in"):
        fajen(np.zeros(3), np.zeros(3), np.zeros(2), 1.0, 1.0)
    with pytest.raises(ValueError, match="d in"):
        khatib(np.zeros(4), np.zeros(4), 1.0, 1.0)
