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

The field may also act at several control points on the links (issue 23, core.chain.ControlPoints),
each through its own point Jacobian J_c: the coupling term is the sum over the points of each
point's mapped term, (J_c D)^+ p_c or J_c^+ p_c (then D^+ as above), p_c the field at the point's
position and velocity J_c qd (``PointsCoupling``). A scene of several, sized, moving obstacles
(core.fields.fajen_scene, core.scene.tracks) runs through ``scene_rollouts``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pipeline.core import dmp, fields
from pipeline.core import scene as scene_core
from pipeline.core.chain import Chain, ControlPoints, points_fk_jacobian

# fk_jacobian_batch(q (B, n)) -> (x (B, 3), J (B, 3, n))
BatchKinematics = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
# field(x (B, 3), xd (B, 3)) -> p_x (B, 3)
Field = Callable[[np.ndarray, np.ndarray], np.ndarray]
# kinematics of P control points: q (B, n) -> (x (B, P, 3), J (B, P, 3, n)); point 0 is the hand
PointsKinematics = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
# a field that may change with time: field(k, x (B, 3), xd (B, 3)) -> p_x (B, 3) at integration step k
StepField = Callable[[int, np.ndarray, np.ndarray], np.ndarray]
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


def hand_only(kinematics: BatchKinematics) -> PointsKinematics:
    """A hand's batched kinematics as PointsKinematics of the one point: x (B, 1, 3), J (B, 1, 3, n)."""

    def points(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, jac = kinematics(q)
        return x[:, None], jac[:, None]

    return points


def chain_points(chain: Chain, points: ControlPoints) -> PointsKinematics:
    """The control points' kinematics in plain numpy (core.chain.points_fk_jacobian), row by row:
    the reference for the compiled kernel's."""
    points.check(chain)

    def kinematics(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.empty((q.shape[0], points.count, 3))
        jac = np.empty((q.shape[0], points.count, 3, chain.n_joints))
        for b in range(q.shape[0]):
            x[b], jac[b] = points_fk_jacobian(chain, points, q[b])
        return x, jac

    return kinematics


def step_index(t: float, dt: float) -> int:
    """The integration step k of core.dmp.rollout's time t.

    rollout's grid is t_k = fl(k dt) (np.arange(n_steps + 1) * dt): two roundings of relative size
    2^-53 each, so |t_k / dt - k| <= k 2^-52, and rounding recovers k exactly for any k below
    2^50, whatever dt.
    """
    return int(round(t / dt))


class PointsCoupling:
    """A coupling term for core.dmp.rollout from a field acting at P control points.

    At each step: the points' positions x_c and Jacobians J_c from ``kinematics``, their velocities
    xd_c = J_c qd, the field p_c = field(k, x_c, xd_c) at each, mapped as CartesianCoupling maps
    the hand's (``tanh``: (J_c D)^+ p_c; ``joint``: J_c^+ p_c, D^+ by rollout), and the mapped
    terms summed over the points, the first term then the others added. A point whose field is
    exactly 0 (an idle cut-off) adds nothing and skips its pseudo-inverse. With the hand alone
    and a field that ignores k it is CartesianCoupling, bit for bit.

    The field may depend on the step (a moving scene): k comes from rollout's t by ``step_index``
    and ``dt``, not from a count of the calls, so no call order is assumed (core.dmp.rollout
    passes t, not k). One coupling serves one rollout: it records as it goes.

    It records point 0's positions and velocities, the path a rollout reports. Errors and
    warnings as for CartesianCoupling.

    Parameters
    ----------
    kinematics : callable
        PointsKinematics.
    field : callable
        StepField, batched.
    damping : float
        mu of the pseudo-inverse.
    field_map : {"joint", "tanh"}
    dt : float
        rollout's step, s.
    """

    def __init__(self, kinematics: PointsKinematics, field: StepField, damping: float, field_map: str, dt: float):
        if field_map not in FIELD_MAPS:
            raise ValueError(f"field_map must be one of {', '.join(FIELD_MAPS)}, got {field_map!r}")
        self.kinematics, self.field, self.damping, self.dt = kinematics, field, damping, dt
        self.in_tanh_space = field_map == "tanh"
        self.x: list[np.ndarray] = []
        self.xd: list[np.ndarray] = []

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray, slope: np.ndarray | None = None) -> np.ndarray:
        k = step_index(t, self.dt)
        x, jac = self.kinematics(q)
        total = None
        for c in range(x.shape[1]):
            jac_c = jac[:, c]
            xd_c = (jac_c @ qd[..., None])[..., 0]
            if c == 0:
                self.x.append(x[:, 0])
                self.xd.append(xd_c)
            p_x = self.field(k, x[:, c], xd_c)
            if not p_x.any():  # idle at this point (obstacles behind): skip the pseudo-inverse
                continue
            if self.in_tanh_space:
                term = damped_pinv_apply(jac_c * slope[:, None, :], p_x, self.damping)  # J_xi = J_c D
            else:
                term = damped_pinv_apply(jac_c, p_x, self.damping)
            total = term if total is None else total + term
        return np.zeros_like(q) if total is None else total

    def path(self, q_last: np.ndarray, qd_last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point 0's recorded x, xd with the final sample added: each (B, n_steps + 1, 3)."""
        x, jac = self.kinematics(q_last)
        xs = self.x + [x[:, 0]]
        xds = self.xd + [np.einsum("bij,bj->bi", jac[:, 0], qd_last)]
        return np.stack(xs, axis=1), np.stack(xds, axis=1)


def points_rollouts(
    model,
    bounds,
    kinematics: PointsKinematics,
    field: StepField,
    *,
    batch: int,
    dt: float,
    n_steps: int,
    damping: float,
    pinv_damping: float,
    field_map: str = "joint",
):
    """``avoidance_rollouts`` with the field acting at control points and free to change with the
    step: the numpy reference of core.rollout_kernel.Rollouts.scene.

    Parameters as for ``avoidance_rollouts``, with ``kinematics`` PointsKinematics and ``field`` a
    StepField (see PointsCoupling). Returns rollout and point 0's path x, xd (batch, n_steps + 1, 3).
    """
    coupling = PointsCoupling(kinematics, field, pinv_damping, field_map, dt)
    out = dmp.rollout(model, dt=dt, n_steps=n_steps, coupling=coupling, bounds=bounds, damping=damping, batch=batch)
    x, xd = coupling.path(out.q[:, -1], out.qd[:, -1])
    return out, x, xd


def scene_field(centres, rates, radii, gamma, beta, *, falloff: float = 0.0, cutoff: bool = False) -> StepField:
    """core.fields.fajen_scene of a batch of scenes as a StepField.

    centres, rates (B, Tc, M, 3) m and m/s, entry 0 at every step for Tc = 1, entry k at step k
    otherwise; radii (B, M) m; gamma, beta (B,) s and 1/rad; falloff 1/m.
    """
    centres, rates = np.asarray(centres, dtype=float), np.asarray(rates, dtype=float)
    static = centres.shape[1] == 1

    def field(k: int, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
        i = 0 if static else k
        return fields.fajen_scene(x, xd, centres[:, i], rates[:, i], radii, gamma, beta, falloff=falloff, cutoff=cutoff)

    return field


def scene_rollouts(
    model,
    bounds,
    kinematics: BatchKinematics,
    chain: Chain | None,
    *,
    points: ControlPoints | None = None,
    cutoff: bool,
    falloff: float = 0.0,
    dt: float,
    n_steps: int,
    damping: float,
    pinv_damping: float,
    field_map: str = "joint",
    compiled: bool = True,
) -> Callable[..., tuple]:
    """``fajen_rollouts`` for scenes, with the field acting at control points.

    The returned function takes centres and rates (B, Tc, M, 3) m and m/s (Tc = 1 static, or
    n_steps + 1, entry k at step k), radii (B, M) m, gamma (B,) s and beta (B,) 1/rad, row b
    seeing its own scene, and returns the rollout and point 0's path x, xd (B, n_steps + 1, 3). It
    is core.rollout_kernel.Rollouts.scene when ``compiled`` is set and the chain and bounds
    exist; otherwise the numpy path (``points_rollouts``), the reference: with ``points`` its
    kinematics are core.chain's (which needs the chain), without them the hand's ``kinematics``.
    """
    common = dict(dt=dt, n_steps=n_steps, damping=damping, pinv_damping=pinv_damping, field_map=field_map)
    if compiled and chain is not None and bounds is not None:
        from pipeline.core import rollout_kernel

        return rollout_kernel.Rollouts(model, bounds, chain, cutoff=cutoff, points=points, falloff=falloff, **common).scene
    if points is not None and chain is None:
        raise ValueError("control points need the robot's chain; without one the field acts at the hand alone")
    if not (falloff >= 0 and np.isfinite(falloff)):
        raise ValueError(f"falloff must be finite and >= 0, got {falloff}")
    at_points = hand_only(kinematics) if points is None else chain_points(chain, points)

    def numpy_rollouts(centres, rates, radii, gamma, beta):
        scene_core.check_batch(centres, rates, radii, gamma, beta, n_steps + 1)
        field = scene_field(centres, rates, radii, gamma, beta, falloff=falloff, cutoff=cutoff)
        return points_rollouts(model, bounds, at_points, field, batch=np.shape(centres)[0], **common)

    return numpy_rollouts
