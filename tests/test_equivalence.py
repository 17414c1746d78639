"""Every fast path against its plain reference: batched against single computations.

Tolerances: batching only regroups the same floating-point operations (broadcast elementwise
arithmetic, batched small matrix products), so results agree to a few ulps; 1e-12 relative or
absolute is the stated tolerance. (CrKR's incremental against dense solve is in test_crkr.py,
at 1e-8: a different factorisation, not a regrouping.)
"""

from __future__ import annotations

import numpy as np

from pipeline.core import dmp
from pipeline.core.cdmp import avoidance_rollouts
from pipeline.core.demos import synthetic_joint_demos
from pipeline.core.fields import fajen
from pipeline.core.metrics import procrustes_distance, procrustes_distance_batch

TOL = dict(rtol=1e-12, atol=1e-12)


def _fajen(obstacles, gamma, beta):
    """A batched Fajen field: row b sees obstacle b with gamma[b], beta[b]."""
    return lambda x, xd: fajen(x, xd, obstacles, gamma, beta)


def test_batched_rollouts_equal_single_rollouts(icub):
    (t, q, _), = synthetic_joint_demos(
        np.array([-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]), np.array([-0.8, 0.9, 0.2, 0.8, 0.0, 0.0, 0.0]),
        np.array([-1.3, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0]), via_at=0.5, count=1, duration=4.0, dt=0.04,
        deviation=0.0, duration_spread=0.0, warp=0.0, noise=0.0, velocity_noise=0.0, rng=np.random.default_rng(0),
    )
    bounds = dmp.TanhBounds(icub.limits.lower, icub.limits.upper)
    model = dmp.fit(t, bounds.to_free(q), n_basis=20, alpha=4.0, kp=1600.0, kv=80.0, ridge=1e-8)
    rng = np.random.default_rng(1)
    obstacles = icub.fk(q[len(q) // 2]) + rng.uniform(-0.03, 0.03, (4, 3))
    gamma, beta = rng.uniform(500, 5000, 4), rng.uniform(1, 5, 4)
    common = dict(dt=0.04, n_steps=len(t) - 1, damping=1e-2, pinv_damping=1e-3)
    out, x, xd = avoidance_rollouts(model, bounds, icub.fk_jacobian_batch, _fajen(obstacles, gamma, beta), batch=4, **common)
    for b in range(4):
        single, xs, xds = avoidance_rollouts(
            model, bounds, icub.fk_jacobian_batch, _fajen(obstacles[b : b + 1], gamma[b : b + 1], beta[b : b + 1]), batch=1, **common
        )
        np.testing.assert_allclose(out.q[b], single.q[0], **TOL)
        np.testing.assert_allclose(out.coupling[b], single.coupling[0], **TOL)
        np.testing.assert_allclose(x[b], xs[0], **TOL)
        np.testing.assert_allclose(xd[b], xds[0], **TOL)


def test_batched_kinematics_equal_one_configuration_at_a_time(icub):
    q = np.random.default_rng(2).uniform(icub.limits.lower, icub.limits.upper, (20, 7))
    x, jac = icub.fk_jacobian_batch(q)
    for b in range(20):
        xb, jb = icub.fk_jacobian(q[b])
        np.testing.assert_allclose(x[b], xb, **TOL)
        np.testing.assert_allclose(jac[b], jb, **TOL)


def test_batched_fajen_parameters_equal_a_loop():
    rng = np.random.default_rng(3)
    x, v, o = rng.standard_normal((3, 50, 3))
    gamma, beta = rng.uniform(0, 100, 50), rng.uniform(0.5, 5, 50)
    batched = fajen(x, v, o, gamma, beta)
    for b in range(50):
        np.testing.assert_allclose(batched[b], fajen(x[b], v[b], o[b], gamma[b], beta[b]), **TOL)


def test_batched_procrustes_equals_single_pairs():
    rng = np.random.default_rng(4)
    reference = np.cumsum(rng.standard_normal((60, 3)), axis=0)
    curves = reference + 0.3 * rng.standard_normal((30, 60, 3))
    curves[5] *= [-1.0, 1.0, 1.0]  # one that needs the reflection guard
    batched = procrustes_distance_batch(curves, reference)
    single = [procrustes_distance(reference, c) for c in curves]
    np.testing.assert_allclose(batched, single, rtol=1e-10, atol=1e-12)
