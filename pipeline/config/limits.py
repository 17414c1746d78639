"""The bounds of a config: every size a stage will allocate from it, and the YAML input itself.

The models (pipeline.config.sections, .toy, .arm) check their values against these at
validation; stages that learn a size only from their input (recorded demonstrations) check it with
``refuse_size`` and the same bounds. ``clip`` and ``echo`` keep every value a refusal quotes short.
"""

from __future__ import annotations

import reprlib
from typing import Any

from pipeline.errors import LamicError

# Every size a stage allocates from config values, and every input the loader reads, is bounded
# here, in one place, and checked at validation, before any stage allocates anything. The bounds
# come from the problem's scales, with 100x or more of room over the shipped configs (the toy: a
# 0.2 s demonstration of 201 samples, a scan of 12 x 10 paths of at most 1001 samples, CDMP rollouts
# of 200-1000 steps; the arm: 5 demonstrations of at most 465 samples, a 200-step CDMP, GMMs of 5
# components in 15 dimensions, 5 CrKR runs of 820 samples, an LQT horizon of 10 steps for 7 joints),
# and from the machine's 24 GiB: no stage's estimated working set may exceed MAX_BYTES.

MAX_SAMPLES = 100_000  # samples of one demonstration or path: duration / dt + 1
MAX_TOTAL_SAMPLES = 1_000_000  # samples of all demonstrations together (as stages.demos.MAX_SAMPLES)
MAX_STEPS = 20_000  # integration steps of one CDMP rollout: the movement's duration / train_cdmp.dt
MAX_SIM_STEPS = 5_000_000  # simulate's integration steps per controller: ~40 s of RK4 (8 us a step); the paper's 59,000
MAX_BYTES = 4 << 30  # 4 GiB: the largest estimated working set of one stage's arrays
# Estimates of those working sets, bytes per element of the sizes they multiply, measured:
GMM_BYTES = 24  # EM (core.gmm): three (H, N, D) double arrays
CRKR_BYTES = 8  # CrKR (core.crkr): per run, a packed Cholesky factor of n (n + 1) / 2 doubles
LQT_BYTES = 40  # batch LQT gains (core.mic.lqt_gains): ~34-40 bytes per T (m n)^2, measured
SIM_BYTES = 8 * 5  # simulate's unpushed run, recorded at every step: q, qd, command, torque (n each) and the hand
ROLLOUT_BYTES = 80  # learn-hyper's batched rollouts: ~10 (rows, T, n) double arrays
ROLLOUT_ROWS = 400  # rows of one batched rollout (stages.arm.rollout_evaluator.BATCH)
MAX_MAGNITUDE = 1e6  # largest |length| (m), |angle| (rad) or time (s): 10^6 times the problem's scale
MIN_DURATION = 1e-3  # s, shortest movement: 100x below the scan's shortest 0.1 s
MIN_PATH = 1e-6  # m, shortest toy demonstration from start to goal: a path of no length has no shape
MAX_SEED = 2**63 - 1  # the largest int64: numpy arrays and HDF5 attributes of seeds hold every seed exactly
MAX_NAME = 256  # characters of a name in a config: a model, a joint, a frame
MAX_PATH = 4096  # characters of a file path in a config (Linux's PATH_MAX)
# YAML input
MAX_CONFIG_BYTES = 1 << 20  # 1 MiB; the shipped configs are ~10 KB
MAX_DEPTH = 100  # levels of nesting, aliases expanded; the shipped configs nest 5 deep
MAX_NODES = 10_000  # values in one document, aliases expanded; the shipped configs hold ~300
MAX_ECHO = 80  # characters of a value quoted in a message


def clip(text: str, limit: int = MAX_ECHO) -> str:
    """``text`` cut to ``limit`` characters, an ellipsis marking the cut."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


_ECHO = reprlib.Repr()
_ECHO.maxlevel, _ECHO.maxstring, _ECHO.maxother, _ECHO.maxlong = 3, MAX_ECHO, MAX_ECHO, MAX_ECHO


def echo(value: Any) -> str:
    """repr(value) as a message quotes it: bounded work whatever the value, at most MAX_ECHO characters."""
    try:
        return clip(_ECHO.repr(value))
    except ValueError:  # an int beyond Python's 4300 digits of str(), as YAML's 0x... forms make
        return f"an integer of {value.bit_length():,} bits" if isinstance(value, int) else type(value).__name__


def _count(x: float) -> str:
    """A size for a message: 12,345 or, beyond the integers one would write out, 1.23e+310 (or inf)."""
    return f"{x:,.0f}" if x < 1e7 else f"{x:.3g}"


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def check_size(what: str, size: float, limit: float, unit: str, hint: str) -> None:
    """Refuse a size beyond its bound: ``what = size unit; at most limit allowed: hint``.

    Raises ValueError (inside a model validator pydantic names the section) for the config models;
    stages that learn a size only from their input (recorded demonstrations) call it through
    ``refuse_size``.
    """
    if not size <= limit:  # also refuses nan
        raise ValueError(f"{what} = {_count(size)} {unit}; at most {_count(limit)} allowed: {hint}")


def check_bytes(what: str, n_bytes: float, hint: str) -> None:
    """Refuse an estimated working set beyond MAX_BYTES."""
    if not n_bytes <= MAX_BYTES:
        raise ValueError(f"{what} = about {_gib(n_bytes)} of arrays; at most {_gib(MAX_BYTES)} allowed: {hint}")


def refuse_size(source: str, check, *args) -> None:
    """Run ``check_size`` or ``check_bytes`` for a stage: a refusal is a LamicError naming ``source``."""
    try:
        check(*args)
    except ValueError as err:
        raise LamicError(f"{source}: {err}") from None


def steps_bound(tau: float, dt: float, key: str = "train_cdmp.dt") -> None:
    """A CDMP rollout of a ``tau`` s movement at step ``dt``: at most MAX_STEPS steps."""
    check_size(f"{key}: {tau:.4g} s / {dt:.4g} s", tau / dt, MAX_STEPS, "integration steps",
               f"raise {key} or shorten the movement")


def gmm_bound(samples: float, components: int, dim: int) -> None:
    """EM of ``components`` Gaussians on ``samples`` points in ``dim`` dimensions."""
    check_bytes(f"fit.components: EM of {components} components on {_count(samples)} samples in {dim} dimensions",
                GMM_BYTES * samples * components * dim, "lower fit.components, or record fewer samples")


def lqt_bound(steps: float, horizon: int, joints: int) -> None:
    """The batch LQT gains of ``steps`` steps, horizon m and n joints: ~LQT_BYTES T (m n)^2."""
    check_bytes(f"control.horizon: the LQT gains of {_count(steps)} steps x (horizon {horizon} x {joints} joints)^2",
                LQT_BYTES * steps * (horizon * joints) ** 2, "lower control.horizon, or raise train_cdmp.dt")


def rollout_bound(steps: float, joints: int) -> None:
    """learn-hyper's batched rollouts: ROLLOUT_ROWS rows of ``steps`` steps and ``joints`` joints."""
    check_bytes(f"train_cdmp.dt: learn-hyper's rollouts of {ROLLOUT_ROWS} x {_count(steps)} steps x {joints} joints",
                ROLLOUT_BYTES * ROLLOUT_ROWS * steps * max(joints, 3), "raise train_cdmp.dt or shorten the movement")


def simulation_bound(motion: float, window: float, pushes: int, dt: float, joints: int) -> None:
    """simulate (issue 24): per controller, the unpushed run over ``motion`` + ``window`` s and
    2 ``pushes`` windows of ``window`` s, at ``dt`` s; the unpushed run is recorded at every step."""
    run = (motion + window) / dt
    check_size(f"simulate.dt: ({motion:.4g} s + {2 * pushes} push windows of {window:.4g} s) / {dt:.4g} s",
               run + 2 * pushes * window / dt, MAX_SIM_STEPS, "integration steps per controller",
               "raise simulate.dt, shorten simulate.push_window or lower control.pushes")
    check_bytes(f"simulate.dt: the unpushed run's {_count(run)} steps x {joints} joints",
                SIM_BYTES * run * max(joints, 3), "raise simulate.dt or shorten the movement")
