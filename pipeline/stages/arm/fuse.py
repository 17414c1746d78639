"""Stage fuse: GMR in both spaces (4)-(8), null-space IK (9), the joint Gaussian of the Cartesian
constraint (10) and their Gaussian product (11).

The GMR is queried at the demonstrations' common time grid. The IK follows the Cartesian GMR
mean with the joint GMR mean as its null-space task (core.fusion.nullspace_ik); the fused
trajectory is N(mu^C, Sigma^C) x N(mu^j, Sigma^j) over [q, qd].

Artifact: t (K,); gmr/cartesian/{mean (K, 6), cov (K, 6, 6)}; gmr/joint/{mean (K, 2n),
cov (K, 2n, 2n)}; ik/{mean, cov} (the Cartesian constraint in joint space); fused/{mean, cov};
fused/x (K, 3), FK of the fused positions; fused/cartesian_error (K,), m, its distance to the
Cartesian GMR mean; fused/limit_margin (K,), rad, the smallest distance of the fused mean to a
joint limit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.core import fusion
from pipeline.core.gmm import Gmm, gmr
from pipeline.errors import LamicError
from pipeline.robots import make_robot
from pipeline.stages.base import StageResult


def load_gmm(art: Artifact, space: str) -> Gmm:
    priors = art.array(f"{space}/priors", (None,))
    h = priors.shape[0]
    means = art.array(f"{space}/means", (h, None))
    d = means.shape[1]
    return Gmm(
        priors=priors,
        means=means,
        covariances=art.array(f"{space}/covariances", (h, d, d)),
        log_likelihood=art.array(f"{space}/log_likelihood", (None,)),
        converged=bool(art.attrs.get(f"{space}_converged", False)),
    )


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.fuse
    robot = make_robot(config)
    n = robot.n_joints
    t = inputs["demos"].array("t", (None,))
    cart, joint = load_gmm(inputs["fit"], "cartesian"), load_gmm(inputs["fit"], "joint")
    if cart.means.shape[1] != 7 or joint.means.shape[1] != 1 + 2 * n:
        raise LamicError(f"{inputs['fit'].path}: GMM dimensions do not match a 3-D end effector and {n} joints; rerun fit")
    mean_x, cov_x = gmr(cart, t)
    mean_j, cov_j = gmr(joint, t)
    reg = spec.regularisation
    cov_x = cov_x + reg * np.eye(6)
    cov_j = cov_j + reg * np.eye(2 * n)

    q_ik, qd_ik, pinv, null = fusion.nullspace_ik(
        robot.fk_jacobian,
        mean_x[:, :3],
        mean_x[:, 3:],
        mean_j[:, :n],
        mean_j[:, n:],
        damping=spec.damping,
        singular_value=spec.singular_value,
        feedback=spec.feedback,
    )
    mean_c = np.concatenate([q_ik, qd_ik], axis=1)
    cov_c = fusion.cartesian_to_joint_covariance(cov_x, cov_j, pinv, null) + reg * np.eye(2 * n)
    mean, cov = fusion.gaussian_product(mean_c, cov_c, mean_j, cov_j)
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
        raise LamicError(f"fuse: the fused trajectory is not finite; raise fuse.regularisation (now {reg:g})")

    x = robot.fk(mean[:, :n])
    error = np.linalg.norm(x - mean_x[:, :3], axis=1)
    lower, upper = robot.limits.lower, robot.limits.upper
    margin = np.min(np.minimum(mean[:, :n] - lower, upper - mean[:, :n]), axis=1)
    ik_error = np.linalg.norm(robot.fk(q_ik) - mean_x[:, :3], axis=1)
    return StageResult(
        datasets={
            "t": Data(t, "s"),
            "gmr/cartesian/mean": Data(mean_x, "m | m/s"),
            "gmr/cartesian/cov": Data(cov_x, "m^2 | m^2/s^2"),
            "gmr/joint/mean": Data(mean_j, "rad | rad/s"),
            "gmr/joint/cov": Data(cov_j, "rad^2 | rad^2/s^2"),
            "ik/mean": Data(mean_c, "rad | rad/s"),
            "ik/cov": Data(cov_c, "rad^2 | rad^2/s^2"),
            "fused/mean": Data(mean, "rad | rad/s"),
            "fused/cov": Data(cov, "rad^2 | rad^2/s^2"),
            "fused/x": Data(x, "m"),
            "fused/cartesian_error": Data(error, "m"),
            "fused/limit_margin": Data(margin, "rad"),
        },
        attrs={
            "cartesian_error_mean_mm": float(1e3 * error.mean()),
            "cartesian_error_max_mm": float(1e3 * error.max()),
            "ik_cartesian_error_max_mm": float(1e3 * ik_error.max()),
            "min_limit_margin": float(margin.min()),
        },
        summary=(
            f"FK(fused mean) lies {1e3 * error.mean():.2f} mm (mean) and {1e3 * error.max():.2f} mm (max) "
            f"from the Cartesian GMR mean (IK alone: max {1e3 * ik_error.max():.3f} mm); "
            f"smallest margin of the fused mean to a joint limit {margin.min():.4f} rad"
        ),
    )
