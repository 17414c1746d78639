"""Cartesian obstacle fields acting on a joint-space constrained DMP.

The field is evaluated where the obstacle is, in Cartesian space at the end effector:
x = FK(q), xd = J(q) qd. Its effect p_x is an end-effector acceleration-like term (see
core.fields). The paper leaves open how it reaches tanh space; both first-order readings of
J D xi'' ~= p_x (D = diag(dq/dxi) = diag(q_e (1 - tanh^2 xi))) are here, as ``field_map``:

* ``joint``: the damped least-squares pseudo-inverse in joint space, p_q = J^T (J J^T + mu^2 I)^-1
  p_x, the minimum-norm joint term whose Cartesian image J p_q is p_x, then core.dmp.rollout's
  damped inverse of D: p_xi = D^+ J^+ p_x. Near a limit D^+ amplifies whatever J^+ gives.
* ``tanh``: the pseudo-inverse of the Jacobian of the tanh coordinates, J_xi = J D:
  p_xi = J_xi^T (J_xi J_xi^T + mu^2 I)^-1 p_x, the minimum-norm xi-space term, added to tau^2 xi''
  as it is. A joint near its limit has a small column in J_xi, so the field moves it little: the
  weighted least-norm form of joint-limit avoidance (Chan and Dubey 1995), and the literal reading
  of "modifications exerted in tanh space" (paper, Algorithm 2 and Figure 3).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pipeline.core import dmp, fields
from pipeline.core.chain import Chain

# fk_jacobian_batch(q (B, n)) -> (x (B, 3), J (B, 3, n))
BatchKinematics = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
# field(x (B, 3), xd (B, 3)) -> p_x (B, 3)
Field = Callable[[np.ndarray, np.ndarray], np.ndarray]
FIELD_MAPS = ("joint", "tanh")  # how p_x reaches tanh space (the module's docstring)


def damped_pinv_apply(jac: np.ndarray, vector: np.ndarray, damping: float) -> np.ndarray:
    """J^T (J J^T + damping^2 I)^-1 v for a batch: jac (B, m, n), v (B, m) -> (B, n).

    A row whose J or v is not finite (a diverged field) comes out NaN without reaching LAPACK or
    BLAS: whether those raise a floating-point flag on inf and NaN depends on the BLAS kernel, so
    the divergence would surface as a RuntimeWarning on some machines and as core.dmp's
    DivergenceError ("the coupling term is not finite") on others. The kernel of
    core.rollout_kernel checks the field at the same point.
    """
    finite = np.isfinite(vector).all(axis=-1) & np.isfinite(jac).all(axis=(-2, -1))
    if not finite.all():
        out = np.full(vector.shape[:-1] + jac.shape[-1:], np.nan)
        out[finite] = damped_pinv_apply(jac[finite], vector[finite], damping)
        return out
    jt = jac.transpose(0, 2, 1)
    gram = jac @ jt + damping**2 * np.eye(jac.shape[1])
    return (jt @ np.linalg.solve(gram, vector[..., None]))[..., 0]


class CartesianCoupling:
    """A coupling term p(t, q, qd) for core.dmp.rollout from a Cartesian field.

    It keeps the end-effector positions and velocities it computed, one entry per integration
    step, so that a rollout's Cartesian path costs no second pass of forward kinematics.

    core.dmp.rollout calls it under its np.errstate: an overflow in J qd, the field or the
    pseudo-inverse makes the term inf or NaN without a RuntimeWarning, and the rollout reports a
    non-finite coupling term at that step, as core.rollout_kernel does.

    Parameters
    ----------
    kinematics : callable
        Batched FK and Jacobian.
    field : callable
        The Cartesian field, batched.
    damping : float
        mu of the pseudo-inverse, m (``joint``) or m per unit xi (``tanh``).
    field_map : {"joint", "tanh"}
        ``joint`` returns p_q = J^+ p_x, rad/s^2, which core.dmp.rollout maps by D^+; ``tanh``
        returns p_xi = (J D)^+ p_x itself (``in_tanh_space``), called with D.
    """

    def __init__(self, kinematics: BatchKinematics, field: Field | None, damping: float, field_map: str = "joint"):
        if field_map not in FIELD_MAPS:
            raise ValueError(f"field_map must be one of {', '.join(FIELD_MAPS)}, got {field_map!r}")
        self.kinematics = kinematics
        self.field = field
        self.damping = damping
        self.in_tanh_space = field_map == "tanh"
        self.x: list[np.ndarray] = []
        self.xd: list[np.ndarray] = []

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray, slope: np.ndarray | None = None) -> np.ndarray:
        x, jac = self.kinematics(q)
        xd = (jac @ qd[..., None])[..., 0]
        self.x.append(x)
        self.xd.append(xd)
        if self.field is None:
            return np.zeros_like(q)
        p_x = self.field(x, xd)
        if not p_x.any():  # the field is idle (obstacle behind): skip the pseudo-inverse
            return np.zeros_like(q)
        if self.in_tanh_space:
            return damped_pinv_apply(jac * slope[:, None, :], p_x, self.damping)  # J_xi = J D
        return damped_pinv_apply(jac, p_x, self.damping)

    def path(self, q_last: np.ndarray, qd_last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The recorded x, xd with the final sample added: each (B, n_steps + 1, 3)."""
        x, jac = self.kinematics(q_last)
        xs = self.x + [x]
        xds = self.xd + [np.einsum("bij,bj->bi", jac, qd_last)]
        return np.stack(xs, axis=1), np.stack(xds, axis=1)


def avoidance_rollouts(
    model,
    bounds,
    kinematics: BatchKinematics,
    field: Field | None,
    *,
    batch: int,
    dt: float,
    n_steps: int,
    damping: float,
    pinv_damping: float,
    field_map: str = "joint",
):
    """Roll out a constrained DMP ``batch`` times under a Cartesian field.

    Parameters
    ----------
    model : core.dmp.Dmp
        Fitted in tanh space.
    bounds : core.dmp.TanhBounds
        The joint limits.
    kinematics, field
        See CartesianCoupling; ``field`` sees the whole batch, so rows may carry their own
        obstacle and parameters.
    batch, dt, n_steps, damping
        As for core.dmp.rollout.
    pinv_damping : float
        mu of the Cartesian-to-joint (or -xi) map.
    field_map : {"joint", "tanh"}
        How the field reaches tanh space (the module's docstring).

    Returns
    -------
    rollout : core.dmp.Rollout
    x, xd : ndarray, shape (batch, n_steps + 1, 3)
        The end effector's path, m and m/s.
    """
    coupling = CartesianCoupling(kinematics, field, pinv_damping, field_map)
    out = dmp.rollout(model, dt=dt, n_steps=n_steps, coupling=coupling, bounds=bounds, damping=damping, batch=batch)
    x, xd = coupling.path(out.q[:, -1], out.qd[:, -1])
    return out, x, xd


def fajen_rollouts(
    model,
    bounds,
    kinematics: BatchKinematics,
    chain: Chain | None,
    *,
    cutoff: bool,
    dt: float,
    n_steps: int,
    damping: float,
    pinv_damping: float,
    field_map: str = "joint",
    compiled: bool = True,
) -> Callable[[np.ndarray, np.ndarray, np.ndarray], tuple]:
    """``avoidance_rollouts`` under a batched Fajen field, compiled where the kernel applies.

    The returned function takes obstacles (B, 3) m, gamma (B,) s and beta (B,) 1/rad, row b
    seeing obstacle b with gamma[b] and beta[b], and returns what ``avoidance_rollouts`` does
    with batch = B. It is the compiled kernel (core.rollout_kernel) when ``compiled`` is set, the
    robot is a revolute ``chain`` and the DMP has tanh ``bounds``; otherwise (a point robot,
    other joints, no bounds) the numpy path, which is the reference. Both agree to rounding.
    """
    common = dict(dt=dt, n_steps=n_steps, damping=damping, pinv_damping=pinv_damping, field_map=field_map)
    if compiled and chain is not None and bounds is not None:
        from pipeline.core import rollout_kernel  # numba loads only where a rollout needs it

        return rollout_kernel.Rollouts(model, bounds, chain, cutoff=cutoff, **common)

    def numpy_rollouts(obstacles, gamma, beta):
        field = lambda x, xd: fields.fajen(x, xd, obstacles, gamma, beta, cutoff=cutoff)  # noqa: E731
        return avoidance_rollouts(model, bounds, kinematics, field, batch=obstacles.shape[0], **common)

    return numpy_rollouts
