"""Rigid-body dynamics of a revolute chain, and its simulation under an affine joint-acceleration law.

The arm is a core.chain.Chain (its kinematics) with one rigid body per joint, the link the joint
moves (``Inertias``; pinocchio's reduced model has already lumped the fixed children into it).
Everything is in the world frame: the chain's root joints include the base placement, so gravity
is a world vector, by default ``GRAVITY`` (0, 0, -9.81) m/s^2. Joint-space quantities follow
q's order through ``chain.columns``, as in core.chain: joint i of the chain drives q[columns[i]].

Formulas (Featherstone, "Rigid Body Dynamics Algorithms", 2008), with every spatial vector in
world coordinates at the world origin: there the coordinate transforms X between bodies are
identities, so a parent's velocity adds to its child's as it is and composite inertias are plain
sums. Joint i's motion subspace is S_i = [w_i; o_i x w_i] (w_i its world axis, o_i its origin)
and body i's spatial inertia about the origin is [[Ibar, h x], [-h x, m 1]] (eq. 2.63), with
h = m c (c the world centre of mass) and Ibar = R I_c R^T + m (|c|^2 1 - c c^T) (parallel axes).

* ``inverse_dynamics``: tau = M(q) qdd + C(q, qd) qd + g(q) - J^T f, the recursive Newton-Euler
  algorithm (RNEA, table 5.1), gravity as the fictitious base acceleration -g (sec. 5.3), f a pure
  force at the hand point, subtracted from the hand's body as an external force (J^T f comes out
  as S_i^T [x x f; f], so the Jacobian is never formed);
* ``mass_and_gravity``: M(q) by the composite-rigid-body algorithm (CRBA, table 6.2), whose
  composite inertias also give g(q) = S_i^T I^c_i [0; -g] at no extra cost;
* ``bias``: h = C qd + g, the RNEA at qdd = 0;
* ``forward_dynamics``: qdd = M^-1 (tau + J^T f - h), by CRBA, RNEA and a Cholesky factor of M:
  on the 7-joint iCub arm 1.3 us against 1.5 us for a world-frame articulated-body algorithm
  (table 7.1) written the same way (medians over 20,000 configurations, side by side), and the
  computed-torque law needs M and h anyway, so one evaluation serves the law and the plant;
* ``simulate``: a batch of closed-loop runs of the law u = k_c + K_c [q; qd] (MIC's u_t = K_t
  tau_t + k_t of core.mic, or a PD in the same form), its gains held over each control step and
  evaluated on the measured state at every simulation step, turned into a torque by computed
  torque (tau = M u + h) or by impedance (tau = M0 u + g, M0 a constant matrix), clipped to the
  effort limits, the plant integrated by semi-implicit Euler or RK4; ``reference`` integrates the
  same held law as a pure double integrator (qdd = u), which computed torque with the exact model
  must reproduce.

The compiled functions take the arrays of ``arrays(chain, inertias)`` followed by their own
arguments (``Dynamics`` wraps them for one chain). The kernel loops over elements, not slices (see
core.rollout_kernel: slice assignments cost seconds of compile time), and its building blocks are
inlined (``inline="always"``) into one evaluation of the loop, ``_evaluate``. The machine code is
cached (pipeline.compiled, keyed on the code of this module and of rollout_kernel, whose
``_placements`` is inlined here), so the compile (about 10 s for the kernel) happens once per
machine and code version.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pipeline.compiled import njit

from pipeline.core.chain import Chain, Inertias
from pipeline.core.rollout_kernel import _placements

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s^2, world frame

# integrator codes of the kernel
EULER, RK4 = 0, 1
INTEGRATORS = {"euler": EULER, "rk4": RK4}

# the control step and the push window of a time step are read at its start; a time within this
# fraction of a step (or control step) of a boundary counts as past it, against rounding in k dt
_BOUNDARY = 1e-9


def _c(x, dtype=float) -> np.ndarray:
    """x as a C-contiguous, writeable array: numba compiles (and caches) another version of a
    function for every other layout, and a read-only array (np.broadcast_to's) is one."""
    out = np.ascontiguousarray(x, dtype=dtype)
    return out if out.flags.writeable else out.copy()


def arrays(chain: Chain, inertias: Inertias) -> tuple:
    """The leading arguments of the compiled functions: parents, rotations, translations, axes,
    columns, tip_joint, tip_offset of the chain, then mass, com, inertia."""
    inertias.check(chain)
    return (_c(chain.parents, np.int64), _c(chain.rotations), _c(chain.translations), _c(chain.axes), _c(chain.columns, np.int64),
            int(chain.tip_joint), _c(chain.tip_offset), inertias.mass, inertias.com, inertias.inertia)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# building blocks, inlined into the public functions and _evaluate; all write into scratch arrays


@njit(__name__, inline="always")
def _bodies(rot, origin, axes, mass, com, inertia, s, bm, bh, bi):
    """From the placements rot (n, 3, 3), origin (n, 3): each joint's motion subspace into s (n, 6)
    = [w; o x w], and each body's spatial inertia about the world origin into bm (n,) kg,
    bh (n, 3) kg m (m c) and bi (n, 3, 3) kg m^2 (R I_c R^T + m (|c|^2 1 - c c^T))."""
    n = mass.shape[0]
    for i in range(n):
        w0 = rot[i, 0, 0] * axes[i, 0] + rot[i, 0, 1] * axes[i, 1] + rot[i, 0, 2] * axes[i, 2]
        w1 = rot[i, 1, 0] * axes[i, 0] + rot[i, 1, 1] * axes[i, 1] + rot[i, 1, 2] * axes[i, 2]
        w2 = rot[i, 2, 0] * axes[i, 0] + rot[i, 2, 1] * axes[i, 1] + rot[i, 2, 2] * axes[i, 2]
        o0, o1, o2 = origin[i, 0], origin[i, 1], origin[i, 2]
        s[i, 0], s[i, 1], s[i, 2] = w0, w1, w2
        s[i, 3], s[i, 4], s[i, 5] = o1 * w2 - o2 * w1, o2 * w0 - o0 * w2, o0 * w1 - o1 * w0
        m = mass[i]
        c0 = o0 + rot[i, 0, 0] * com[i, 0] + rot[i, 0, 1] * com[i, 1] + rot[i, 0, 2] * com[i, 2]
        c1 = o1 + rot[i, 1, 0] * com[i, 0] + rot[i, 1, 1] * com[i, 1] + rot[i, 1, 2] * com[i, 2]
        c2 = o2 + rot[i, 2, 0] * com[i, 0] + rot[i, 2, 1] * com[i, 1] + rot[i, 2, 2] * com[i, 2]
        bm[i] = m
        bh[i, 0], bh[i, 1], bh[i, 2] = m * c0, m * c1, m * c2
        cc = c0 * c0 + c1 * c1 + c2 * c2
        for r in range(3):
            # (R I_c)[r, :], then (R I_c R^T)[r, k] = (R I_c)[r, :] . R[k, :]
            t0 = rot[i, r, 0] * inertia[i, 0, 0] + rot[i, r, 1] * inertia[i, 1, 0] + rot[i, r, 2] * inertia[i, 2, 0]
            t1 = rot[i, r, 0] * inertia[i, 0, 1] + rot[i, r, 1] * inertia[i, 1, 1] + rot[i, r, 2] * inertia[i, 2, 1]
            t2 = rot[i, r, 0] * inertia[i, 0, 2] + rot[i, r, 1] * inertia[i, 1, 2] + rot[i, r, 2] * inertia[i, 2, 2]
            cr = c0 if r == 0 else (c1 if r == 1 else c2)
            for k in range(3):
                ck = c0 if k == 0 else (c1 if k == 1 else c2)
                value = t0 * rot[i, k, 0] + t1 * rot[i, k, 1] + t2 * rot[i, k, 2] - m * cr * ck
                bi[i, r, k] = value + m * cc if r == k else value


@njit(__name__, inline="always")
def _crba(parents, columns, s, bm, bh, bi, gravity, cm, ch, ci, mm, g):
    """Mass matrix into mm (n, n) and gravity torque into g (n,), both in q order, by the CRBA
    (Featherstone table 6.2); cm (n,), ch (n, 3), ci (n, 3, 3) get the composite inertias."""
    n = parents.shape[0]
    for i in range(n):
        cm[i] = bm[i]
        for r in range(3):
            ch[i, r] = bh[i, r]
            for k in range(3):
                ci[i, r, k] = bi[i, r, k]
        for j in range(n):
            mm[i, j] = 0.0  # a tree's joints off each other's paths stay 0
    for i in range(n - 1, -1, -1):  # children come after their parents: each is complete here
        p = parents[i]
        if p >= 0:
            cm[p] += cm[i]
            for r in range(3):
                ch[p, r] += ch[i, r]
                for k in range(3):
                    ci[p, r, k] += ci[i, r, k]
    g0, g1, g2 = gravity[0], gravity[1], gravity[2]
    for i in range(n):
        w0, w1, w2, l0, l1, l2 = s[i, 0], s[i, 1], s[i, 2], s[i, 3], s[i, 4], s[i, 5]
        h0, h1, h2, m = ch[i, 0], ch[i, 1], ch[i, 2], cm[i]
        # F = I^c_i S_i: [Ibar w + h x l; m l - h x w]
        f0 = ci[i, 0, 0] * w0 + ci[i, 0, 1] * w1 + ci[i, 0, 2] * w2 + (h1 * l2 - h2 * l1)
        f1 = ci[i, 1, 0] * w0 + ci[i, 1, 1] * w1 + ci[i, 1, 2] * w2 + (h2 * l0 - h0 * l2)
        f2 = ci[i, 2, 0] * w0 + ci[i, 2, 1] * w1 + ci[i, 2, 2] * w2 + (h0 * l1 - h1 * l0)
        f3 = m * l0 - (h1 * w2 - h2 * w1)
        f4 = m * l1 - (h2 * w0 - h0 * w2)
        f5 = m * l2 - (h0 * w1 - h1 * w0)
        col = columns[i]
        mm[col, col] = w0 * f0 + w1 * f1 + w2 * f2 + l0 * f3 + l1 * f4 + l2 * f5
        j = parents[i]
        while j >= 0:  # M_ij = S_j^T F for the ancestors j (X = 1 in world coordinates)
            value = s[j, 0] * f0 + s[j, 1] * f1 + s[j, 2] * f2 + s[j, 3] * f3 + s[j, 4] * f4 + s[j, 5] * f5
            mm[col, columns[j]] = value
            mm[columns[j], col] = value
            j = parents[j]
        # g_i = S_i^T I^c_i [0; -g] = -(w . (h x g) + m l . g)
        g[col] = -(w0 * (h1 * g2 - h2 * g1) + w1 * (h2 * g0 - h0 * g2) + w2 * (h0 * g1 - h1 * g0) + m * (l0 * g0 + l1 * g1 + l2 * g2))


@njit(__name__, inline="always")
def _rnea(parents, columns, s, bm, bh, bi, qd, qdd, gravity, v, a, f, tau):
    """tau (n,) = M qdd + C qd + g in q order by the RNEA (Featherstone table 5.1), gravity as the
    base's acceleration -g; v, a, f (n, 6) get each body's velocity, acceleration and force."""
    n = parents.shape[0]
    for i in range(n):
        p = parents[i]
        rate, accel = qd[columns[i]], qdd[columns[i]]
        for r in range(6):
            v[i, r] = s[i, r] * rate if p < 0 else v[p, r] + s[i, r] * rate
            a[i, r] = s[i, r] * accel if p < 0 else a[p, r] + s[i, r] * accel
        if p < 0:
            a[i, 3] -= gravity[0]
            a[i, 4] -= gravity[1]
            a[i, 5] -= gravity[2]
        # + v_i x (S_i qd_i): the rate of change of S_i, which turns with the body (eq. 5.7)
        w0, w1, w2, u0, u1, u2 = v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5]
        e0, e1, e2 = s[i, 0] * rate, s[i, 1] * rate, s[i, 2] * rate
        d0, d1, d2 = s[i, 3] * rate, s[i, 4] * rate, s[i, 5] * rate
        a[i, 0] += w1 * e2 - w2 * e1
        a[i, 1] += w2 * e0 - w0 * e2
        a[i, 2] += w0 * e1 - w1 * e0
        a[i, 3] += (w1 * d2 - w2 * d1) + (u1 * e2 - u2 * e1)
        a[i, 4] += (w2 * d0 - w0 * d2) + (u2 * e0 - u0 * e2)
        a[i, 5] += (w0 * d1 - w1 * d0) + (u0 * e1 - u1 * e0)
        # f_i = I_i a_i + v_i x* (I_i v_i)
        m, h0, h1, h2 = bm[i], bh[i, 0], bh[i, 1], bh[i, 2]
        n0 = bi[i, 0, 0] * w0 + bi[i, 0, 1] * w1 + bi[i, 0, 2] * w2 + (h1 * u2 - h2 * u1)
        n1 = bi[i, 1, 0] * w0 + bi[i, 1, 1] * w1 + bi[i, 1, 2] * w2 + (h2 * u0 - h0 * u2)
        n2 = bi[i, 2, 0] * w0 + bi[i, 2, 1] * w1 + bi[i, 2, 2] * w2 + (h0 * u1 - h1 * u0)
        p0 = m * u0 - (h1 * w2 - h2 * w1)
        p1 = m * u1 - (h2 * w0 - h0 * w2)
        p2 = m * u2 - (h0 * w1 - h1 * w0)
        b0, b1, b2, b3, b4, b5 = a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], a[i, 5]
        f[i, 0] = bi[i, 0, 0] * b0 + bi[i, 0, 1] * b1 + bi[i, 0, 2] * b2 + (h1 * b5 - h2 * b4) + (w1 * n2 - w2 * n1) + (u1 * p2 - u2 * p1)
        f[i, 1] = bi[i, 1, 0] * b0 + bi[i, 1, 1] * b1 + bi[i, 1, 2] * b2 + (h2 * b3 - h0 * b5) + (w2 * n0 - w0 * n2) + (u2 * p0 - u0 * p2)
        f[i, 2] = bi[i, 2, 0] * b0 + bi[i, 2, 1] * b1 + bi[i, 2, 2] * b2 + (h0 * b4 - h1 * b3) + (w0 * n1 - w1 * n0) + (u0 * p1 - u1 * p0)
        f[i, 3] = m * b3 - (h1 * b2 - h2 * b1) + (w1 * p2 - w2 * p1)
        f[i, 4] = m * b4 - (h2 * b0 - h0 * b2) + (w2 * p0 - w0 * p2)
        f[i, 5] = m * b5 - (h0 * b1 - h1 * b0) + (w0 * p1 - w1 * p0)
    for i in range(n - 1, -1, -1):
        tau[columns[i]] = s[i, 0] * f[i, 0] + s[i, 1] * f[i, 1] + s[i, 2] * f[i, 2] + s[i, 3] * f[i, 3] + s[i, 4] * f[i, 4] + s[i, 5] * f[i, 5]
        p = parents[i]
        if p >= 0:
            for r in range(6):
                f[p, r] += f[i, r]


@njit(__name__, inline="always")
def _hand(rot, origin, tip_joint, tip_offset, x):
    """The hand point into x (3,), m, world frame (as core.chain._point, without the Jacobian)."""
    for r in range(3):
        x[r] = origin[tip_joint, r] + (rot[tip_joint, r, 0] * tip_offset[0] + rot[tip_joint, r, 1] * tip_offset[1] + rot[tip_joint, r, 2] * tip_offset[2])


@njit(__name__, inline="always")
def _force_torque(parents, columns, s, tip_joint, x, force, out):
    """J^T f into out (n,), q order: the torques of a pure force f (3,) N at the hand point x (3,);
    S_i^T [x x f; f] for the hand's ancestors i, 0 for the other joints."""
    n = parents.shape[0]
    for j in range(n):
        out[j] = 0.0
    f0, f1, f2 = force[0], force[1], force[2]
    m0, m1, m2 = x[1] * f2 - x[2] * f1, x[2] * f0 - x[0] * f2, x[0] * f1 - x[1] * f0
    i = tip_joint
    while i >= 0:
        out[columns[i]] = s[i, 0] * m0 + s[i, 1] * m1 + s[i, 2] * m2 + s[i, 3] * f0 + s[i, 4] * f1 + s[i, 5] * f2
        i = parents[i]


@njit(__name__, inline="always")
def _solve_spd(mm, rhs, low, out):
    """out (n,) = mm^-1 rhs for a symmetric positive definite mm (n, n) by its Cholesky factor
    (into low, lower triangle). A non-positive pivot gives NaN, not an exception."""
    n = mm.shape[0]
    for j in range(n):
        d = mm[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        d = math.sqrt(d) if d > 0.0 else math.nan
        low[j, j] = d
        for i in range(j + 1, n):
            acc = mm[i, j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            low[i, j] = acc / d
    for i in range(n):  # L y = rhs
        acc = rhs[i]
        for k in range(i):
            acc -= low[i, k] * out[k]
        out[i] = acc / low[i, i]
    for i in range(n - 1, -1, -1):  # L^T out = y
        acc = out[i]
        for k in range(i + 1, n):
            acc -= low[k, i] * out[k]
        out[i] = acc / low[i, i]


# ---------------------------------------------------------------------------------------------
# one configuration at a time


@njit(__name__)
def inverse_dynamics(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
                     q, qd, qdd, gravity, force):  # fmt: skip
    """RNEA: the joint torques that give qdd at (q, qd) under gravity and a force at the hand.

    Parameters
    ----------
    (the arrays of ``arrays``)
    q, qd, qdd : ndarray, shape (n,)
        rad, rad/s, rad/s^2, q order.
    gravity : ndarray, shape (3,)
        m/s^2, world frame.
    force : ndarray, shape (3,)
        N, world frame: a pure force at the hand point (no moment).

    Returns
    -------
    tau : ndarray, shape (n,)
        N m, q order: M(q) qdd + C(q, qd) qd + g(q) - J(q)^T force.
    """
    n = parents.shape[0]
    rot, origin = np.empty((n, 3, 3)), np.empty((n, 3))
    s, bm, bh, bi = np.empty((n, 6)), np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    v, a, f = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    tau, push, x = np.empty(n), np.empty(n), np.empty(3)
    _placements(parents, rotations, translations, axes, columns, q, rot, origin)
    _bodies(rot, origin, axes, mass, com, inertia, s, bm, bh, bi)
    _rnea(parents, columns, s, bm, bh, bi, qd, qdd, gravity, v, a, f, tau)
    _hand(rot, origin, tip_joint, tip_offset, x)
    _force_torque(parents, columns, s, tip_joint, x, force, push)
    for j in range(n):
        tau[j] -= push[j]
    return tau


@njit(__name__)
def mass_and_gravity(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia, q, gravity):
    """CRBA: the joint-space mass matrix M(q) (n, n) kg m^2 and the gravity torque g(q) (n,) N m,
    both in q order, at q (n,) rad under gravity (3,) m/s^2."""
    n = parents.shape[0]
    rot, origin = np.empty((n, 3, 3)), np.empty((n, 3))
    s, bm, bh, bi = np.empty((n, 6)), np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    cm, ch, ci = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    mm, g = np.empty((n, n)), np.empty(n)
    _placements(parents, rotations, translations, axes, columns, q, rot, origin)
    _bodies(rot, origin, axes, mass, com, inertia, s, bm, bh, bi)
    _crba(parents, columns, s, bm, bh, bi, gravity, cm, ch, ci, mm, g)
    return mm, g


@njit(__name__)
def bias(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia, q, qd, gravity):
    """h(q, qd) = C(q, qd) qd + g(q) (n,) N m, q order: the RNEA at qdd = 0 and no hand force."""
    n = parents.shape[0]
    return inverse_dynamics(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
                            q, qd, np.zeros(n), gravity, np.zeros(3))  # fmt: skip


@njit(__name__)
def forward_dynamics(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
                     q, qd, tau, gravity, force):  # fmt: skip
    """qdd (n,) rad/s^2 = M(q)^-1 (tau + J^T force - h(q, qd)), q order, for torques tau (n,) N m
    and a pure force (3,) N at the hand (Cholesky solve; see the module docstring)."""
    n = parents.shape[0]
    rhs = -inverse_dynamics(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
                            q, qd, np.zeros(n), gravity, force)  # fmt: skip
    for j in range(n):
        rhs[j] += tau[j]
    mm, _ = mass_and_gravity(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia, q, gravity)
    qdd, low = np.empty(n), np.empty((n, n))
    _solve_spd(mm, rhs, low, qdd)
    return qdd


# ---------------------------------------------------------------------------------------------
# the closed loop


# Called, not inlined into _simulate: inlined, a step took 22 % less (Euler 1.65 against 2.13 us,
# RK4 6.2 against 7.8 us on the iCub arm) but the cold compile 17 s instead of 10.5 s, beyond the
# test suite's budget, while the simulate stage's 38,000 steps take well under its 1 s either way.
@njit(__name__)
def _evaluate(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
              q, qd, gain_c, feedforward_c, force, dynamic, model_based, fixed_mass, effort, gravity,
              work, u, tau, clipped, qdd):  # fmt: skip
    """One evaluation of the closed loop at the state (q, qd) (n,): the law's command into u,
    and, when ``dynamic``, the clipped torque into tau, the clipped joints or-ed into clipped,
    the hand into work's x (3,) and the plant's acceleration into qdd; qdd = u otherwise (the
    double-integrator reference). ``work`` is the tuple of scratch arrays of ``_simulate``: a
    call of more than 30 arguments is compiled by CPython as f(*args), which numba could not
    inline (inline="always" fails with "Calling a closure with *args is unsupported")."""
    rot, origin, s, bm, bh, bi, cm, ch, ci, v, a, f, mm, g, h, push, low, x = work
    n = q.shape[0]
    for j in range(n):  # u = k_c + K_c [q; qd]
        acc = feedforward_c[j]
        for k in range(n):
            acc += gain_c[j, k] * q[k] + gain_c[j, n + k] * qd[k]
        u[j] = acc
    if not dynamic:
        for j in range(n):
            qdd[j] = u[j]
        return
    _placements(parents, rotations, translations, axes, columns, q, rot, origin)
    _bodies(rot, origin, axes, mass, com, inertia, s, bm, bh, bi)
    _crba(parents, columns, s, bm, bh, bi, gravity, cm, ch, ci, mm, g)
    for j in range(n):
        qdd[j] = 0.0  # scratch: the RNEA's qdd = 0 for h = C qd + g
    _rnea(parents, columns, s, bm, bh, bi, qd, qdd, gravity, v, a, f, h)
    for j in range(n):
        acc = 0.0
        if model_based:  # computed torque: M(q) u + h(q, qd)
            for k in range(n):
                acc += mm[j, k] * u[k]
            acc += h[j]
        else:  # impedance: M0 u + g(q)
            for k in range(n):
                acc += fixed_mass[j, k] * u[k]
            acc += g[j]
        if acc > effort[j]:
            acc = effort[j]
            clipped[j] = True
        elif acc < -effort[j]:
            acc = -effort[j]
            clipped[j] = True
        tau[j] = acc
    _hand(rot, origin, tip_joint, tip_offset, x)
    _force_torque(parents, columns, s, tip_joint, x, force, push)
    for j in range(n):
        push[j] = tau[j] + push[j] - h[j]  # M qdd = tau + J^T f - h
    _solve_spd(mm, push, low, qdd)


@njit(__name__, nogil=True)  # nogil: a caller may run batches on several threads
def _simulate(
    parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
    q0, qd0, gain, feedforward, schedule, force, sim_dt, dynamic, model_based, fixed_mass, effort, gravity,
    integrator, record_every, q_out, qd_out, command_out, torque_out, hand_out, saturated, diverged,
):  # fmt: skip
    """Every run's closed loop into the outputs; see ``simulate`` for the arguments. schedule
    (B, steps + 1) holds the control step of each time step (and of the end), force (B, steps, 3)
    the hand force of each time step, held over its RK4 stages; a run whose state stops being
    finite stops there, diverged[b] its step (-1 if none), its remaining records NaN."""
    batch, n = q0.shape
    steps = schedule.shape[1] - 1
    rot, origin = np.empty((n, 3, 3)), np.empty((n, 3))
    s, bm, bh, bi = np.empty((n, 6)), np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    cm, ch, ci = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    v, a, f = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    mm, low = np.empty((n, n)), np.empty((n, n))
    g, h, push, x = np.empty(n), np.empty(n), np.empty(n), np.empty(3)
    u, tau, acc = np.empty(n), np.empty(n), np.empty(n)
    clipped = np.empty(n, dtype=np.bool_)
    q, qd, qs, qds, sum_q, sum_qd = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    work = (rot, origin, s, bm, bh, bi, cm, ch, ci, v, a, f, mm, g, h, push, low, x)
    no_force = np.zeros(3)
    records = q_out.shape[1]
    for b in range(batch):
        for j in range(n):
            q[j] = q0[b, j]
            qd[j] = qd0[b, j]
            saturated[b, j] = 0
        diverged[b] = -1
        r = 0
        for k in range(steps + 1):
            last = k == steps
            if last and k % record_every != 0:
                break
            c = schedule[b, k]
            push_k = no_force if last else force[b, k]
            for j in range(n):
                clipped[j] = False
                qs[j], qds[j] = q[j], qd[j]
            # one call site for all stages (an inlined _evaluate would cost compile time at each)
            stages = 4 if integrator == RK4 and not last else 1
            for stage in range(stages):
                _evaluate(parents, rotations, translations, axes, columns, tip_joint, tip_offset, mass, com, inertia,
                          qs, qds, gain[c], feedforward[c], push_k, dynamic, model_based, fixed_mass, effort, gravity,
                          work, u, tau, clipped, acc)  # fmt: skip
                if stage == 0 and k % record_every == 0:  # the state at the step's start
                    if not dynamic:  # the reference has no placements of its own
                        _placements(parents, rotations, translations, axes, columns, q, rot, origin)
                        _hand(rot, origin, tip_joint, tip_offset, x)
                    for j in range(n):
                        q_out[b, r, j] = q[j]
                        qd_out[b, r, j] = qd[j]
                        command_out[b, r, j] = u[j]
                        torque_out[b, r, j] = tau[j] if dynamic else 0.0
                    for j in range(3):
                        hand_out[b, r, j] = x[j]
                    r += 1
                if last:
                    break
                if integrator == EULER:  # semi-implicit: the new velocity moves the position
                    for j in range(n):
                        qd[j] += sim_dt * acc[j]
                        q[j] += sim_dt * qd[j]
                    break
                # classical RK4 on (q, qd), the control step and the force held over the stages:
                # k_i = (qds, acc) at stage i, weights 1 2 2 1, stage i + 1 at y + (h/2, h/2, h) k_i
                weight = 1.0 if stage == 0 or stage == 3 else 2.0
                step = 0.5 * sim_dt if stage < 2 else sim_dt
                for j in range(n):
                    sum_q[j] = weight * qds[j] if stage == 0 else sum_q[j] + weight * qds[j]
                    sum_qd[j] = weight * acc[j] if stage == 0 else sum_qd[j] + weight * acc[j]
                    qs[j] = q[j] + step * qds[j]  # before qds is overwritten: it is this stage's velocity
                    qds[j] = qd[j] + step * acc[j]
            if last:
                break
            if integrator == RK4:
                sixth = sim_dt / 6.0
                for j in range(n):
                    q[j] += sixth * sum_q[j]
                    qd[j] += sixth * sum_qd[j]
            finite = True
            for j in range(n):
                saturated[b, j] += clipped[j]
                finite = finite and math.isfinite(q[j]) and math.isfinite(qd[j])
            if not finite:
                diverged[b] = k + 1
                for rr in range(r, records):
                    for j in range(n):
                        q_out[b, rr, j] = qd_out[b, rr, j] = command_out[b, rr, j] = torque_out[b, rr, j] = math.nan
                    for j in range(3):
                        hand_out[b, rr, j] = math.nan
                break


@dataclass(frozen=True)
class Simulation:
    """B runs recorded at K = steps // record_every + 1 times (the start included).

    Attributes
    ----------
    t : ndarray, shape (B, K)
        s, each run's clock (t0 + k sim_dt).
    q, qd : ndarray, shape (B, K, n)
        rad, rad/s, q order.
    command : ndarray, shape (B, K, n)
        The law's u = k_c + K_c [q; qd] at the recorded states, rad/s^2.
    hand : ndarray, shape (B, K, 3)
        The hand point, m, world frame.
    diverged : ndarray, shape (B,), int64
        The first step whose state was not finite (the records from there on are NaN), -1 if none.
    torque : ndarray, shape (B, K, n), or None
        The clipped torque the law applies at the recorded states, N m; None for ``reference``.
    saturated : ndarray, shape (B, n), int64, or None
        Per joint, the number of time steps in which the torque was clipped (at any RK4 stage);
        None for ``reference``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    command: np.ndarray
    hand: np.ndarray
    diverged: np.ndarray
    torque: np.ndarray | None = None
    saturated: np.ndarray | None = None


def _forces(force, start, duration, t, batch: int, steps: int) -> np.ndarray:
    """The hand force of every time step, (B, steps, 3) N, from the forms ``simulate`` takes."""
    if force is None:
        if start is not None or duration is not None:
            raise ValueError("a push's start and duration need its force")
        return np.zeros((batch, steps, 3))
    force = np.asarray(force, dtype=float)
    if force.ndim == 3:
        if force.shape != (batch, steps, 3) or start is not None or duration is not None:
            raise ValueError(f"a per-step force needs shape ({batch}, {steps}, 3) and no start or duration, got {force.shape}")
        out = force
    else:
        force = np.broadcast_to(force, (batch, 3))
        if start is None or duration is None:
            raise ValueError("a constant push needs its start and duration (s)")
        start = np.broadcast_to(np.asarray(start, dtype=float), (batch,))[:, None]
        end = start + np.broadcast_to(np.asarray(duration, dtype=float), (batch,))[:, None]
        slack = _BOUNDARY * (t[:, 1:2] - t[:, 0:1])
        on = (t[:, :-1] >= start - slack) & (t[:, :-1] < end - slack)  # by each step's start time
        out = np.where(on[:, :, None], force[:, None, :], 0.0)
    if not np.isfinite(out).all():
        raise ValueError("the hand force must be finite")
    return _c(out)


def _run(chain, inertias, q0, qd0, gain, feedforward, *, control_dt, sim_dt, steps, dynamic, model_based, fixed_mass,
         force, start, duration, t0, effort, gravity, integrator, record_every) -> Simulation:  # fmt: skip
    q0 = _c(np.atleast_2d(np.asarray(q0, dtype=float)))
    batch, n = q0.shape
    qd0 = _c(np.broadcast_to(np.asarray(qd0, dtype=float), (batch, n)))
    gain, feedforward = _c(gain), _c(feedforward)
    if n != chain.n_joints or gain.ndim != 3 or gain.shape[1:] != (n, 2 * n) or feedforward.shape != (gain.shape[0], n):
        raise ValueError(f"need q0 (B, {chain.n_joints}), gain (Tc, n, 2n) and feedforward (Tc, n); got {q0.shape}, {gain.shape}, {feedforward.shape}")
    if not (steps >= 1 and record_every >= 1 and sim_dt > 0 and control_dt > 0):
        raise ValueError(f"need steps >= 1, record_every >= 1, sim_dt > 0 and control_dt > 0; got {steps}, {record_every}, {sim_dt}, {control_dt}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    t0 = np.broadcast_to(np.zeros(1) if t0 is None else np.asarray(t0, dtype=float), (batch,))
    if not (np.isfinite(t0).all() and (t0 >= 0).all()):
        raise ValueError("the runs' start times t0 must be finite and >= 0")
    t = t0[:, None] + np.arange(steps + 1) * sim_dt  # (B, steps + 1)
    # the control step a time falls in, the last one held beyond the gains' end
    schedule = np.minimum(np.floor(t / control_dt + _BOUNDARY).astype(np.int64), gain.shape[0] - 1)
    forces = _forces(force, start, duration, t, batch, steps)
    effort = np.full(n, np.inf) if effort is None else _c(np.broadcast_to(np.asarray(effort, dtype=float), (n,)))
    if np.isnan(effort).any() or (effort < 0).any():
        raise ValueError("effort limits must be >= 0 (inf: none)")
    if dynamic and not model_based:
        if fixed_mass is None:
            raise ValueError("the impedance law (model_based=False) needs fixed_mass (n, n)")
        fixed_mass = _c(fixed_mass)
        if fixed_mass.shape != (n, n):
            raise ValueError(f"fixed_mass must be ({n}, {n}), got {fixed_mass.shape}")
    else:
        fixed_mass = np.zeros((n, n))
    gravity = _c(gravity)
    if gravity.shape != (3,) or not np.isfinite(gravity).all():
        raise ValueError(f"gravity must be a finite (3,) vector, got {gravity}")
    if inertias is None:  # the reference never reads them
        inertias = Inertias(np.ones(n), np.zeros((n, 3)), np.zeros((n, 3, 3)))
    records = steps // record_every + 1
    q_out, qd_out, command, torque = (np.empty((batch, records, n)) for _ in range(4))
    hand = np.empty((batch, records, 3))
    saturated = np.zeros((batch, n), dtype=np.int64)
    diverged = np.empty(batch, dtype=np.int64)
    _simulate(*arrays(chain, inertias), q0, qd0, gain, feedforward, schedule, forces, float(sim_dt), bool(dynamic),
              bool(model_based), fixed_mass, effort, gravity, INTEGRATORS[integrator],
              int(record_every), q_out, qd_out, command, torque, hand, saturated, diverged)  # fmt: skip
    return Simulation(t=t[:, ::record_every], q=q_out, qd=qd_out, command=command, hand=hand, diverged=diverged,
                      torque=torque if dynamic else None, saturated=saturated if dynamic else None)  # fmt: skip


def simulate(
    chain: Chain, inertias: Inertias, q0, qd0, gain, feedforward, *, control_dt: float, sim_dt: float, steps: int,
    model_based: bool, fixed_mass=None, force=None, start=None, duration=None, t0=None, effort=None,
    gravity=GRAVITY, integrator: str = "rk4", record_every: int = 1,
) -> Simulation:  # fmt: skip
    """B independent closed-loop runs of the arm under rigid-body dynamics, in one compiled call.

    At each time step k of run b (time t = t0[b] + k sim_dt) the law's control step is
    c = floor(t / control_dt) (the last one held past the gains' end), and at every evaluation
    (one per step for Euler, four for RK4) on the measured state:

        u = feedforward[c] + gain[c] @ [q; qd]                      (rad/s^2)
        tau = M(q) u + h(q, qd)   (model_based: computed torque)    or   fixed_mass @ u + g(q)
        tau = clip(tau, -effort, effort)
        qdd = M(q)^-1 (tau + J(q)^T f - h(q, qd))                   (the plant)

    Parameters
    ----------
    chain, inertias : core.chain.Chain, Inertias
    q0, qd0 : ndarray, shape (B, n) or (n,)
        Start states, rad and rad/s, q order.
    gain : ndarray, shape (Tc, n, 2n)
        K_c (core.mic.lqt_gains' K_t), 1/s^2 and 1/s.
    feedforward : ndarray, shape (Tc, n)
        k_c, rad/s^2.
    control_dt, sim_dt : float
        s: the control step (gains held over it) and the integration step.
    steps : int
        Integration steps of every run.
    model_based : bool
        Computed torque (True) or impedance with ``fixed_mass`` (False).
    fixed_mass : ndarray, shape (n, n), optional
        kg m^2, the impedance law's constant M0 (e.g. M at a mean posture); needed without model_based.
    force : ndarray, shape (B, 3) or (3,), or (B, steps, 3), optional
        N, world frame, a pure force at the hand point. (B, 3): constant, on over
        [start, start + duration) (s, each (B,) or scalar, on the runs' clocks); (B, steps, 3):
        the force of each time step. Either way it is held over a step's RK4 stages, set by the
        step's start time: a push on the step grid is then integrated exactly as a
        piecewise-constant input (read at the stages, the last stage of a push's last step would
        miss it and cut RK4 to first order there). None: no force.
    t0 : ndarray, shape (B,), or float, optional
        s, each run's start time on the gains' clock (a push window starting mid-motion); default 0.
    effort : ndarray, shape (n,), optional
        N m, >= 0, q order (UrdfArm.dynamics gives the URDF's); default inf (no clipping).
    gravity : ndarray, shape (3,)
        m/s^2, world frame.
    integrator : {"rk4", "euler"}
        Classical RK4 (the default), or semi-implicit (symplectic) Euler: qd += dt qdd, then
        q += dt qd. Measured on the iCub arm under MIC's gains with 5 N pushes (benchmarks/
        bench_dynamics.py): halving a 1 ms step moves the hand by 6e-9 mm with RK4 and 0.09 mm
        with Euler (the 0.1 mm tolerance), for 7.7 against 2.0 us a step; the 38,000 steps of the
        simulate stage take 0.29 s with RK4.
    record_every : int
        Record every this many steps.

    Returns
    -------
    Simulation
    """
    return _run(chain, inertias, q0, qd0, gain, feedforward, control_dt=control_dt, sim_dt=sim_dt, steps=steps, dynamic=True,
                model_based=model_based, fixed_mass=fixed_mass, force=force, start=start, duration=duration, t0=t0,
                effort=effort, gravity=gravity, integrator=integrator, record_every=record_every)  # fmt: skip


def reference(chain: Chain, q0, qd0, gain, feedforward, *, control_dt: float, sim_dt: float, steps: int, t0=None,
              integrator: str = "rk4", record_every: int = 1) -> Simulation:  # fmt: skip
    """The same held law integrated as a pure double integrator, qdd = u, by the same integrator
    and steps: what computed torque with the exact model and no force must reproduce. Arguments
    as for ``simulate``; the result has no torque and no saturation count."""
    return _run(chain, None, q0, qd0, gain, feedforward, control_dt=control_dt, sim_dt=sim_dt, steps=steps, dynamic=False,
                model_based=False, fixed_mass=None, force=None, start=None, duration=None, t0=t0, effort=None,
                gravity=GRAVITY, integrator=integrator, record_every=record_every)  # fmt: skip


class Dynamics:
    """The compiled single-configuration functions for one chain and its inertias (q order).

    Parameters
    ----------
    chain, inertias : core.chain.Chain, Inertias
    gravity : ndarray, shape (3,)
        m/s^2, world frame.
    """

    def __init__(self, chain: Chain, inertias: Inertias, gravity=GRAVITY):
        self.chain, self.inertias = chain, inertias
        self.args = arrays(chain, inertias)
        self.gravity = _c(gravity)

    def _force(self, force) -> np.ndarray:
        return np.zeros(3) if force is None else _c(force)

    def inverse(self, q, qd, qdd, force=None) -> np.ndarray:
        """tau (n,) N m = M qdd + C qd + g - J^T force; force (3,) N at the hand, world frame."""
        return inverse_dynamics(*self.args, _c(q), _c(qd), _c(qdd), self.gravity, self._force(force))

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (n, n) kg m^2."""
        return mass_and_gravity(*self.args, _c(q), self.gravity)[0]

    def gravity_torque(self, q) -> np.ndarray:
        """g(q) (n,) N m."""
        return mass_and_gravity(*self.args, _c(q), self.gravity)[1]

    def bias(self, q, qd) -> np.ndarray:
        """h(q, qd) = C qd + g (n,) N m."""
        return bias(*self.args, _c(q), _c(qd), self.gravity)

    def forward(self, q, qd, tau, force=None) -> np.ndarray:
        """qdd (n,) rad/s^2 under torques tau (n,) N m and force (3,) N at the hand."""
        return forward_dynamics(*self.args, _c(q), _c(qd), _c(tau), self.gravity, self._force(force))

    def kinetic_energy(self, q, qd) -> float:
        """0.5 qd^T M(q) qd, J."""
        qd = _c(qd)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

