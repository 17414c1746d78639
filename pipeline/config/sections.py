"""What the models of both pipelines share: the Section base, the checked value types, the run,
the obstacle, the obstacle fields, the DMP, the report and the Experiment base.

Every model rejects unknown keys, wrong types, NaN or infinity (Section); the value types bound
lengths, angles, times, names and seeds (pipeline.config.limits).
"""

from __future__ import annotations

import functools
import math
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from pipeline.config.limits import MAX_MAGNITUDE, MAX_NAME, MAX_PATH, MAX_SEED, MIN_DURATION
from pipeline.names import RULE, RUN_NAME


class Section(BaseModel):
    """Base of every config model: strict types, no unknown keys, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


def _magnitude(value: float) -> float:
    if not abs(value) <= MAX_MAGNITUDE:
        raise ValueError(f"{value:.3g} is beyond +-{MAX_MAGNITUDE:g}, the largest length (m), angle (rad) or time (s) allowed")
    return value


def _duration(value: float) -> float:
    if not value >= MIN_DURATION:
        raise ValueError(f"a movement lasts at least {MIN_DURATION:g} s, got {value:.3g} s")
    return value


def _name(value: str, limit: int = MAX_NAME) -> str:
    if len(value) > limit:
        raise ValueError(f"{len(value):,} characters; at most {limit:,} allowed")
    return value


# Lengths (m), angles (rad) and times (s): finite (Section) and within +-MAX_MAGNITUDE.
Coordinate = Annotated[float, AfterValidator(_magnitude)]
Length = Annotated[float, Field(gt=0), AfterValidator(_magnitude)]  # also a time step, s
Margin = Annotated[float, Field(ge=0), AfterValidator(_magnitude)]
Duration = Annotated[float, Field(gt=0), AfterValidator(_magnitude), AfterValidator(_duration)]
Name = Annotated[str, AfterValidator(_name)]
PathText = Annotated[str, AfterValidator(functools.partial(_name, limit=MAX_PATH))]
Seed = Annotated[int, Field(ge=0, le=MAX_SEED)]
Point = Annotated[list[Coordinate], Field(min_length=2, max_length=3)]


def _run_name(name: str) -> str:
    if not RUN_NAME.fullmatch(name):
        raise ValueError(f"a run name is {RULE}")
    return name


class RunSection(Section):
    """Names the experiment: its artifacts go to runs/<name>/ and its reports to reports/<name>/."""

    name: Annotated[str, AfterValidator(_run_name)]
    seed: Seed = 0


class Obstacle(Section):
    """A point obstacle in the world frame (m) and the distance to keep from it (m)."""

    position: Point
    safety_radius: Length = 0.05


class KhatibField(Section):
    """Khatib's potential (32): gain eta (m^4) and threshold distance rho0 (m)."""

    eta: NonNegative
    rho0: Length


class FajenField(Section):
    """Fajen's steering field (12)-(14): strength gamma (s) and angular decay beta (1/rad).

    ``cutoff``: zero the field once the obstacle is behind the motion (phi >= pi/2). It is not in
    eq. (12), so the default is False; see core.fields.fajen.
    """

    gamma: NonNegative
    beta: Positive
    cutoff: bool = False


class Fields(Section):
    """The obstacle fields to reproduce with; each given field gets its own rollout."""

    khatib: KhatibField | None = None
    fajen: FajenField | None = None

    @model_validator(mode="after")
    def _some(self):
        if self.khatib is None and self.fajen is None:
            raise ValueError("name at least one field: khatib or fajen")
        return self

    def items(self) -> list[tuple[str, Section]]:
        return [(name, f) for name, f in (("khatib", self.khatib), ("fajen", self.fajen)) if f is not None]


class DmpSection(Section):
    """The DMP of eq. (23): basis, gains, weight ridge, integration step, tanh-space damping."""

    n_basis: Annotated[int, Field(ge=2, le=500)] = 30
    alpha: Positive = 4.0
    kp: Positive = 400.0
    kv: Positive | None = None
    ridge: NonNegative = 1e-8
    dt: Length = 1e-3
    damping: Positive = 1e-3

    @property
    def damping_gain(self) -> float:
        """Kv of (23); critical damping 2 sqrt(Kp) unless given."""
        return self.kv if self.kv is not None else 2.0 * math.sqrt(self.kp)


class ReportSection(Section):
    """Figures and tables."""

    dpi: Annotated[int, Field(ge=50, le=600)] = 120


class Experiment(Section):
    """Base of a whole experiment config; ``source`` is the file it was read from."""

    _source: str = PrivateAttr("")
    _overrides: tuple[str, ...] = PrivateAttr(())

    @property
    def source(self) -> str:
        return self._source

    @property
    def overrides(self) -> tuple[str, ...]:
        """The ``--set`` overrides it was loaded with, in order."""
        return self._overrides
