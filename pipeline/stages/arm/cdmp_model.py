"""The arm's constrained DMP as stored in cdmp.h5.

Shared by the stages that roll the arm's CDMP out again: learn-hyper and control.
"""

from __future__ import annotations

from pipeline.store import Artifact, Data
from pipeline.core import dmp as dmp_core


def datasets(model: dmp_core.Dmp, bounds: dmp_core.TanhBounds) -> dict[str, Data]:
    """The DMP and its joint limits as datasets under dmp/."""
    return {
        "dmp/weights": Data(model.weights, "1"),
        "dmp/start": Data(model.start, "1"),
        "dmp/start_velocity": Data(model.start_velocity, "1/s"),
        "dmp/goal": Data(model.goal, "1"),
        "dmp/centres": Data(model.centres, "1"),
        "dmp/widths": Data(model.widths, "1"),
        "dmp/lower": Data(bounds.lower, "rad"),
        "dmp/upper": Data(bounds.upper, "rad"),
    }


def attrs(model: dmp_core.Dmp) -> dict:
    return {"tau": model.tau, "kp": model.kp, "kv": model.kv, "alpha": model.alpha}


def load(art: Artifact) -> tuple[dmp_core.Dmp, dmp_core.TanhBounds]:
    """The DMP and bounds written by ``datasets`` and ``attrs``."""
    weights = art.array("dmp/weights", (None, None))
    n, n_basis = weights.shape
    model = dmp_core.Dmp(
        weights=weights,
        start=art.array("dmp/start", (n,)),
        goal=art.array("dmp/goal", (n,)),
        start_velocity=art.array("dmp/start_velocity", (n,)),
        tau=float(art.attrs["tau"]),
        kp=float(art.attrs["kp"]),
        kv=float(art.attrs["kv"]),
        alpha=float(art.attrs["alpha"]),
        centres=art.array("dmp/centres", (n_basis,)),
        widths=art.array("dmp/widths", (n_basis,)),
    )
    return model, dmp_core.TanhBounds(art.array("dmp/lower", (n,)), art.array("dmp/upper", (n,)))
