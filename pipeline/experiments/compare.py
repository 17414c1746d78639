"""`lamic compare`: a run's metrics against a statistical baseline, or several runs side by side.

Two files, ``NEW BASELINE``: each metric of the baseline is judged by the tolerance the baseline
stores for it (pipeline.experiments.baseline derives it from the spread over seeds), on the metric's scale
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
import sys
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import LamicError
from pipeline.userfile import read_bounded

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


# --- Reading and validating the files ---------------------------------------------------------
#
# Both files are read whole and checked before any value is used: at most MAX_BYTES bytes of UTF-8
# JSON text, no object nested deeper than MAX_DEPTH levels, no key twice in one object, then the
# schema of its kind, every key and type, closed (a key the format does not have is refused, so
# that a misspelt one is not silently ignored). A refusal is a LamicError naming the file and the
# key path.
#
# A metrics file (pipeline.stages.toy.evaluate, evaluate_arm) is either
#     {"metrics": {name: number}, "verdicts": [...], "flags": [...], "params": {...}}
# (only "metrics" required; "verdicts" and "flags" must be lists, whose items compare never reads;
# "params" an object, the run's config) or a flat object {name: number}. A baseline
# (pipeline.experiments.baseline.document) is
#     {"made": {configs, seeds, commit, machine, date}, "rule": str, "params": {...},
#      "metrics": {name: {mean, std, n, better, tolerance, gated, [scale, deterministic, k]}}}
# ("made" and "metrics" required). Numbers are finite floats (a JSON integer beyond the float
# range is refused, not rounded to inf), n an integer from 1 to MAX_N, names 1 to MAX_NAME
# printable characters; on the log scale mean and tolerance are at most ln(float max), so that
# e^mean and e^tolerance, which the table shows, are floats.

MAX_BYTES = 10 * 1024 * 1024  # a metrics or baseline file; the shipped ones are below 10 kB
MAX_DEPTH = 64  # levels of nested objects and lists; the formats need 5, params a few more
MAX_NAME = 200  # characters of a metric name
MAX_N = 1_000_000_000  # seeds of a baseline metric
LOG_MAX = math.log(sys.float_info.max)  # 709.78: the largest ln value whose e^ is a float

METRICS_KEYS = ("metrics", "verdicts", "flags", "params")
BASELINE_KEYS = ("made", "rule", "metrics", "params")
MADE_KEYS = {"configs": "a list of strings", "seeds": "a list of integers", "commit": "a string", "machine": "an object of strings", "date": "a string"}
ENTRY_REQUIRED = ("mean", "std", "n", "better", "tolerance", "gated")
ENTRY_KEYS = (*ENTRY_REQUIRED, "scale", "deterministic", "k")


def _show(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters: a message stays one short line whatever the
    file holds."""
    text = repr(value) if not isinstance(value, int) or isinstance(value, bool) or abs(value) < 10**40 else f"an integer of {len(str(abs(value)))} digits"
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _name(key: str) -> str:
    """A key as a key path shows it: plain, or quoted when it would not print plainly."""
    return key if key.isprintable() and key == key.strip() and 0 < len(key) <= 60 else _show(key)


def _where(keys: tuple) -> str:
    parts = "".join(f"[{k}]" if isinstance(k, int) else f".{_name(k)}" for k in (keys if len(keys) <= 6 else (*keys[:3], "…", *keys[-2:])))
    return parts.lstrip(".") or "the top level"


def _no_duplicates(pairs: list) -> dict:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise _Duplicate(key)
            seen.add(key)
    return out


class _Duplicate(Exception):
    pass


def _check_depth(data, path: Path) -> None:
    """Refuse nesting deeper than MAX_DEPTH, naming where; iterative, so any depth is safe."""
    stack = [(data, 1, ())]
    while stack:
        node, depth, keys = stack.pop()
        if depth > MAX_DEPTH:
            raise LamicError(f"{path}: {_where(keys)}: nested more than {MAX_DEPTH} levels deep")
        items = node.items() if isinstance(node, dict) else enumerate(node)
        stack.extend((v, depth + 1, (*keys, k)) for k, v in items if isinstance(v, (dict, list)))


def _read(path: Path) -> dict:
    """The file's JSON object, read within MAX_BYTES and MAX_DEPTH (not yet its schema)."""
    path = Path(path)
    unreadable = f"{path}: not a readable JSON file"
    raw = read_bounded(path, MAX_BYTES, refusal="not a readable JSON file", missing="file not found")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise LamicError(f"{unreadable}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start})") from None
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except RecursionError:
        raise LamicError(f"{unreadable}: nested more than {MAX_DEPTH} levels deep") from None
    except _Duplicate as dup:
        raise LamicError(f"{path}: the key {_show(dup.args[0])} appears twice in one object") from None
    except json.JSONDecodeError as err:
        raise LamicError(f"{unreadable}: {' '.join(str(err).split())[:200]}") from None
    except ValueError:  # Python reads no integer of more than sys.get_int_max_str_digits() digits
        raise LamicError(f"{unreadable}: a number has more than {sys.get_int_max_str_digits()} digits") from None
    if not isinstance(data, dict):
        raise LamicError(f"{path}: expected a JSON object of metrics")
    _check_depth(data, path)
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


def _metric_name(key: str, path: Path, where: str) -> str:
    if not 0 < len(key) <= MAX_NAME or not key.isprintable():
        raise LamicError(f"{path}: {where}: a metric name must be 1 to {MAX_NAME} printable characters, got {_show(key)}")
    return key


def _closed(data: dict, allowed, path: Path, what: str, where: str = "") -> None:
    """Refuse a key the format does not have."""
    for key in data:
        if key not in allowed:
            at = f"{where}.{_name(key)}" if where else _name(key)
            raise LamicError(f"{path}: {at}: not a key of {what} (its keys are {', '.join(allowed)})")


def _params(data: dict, path: Path) -> None:
    if "params" in data and not isinstance(data["params"], dict):
        raise LamicError(f"{path}: params: expected an object (the run's config), got {_show(data['params'])}")


def is_baseline(data: dict) -> bool:
    return isinstance(data.get("metrics"), dict) and "made" in data


def read_metrics(path: Path, data: dict | None = None) -> dict[str, float]:
    """A run's metrics: a flat object of numbers, or {"metrics": {...}, ...} as evaluate writes it."""
    data = _read(path) if data is None else data
    values = data.get("metrics", data)
    if not isinstance(values, dict):
        raise LamicError(f"{path}: 'metrics' must be an object of name -> number")
    if values is not data:
        _closed(data, METRICS_KEYS, path, "a metrics file")
        for key in ("verdicts", "flags"):
            if key in data and not isinstance(data[key], list):
                raise LamicError(f"{path}: {key}: expected a list, got {_show(data[key])}")
        _params(data, path)
    where = "metrics" if values is not data else "the top level"
    return {_metric_name(key, path, where): _number(value, path, f"metric {key!r}") for key, value in values.items()}


def _made(made, path: Path) -> None:
    if not isinstance(made, dict):
        raise LamicError(f"{path}: made: expected an object ({', '.join(MADE_KEYS)}), got {_show(made)}")
    _closed(made, tuple(MADE_KEYS), path, "a baseline's made", "made")
    checks = {
        "configs": lambda v: isinstance(v, list) and all(isinstance(i, str) for i in v),
        "seeds": lambda v: isinstance(v, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in v),
        "commit": lambda v: isinstance(v, str),
        "machine": lambda v: isinstance(v, dict) and all(isinstance(i, str) for i in v.values()),
        "date": lambda v: isinstance(v, str),
    }
    for key, ok in checks.items():
        if key in made and not ok(made[key]):
            raise LamicError(f"{path}: made.{key}: expected {MADE_KEYS[key]}, got {_show(made[key])}")


def _reference(entry, path: Path, where: str) -> Reference:
    if not isinstance(entry, dict):
        raise LamicError(f"{path}: {where}: expected an object with mean, std, n, better, tolerance and gated")
    scale = entry.get("scale", "linear")
    if scale not in SCALES:
        raise LamicError(f"{path}: {where}.scale is {_show(scale)}; expected one of {', '.join(SCALES)}")
    for name in ENTRY_REQUIRED:
        if name not in entry:
            raise LamicError(f"{path}: {where}: missing {name!r}")
    _closed(entry, ENTRY_KEYS, path, "a baseline metric", where)
    better, gated, n = entry["better"], entry["gated"], entry["n"]
    numbers = {name: _number(entry[name], path, f"{where}.{name}") for name in ("mean", "std", "tolerance")}
    if better not in DIRECTIONS:
        raise LamicError(f"{path}: {where}.better is {_show(better)}; expected one of {', '.join(DIRECTIONS)}")
    if not isinstance(gated, bool) or isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise LamicError(f"{path}: {where}: gated must be true or false and n a positive integer")
    if n > MAX_N:
        raise LamicError(f"{path}: {where}.n is {_show(n)}; expected at most {MAX_N} seeds")
    if numbers["std"] < 0 or numbers["tolerance"] < 0:
        raise LamicError(f"{path}: {where}: std and tolerance must be >= 0")
    if "deterministic" in entry and not isinstance(entry["deterministic"], bool):
        raise LamicError(f"{path}: {where}.deterministic is {_show(entry['deterministic'])}; expected true or false")
    if entry.get("k") is not None:
        _number(entry["k"], path, f"{where}.k")
    if scale == "log":
        for name in ("mean", "tolerance"):
            if numbers[name] > LOG_MAX:
                raise LamicError(
                    f"{path}: {where}.{name} is {numbers[name]:g} on the log scale; expected at most {LOG_MAX:.6g} "
                    f"(e^{name} must be a float)"
                )
    return Reference(numbers["mean"], numbers["std"], n, better, numbers["tolerance"], gated, scale)


def read_baseline(path: Path, data: dict | None = None) -> dict[str, Reference]:
    """A baseline's references by metric, or a plain metrics file as a baseline of one sample."""
    data = _read(path) if data is None else data
    if not is_baseline(data):
        return {key: Reference(value, 0.0, 1, "none", 0.0, False) for key, value in read_metrics(path, data).items()}
    _closed(data, BASELINE_KEYS, path, "a baseline file")
    _made(data["made"], path)
    if "rule" in data and not isinstance(data["rule"], str):
        raise LamicError(f"{path}: rule: expected a string, got {_show(data['rule'])}")
    _params(data, path)
    if not data["metrics"]:
        raise LamicError(f"{path}: metrics: a baseline needs at least one metric; this one would judge nothing")
    return {
        _metric_name(key, path, "metrics"): _reference(entry, path, f"metrics.{_name(key)}")
        for key, entry in data["metrics"].items()
    }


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
    tables = [{key: ref.centre for key, ref in read_baseline(p).items()} for p in paths]  # a metrics file's centre is its value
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


# Config keys that name files, resolved to absolute paths when a config is loaded: compared by the
# file's name, since the same experiment in another clone or on another machine has another folder.
FILE_KEYS = ("robot.urdf", "demos.path", "report.setups")


def params(path: Path) -> dict | None:
    """The config a metrics file was computed from, flattened to dotted keys, if it can be found;
    the FILE_KEYS by file name."""
    data = _read(path)
    read_baseline(path, data)  # the whole file checked, whichever kind it is
    if isinstance(data.get("params"), dict):
        return _file_names(_flatten(data["params"]))
    path = Path(path).resolve()
    reports = next((folder for folder in path.parents if folder.name == "reports"), None)
    if path.name != "metrics.json" or reports is None:
        return None
    run = reports.parent / "runs" / path.parent.relative_to(reports)  # a sweep's variant is <sweep>/<variant>
    if not run.is_dir():
        return None
    from pipeline.store import artifact_configs  # h5py only when a run's folder is there

    return _file_names(_flatten(artifact_configs(run)))


def _file_names(flat: dict) -> dict:
    def name(value):
        return [name(v) for v in value] if isinstance(value, list) else Path(value).name if isinstance(value, str) else value

    return {key: name(value) if key in FILE_KEYS else value for key, value in flat.items()}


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
