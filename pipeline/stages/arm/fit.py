"""Stage fit: a GMM over [t, x, xd] and one over [t, q, qd], eq. (1)-(3), by EM.

All demonstrations' samples on the common time grid are pooled. Artifact, for each space
``cartesian`` and ``joint``: priors (H,), means (H, D), covariances (H, D, D) with time as
dimension 0, and log_likelihood (n_iter,), the mean log-likelihood per sample after each
iteration; attributes say whether EM converged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.store import Artifact, Data
from pipeline.config import Config, gmm_bound, refuse_size
from pipeline.core.gmm import fit_gmm
from pipeline.errors import LamicError
from pipeline.stages.base import StageResult


def samples(demos: Artifact, space: str) -> np.ndarray:
    """Pooled samples [t, position, velocity] of one space, shape (M K, 1 + 2 d)."""
    t = demos.array("t", (None,))
    pos, vel = ("x", "xd") if space == "cartesian" else ("q", "qd")
    p = demos.array(pos, (None, t.shape[0], None))
    v = demos.array(vel, p.shape)
    m, k, d = p.shape
    return np.concatenate([np.broadcast_to(t, (m, k))[..., None], p, v], axis=2).reshape(m * k, 1 + 2 * d)


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    spec = config.fit
    datasets: dict[str, Data] = {}
    attrs: dict = {}
    notes = []
    for space in ("cartesian", "joint"):
        x = samples(inputs["demos"], space)
        refuse_size(config.source, gmm_bound, x.shape[0], spec.components, x.shape[1])  # recorded demos' size
        try:
            gmm = fit_gmm(
                x, spec.components, rng=rng, max_iter=spec.max_iter, tol=spec.tol, reg_covar=spec.reg_covar, init=spec.init
            )
        except ValueError as err:
            raise LamicError(f"fit: the {space} GMM of {config.source} (fit.components = {spec.components}): {err}") from None
        unit = "m" if space == "cartesian" else "rad"
        datasets.update(
            {
                f"{space}/priors": Data(gmm.priors, "1"),
                f"{space}/means": Data(gmm.means, f"s | {unit} | {unit}/s"),
                f"{space}/covariances": Data(gmm.covariances, "products of the means' units"),
                f"{space}/log_likelihood": Data(gmm.log_likelihood, "nat per sample"),
            }
        )
        attrs[f"{space}_converged"] = bool(gmm.converged)
        attrs[f"{space}_log_likelihood"] = float(gmm.log_likelihood[-1])
        state = "converged" if gmm.converged else "hit fit.max_iter"
        notes.append(
            f"{space}: log-likelihood {gmm.log_likelihood[-1]:.4f} per sample "
            f"({gmm.log_likelihood.size} EM iterations, {state})"
        )
    return StageResult(datasets=datasets, attrs=attrs, summary="; ".join(notes))
