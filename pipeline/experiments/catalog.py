"""`lamic runs` and `lamic show RUN`: every run under a root, what made it, its stages and metrics.

The runs are those pipeline.names.run_names finds under runs/: a folder holding what lamic wrote
for a run, and inside a sweep's folder each variant, ``<sweep>/<variant>``.

What a run was made with comes from runs/<run>/provenance.json (the config file as given, the
``--set`` overrides): its stages' states are computed against that config and those overrides,
as `lamic status` computes them, or against runs/<run>/config.yaml (the resolved config) where
the config file is gone. A run made before lamic wrote these
records is still listed, with "?" for what only they would tell. Its metrics are
reports/<run>/metrics.json (pipeline.experiments.compare.read_metrics). `lamic runs --where EXPR`
keeps the runs whose metrics and parameters match EXPR (pipeline.experiments.query).

Stage states hash every artifact (pipeline.experiments.runner.statuses), which is most of the cost, measured
on this project's 2-core machine: about 27 ms per toy run and 70 ms per arm run, and as much
again for each companion run its report shows (report.seeds, report.setups; a sweep's variants
have none). About half of it is pipeline.codehash finding each stage's code again for every
stage of every run. 30 toy runs list in 0.8 s, 1.3 s with the imports (pandas, h5py, pydantic).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.errors import LamicError
from pipeline.experiments.query import COLUMNS

if TYPE_CHECKING:
    import pandas as pd

    from pipeline.config import Config

UNKNOWN = "?"  # what a run made before lamic recorded its provenance cannot tell
NOT_RECORDED = "no config recorded in runs/"  # why such a run has no states
RECORDS = ("provenance.json", "config.yaml")  # pipeline.experiments.runner._run_records
MAX_RECORD = 1 << 20  # bytes of provenance.json read; lamic writes some 10 kB
STATE_ORDER = ("incomplete", "stale", "missing")  # the states a summary names, worst first

# The metrics `lamic runs` shows by default, per pipeline (every metric is in the --csv form):
# the toy's two ratios of Table 1, and the arm's learned policy: its cost, the executed hand's
# clearance beyond the safety radius, and the field parameters it learned.
KEY_METRICS = {
    "toy": ("ratio_rmse", "ratio_procrustes"),
    "arm": ("final_cost_mean", "executed_clearance", "learned_gamma", "learned_beta"),
}


# --- Finding runs --------------------------------------------------------------------------------


def run_names(root: Path) -> list[str]:
    """Every run under root/runs, sorted: ``name``, and ``<sweep>/<variant>`` inside a sweep."""
    from pipeline.names import run_names as under

    return under(Path(root) / "runs")


# --- One run's records ---------------------------------------------------------------------------


def provenance(root: Path, run: str) -> dict | None:
    """runs/<run>/provenance.json, or None when the run has none (or it is no JSON object)."""
    from pipeline.userfile import read_bounded

    path = Path(root) / "runs" / run / "provenance.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(read_bounded(path, MAX_RECORD, refusal="cannot read", missing="missing"))
    except (LamicError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def run_config(root: Path, run: str, record: dict | None) -> Config | None:
    """The config the run was made with: its config file and overrides as provenance.json records
    them (what `lamic status` would be given), or where that file is gone, the resolved copy
    runs/<run>/config.yaml; None if it has neither. A config lamic cannot read raises its
    LamicError."""
    from pipeline.config import load_config

    source = (record or {}).get("config")
    overrides = (record or {}).get("overrides")
    if isinstance(source, str) and (Path(root) / source).is_file() and isinstance(overrides, list):
        config = load_config(Path(root) / source, [str(o) for o in overrides])
        if config.run.name == run:
            return config
    path = Path(root) / "runs" / run / "config.yaml"
    return load_config(path) if path.is_file() else None


def states(root: Path, run: str, config: Config | None):
    """The run's stage statuses by stage (pipeline.experiments.runner.Status), or a text saying why there are
    none: it has no config.yaml, or its states cannot be computed (a companion's config is gone)."""
    from pipeline.experiments import runner

    if config is None:
        return f"{NOT_RECORDED}{run}/ (made before lamic recorded it)"
    try:
        return runner.statuses(config, runner.Paths(Path(root), run))
    except LamicError as err:
        return str(err)


def state_summary(statuses) -> str:
    """"fresh 8/8" when every stage is fresh; otherwise the stages that are not, by state, worst
    first: "fresh 5/8; stale: evaluate, report; missing: scan"."""
    if isinstance(statuses, str):  # no states: why is for `lamic show`, unless it is news
        return UNKNOWN if statuses.startswith(NOT_RECORDED) else f"{UNKNOWN} ({statuses})"
    fresh = sum(s.fresh for s in statuses.values())
    parts = [f"fresh {fresh}/{len(statuses)}"]
    for state in STATE_ORDER:
        names = [s.stage for s in statuses.values() if s.state == state]
        if names:
            parts.append(f"{state}: {', '.join(names)}")
    return "; ".join(parts)


def metrics(root: Path, run: str) -> tuple[dict[str, float], str]:
    """The run's metrics from reports/<run>/metrics.json, and "" or why there are none."""
    from pipeline.experiments.compare import read_metrics

    path = Path(root) / "reports" / run / "metrics.json"
    if not path.exists():
        return {}, f"no reports/{run}/metrics.json"
    try:
        return read_metrics(path), ""
    except LamicError as err:
        return {}, str(err)


# --- The table of runs ---------------------------------------------------------------------------


def runs(root: Path, every_metric: bool = False, where: str | None = None) -> pd.DataFrame:
    """One row per run under root/runs (``run_names``), with the columns

    * ``run``: its name, ``<sweep>/<variant>`` for a sweep's variant;
    * ``pipeline``: "toy" or "arm" (robot.kind), "?" without a readable config.yaml;
    * ``config``: the config file the run was made from, as given to lamic ("?" if unrecorded);
    * ``overrides``: its ``--set`` overrides in order, joined with "; " ("" for none, "?" if unrecorded);
    * ``states``: its stages' states (``state_summary``): "fresh 5/5", or the stages that are
      not fresh; "?" without config.yaml; "config unreadable: <why>" for one this lamic refuses;
    * the key metrics (KEY_METRICS of both pipelines: NaN where a run has no such metric), and
      with ``every_metric`` every other metric of any run too, sorted by name.

    ``where`` (`lamic runs --where EXPR`) keeps only the runs it matches, over their metrics,
    parameters (``parameters``) and these columns (pipeline.experiments.query). It is parsed before
    any run is read, and a name that no run has is refused; the stages' states, the costly part,
    are computed only for the runs kept (for every run if it reads ``states``).
    """
    import pandas as pd

    from pipeline.experiments.query import Query

    query = Query(where) if where is not None else None
    keys = list(dict.fromkeys(m for names in KEY_METRICS.values() for m in names))
    rows, others, found = [], set(), []
    for name in run_names(root):
        record = provenance(root, name)
        try:
            config, problem = run_config(root, name, record), ""
        except LamicError as err:
            config, problem = None, f"config unreadable: {err}"
        values, _ = metrics(root, name)
        others.update(values)
        row = {
            "run": name,
            "pipeline": config.kind if config is not None else UNKNOWN,
            "config": _recorded(record, "config"),
            "overrides": _recorded(record, "overrides"),
            "states": problem,
            **values,
        }
        rows.append(row)
        found.append((config, parameters(root, name, config, record)[0] if query is not None else {}))

    def summarize(row: dict, config) -> None:
        if not row["states"]:
            row["states"] = state_summary(states(root, row["run"], config))

    if query is not None:
        if "states" in query.names:
            for row, (config, _) in zip(rows, found):
                summarize(row, config)
        query.check({*COLUMNS, *others, *(key for _, params in found for key in params)})
        kept = [(row, config) for row, (config, params) in zip(rows, found)
                if query.matches({**params, **{k: v for k, v in row.items() if k != "states" or v}}, row["run"])]
    else:
        kept = [(row, config) for row, (config, _) in zip(rows, found)]
    for row, config in kept:
        summarize(row, config)
    columns = ["run", "pipeline", "config", "overrides", "states", *keys]
    if every_metric:
        columns += sorted(others - set(keys))
    return pd.DataFrame([row for row, _ in kept], columns=columns)


def _recorded(record: dict | None, key: str) -> str:
    """A provenance entry as the table shows it: the config path, or the overrides joined."""
    value = (record or {}).get(key)
    if key == "overrides" and isinstance(value, list):
        return "; ".join(str(item) for item in value)
    return value if isinstance(value, str) else UNKNOWN


def format_table(frame: pd.DataFrame, width: int = 48) -> str:
    """The frame as plain text for a terminal: columns aligned, text left and numbers right,
    numbers to 4 significant digits, "-" for no value, a cell longer than ``width`` cut with "…".
    A numeric column with no value at all (a metric of a pipeline no listed run has) is left out."""
    frame = frame.loc[:, [c for c in frame.columns if not (_numeric(frame[c]) and frame[c].isna().all())]]
    header = [str(c) for c in frame.columns]
    numeric = [_numeric(frame[c]) for c in frame.columns]
    body = [[_cell(v, width) for v in row] for row in frame.itertuples(index=False)]
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    lines = [
        "  ".join(c.rjust(w) if right else c.ljust(w) for c, w, right in zip(row, widths, numeric)).rstrip()
        for row in [header, *body]
    ]
    return "\n".join(lines)


def _numeric(column) -> bool:
    import pandas as pd

    return pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column)


def _cell(value, width: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)) or value == "":
        return "-"
    text = format(value, ".4g") if isinstance(value, float) else str(value)
    return text if len(text) <= width else text[: width - 1] + "…"


# --- One run -------------------------------------------------------------------------------------


def show(root: Path, run: str) -> str:
    """One run as text: what made it (config file, overrides, lamic, commit, date), its parameters
    (the sections its pipeline reads, as ``section.key = value`` lines), its stages with state and
    reason, and its metrics. A run that does not exist is a LamicError naming the runs that do."""
    root = Path(root)
    names = run_names(root)
    if run not in names:
        raise LamicError(f"run {run!r}: no such run under {root / 'runs'}; {_held(names)}")
    record = provenance(root, run)
    lines = [f"run {run}"]
    if record is None:
        lines.append(f"  made before lamic recorded its provenance (no runs/{run}/provenance.json)")
    else:
        lines += [
            f"  config     {_recorded(record, 'config')}",
            f"  overrides  {_recorded(record, 'overrides') or 'none'}",
            f"  made       {record.get('date', UNKNOWN)} by lamic {record.get('lamic', UNKNOWN)}"
            + (f", commit {record['commit']}" if record.get("commit") else ""),
        ]
    try:
        config, problem = run_config(root, run, record), ""
    except LamicError as err:
        config, problem = None, f"config unreadable: {err}"
    lines += ["", *_parameters(root, run, config, record)]
    lines += ["", "stages"]
    found = states(root, run, config) if not problem else problem
    if isinstance(found, str):
        present = sorted(p.name for p in (root / "runs" / run).glob("*.h5"))
        lines += [f"  unknown: {found}", f"  artifacts: {', '.join(present) or 'none'}"]
    else:
        width = max(len(s.stage) for s in found.values())
        lines += [f"  {s.stage:<{width}}  {s.state:<10} {s.reason}".rstrip() for s in found.values()]
    values, missing = metrics(root, run)
    lines += ["", f"metrics (reports/{run}/metrics.json)" if values else "metrics"]
    if values:
        width = max(len(k) for k in values)
        lines += [f"  {k:<{width}}  {v:.6g}" for k, v in values.items()]
    else:
        lines.append(f"  none: {missing}")
    return "\n".join(lines)


def _held(names: list[str], shown: int = 12) -> str:
    """The runs that exist, a few of them by name."""
    if not names:
        return "runs/ holds no runs"
    more = f" and {len(names) - shown} more" if len(names) > shown else ""
    return f"the runs are {', '.join(names[:shown])}{more} (lamic runs lists them)"


def _parameters(root: Path, run: str, config: Config | None, record: dict | None) -> list[str]:
    """The ``parameters`` lines of ``show`` (``parameters``), as ``key = value`` lines."""
    flat, source = parameters(root, run, config, record)
    if not flat:
        return ["parameters", "  none recorded"]
    width = max(len(k) for k in flat)
    return [f"parameters ({source})", *(f"  {k:<{width}} = {json.dumps(v)}" for k, v in flat.items())]


def parameters(root: Path, run: str, config: Config | None, record: dict | None) -> tuple[dict, str]:
    """A run's parameters, flattened ({"section.key": value}), and where they come from: the
    resolved config's sections that the run's pipeline reads (and run). Without config.yaml, the
    resolved config the provenance recorded, or else the sections the run's artifacts were
    computed with. `lamic show` lists them and `lamic runs --where` queries them."""
    from pipeline.stages import PIPELINES

    if config is not None:
        resolved, source = config.model_dump(mode="json"), f"runs/{run}/config.yaml"
        read = {"run", *(section for stage in PIPELINES[config.kind] for section in stage.sections)}
        resolved = {key: value for key, value in resolved.items() if key in read}
    elif isinstance((record or {}).get("resolved"), dict):
        resolved, source = record["resolved"], f"runs/{run}/provenance.json"
    else:
        from pipeline.store import artifact_configs

        resolved, source = artifact_configs(Path(root) / "runs" / run), f"as recorded by runs/{run}/*.h5"
    return _flatten(resolved), source


def _flatten(value, prefix: str = "") -> dict:
    """Nested sections as {"section.key": value}; a list stays one value."""
    if isinstance(value, dict):
        out: dict = {}
        for key, item in value.items():
            out.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return out
    return {prefix: value}
