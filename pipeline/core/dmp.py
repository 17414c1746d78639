"""Dynamic movement primitives, eq. (23), and constrained DMPs in tanh space, eq. (21)-(22).

The transformation system of the paper, per coordinate,

    tau^2 xi'' = Kp (g - xi) - tau Kv xi' + omega f(omega) + p,        (23)
    tau omega' = -alpha omega,

is integrated here with the semi-implicit (symplectic) Euler rule. The phase has the closed form
omega(t) = exp(-alpha t / tau), which is used instead of integrating it.

A constrained DMP (Duan et al. 2018) runs the same system on xi = arctanh((q - q_o) / q_e), so that
q = q_e tanh(xi) + q_o can never leave [q_min, q_max] however large the coupling term p grows.

Everything here is pure: arrays in, arrays out. Time is in seconds; the coordinate's unit is the
caller's (m for the toy, rad for joints).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

# A coupling term p(t, q, qd) -> p, each of shape (batch, n_dims), in physical coordinates.
# p(t, q, qd) -> p, in physical coordinates; a coupling whose ``in_tanh_space`` is true is called as
# p(t, q, qd, D) with D = dq/dxi and returns the term added to tau^2 xi'' itself (rollout).
Coupling = Callable[..., np.ndarray]


class DivergenceError(RuntimeError):
    """An integration produced a non-finite value or left its bounding box.

    Attributes
    ----------
    step : int
        Index of the first offending integration step.
    time : float
        Its time, s.
    reason : str
        What went wrong, in words.
    """

    def __init__(self, step: int, time: float, reason: str):
        super().__init__(f"step {step} (t = {time:.4g} s): {reason}")
        self.step = step
        self.time = time
        self.reason = reason


@dataclass(frozen=True)
class TanhBounds:
    """The bijection (21) between an open box (q_min, q_max) and R^n.

    Parameters
    ----------
    lower, upper : ndarray, shape (n_dims,)
        The bounds, lower < upper elementwise.
    """

    lower: np.ndarray
    upper: np.ndarray
    half_range: np.ndarray = field(init=False, repr=False)  # q_e of (21)
    centre: np.ndarray = field(init=False, repr=False)  # q_o of (21)

    def __post_init__(self):
        lower = np.asarray(self.lower, dtype=float)
        upper = np.asarray(self.upper, dtype=float)
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ValueError(f"bounds must be two vectors of one length, got {lower.shape} and {upper.shape}")
        if not np.all(np.isfinite(lower) & np.isfinite(upper)) or np.any(upper <= lower):
            raise ValueError(f"bounds need finite lower < upper, got lower={lower}, upper={upper}")
        centre = 0.5 * (upper + lower)
        half = 0.5 * (upper - lower)
        # Shrink q_e by ulps until centre +- q_e stays inside the box after rounding; then, since
        # |tanh| <= 1 and rounding is monotone, q_e tanh(xi) + q_o can never leave it.
        while np.any((centre + half > upper) | (centre - half < lower)):
            half = np.where((centre + half > upper) | (centre - half < lower), np.nextafter(half, 0.0), half)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "half_range", half)
        object.__setattr__(self, "centre", centre)

    def to_bounded(self, xi: np.ndarray) -> np.ndarray:
        """q = q_e tanh(xi) + q_o, eq. (21); shape preserved. Stays in the closed box even where
        tanh saturates to +-1 in floating point (|xi| > ~19), see __post_init__."""
        return self.half_range * np.tanh(xi) + self.centre

    def bounded_and_derivative(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``to_bounded`` and ``derivative`` from one tanh, for the integration loop."""
        th = np.tanh(xi)
        return self.half_range * th + self.centre, self.half_range * (1.0 - th * th)

    def to_free(self, q: np.ndarray) -> np.ndarray:
        """xi = arctanh((q - q_o) / q_e), eq. (22). q must lie strictly inside the bounds."""
        u = (np.asarray(q, dtype=float) - self.centre) / self.half_range
        if np.any(np.abs(u) >= 1.0):
            raise ValueError("a value lies on or beyond its bound; arctanh is undefined there")
        return np.arctanh(u)

    def derivative(self, xi: np.ndarray) -> np.ndarray:
        """dq/dxi = q_e (1 - tanh^2 xi), elementwise; never overflows, tends to 0 at the bounds."""
        th = np.tanh(xi)
        return self.half_range * (1.0 - th * th)


@dataclass(frozen=True)
class Dmp:
    """A fitted DMP, one transformation system per coordinate sharing one phase.

    Attributes
    ----------
    weights : ndarray, shape (n_dims, n_basis)
        chi of (23).
    start, goal : ndarray, shape (n_dims,)
        xi at t = 0 and g of (23), in the DMP's own (possibly tanh) coordinates.
    start_velocity : ndarray, shape (n_dims,)
        xi' at t = 0, per second.
    tau : float
        Movement duration, s.
    kp, kv : float
        Stiffness and damping of (23), dimensionless (time scaled by tau).
    alpha : float
        Decay of the canonical system.
    centres, widths : ndarray, shape (n_basis,)
        l_i and h_i of the basis functions phi_i(omega) = exp(-h_i (omega - l_i)^2).
    """

    weights: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    start_velocity: np.ndarray
    tau: float
    kp: float
    kv: float
    alpha: float
    centres: np.ndarray
    widths: np.ndarray


def phase(t: np.ndarray, tau: float, alpha: float) -> np.ndarray:
    """Closed-form canonical system omega(t) = exp(-alpha t / tau); shape of t."""
    return np.exp(-alpha * np.asarray(t, dtype=float) / tau)


def basis(n_basis: int, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres l_i and widths h_i of n_basis Gaussians spread evenly in time over [0, tau].

    The centres are the phase at evenly spaced times, so the basis covers slow and fast parts of
    the movement alike; each width makes neighbouring Gaussians cross at about half height.

    Returns
    -------
    centres, widths : ndarray, shape (n_basis,)
    """
    if n_basis < 2:
        raise ValueError(f"n_basis must be at least 2, got {n_basis}")
    centres = np.exp(-alpha * np.linspace(0.0, 1.0, n_basis))
    gaps = np.abs(np.diff(centres))
    gaps = np.append(gaps, gaps[-1])
    widths = np.log(2.0) / (0.5 * gaps) ** 2
    return centres, widths


def forcing_features(omega: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """omega * phi_i(omega) / sum_j phi_j(omega): the regressors of omega f(omega) in (23).

    Parameters
    ----------
    omega : ndarray, shape (n_samples,)

    Returns
    -------
    ndarray, shape (n_samples, n_basis)
    """
    omega = np.asarray(omega, dtype=float)[:, None]
    phi = np.exp(-widths * (omega - centres) ** 2)
    # The floor keeps the normalisation finite far from every centre, where phi underflows.
    return omega * phi / np.maximum(phi.sum(axis=1, keepdims=True), 1e-300)


def fit(
    t: np.ndarray,
    y: np.ndarray,
    *,
    n_basis: int,
    alpha: float,
    kp: float,
    kv: float,
    ridge: float,
) -> Dmp:
    """Fit the forcing term of (23) to a demonstration by ridge-regularised least squares.

    The target is the forcing the demonstration needs, F = tau^2 y'' - Kp (g - y) + tau Kv y',
    with velocity and acceleration from second-order finite differences; the weights solve
    min ||Phi chi - F||^2 + ridge ||chi||^2 for every coordinate at once.

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Strictly increasing times, s; tau = t[-1] - t[0].
    y : ndarray, shape (n_samples, n_dims)
        The demonstration in the DMP's coordinates.
    n_basis : int
        Number of basis functions, >= 2.
    alpha, kp, kv, ridge : float
        Canonical decay, gains and ridge factor, all > 0 (ridge >= 0).

    Returns
    -------
    Dmp
        Its weights are inf or NaN where the target overflows (kp or kv near the float range).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.shape[0]:
        raise ValueError(f"need t of shape (K,) and y of shape (K, d), got {t.shape} and {y.shape}")
    if t.shape[0] < 3:
        raise ValueError(f"a DMP needs at least 3 samples, got {t.shape[0]}")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time must be strictly increasing")
    s = t - t[0]
    tau = float(s[-1])
    # A target beyond the float range (kp or kv near 1e308) gives non-finite weights, silently: the
    # rollout every stage runs next reports them as a DivergenceError at step 1, not numpy's warning.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        yd = np.gradient(y, s, axis=0, edge_order=2)
        ydd = np.gradient(yd, s, axis=0, edge_order=2)
        goal = y[-1]
        target = tau**2 * ydd - kp * (goal - y) + tau * kv * yd
        centres, widths = basis(n_basis, alpha)
        features = forcing_features(phase(s, tau, alpha), centres, widths)
        gram = features.T @ features + ridge * np.eye(n_basis)
        weights = np.linalg.solve(gram, features.T @ target).T
    return Dmp(
        weights=weights,
        start=y[0].copy(),
        goal=goal.copy(),
        start_velocity=yd[0].copy(),
        tau=tau,
        kp=float(kp),
        kv=float(kv),
        alpha=float(alpha),
        centres=centres,
        widths=widths,
    )


@dataclass(frozen=True)
class Rollout:
    """A reproduced movement, sampled at every integration step.

    Attributes
    ----------
    t : ndarray, shape (n_steps + 1,)
        Time, s.
    xi, xid : ndarray, shape (batch, n_steps + 1, n_dims)
        The DMP's state (tanh space for a constrained DMP).
    q, qd : ndarray, shape (batch, n_steps + 1, n_dims)
        The same in physical coordinates (equal to xi, xid without bounds).
    coupling : ndarray, shape (batch, n_steps + 1, n_dims)
        The coupling term at each step as the coupling returned it (0 at the last sample): p in
        physical coordinates, or for a coupling ``in_tanh_space`` the xi-space term.
    """

    t: np.ndarray
    xi: np.ndarray
    xid: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    coupling: np.ndarray


def damped_inverse(d: np.ndarray, damping: float) -> np.ndarray:
    """Elementwise d / (d^2 + damping^2): 1/d away from 0, bounded by 1/(2 damping) near it."""
    return d / (d * d + damping * damping)


def rollout(
    dmp: Dmp,
    *,
    dt: float,
    n_steps: int,
    coupling: Coupling | None = None,
    bounds: TanhBounds | None = None,
    damping: float = 1e-3,
    box: tuple[np.ndarray, np.ndarray] | None = None,
    batch: int = 1,
) -> Rollout:
    """Integrate (23) from the DMP's start for n_steps steps of dt seconds.

    With ``bounds`` the DMP lives in tanh space: the coupling term is evaluated at the physical
    q = q_e tanh(xi) + q_o and qd = D xi', D = dq/dxi, and mapped back by xi'' += D^+ p / tau^2,
    with D^+ the damped inverse of D. The damping keeps xi finite when q sits at a bound (D -> 0),
    where the exact inverse is unbounded. The curvature term D' xi'^2 of q'' = D xi'' + D' xi'^2
    belongs to the unperturbed motion, so it is not part of the mapping.

    Parameters
    ----------
    dmp : Dmp
    dt : float
        Integration step, s, > 0.
    n_steps : int
        Number of steps, >= 1.
    coupling : callable, optional
        p(t, q, qd) -> p, arrays of shape (batch, n_dims), in physical units. With ``bounds``, a
        coupling whose attribute ``in_tanh_space`` is true is called as p(t, q, qd, D), D = dq/dxi
        (batch, n_dims), and returns the xi-space term itself, added to tau^2 xi'' without D^+.
    bounds : TanhBounds, optional
        Makes the DMP a constrained DMP.
    damping : float
        Damping of D^+, in the coordinate's unit per unit xi.
    box : (lower, upper), optional
        Physical bounding box, each shape (n_dims,); leaving it is a divergence.
    batch : int
        Number of identical copies integrated together (a coupling may tell them apart).

    Returns
    -------
    Rollout

    Raises
    ------
    DivergenceError
        On the first non-finite value or step outside ``box``. An overflow or invalid operation
        anywhere in a step (the spring, the damped inverse, the coupling term and the field inside
        it) raises no numpy RuntimeWarning: it makes the coupling term or the next state non-finite,
        reported here at that step, as core.rollout_kernel reports it.
    """
    if dt <= 0 or n_steps < 1:
        raise ValueError(f"need dt > 0 and n_steps >= 1, got dt={dt}, n_steps={n_steps}")
    # A diverging rollout is an error, never a warning: an overflow or an invalid operation anywhere
    # in the integration (the forcing, a step, the coupling term with the field and the maps inside
    # it) just becomes inf or NaN, which _check or the coupling check reports as a DivergenceError
    # naming its step. One context for the whole rollout, not one per step or per field call:
    # entering one costs about 2 us, a tenth of an unforced step. It changes no value.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _rollout(dmp, dt, n_steps, coupling, bounds, damping, box, batch)


def _rollout(dmp, dt, n_steps, coupling, bounds, damping, box, batch) -> Rollout:
    """``rollout`` past its argument check, under its np.errstate."""
    n_dims = dmp.start.shape[0]
    t = np.arange(n_steps + 1) * dt
    omega = phase(t, dmp.tau, dmp.alpha)
    forcing = forcing_features(omega, dmp.centres, dmp.widths) @ dmp.weights.T  # (steps+1, n_dims)

    shape = (batch, n_steps + 1, n_dims)
    xi, xid, q, qd, p_all = (np.zeros(shape) for _ in range(5))
    x = np.broadcast_to(dmp.start, (batch, n_dims)).copy()
    v = np.broadcast_to(dmp.start_velocity, (batch, n_dims)).copy()
    gain = dt / dmp.tau**2
    pull = dmp.kp * dmp.goal + forcing  # (steps+1, n_dims): the state-independent part of (23)
    drag = dmp.tau * dmp.kv
    in_tanh = bounds is not None and bool(getattr(coupling, "in_tanh_space", False))
    for k in range(n_steps + 1):
        if bounds is None:
            q_k, qd_k = x, v
        else:
            q_k, slope = bounds.bounded_and_derivative(x)
            qd_k = slope * v
        xi[:, k], xid[:, k], q[:, k], qd[:, k] = x, v, q_k, qd_k
        _check(k, t[k], x, v, box, q_k)
        if k == n_steps:
            break
        acc = pull[k] - dmp.kp * x - drag * v
        if coupling is not None:
            p = np.asarray(coupling(t[k], q_k, qd_k, slope) if in_tanh else coupling(t[k], q_k, qd_k), dtype=float)
            p_all[:, k] = p
            if not np.isfinite(p).all():
                raise DivergenceError(k, t[k], "the coupling term is not finite")
            acc = acc + (p if bounds is None or in_tanh else damped_inverse(slope, damping) * p)
        v = v + gain * acc  # an overflow is caught by _check at the next step
        x = x + dt * v
    return Rollout(t=t, xi=xi, xid=xid, q=q, qd=qd, coupling=p_all)


def _check(step: int, time: float, x, v, box, q) -> None:
    if not (np.isfinite(x).all() and np.isfinite(v).all()):
        raise DivergenceError(step, time, "the state is not finite")
    if box is not None:
        lower, upper = box
        outside = (q < lower) | (q > upper)
        if np.any(outside):
            row, dim = (int(i) for i in np.argwhere(outside)[0])
            raise DivergenceError(
                step,
                time,
                f"coordinate {dim} = {q[row, dim]:.4g} left the bounding box "
                f"[{lower[dim]:.4g}, {upper[dim]:.4g}]",
            )
