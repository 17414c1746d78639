"""The compiled arm rollout: a constrained DMP under a Fajen field, on a revolute chain.

One numba kernel runs, for every row of a batch, the whole integration that core.cdmp's numpy
path spreads over Python calls: the tanh-space DMP step of core.dmp.rollout, FK and the linear
Jacobians of a core.chain.Chain at its control points (core.chain.points_fk_jacobian), the Fajen
field of a scene at each point (core.fields.fajen_scene) and the damped pseudo-inverse of
core.cdmp.damped_pinv_apply, the points' mapped terms summed (core.cdmp.PointsCoupling). The
numpy path is the reference: each operation here follows its formula and order of evaluation, so
well-conditioned rows agree to rounding (tests/test_rollout_kernel.py, tests/test_scene_rollouts.py).
One static point obstacle acting at the hand alone runs exactly the operations of the kernel
before scenes and control points (issue 23), so its results are bit for bit the same.

The kernel loops over elements, not array slices: numba compiles each slice assignment into
seconds of extra compile time. The machine code is cached (pipeline.compiled, keyed on the code
of this module and of the modules it bakes in, core.fields' tolerances among them), so the compile
(a few seconds) happens once per machine and code version. The kinematics and the field are inlined into
the kernel by numba (``inline="always"``) and the field passes scalars, not scratch arrays: left
to LLVM, the loops over obstacles and points made the one-point rollout 15 % slower than the
kernel before scenes, and four points 35 % slower than inlined (measured beside each other);
inlined, the one point runs as fast as before, and the compile takes about 2.5 s longer (the
probe of benchmarks/bench.py: 6.4-7.3 s cold against 3.7-4.3 s on the 2-core host).
"""

from __future__ import annotations

import math

import numpy as np
from pipeline.compiled import njit

from pipeline.core import dmp as dmp_core
from pipeline.core import scene as scene_core
from pipeline.core.chain import Chain, ControlPoints

# Same constants as core.fields (see there): parallel threshold and cancellation switch.
from pipeline.core.fields import _CANCELLATION, _PARALLEL

# Failure codes of a row, returned by the kernel.
OK, STATE_NOT_FINITE, COUPLING_NOT_FINITE = 0, 1, 2
_REASONS = {STATE_NOT_FINITE: "the state is not finite", COUPLING_NOT_FINITE: "the coupling term is not finite"}


@njit(__name__, inline="always")
def _placements(parents, rotations, translations, axes, columns, q, rot, origin):
    """Every joint's world rotation into rot (n, 3, 3) and origin into origin (n, 3) m at q (n,)
    rad. See core.chain._placements, the reference."""
    n = parents.shape[0]
    local = np.empty((3, 3))
    for i in range(n):
        angle = q[columns[i]]
        s, c = math.sin(angle), math.cos(angle)
        ax, ay, az = axes[i, 0], axes[i, 1], axes[i, 2]
        # Rodrigues: I + s K + (1 - c) K^2, K the cross-product matrix of the axis
        t = 1.0 - c
        rodrigues = (
            (1.0 - t * (ay * ay + az * az), -s * az + t * ax * ay, s * ay + t * ax * az),
            (s * az + t * ax * ay, 1.0 - t * (ax * ax + az * az), -s * ax + t * ay * az),
            (-s * ay + t * ax * az, s * ax + t * ay * az, 1.0 - t * (ax * ax + ay * ay)),
        )
        for r in range(3):
            for k in range(3):
                local[r, k] = (
                    rotations[i, r, 0] * rodrigues[0][k]
                    + rotations[i, r, 1] * rodrigues[1][k]
                    + rotations[i, r, 2] * rodrigues[2][k]
                )
        p = parents[i]
        if p < 0:
            for r in range(3):
                origin[i, r] = translations[i, r]
                for k in range(3):
                    rot[i, r, k] = local[r, k]
        else:
            for r in range(3):
                origin[i, r] = origin[p, r] + (
                    rot[p, r, 0] * translations[i, 0] + rot[p, r, 1] * translations[i, 1] + rot[p, r, 2] * translations[i, 2]
                )
                for k in range(3):
                    rot[i, r, k] = rot[p, r, 0] * local[0, k] + rot[p, r, 1] * local[1, k] + rot[p, r, 2] * local[2, k]


@njit(__name__, inline="always")
def _point(parents, axes, columns, rot, origin, joint, offset, x, jac):
    """Position into x (3,) m and linear Jacobian into jac (3, n) m/rad of the point ``offset`` (3,)
    in joint ``joint``'s frame, from the placements. See core.chain._point, the reference."""
    n = parents.shape[0]
    for r in range(3):
        x[r] = origin[joint, r] + (rot[joint, r, 0] * offset[0] + rot[joint, r, 1] * offset[1] + rot[joint, r, 2] * offset[2])
        for j in range(n):
            jac[r, j] = 0.0
    i = joint
    while i >= 0:
        w0 = rot[i, 0, 0] * axes[i, 0] + rot[i, 0, 1] * axes[i, 1] + rot[i, 0, 2] * axes[i, 2]
        w1 = rot[i, 1, 0] * axes[i, 0] + rot[i, 1, 1] * axes[i, 1] + rot[i, 1, 2] * axes[i, 2]
        w2 = rot[i, 2, 0] * axes[i, 0] + rot[i, 2, 1] * axes[i, 1] + rot[i, 2, 2] * axes[i, 2]
        d0, d1, d2 = x[0] - origin[i, 0], x[1] - origin[i, 1], x[2] - origin[i, 2]
        col = columns[i]
        jac[0, col] = w1 * d2 - w2 * d1
        jac[1, col] = w2 * d0 - w0 * d2
        jac[2, col] = w0 * d1 - w1 * d0
        i = parents[i]


@njit(__name__)
def _fk_jacobian(parents, rotations, translations, axes, columns, tip_joint, tip_offset, q, rot, origin, x, jac):
    """FK and linear Jacobian of one configuration q (n,) into x (3,), jac (3, n); rot (n, 3, 3)
    and origin (n, 3) are scratch. See core.chain.fk_jacobian, the reference."""
    _placements(parents, rotations, translations, axes, columns, q, rot, origin)
    _point(parents, axes, columns, rot, origin, tip_joint, tip_offset, x, jac)


@njit(__name__)
def fk_jacobian_batch(parents, rotations, translations, axes, columns, tip_joint, tip_offset, q):
    """Compiled FK and Jacobian for a batch: q (B, n) -> x (B, 3) m, jac (B, 3, n) m/rad."""
    batch, n = q.shape
    x = np.empty((batch, 3))
    jac = np.empty((batch, 3, n))
    rot = np.empty((n, 3, 3))
    origin = np.empty((n, 3))
    for b in range(batch):
        _fk_jacobian(parents, rotations, translations, axes, columns, tip_joint, tip_offset, q[b], rot, origin, x[b], jac[b])
    return x, jac


@njit(__name__)
def points_fk_jacobian_batch(parents, rotations, translations, axes, columns, joints, offsets, q):
    """Compiled control-point kinematics for a batch: joints (P,), offsets (P, 3) m, q (B, n) ->
    x (B, P, 3) m, jac (B, P, 3, n) m/rad. See core.chain.points_fk_jacobian, the reference."""
    batch, n = q.shape
    count = joints.shape[0]
    x = np.empty((batch, count, 3))
    jac = np.empty((batch, count, 3, n))
    rot = np.empty((n, 3, 3))
    origin = np.empty((n, 3))
    for b in range(batch):
        _placements(parents, rotations, translations, axes, columns, q[b], rot, origin)
        for c in range(count):
            _point(parents, axes, columns, rot, origin, joints[c], offsets[c], x[b, c], jac[b, c])
    return x, jac


@njit(__name__, inline="always")
def _fajen(x0, x1, x2, v0, v1, v2, o0, o1, o2, gamma, beta, cutoff):
    """core.fields.fajen for one 3-D point x, velocity v and obstacle o, as a tuple (3,)."""
    a0, a1, a2 = o0 - x0, o1 - x1, o2 - x2
    along = a0 * v0 + a1 * v1 + a2 * v2
    speed2 = v0 * v0 + v1 * v1 + v2 * v2
    scale2 = (a0 * a0 + a1 * a1 + a2 * a2) * speed2
    across2 = scale2 - along * along
    if across2 < _CANCELLATION * _CANCELLATION * scale2:
        c0, c1, c2 = a1 * v2 - a2 * v1, a2 * v0 - a0 * v2, a0 * v1 - a1 * v0
        across2 = c0 * c0 + c1 * c1 + c2 * c2
    active = across2 > _PARALLEL * _PARALLEL * scale2
    if cutoff:
        active = active and along > 0.0
    if not active:
        if cutoff and not along > 0.0:  # behind the motion: exactly 0, as in numpy
            return 0.0, 0.0, 0.0
        # numpy's gain of 0 times the direction, as +0: NaN where the direction overflowed
        # (|xd| beyond ~1e154 m/s), a non-finite coupling term on both paths
        return abs(0.0 * (v0 * along - a0 * speed2)), abs(0.0 * (v1 * along - a1 * speed2)), abs(0.0 * (v2 * along - a2 * speed2))
    across = math.sqrt(across2)
    phi = math.atan2(across, along)
    gain = gamma * phi * math.exp(-beta * phi) / across
    return gain * (v0 * along - a0 * speed2), gain * (v1 * along - a1 * speed2), gain * (v2 * along - a2 * speed2)


@njit(__name__, inline="always")
def _fajen_term(x, xd, centres, rates, radii, b, i, m, gamma, beta, falloff, cutoff):
    """Obstacle m's term of core.fields.fajen_scene at one 3-D point (see _fajen_scene), as a
    tuple (3,): fajen of the relative velocity, times the distance factor unless k = 0."""
    c0, c1, c2 = centres[b, i, m, 0], centres[b, i, m, 1], centres[b, i, m, 2]
    # the steering angle is taken against the velocity relative to the obstacle; xd - 0 is xd
    p0, p1, p2 = _fajen(x[0], x[1], x[2], xd[0] - rates[b, i, m, 0], xd[1] - rates[b, i, m, 1], xd[2] - rates[b, i, m, 2],
                        c0, c1, c2, gamma, beta, cutoff)  # fmt: skip
    if falloff != 0.0:  # core.fields.distance_factor, skipped at k = 0 as there
        d0, d1, d2 = x[0] - c0, x[1] - c1, x[2] - c2
        gap = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[b, m]
        if gap < 0.0:  # np.maximum(gap, 0): a NaN stays NaN
            gap = 0.0
        factor = math.exp(-falloff * gap)
        p0, p1, p2 = p0 * factor, p1 * factor, p2 * factor
    return p0, p1, p2


@njit(__name__, inline="always")
def _fajen_scene(x, xd, centres, rates, radii, b, i, gamma, beta, falloff, cutoff, out):
    """core.fields.fajen_scene for one 3-D point x, xd (3,) into out (3,), in row b's scene at
    track index i: centres[b, i], rates[b, i] (M, 3), radii[b] (M,). The first obstacle's term is
    out itself and the others are added to it, as in numpy (0 + term could turn a -0 into +0)."""
    out[0], out[1], out[2] = _fajen_term(x, xd, centres, rates, radii, b, i, 0, gamma, beta, falloff, cutoff)
    for m in range(1, centres.shape[2]):
        p0, p1, p2 = _fajen_term(x, xd, centres, rates, radii, b, i, m, gamma, beta, falloff, cutoff)
        out[0], out[1], out[2] = out[0] + p0, out[1] + p1, out[2] + p2


@njit(__name__)
def _damped_pinv(jac, p_x, damping, out):
    """J^T (J J^T + damping^2 I)^-1 p_x for one J (3, n) into out (n,), by a 3 x 3 Cholesky."""
    n = jac.shape[1]
    g = np.empty((3, 3))
    for r in range(3):
        for k in range(r + 1):
            acc = 0.0
            for j in range(n):
                acc += jac[r, j] * jac[k, j]
            g[r, k] = acc
        g[r, r] += damping * damping
    l00 = math.sqrt(g[0, 0])
    l10 = g[1, 0] / l00
    l20 = g[2, 0] / l00
    l11 = math.sqrt(g[1, 1] - l10 * l10)
    l21 = (g[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(g[2, 2] - l20 * l20 - l21 * l21)
    z0 = p_x[0] / l00
    z1 = (p_x[1] - l10 * z0) / l11
    z2 = (p_x[2] - l20 * z0 - l21 * z1) / l22
    y2 = z2 / l22
    y1 = (z1 - l21 * y2) / l11
    y0 = (z0 - l10 * y1 - l20 * y2) / l00
    for j in range(n):
        out[j] = jac[0, j] * y0 + jac[1, j] * y1 + jac[2, j] * y2


@njit(__name__, nogil=True)  # nogil: learn-hyper surveys its landscape on a second thread meanwhile
def _rollouts(
    parents, rotations, translations, axes, columns, point_joints, point_offsets,
    pull, kp, drag, gain, dt, start, start_velocity, half_range, centre, damping,
    centres, rates, radii, falloff, gamma, beta, cutoff, pinv_damping, tanh_map,
    xi, xid, q, qd, coupling, x, xd, failure,
):  # fmt: skip
    """Every row's rollout into the output arrays (B, K + 1, n) and (B, K + 1, 3); failure (B, 2)
    gets (code, step) of a row's first failure, code OK if none. Follows core.dmp.rollout, with
    core.cdmp's ``joint`` field map or, with ``tanh_map``, its ``tanh`` one, at every control
    point (point_joints (P,), point_offsets (P, 3) m); x and xd are point 0's path.

    Row b's scene: centres[b, i] and rates[b, i] (M, 3), m and m/s, with i = 0 at every step when
    the scene is static (Tc = 1) and i = k at step k when it moves (Tc = K + 1); radii[b] (M,) m."""
    batch, steps, n = xi.shape
    n_steps = steps - 1
    count = point_joints.shape[0]
    moving = centres.shape[1] > 1
    rot = np.empty((n, 3, 3))
    origin = np.empty((n, 3))
    jac = np.empty((3, n))
    jac_xi = np.empty((3, n))
    pos = np.empty(3)
    vel = np.empty(3)
    p_x = np.empty(3)
    p_q = np.empty(n)
    total = np.empty(n)
    slope = np.empty(n)
    s = np.empty(n)
    v = np.empty(n)
    for b in range(batch):
        failure[b, 0] = OK
        failure[b, 1] = 0
        for j in range(n):
            s[j] = start[j]
            v[j] = start_velocity[j]
        for k in range(steps):
            finite = True
            for j in range(n):
                th = math.tanh(s[j])
                slope[j] = half_range[j] * (1.0 - th * th)
                xi[b, k, j] = s[j]
                xid[b, k, j] = v[j]
                q[b, k, j] = half_range[j] * th + centre[j]
                qd[b, k, j] = slope[j] * v[j]
                finite = finite and math.isfinite(s[j]) and math.isfinite(v[j])
            if not finite:
                failure[b, 0] = STATE_NOT_FINITE
                failure[b, 1] = k
                break
            _placements(parents, rotations, translations, axes, columns, q[b, k], rot, origin)
            scene = k if moving else 0
            field_finite = True
            for c in range(count):
                _point(parents, axes, columns, rot, origin, point_joints[c], point_offsets[c], pos, jac)
                for r in range(3):
                    acc = 0.0
                    for j in range(n):
                        acc += jac[r, j] * qd[b, k, j]
                    vel[r] = acc
                if c == 0:  # the reported path is point 0's, the hand's
                    for r in range(3):
                        x[b, k, r] = pos[r]
                        xd[b, k, r] = vel[r]
                if k == n_steps:
                    break
                _fajen_scene(pos, vel, centres, rates, radii, b, scene, gamma[b], beta[b], falloff, cutoff, p_x)
                # a non-finite field is a non-finite coupling term before the pseudo-inverse, as in
                # core.cdmp.damped_pinv_apply (which keeps it from BLAS), so both paths agree on it
                if not (math.isfinite(p_x[0]) and math.isfinite(p_x[1]) and math.isfinite(p_x[2])):
                    field_finite = False
                    break
                if tanh_map:  # p_xi = (J D)^+ p_x, added as it is
                    for r in range(3):
                        for j in range(n):
                            jac_xi[r, j] = jac[r, j] * slope[j]
                    _damped_pinv(jac_xi, p_x, pinv_damping, p_q)
                else:  # p_q = J^+ p_x, then D^+ below
                    _damped_pinv(jac, p_x, pinv_damping, p_q)
                for j in range(n):  # the points' terms summed: the first, then the others added
                    total[j] = p_q[j] if c == 0 else total[j] + p_q[j]
            if k == n_steps:
                break
            if not field_finite:
                for j in range(n):
                    coupling[b, k, j] = math.nan
                failure[b, 0] = COUPLING_NOT_FINITE
                failure[b, 1] = k
                break
            for j in range(n):
                coupling[b, k, j] = total[j]
                finite = finite and math.isfinite(total[j])
            if not finite:
                failure[b, 0] = COUPLING_NOT_FINITE
                failure[b, 1] = k
                break
            for j in range(n):
                acc = pull[k, j] - kp * s[j] - drag * v[j]
                if tanh_map:
                    acc = acc + total[j]
                else:
                    # at a saturated joint (tanh = +-1, slope 0) with a damping whose square underflows
                    # the damped inverse is 0 / 0: NaN as in numpy, a non-finite state at the next step on
                    # both paths, not numba's ZeroDivisionError (error_model="numpy" slowed the kernel)
                    den = slope[j] * slope[j] + damping * damping
                    acc = acc + (slope[j] / den if den != 0.0 else math.nan) * total[j]
                v[j] = v[j] + gain * acc
                s[j] = s[j] + dt * v[j]


class Rollouts:
    """Compiled core.cdmp.avoidance_rollouts under a batched Fajen field, for one DMP and chain;
    compiled core.cdmp.points_rollouts under a scene's field (``scene``).

    The forcing term is computed once here; each call rolls out a batch.

    Parameters
    ----------
    model : core.dmp.Dmp
        Fitted in tanh space.
    bounds : core.dmp.TanhBounds
    chain : core.chain.Chain
    cutoff : bool
        core.fields.fajen's cut-off.
    dt, n_steps, damping, pinv_damping, field_map
        As for core.cdmp.avoidance_rollouts.
    points : core.chain.ControlPoints, optional
        Where the field acts; by default the hand alone (ControlPoints.hand). The rollout's x, xd
        are point 0's path.
    falloff : float
        k of core.fields.distance_factor, 1/m, >= 0; 0 (the default) leaves the factor out.
    """

    def __init__(self, model, bounds, chain: Chain, *, cutoff: bool, dt: float, n_steps: int, damping: float, pinv_damping: float,
                 field_map: str = "joint", points: ControlPoints | None = None, falloff: float = 0.0):
        if dt <= 0 or n_steps < 1:
            raise ValueError(f"need dt > 0 and n_steps >= 1, got dt={dt}, n_steps={n_steps}")
        if field_map not in ("joint", "tanh"):
            raise ValueError(f"field_map must be joint or tanh, got {field_map!r}")
        if not (falloff >= 0 and math.isfinite(falloff)):
            raise ValueError(f"falloff must be finite and >= 0, got {falloff}")
        points = ControlPoints.hand(chain) if points is None else points
        points.check(chain)
        self.model, self.bounds, self.chain, self.points = model, bounds, chain, points
        self.cutoff, self.dt, self.damping, self.pinv_damping = bool(cutoff), dt, damping, pinv_damping
        self.falloff = float(falloff)
        self.tanh_map = field_map == "tanh"
        self.t = np.arange(n_steps + 1) * dt
        # as in core.dmp.rollout, also its errstate: an overflow here is a non-finite state at step 1
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            omega = dmp_core.phase(self.t, model.tau, model.alpha)
            forcing = dmp_core.forcing_features(omega, model.centres, model.widths) @ model.weights.T
            self.pull = np.ascontiguousarray(model.kp * model.goal + forcing)

    def __call__(self, obstacles: np.ndarray, gamma: np.ndarray, beta: np.ndarray):
        """Row b sees obstacle b (B, 3) m with gamma[b] (s) and beta[b] (1/rad), each (B,): the
        scene of one static point, acting at every control point.

        Returns
        -------
        rollout : core.dmp.Rollout
        x, xd : ndarray, shape (B, n_steps + 1, 3)
            m and m/s.

        Raises
        ------
        core.dmp.DivergenceError
            At the earliest step at which any row's state or coupling stopped being finite.
        """
        obstacles = np.asarray(obstacles, dtype=float)
        if obstacles.ndim != 2 or obstacles.shape[1] != 3:
            raise ValueError(f"need obstacles of shape (B, 3), got {obstacles.shape}")
        batch = obstacles.shape[0]
        centres = obstacles.reshape(batch, 1, 1, 3)
        return self.scene(centres, np.zeros_like(centres), np.zeros((batch, 1)), gamma, beta)

    def scene(self, centres: np.ndarray, rates: np.ndarray, radii: np.ndarray, gamma: np.ndarray, beta: np.ndarray):
        """Row b sees its own scene of M spheres with gamma[b] (s) and beta[b] (1/rad), each (B,).

        Parameters
        ----------
        centres, rates : ndarray, shape (B, Tc, M, 3)
            Each obstacle's centre (m) and velocity (m/s); Tc = 1 for a static scene, whose entry
            0 serves every step, or Tc = n_steps + 1, entry k at step k (core.scene.tracks on
            the rollout's time grid).
        radii : ndarray, shape (B, M)
            m.
        gamma, beta : ndarray, shape (B,)

        Returns and raises as ``__call__``.
        """
        model, bounds, chain, t = self.model, self.bounds, self.chain, self.t
        centres = np.ascontiguousarray(centres, dtype=float)
        rates = np.ascontiguousarray(rates, dtype=float)
        radii = np.ascontiguousarray(radii, dtype=float)
        gamma = np.ascontiguousarray(gamma, dtype=float)
        beta = np.ascontiguousarray(beta, dtype=float)
        scene_core.check_batch(centres, rates, radii, gamma, beta, t.shape[0])
        batch, n = centres.shape[0], model.start.shape[0]
        shape = (batch, t.shape[0], n)
        xi, xid, q, qd, coupling = (np.zeros(shape) for _ in range(5))
        x, xd = np.zeros((batch, t.shape[0], 3)), np.zeros((batch, t.shape[0], 3))
        failure = np.zeros((batch, 2), dtype=np.int64)
        _rollouts(
            chain.parents, chain.rotations, chain.translations, chain.axes, chain.columns,
            self.points.joints, self.points.offsets,
            self.pull, model.kp, model.tau * model.kv, self.dt / model.tau**2, self.dt,
            np.asarray(model.start, dtype=float), np.asarray(model.start_velocity, dtype=float),
            bounds.half_range, bounds.centre, self.damping,
            centres, rates, radii, self.falloff, gamma, beta, self.cutoff,
            self.pinv_damping, self.tanh_map, xi, xid, q, qd, coupling, x, xd, failure,
        )  # fmt: skip
        failed = np.flatnonzero(failure[:, 0] != OK)
        if failed.size:
            # the earliest step and, at a tie between rows, the state: core.dmp.rollout checks every
            # row's state before any row's coupling (STATE_NOT_FINITE < COUPLING_NOT_FINITE)
            first = failed[np.lexsort((failure[failed, 0], failure[failed, 1]))[0]]
            step = int(failure[first, 1])
            raise dmp_core.DivergenceError(step, float(t[step]), _REASONS[int(failure[first, 0])])
        return dmp_core.Rollout(t=t, xi=xi, xid=xid, q=q, qd=qd, coupling=coupling), x, xd
