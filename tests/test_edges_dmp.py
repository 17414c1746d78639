"""Edge regimes of core.dmp: a rollout past tau against the spring-damper's closed forms, the
integration scheme against an independent re-derivation, the fit's target on a demonstration whose
derivatives are exact, the basis, the damped inverse between 0 and its damping, tanh bounds, and
rollouts whose arithmetic overflows (lamic's DivergenceError at its step, never numpy's warning)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pipeline.core import dmp


def spring(start, velocity, goal, *, tau=1.0, kp=100.0, kv=20.0, alpha=4.0, n_basis=5):
    centres, widths = dmp.basis(n_basis, alpha)
    return dmp.Dmp(
        weights=np.zeros((len(start), n_basis)),
        start=np.asarray(start, dtype=float),
        goal=np.asarray(goal, dtype=float),
        start_velocity=np.asarray(velocity, dtype=float),
        tau=tau,
        kp=kp,
        kv=kv,
        alpha=alpha,
        centres=centres,
        widths=widths,
    )


def test_an_unforced_dmp_is_the_semi_implicit_euler_spring_damper_in_closed_form():
    # weights 0: tau^2 e'' = -Kp e - tau Kv e' with e = xi - g. One step of the scheme is the linear
    # map [v, e] -> [v + h (-Kp e - tau Kv v) / tau^2, e + dt v'], so step k is a matrix power.
    tau, kp, kv, dt = 0.8, 64.0, 12.0, 0.01
    model = spring([0.3, -1.2], [0.5, 2.0], [1.0, 0.5], tau=tau, kp=kp, kv=kv)
    n = 400  # 5 tau
    out = dmp.rollout(model, dt=dt, n_steps=n)
    g = dt / tau**2
    step = np.array([[1.0 - g * tau * kv, -g * kp], [dt * (1.0 - g * tau * kv), 1.0 - dt * g * kp]])
    state = np.stack([model.start_velocity, model.start - model.goal])  # (2, dims)
    for k in (1, 37, 100, 250, 400):
        expected = np.linalg.matrix_power(step, k) @ state
        np.testing.assert_allclose(out.xid[0, k], expected[0], rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(out.xi[0, k] - model.goal, expected[1], rtol=1e-11, atol=1e-13)
    np.testing.assert_array_equal(out.t, np.arange(n + 1) * dt)
    np.testing.assert_array_equal(out.q, out.xi)  # no bounds: physical = DMP coordinates
    np.testing.assert_array_equal(out.coupling, 0.0)


def test_past_tau_the_motion_follows_the_critically_damped_tail_and_converges_to_its_goal():
    # Kv = 2 sqrt(Kp): e(t) = (e0 + (w e0 + v0) t) exp(-w t), w = sqrt(Kp) / tau (continuous time);
    # the scheme is first order, so the gap to it shrinks tenfold with dt.
    tau, kp = 0.5, 100.0
    kv = 2 * np.sqrt(kp)
    w = np.sqrt(kp) / tau
    e0, v0 = -0.8, -0.4
    gaps = []
    for dt in (1e-3, 1e-4):
        out = dmp.rollout(spring([0.2], [v0], [1.0], tau=tau, kp=kp, kv=kv), dt=dt, n_steps=int(round(2.0 / dt)))  # 4 tau
        exact = (e0 + (w * e0 + v0) * out.t) * np.exp(-w * out.t)
        gaps.append(np.max(np.abs(out.q[0, :, 0] - 1.0 - exact)))
        # at 4 tau the closed form is ~1e-34 from the goal; the scheme stalls once dt |v| < ulp/2,
        # i.e. within ulp(g) tau Kv / (2 Kp dt) of it
        assert abs(out.q[0, -1, 0] - 1.0) <= np.spacing(1.0) * tau * kv / (2 * kp * dt)
    assert gaps[1] < 6e-4
    assert 9.0 < gaps[0] / gaps[1] < 11.0


def test_a_fitted_dmp_rolled_out_far_past_tau_settles_on_its_goal():
    t = np.linspace(0.0, 1.0, 201)
    s = t
    m = s**3 * (10 - 15 * s + 6 * s**2)
    y = np.stack([m, 0.3 * np.sin(np.pi * m), 0.5 - 0.7 * m], axis=1)
    model = dmp.fit(t, y, n_basis=20, alpha=4.0, kp=100.0, kv=20.0, ridge=1e-8)
    out = dmp.rollout(model, dt=0.005, n_steps=2000)  # 10 tau
    # the forcing is omega f(omega) with omega(10 tau) = exp(-40): the tail is the spring alone
    np.testing.assert_allclose(out.q[0, -1], y[-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.qd[0, -1], 0.0, atol=1e-11)
    # and from 3 tau on it closes in: a thousandfold nearer at 10 tau
    dist = np.linalg.norm(out.q[0, 600:] - y[-1], axis=1)
    assert dist[-1] < 1e-3 * dist[0]


def test_the_forced_rollout_equals_an_independent_integration_of_eq_23_with_coupling():
    rng = np.random.default_rng(4)
    centres, widths = dmp.basis(6, 3.0)
    model = dmp.Dmp(rng.standard_normal((2, 6)) * 50, np.array([0.1, 0.2]), np.array([0.9, -0.3]),
                    np.array([0.3, 0.0]), 1.3, 90.0, 17.0, 3.0, centres, widths)
    dt, n = 0.01, 200

    def push(t, q, qd):
        return np.stack([np.sin(3 * t) + 0.2 * q[:, 1], -qd[:, 0]], axis=1)

    out = dmp.rollout(model, dt=dt, n_steps=n, coupling=push)
    x, v = model.start.copy(), model.start_velocity.copy()
    for k in range(n):
        t = k * dt
        omega = np.exp(-model.alpha * t / model.tau)
        phi = np.exp(-widths * (omega - centres) ** 2)
        f = model.weights @ (omega * phi / phi.sum())
        p = push(t, x[None], v[None])[0]
        acc = (model.kp * (model.goal - x) - model.tau * model.kv * v + f + p) / model.tau**2
        v = v + dt * acc
        x = x + dt * v
        np.testing.assert_allclose(out.xi[0, k + 1], x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.coupling[0, k], p, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(out.coupling[0, -1], 0.0)


def test_the_fit_target_on_a_quadratic_demonstration_whose_derivatives_are_exact():
    # y = c0 + c1 s + c2 s^2 sampled on a grid starting at t0 = 5 s: second-order differences are
    # exact, so F = tau^2 y'' - Kp (g - y) + tau Kv y' is known in closed form.
    t0, tau, kp, kv, alpha, ridge = 5.0, 2.0, 80.0, 15.0, 3.0, 1e-3
    t = t0 + np.linspace(0.0, tau, 41)
    s = t - t0
    c = np.array([[0.5, -1.0], [0.3, 0.8], [-0.2, 0.4]])  # rows c0, c1, c2; two coordinates
    y = c[0] + np.outer(s, c[1]) + np.outer(s**2, c[2])
    yd = c[1] + 2 * np.outer(s, c[2])
    ydd = np.broadcast_to(2 * c[2], y.shape)
    goal = y[-1]
    target = tau**2 * ydd - kp * (goal - y) + tau * kv * yd
    model = dmp.fit(t, y, n_basis=7, alpha=alpha, kp=kp, kv=kv, ridge=ridge)
    centres, widths = dmp.basis(7, alpha)
    feats = dmp.forcing_features(np.exp(-alpha * s / tau), centres, widths)
    expected = np.linalg.solve(feats.T @ feats + ridge * np.eye(7), feats.T @ target).T
    np.testing.assert_allclose(model.weights, expected, rtol=1e-9, atol=1e-9)
    assert model.tau == tau
    np.testing.assert_allclose(model.start, c[0], rtol=1e-15)
    np.testing.assert_allclose(model.start_velocity, c[1], rtol=1e-12)
    np.testing.assert_allclose(model.goal, c[0] + tau * c[1] + tau**2 * c[2], rtol=1e-15)
    assert (model.kp, model.kv, model.alpha) == (kp, kv, alpha)


def test_the_fit_refuses_too_short_or_unordered_time():
    y = np.zeros((3, 1))
    with pytest.raises(ValueError, match="at least 3 samples"):
        dmp.fit(np.array([0.0, 1.0]), y[:2], n_basis=2, alpha=1.0, kp=1.0, kv=1.0, ridge=0.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        dmp.fit(np.array([0.0, 1.0, 1.0]), y, n_basis=2, alpha=1.0, kp=1.0, kv=1.0, ridge=0.0)


def test_neighbouring_basis_functions_cross_at_half_height_and_features_sum_to_omega():
    alpha = 4.0
    centres, widths = dmp.basis(10, alpha)
    np.testing.assert_allclose(centres, np.exp(-alpha * np.arange(10) / 9), rtol=1e-15)
    mid = 0.5 * (centres[:-1] + centres[1:])
    # phi_i at the midpoint to its successor is exp(-ln 2) = 1/2 (the last width repeats the last gap)
    np.testing.assert_allclose(np.exp(-widths[:-1] * (mid - centres[:-1]) ** 2), 0.5, rtol=1e-13)
    np.testing.assert_allclose(np.exp(-widths[1:] * (mid - centres[1:]) ** 2)[:-1], 0.5 ** ((np.diff(centres)[:-1] / np.diff(centres)[1:]) ** 2), rtol=1e-12)
    assert widths[-1] == widths[-2]
    omega = np.array([1.0, 0.5, 1e-3, 0.0])
    feats = dmp.forcing_features(omega, centres, widths)
    np.testing.assert_allclose(feats.sum(axis=1), omega, rtol=1e-14)
    # far from every centre every phi underflows: the floor keeps the features finite (zero)
    far = dmp.forcing_features(np.array([50.0]), centres, widths)
    assert np.all(np.isfinite(far)) and np.all(far == 0.0)
    np.testing.assert_allclose(dmp.phase(np.array([0.0, 1.5, 3.0]), 1.5, alpha), [1.0, np.exp(-4.0), np.exp(-8.0)], rtol=1e-15)
    with pytest.raises(ValueError, match="at least 2"):
        dmp.basis(1, alpha)


@pytest.mark.parametrize("damping", [1e-3, 0.25])
def test_the_damped_inverse_between_zero_and_its_damping_and_beyond(damping):
    d = np.array([0.0, 1e-3 * damping, 0.5 * damping, damping, 2 * damping, 1e3 * damping, -damping])
    out = dmp.damped_inverse(d, damping)
    np.testing.assert_allclose(out, d / (d**2 + damping**2), rtol=1e-15)
    assert out[0] == 0.0
    assert out[3] == pytest.approx(1.0 / (2.0 * damping), rel=1e-15)  # the maximum, 1/(2 mu) at d = mu
    assert out[2] == pytest.approx(0.4 / damping, rel=1e-15)  # (mu/2) / (mu^2/4 + mu^2)
    assert out[4] == pytest.approx(0.4 / damping, rel=1e-15)
    assert out[5] == pytest.approx(1.0 / d[5] / (1 + 1e-6), rel=1e-15)
    assert out[6] == -out[3]
    assert np.all(out[1:6] <= 1.0 / (2.0 * damping) * (1 + 1e-15))


def test_a_constrained_rollout_maps_its_coupling_through_the_damped_inverse():
    # xi'' gets D^+ p / tau^2 with D = q_e (1 - tanh^2 xi): one step from rest checks the map
    bounds = dmp.TanhBounds(np.array([-1.0, 0.0]), np.array([3.0, 0.5]))
    start = bounds.to_free(np.array([2.9, 0.25]))  # near the upper bound, and at the centre
    model = spring(start, [0.0, 0.0], start, tau=0.7)
    p = np.array([5.0, -3.0])
    out = dmp.rollout(model, dt=0.01, n_steps=1, bounds=bounds, damping=0.05, coupling=lambda t, q, qd: np.tile(p, (1, 1)))
    slope = bounds.derivative(start)
    dv = 0.01 / 0.7**2 * slope / (slope**2 + 0.05**2) * p
    np.testing.assert_allclose(out.xid[0, 1], dv, rtol=1e-13)
    np.testing.assert_allclose(out.xi[0, 1], start + 0.01 * dv, rtol=1e-13)
    np.testing.assert_allclose(out.q[0, 1], bounds.to_bounded(out.xi[0, 1]), rtol=1e-15)
    np.testing.assert_allclose(out.qd[0, 1], bounds.derivative(out.xi[0, 1]) * out.xid[0, 1], rtol=1e-15)


@pytest.mark.parametrize(("lower", "upper"), [(0.1, 0.7), (-3.3, 1e-9), (1e8, 1e8 + 1e-6), (-0.3, -0.1)])
def test_tanh_bounds_hold_where_tanh_saturates(lower, upper):
    bounds = dmp.TanhBounds(np.array([lower]), np.array([upper]))
    for xi in (-40.0, -19.5, 19.5, 40.0, 1e300):
        q = bounds.to_bounded(np.array([xi]))
        assert lower <= q[0] <= upper
    q, slope = bounds.bounded_and_derivative(np.array([0.3]))
    np.testing.assert_array_equal(q, bounds.to_bounded(np.array([0.3])))
    np.testing.assert_array_equal(slope, bounds.derivative(np.array([0.3])))
    assert bounds.half_range[0] == pytest.approx(0.5 * (upper - lower), rel=1e-9)
    assert bounds.to_bounded(np.array([0.0]))[0] == bounds.centre[0] == 0.5 * (upper + lower)


def diverges(run) -> dmp.DivergenceError:
    """The DivergenceError ``run()`` raises, every RuntimeWarning made an error: none may come first."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(dmp.DivergenceError) as err:
            run()
    return err.value


def constant(p):
    """A constant coupling term p for one row."""
    return lambda t, q, qd: np.tile(p, (1, 1))


BOX = dmp.TanhBounds(np.array([-0.5, -0.5]), np.array([0.5, 0.5]))  # D = 0.5 (1 - tanh^2) <= 0.5
# Each step's arithmetic past the float range: (model, rollout keywords, step, reason). The step is
# where lamic sees the inf or NaN, in the order of core.dmp.rollout: the state at step k, then the
# coupling term, then the update, whose overflow is the next step's non-finite state.
OVERFLOWS = {
    # x1 ~ 1e296 after one step, so Kp x1 overflows at step 1: v2 is not finite
    "Kp xi (Kp = 1e300)": (spring([0.3, -1.2], [0.5, 2.0], [1.0, 0.5], kp=1e300), {}, 2, "the state is not finite"),
    # tau Kv xi' = 2e308 at step 0
    "tau Kv xi' (Kv = 1e308)": (spring([0.3, -1.2], [0.5, 2.0], [1.0, 0.5], kv=1e308), {}, 1, "the state is not finite"),
    # Kp g = 3e308 in the forcing, before the first step
    "Kp g (Kp = 1.5e308, g = 2)": (spring([0.3, 0.0], [0.0, 0.0], [2.0, 0.0], kp=1.5e308), {}, 1, "the state is not finite"),
    # D^+ p = 2 p with p = 1e308, a finite coupling term
    "D^+ p (p = 1e308)": (
        spring([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]),
        dict(bounds=BOX, coupling=constant([1e308, 0.0])),
        1,
        "the state is not finite",
    ),
    # xi = 40 saturates tanh to exactly 1: D = 0, and damping^2 = 1e-600 underflows to 0, so
    # D^+ = D / (D^2 + damping^2) is 0 / 0, even under a zero coupling term
    "D / (D^2 + damping^2) = 0 / 0 (damping = 1e-300)": (
        spring([40.0, 0.0], [0.0, 0.0], [40.0, 0.0]),
        dict(bounds=BOX, coupling=constant([0.0, 0.0]), damping=1e-300),
        1,
        "the state is not finite",
    ),
}


@pytest.mark.parametrize("case", OVERFLOWS)
def test_an_overflow_in_a_step_is_a_divergence_error_naming_its_step_not_a_warning(case):
    model, keywords, step, reason = OVERFLOWS[case]
    error = diverges(lambda: dmp.rollout(model, dt=0.01, n_steps=50, **keywords))
    assert (error.step, error.reason) == (step, reason)
    assert str(error) == f"step {step} (t = {step * 0.01:.4g} s): {reason}"


def test_a_fit_whose_target_overflows_warns_nothing_and_its_rollout_diverges_at_step_1():
    # Kp (g - y) ~ 1e308 over the demonstration: Phi^T F overflows, the weights are not finite, and
    # the rollout every stage runs next reports it; numpy's "overflow in matmul" would come first
    t = np.linspace(0.0, 0.2, 201)
    s = t / 0.2
    y = (s**3 * (10 - 15 * s + 6 * s**2))[:, None] * np.array([1.0, 0.3])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        model = dmp.fit(t, y, n_basis=30, alpha=4.0, kp=1e308, kv=40.0, ridge=1e-8)
    assert not np.isfinite(model.weights).all()
    error = diverges(lambda: dmp.rollout(model, dt=1e-3, n_steps=200))
    assert (error.step, error.reason) == (1, "the state is not finite")

