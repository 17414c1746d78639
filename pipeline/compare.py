"""Metric comparison against a stored baseline, with tolerances: `dvc metrics diff` that can fail.

A baseline file is JSON:

    {"metrics": {"rmse": 0.031, ...},
     "tolerances": {"default": {"abs": 1e-9, "rel": 1e-6}, "learned_gamma": {"abs": 0, "rel": 0.3}}}

A metric passes when |new - baseline| <= abs + rel * |baseline|, with its own tolerance or the
default. A metric of the baseline that the new file lacks is a regression; one that only the new
file has is reported as new and does not fail. The new file is a flat metrics.json, or a file in the
baseline format.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import LamicError

DEFAULT_TOLERANCE = {"abs": 1e-9, "rel": 1e-6}


@dataclass(frozen=True)
class Row:
    metric: str
    baseline: float | None
    new: float | None
    verdict: str  # "ok", "REGRESSION", "missing" or "new"

    @property
    def delta(self) -> float | None:
        return None if self.baseline is None or self.new is None else self.new - self.baseline

    @property
    def failed(self) -> bool:
        return self.verdict in ("REGRESSION", "missing")


def _read(path: Path) -> dict:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LamicError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise LamicError(f"{path}: not a readable JSON file: {err}") from None
    if not isinstance(data, dict):
        raise LamicError(f"{path}: expected a JSON object of metrics")
    return data


def _metrics(data: dict, path: Path) -> dict[str, float]:
    values = data.get("metrics", data)
    if not isinstance(values, dict):
        raise LamicError(f"{path}: 'metrics' must be an object of name -> number")
    out = {}
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise LamicError(f"{path}: metric {key!r} is {value!r}; expected a finite number")
        out[key] = float(value)
    return out


def _tolerance(data: dict, metric: str, path: Path) -> tuple[float, float]:
    table = data.get("tolerances", {})
    chosen = {**DEFAULT_TOLERANCE, **table.get("default", {}), **table.get(metric, {})}
    try:
        tol_abs, tol_rel = float(chosen["abs"]), float(chosen["rel"])
    except (TypeError, ValueError, KeyError):
        raise LamicError(f"{path}: tolerances.{metric}: expected {{'abs': number, 'rel': number}}") from None
    if tol_abs < 0 or tol_rel < 0:
        raise LamicError(f"{path}: tolerances.{metric}: abs and rel must be >= 0")
    return tol_abs, tol_rel


def compare(new_path: Path, baseline_path: Path) -> list[Row]:
    """Rows of the comparison, baseline metrics first in their order, then new-only metrics."""
    baseline_data = _read(baseline_path)
    baseline = _metrics(baseline_data, baseline_path)
    new = _metrics(_read(new_path), new_path)
    rows = []
    for metric, base in baseline.items():
        if metric not in new:
            rows.append(Row(metric, base, None, "missing"))
            continue
        tol_abs, tol_rel = _tolerance(baseline_data, metric, baseline_path)
        ok = abs(new[metric] - base) <= tol_abs + tol_rel * abs(base)
        rows.append(Row(metric, base, new[metric], "ok" if ok else "REGRESSION"))
    rows += [Row(metric, None, value, "new") for metric, value in new.items() if metric not in baseline]
    return rows


def format_rows(rows: list[Row]) -> str:
    def num(value):
        return "-" if value is None else f"{value:.6g}"

    width = max([len("metric")] + [len(r.metric) for r in rows])
    lines = [f"{'metric':<{width}}  {'baseline':>12}  {'new':>12}  {'delta':>12}  verdict"]
    lines += [f"{r.metric:<{width}}  {num(r.baseline):>12}  {num(r.new):>12}  {num(r.delta):>12}  {r.verdict}" for r in rows]
    return "\n".join(lines)
