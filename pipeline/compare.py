"""`lamic compare`: a run's metrics against a statistical baseline, or several runs side by side.

Two files, ``NEW BASELINE``: each metric of the baseline is judged by the tolerance the baseline
stores for it (pipeline.baseline derives it from the spread over seeds), on the metric's scale
(``linear``, or ``log``: the mean and tolerance are of ln value, and the table shows the geometric
mean and the tolerance as a factor):

* ``within``: |new - mean| <= tolerance;
* ``better`` or ``worse`` beyond it, by the metric's direction (lower or higher is better);
* ``changed`` beyond it, for a metric without a direction;
* ``missing`` from the new file; ``new`` for a metric only the new file has.

Only ``worse`` on a gated metric, or ``missing``, fails. A plain metrics file as the second
argument is a baseline of one sample with tolerance 0 and no direction: it shows what changed and
fails only on a missing metric.

Three or more files: their metrics side by side, in the form of `dvc metrics diff`, with the
change from the first to the last; never fails.

Both forms also list the parameters (config keys) that differ between the files, as
`dvc params diff` does. A metrics file's parameters are those its run's artifacts were computed
with (runs/<run>/*.h5 beside reports/<run>/metrics.json); a baseline stores its own.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import LamicError

DIRECTIONS = ("lower", "higher", "none")


SCALES = ("linear", "log")


@dataclass(frozen=True)
class Reference:
    """One metric of a baseline: its distribution over seeds and the tolerance derived from it,
    both on ``scale`` (for "log", of the metric's natural logarithm)."""

    mean: float
    std: float
    n: int
    better: str
    tolerance: float
    gated: bool
    scale: str = "linear"

    @property
    def centre(self) -> float:
        """The baseline's value in the metric's own unit (the geometric mean on a log scale)."""
        return math.exp(self.mean) if self.scale == "log" else self.mean

    def offset(self, value: float) -> float:
        """How far ``value`` lies from the mean, on the reference's scale."""
        if self.scale == "linear":
            return value - self.mean
        return math.log(value) - self.mean if value > 0 else -math.inf


@dataclass(frozen=True)
class Row:
    metric: str
    new: float | None
    reference: Reference | None
    verdict: str  # within, better, worse, changed, missing or new

    @property
    def delta(self) -> float | None:
        return None if self.new is None or self.reference is None else self.new - self.reference.centre

    @property
    def delta_percent(self) -> float | None:
        if self.delta is None or self.reference.centre == 0:
            return None
        return 100.0 * self.delta / abs(self.reference.centre)

    @property
    def failed(self) -> bool:
        return self.verdict == "missing" or (self.verdict == "worse" and self.reference.gated)


def _read(path: Path) -> dict:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LamicError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as err:
        raise LamicError(f"{path}: not a readable JSON file: {str(err)[:200]}") from None
    if not isinstance(data, dict):
        raise LamicError(f"{path}: expected a JSON object of metrics")
    return data


def _number(value, path: Path, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LamicError(f"{path}: {where} is {str(value)[:60]!r}; expected a finite number")
    try:
        number = float(value)
    except OverflowError:
        raise LamicError(f"{path}: {where} is too large for a float") from None
    if not math.isfinite(number):
        raise LamicError(f"{path}: {where} is {value!r}; expected a finite number")
    return number


def is_baseline(data: dict) -> bool:
    return isinstance(data.get("metrics"), dict) and "made" in data


def read_metrics(path: Path, data: dict | None = None) -> dict[str, float]:
    """A run's metrics: a flat object of numbers, or {"metrics": {...}, ...} as evaluate writes it."""
    data = _read(path) if data is None else data
    values = data.get("metrics", data)
    if not isinstance(values, dict):
        raise LamicError(f"{path}: 'metrics' must be an object of name -> number")
    return {key: _number(value, path, f"metric {key!r}") for key, value in values.items()}


def read_baseline(path: Path, data: dict | None = None) -> dict[str, Reference]:
    """A baseline's references by metric, or a plain metrics file as a baseline of one sample."""
    data = _read(path) if data is None else data
    if not is_baseline(data):
        return {key: Reference(value, 0.0, 1, "none", 0.0, False) for key, value in read_metrics(path, data).items()}
    out = {}
    for key, entry in data["metrics"].items():
        where = f"metrics.{key}"
        if not isinstance(entry, dict):
            raise LamicError(f"{path}: {where}: expected an object with mean, std, n, better, tolerance and gated")
        scale = entry.get("scale", "linear")
        if scale not in SCALES:
            raise LamicError(f"{path}: {where}.scale is {scale!r}; expected one of {', '.join(SCALES)}")
        try:
            better, gated, n = entry["better"], entry["gated"], entry["n"]
            numbers = {name: _number(entry[name], path, f"{where}.{name}") for name in ("mean", "std", "tolerance")}
        except KeyError as err:
            raise LamicError(f"{path}: {where}: missing {err.args[0]!r}") from None
        if better not in DIRECTIONS:
            raise LamicError(f"{path}: {where}.better is {better!r}; expected one of {', '.join(DIRECTIONS)}")
        if not isinstance(gated, bool) or isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise LamicError(f"{path}: {where}: gated must be true or false and n a positive integer")
        if numbers["std"] < 0 or numbers["tolerance"] < 0:
            raise LamicError(f"{path}: {where}: std and tolerance must be >= 0")
        out[key] = Reference(numbers["mean"], numbers["std"], n, better, numbers["tolerance"], gated, scale)
    return out


def judge(new: float, ref: Reference) -> str:
    """within, better, worse or changed (see the module docstring)."""
    delta = ref.offset(new)
    if abs(delta) <= ref.tolerance:
        return "within"
    if ref.better == "none":
        return "changed"
    return "better" if (delta < 0) == (ref.better == "lower") else "worse"


def compare(new_path: Path, baseline_path: Path) -> list[Row]:
    """Rows of the comparison: the baseline's metrics in its order, then metrics only the new file has."""
    baseline = read_baseline(baseline_path)
    new = read_metrics(new_path)
    rows = [
        Row(metric, new.get(metric), ref, "missing" if metric not in new else judge(new[metric], ref))
        for metric, ref in baseline.items()
    ]
    rows += [Row(metric, value, None, "new") for metric, value in new.items() if metric not in baseline]
    return rows


def _num(value: float | None, spec: str = ".6g") -> str:
    return "-" if value is None else format(value, spec)


def _tolerance(ref: Reference | None) -> str:
    if ref is None:
        return "-"
    return f"×{math.exp(ref.tolerance):.3g}" if ref.scale == "log" else format(ref.tolerance, ".4g")


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(c).ljust(w) if i == 0 else str(c).rjust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in [header, *rows]]
    return "\n".join(line.rstrip() for line in lines)


def format_rows(rows: list[Row]) -> str:
    """metric, new, baseline, delta, delta %, tolerance, verdict: the arguments' order."""
    body = []
    for r in rows:
        ref = r.reference
        verdict = r.verdict if ref is None or ref.gated or r.verdict in ("within", "missing") else f"{r.verdict} (not gated)"
        body.append([
            r.metric, _num(r.new), _num(None if ref is None else ref.centre), _num(r.delta, "+.4g"),
            _num(r.delta_percent, "+.2f"), _tolerance(ref), verdict,
        ])
    return _table(["metric", "new", "baseline", "Δ", "Δ %", "tolerance", "verdict"], body)


def side_by_side(paths: list[Path]) -> str:
    """Several files' metrics in columns, with the change from the first to the last."""
    tables = [read_metrics(p) if not is_baseline(_read(p)) else {k: r.centre for k, r in read_baseline(p).items()} for p in paths]
    metrics = list(dict.fromkeys(key for table in tables for key in table))
    rows = []
    for key in metrics:
        values = [table.get(key) for table in tables]
        change = None if values[0] is None or values[-1] is None else values[-1] - values[0]
        rows.append([key, *(_num(v) for v in values), _num(change, "+.4g")])
    return _table(["metric", *(str(p) for p in paths), "change"], rows)


# --- Parameters ---------------------------------------------------------------------------------


def _flatten(value, prefix: str = "") -> dict:
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            out.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return out
    return {prefix: value}


def params(path: Path) -> dict | None:
    """The config a metrics file was computed from, flattened to dotted keys, if it can be found."""
    data = _read(path)
    if isinstance(data.get("params"), dict):
        return _flatten(data["params"])
    path = Path(path)
    run = path.resolve().parent.parent.parent / "runs" / path.parent.name
    if path.name != "metrics.json" or not run.is_dir():
        return None
    from pipeline.artifacts import artifact_configs  # h5py only when a run's folder is there

    return _flatten(artifact_configs(run))


def params_diff(paths: list[Path]) -> str:
    """The config keys whose values differ between the files, one column per file ('' if none)."""
    found = [params(p) for p in paths]
    if any(f is None for f in found):
        missing = ", ".join(str(p) for p, f in zip(paths, found) if f is None)
        return f"params: not found for {missing}"
    keys = sorted({key for f in found for key in f})
    rows = [[key, *(json.dumps(f.get(key, "-")) for f in found)] for key in keys if len({json.dumps(f.get(key)) for f in found}) > 1]
    if not rows:
        return "params: no difference"
    return _table(["param", *(str(p) for p in paths)], rows)
