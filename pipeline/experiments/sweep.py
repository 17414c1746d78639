"""Sweeps: the variants of one experiment over a grid of config values and seeds, run on
dask.distributed (issue 16).

A sweep file (configs/sweeps/*.yaml) names a base config, fixed overrides, a grid of keys to value
lists (every combination), optional zipped keys (lists of one length that vary together), optional
random scenes (pipeline.experiments.scenes: each a zipped value of ``obstacles``) and the seeds. Every variant is a run of its own, runs/<sweep>/<variant>/ and reports/<sweep>/<variant>/
(its run.name is "<sweep>/<variant>"), with its resolved config beside it (runs/<..>/config.yaml,
written by the runner). The variant's name is made of its swept values, e.g.
``position0_0p41-position2_0p15-s1``.

The variants are tasks on a Dask cluster: by default a LocalCluster with one single-threaded worker
process per core, over TLS with credentials of its own, or an existing cluster (``scheduler``)
whose workers have lamic installed and see the same runs/ folder (pipeline.experiments.sweep_cluster).
Every variant's config is validated before the cluster starts (``validated``): a sweep with a bad
key, value or ``until`` is refused as a whole, in one line, with nothing written. Each task brings its variant up to date through the runner, so a rerun
computes only what is stale or missing, and a sweep stopped half-way resumes where it stopped.

Work shared between variants is done once through the stage cache (pipeline.experiments.cache), not through
the task graph: a stage's key is known only once its inputs exist, the cache's per-key lock makes
the first worker compute and the others wait and reuse, and the same sharing then holds between
sweeps and plain `lamic run`s. A sweep over obstacle positions computes demos, fit and fuse once.

A variant that fails as it runs (a divergence, a refused artifact) is reported with its error; the
others go on. Companion runs are switched off in a variant (report.seeds=[] for the arm, report.setups=[]
for the toy): the sweep's own seeds are the replicates, and a companion shared by concurrent
variants would be written by several of them at once.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.errors import Interrupted, LamicError
from pipeline.experiments import seed_range

MAX_VARIANTS = 100_000
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


@dataclass(frozen=True)
class Variant:
    """One run of a sweep: its name, the swept values (key -> value) and seed, and the overrides
    that make it from the base config (fixed overrides, swept values, seed, run name, no
    companions), in order."""

    sweep: str
    name: str
    values: dict
    seed: int
    overrides: tuple[str, ...]

    @property
    def run(self) -> str:
        return f"{self.sweep}/{self.name}"


@dataclass(frozen=True)
class Sweep:
    """A sweep as read from its file or the command line (``read`` / ``from_options``)."""

    name: str
    base: Path
    sets: tuple[str, ...] = ()
    grid: dict = field(default_factory=dict)
    zipped: dict = field(default_factory=dict)
    seeds: tuple[int, ...] = (0,)
    until: str | None = None
    until_from: str = "--until"  # where ``until`` was given, for a refusal: the option or the sweep file
    metrics: tuple[str, ...] = ()  # the metrics the summary's figures show (all that vary if empty)
    source: str = "the command line"

    def variants(self) -> list[Variant]:
        """Every combination of the grid, times the zipped tuples, times the seeds, in that order."""
        from pipeline.config import load_config

        kind = load_config(self.base, list(self.sets)).kind
        alone = "report.seeds=[]" if kind == "arm" else "report.setups=[]"
        keys = [*self.grid, *self.zipped]
        total = math.prod(len(v) for v in self.grid.values()) * len(next(iter(self.zipped.values()), [None])) * len(self.seeds)
        if total > MAX_VARIANTS:  # counted before a row is made
            raise LamicError(f"{self.source}: {total:,} variants; at most {MAX_VARIANTS:,} allowed")
        rows = [dict(zip(self.grid, combo)) for combo in itertools.product(*self.grid.values())]
        if self.zipped:
            tuples = [dict(zip(self.zipped, values)) for values in zip(*self.zipped.values())]
            rows = [{**row, **extra} for row in rows for extra in tuples]
        names = [_readable(keys, row) for row in rows]
        room = 64 - len("-s") - max(len(str(seed)) for seed in self.seeds)  # a run name's part is at most 64
        if len(set(names)) < len(names) or any(len(n) > room for n in names):
            names = [f"v{i:0{len(str(len(rows)))}d}-{_digest(row)}" for i, row in enumerate(rows)]
        out = []
        for row, name in zip(rows, names):
            for seed in self.seeds:
                variant = f"{name}-s{seed}" if name else f"s{seed}"  # a sweep over seeds alone: s0, s1, ...
                swept = [f"{key}={json.dumps(value)}" for key, value in row.items()]
                overrides = (*self.sets, *swept, f"run.seed={seed}", f"run.name={self.name}/{variant}", alone)
                out.append(Variant(self.name, variant, _shown(row), seed, overrides))
        return out


def validated(sweep: Sweep, root: Path) -> list[Variant]:
    """Every variant, once each one's config loads and validates and ``until`` is a stage of its
    pipeline, and the sweep's name is no plain run's under ``root``: a sweep is refused as one
    line, before any cluster starts or any file is written, rather than failing variant by variant."""
    from pipeline.config import load_config
    from pipeline.experiments import runner

    _refuse_run_folder(Path(root).resolve(), sweep.name)
    variants = sweep.variants()
    for variant in variants:
        try:
            config = load_config(sweep.base, list(variant.overrides))
        except LamicError as err:
            raise LamicError(f"sweep {sweep.name}, variant {variant.name}: {err}") from None
        stages = list(runner.pipeline_for(config))
        if sweep.until is not None and sweep.until not in stages:
            raise LamicError(f"{sweep.until_from} {sweep.until!r}: not a stage of the {config.kind} pipeline of {sweep.base.name}; "
                             f"its stages are {', '.join(stages)}")
    return variants


def _shown(row: dict) -> dict:
    """A variant's swept values as its summary shows them: a drawn scene (the zipped ``obstacles``
    of a ``scenes:`` section) by its index and what it holds, not as a list of mappings."""
    if not isinstance(row.get("obstacles"), list) or "obstacle" not in row:
        return row
    from pipeline.experiments import scenes

    shown = {k: v for k, v in row.items() if k not in ("obstacle", "obstacles")}
    return {**scenes.columns(row["obstacles"]), **shown}


def read(path: Path) -> Sweep:
    """A sweep file: name (default: the file's stem), base (a config, relative to the sweep file),
    set (overrides for every variant: a mapping of key to value, or a list of key=value), grid
    (key -> list of values), zip (key -> list of values, all of one length), seeds (a list, or
    "0-4"), until (the last stage to run), metrics (those the summary's figures show). Unknown
    keys are refused."""
    from pipeline.config import parse_yaml, read_config

    raw = parse_yaml(read_config(path), str(path))
    if not isinstance(raw, dict):
        raise LamicError(f"{path}: a sweep file is a mapping with base, grid, zip, set, seeds and until")
    unknown = sorted(set(raw) - {"name", "base", "set", "grid", "zip", "scenes", "seeds", "until", "metrics"})
    if unknown:
        raise LamicError(f"{path}: unknown key {unknown[0]!r}; a sweep file has name, base, set, grid, zip, scenes, seeds, until and metrics")
    metrics = raw.get("metrics", [])
    if not (isinstance(metrics, list) and all(isinstance(m, str) for m in metrics)):
        raise LamicError(f"{path}: metrics: expected a list of metric names (those of reports/<run>/metrics.json)")
    if not isinstance(raw.get("base"), str):
        raise LamicError(f"{path}: base: expected the path of a config file (relative to the sweep file)")
    until = raw.get("until")
    if until is not None and not isinstance(until, str):
        raise LamicError(f"{path}: until: expected the name of a stage, such as evaluate")
    sets = raw.get("set", [])
    if isinstance(sets, dict):
        sets = [f"{key}={json.dumps(value)}" for key, value in sets.items()]
    if not (isinstance(sets, list) and all(isinstance(s, str) and "=" in s for s in sets)):
        raise LamicError(f"{path}: set: expected a mapping of key to value, or a list of key=value")
    zipped = _value_lists(raw.get("zip", {}), f"{path}: zip")
    if "scenes" in raw:  # random scenes: one zipped variant each, in place of the base's obstacle
        from pipeline.experiments import scenes

        if "obstacles" in zipped or "obstacles" in raw.get("grid", {}):
            raise LamicError(f"{path}: scenes: draws the obstacles itself; do not also sweep obstacles")
        drawn = scenes.draw(raw["scenes"], f"{path}: scenes")
        zipped |= {"obstacle": [None] * len(drawn), "obstacles": drawn}
    return checked(Sweep(
        name=raw.get("name", path.stem),
        base=(path.parent / raw["base"]).resolve(),
        sets=tuple(sets),
        grid=_value_lists(raw.get("grid", {}), f"{path}: grid"),
        zipped=zipped,
        seeds=seed_range.parse(raw.get("seeds", [0]), f"{path}: seeds", most=MAX_VARIANTS),
        until=until,
        until_from=f"{path}: until",
        metrics=tuple(metrics),
        source=str(path),
    ))


def from_options(config: Path, name: str, grid: list[str], zipped: list[str], seeds: str | None,
                 sets: list[str], until: str | None) -> Sweep:
    """A sweep given on the command line: --grid key=v1,v2 (or key=[v1, v2]), --zip likewise."""
    return checked(Sweep(
        name=name,
        base=config.resolve(),
        sets=tuple(sets),
        grid=_value_lists(_option_lists(grid, "--grid"), "--grid"),
        zipped=_value_lists(_option_lists(zipped, "--zip"), "--zip"),
        seeds=seed_range.parse(seeds, "--seeds", most=MAX_VARIANTS) if seeds else (0,),
        until=until,
    ))


def checked(sweep: Sweep) -> Sweep:
    """The sweep, if it is one: a valid name, an existing base, something to sweep."""
    where = sweep.source
    if not (isinstance(sweep.name, str) and NAME.fullmatch(sweep.name)):
        raise LamicError(f"{where}: name {sweep.name!r}: a sweep name is 1-64 letters, digits, '_' or '-'")
    if not sweep.base.is_file():
        raise LamicError(f"{where}: base config {sweep.base} does not exist")
    if not sweep.grid and not sweep.zipped and len(sweep.seeds) < 2:
        raise LamicError(f"{where}: nothing to sweep: give a grid, zipped keys or at least two seeds")
    lengths = {len(v) for v in sweep.zipped.values()}
    if len(lengths) > 1:
        raise LamicError(f"{where}: zip: every zipped key needs as many values; got lengths {sorted(lengths)}")
    overlap = set(sweep.grid) & set(sweep.zipped)
    if overlap:
        raise LamicError(f"{where}: key {sorted(overlap)[0]!r} is both in the grid and zipped")
    keys = sorted([*sweep.grid, *sweep.zipped])
    for whole, part in zip(keys, keys[1:]):  # sorted, a key is followed by the keys inside it
        if part.startswith(whole + "."):
            raise LamicError(f"{where}: keys {whole!r} and {part!r} overlap ({part} is part of {whole}); sweep one of them")
    if any(key.split(".")[0] == "run" for key in [*sweep.grid, *sweep.zipped]):
        raise LamicError(f"{where}: run.* cannot be swept: the sweep sets each variant's run.name, and its seeds are `seeds`")
    return sweep


def _value_lists(raw, where: str) -> dict[str, list]:
    if not isinstance(raw, dict):
        raise LamicError(f"{where}: expected a mapping of dotted config keys to lists of values")
    for key, values in raw.items():
        if not (isinstance(key, str) and key and all(key.split("."))):
            raise LamicError(f"{where}: {key!r} is not a dotted config key such as obstacle.position.0")
        if not (isinstance(values, list) and values):
            raise LamicError(f"{where}: {key}: expected a non-empty list of values")
        if len({json.dumps(v, sort_keys=True) for v in values}) < len(values):
            raise LamicError(f"{where}: {key}: a value is given twice")
    return dict(raw)


def _option_lists(items: list[str], option: str) -> dict[str, list]:
    """--grid key=v1,v2 (commas outside brackets split) or key=[v1, v2] (one YAML list), each value
    read as YAML -> {key: [v1, v2]}. A list value: key=[0.3, 0.1],[0.4, 0.1]."""
    from pipeline.config import parse_yaml

    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise LamicError(f"{option} {item!r}: expected key=v1,v2 or key=[v1, v2]")
        parts = _split(text.strip())
        if len(parts) == 1 and parts[0].startswith("["):
            values = parse_yaml(parts[0], f"{option} {key}")
        else:
            values = [parse_yaml(part, f"{option} {key}") for part in parts]
        if key.strip() in out:  # a second value list would silently replace the first
            raise LamicError(f"{option} {key.strip()}: given twice; give all its values in one {option} {key.strip()}=v1,v2")
        out[key.strip()] = values
    return out


def _split(text: str) -> list[str]:
    """Split on the commas outside brackets: '[0, 1],[2, 3]' -> ['[0, 1]', '[2, 3]']."""
    parts, depth, start = [], 0, 0
    for i, c in enumerate(text):
        depth += c == "["
        depth -= c == "]"
        if c == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    return [p.strip() for p in [*parts, text[start:]]]


def _readable(keys: list[str], row: dict) -> str:
    """A variant's name from its swept values: obstacle.position.0=0.41 -> position0_0p41."""
    parts = []
    for key in keys:
        words = key.split(".")
        last = max(i for i, w in enumerate(words) if not w.isdigit()) if any(not w.isdigit() for w in words) else 0
        parts.append(f"{''.join(words[last:])}_{_token(row[key])}")
    return "-".join(parts)


def _token(value) -> str:
    if isinstance(value, list):
        return "_".join(_token(v) for v in value)
    text = f"{value:g}" if isinstance(value, float) else str(value)
    text = text.replace("-", "m").replace(".", "p").replace("+", "")
    return re.sub(r"[^A-Za-z0-9_]", "", text) or "x"


def _digest(row: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(row, sort_keys=True).encode()).hexdigest()[:8]


# --------------------------------------------------------------------------------------------
# Running


def run_variant(root: str, base: str, overrides: tuple[str, ...], until: str | None) -> dict:
    """Bring one variant up to date (a Dask task; also callable directly). Returns its record:
    run, seconds, the stages computed, reused from the cache and fresh, and its error or None."""
    from pipeline.experiments import runner
    from pipeline.config import load_config

    start = time.perf_counter()
    record = {"run": None, "computed": [], "reused": [], "fresh": [], "error": None, "seconds": 0.0}
    try:
        config = load_config(base, list(overrides))
        paths = runner.Paths(Path(root), config.run.name)
        record["run"] = config.run.name
        with runner.locked(paths):
            for stage in runner.pipeline_for(config).values():
                _, result = runner.run_if_stale(stage, config, paths, f"{base} (sweep)")
                state = "fresh" if result is None else "reused" if result.reused_from else "computed"
                record[state].append(stage.name)
                if stage.name == until:
                    break
    except Exception as err:  # noqa: BLE001 - a variant's failure is its result; the sweep goes on
        from pipeline.errors import LamicError as Refusal

        record["error"] = str(err) if isinstance(err, Refusal) else f"{type(err).__name__}: {err}"
    record["seconds"] = time.perf_counter() - start
    return record


def plan(sweep: Sweep, root: Path) -> list[tuple[Variant, dict[str, str]]]:
    """What each variant would compute: {stage: its state and reason} of every stage that is not
    fresh (up to ``until``), without running anything (--dry-run)."""
    from pipeline.experiments import runner
    from pipeline.config import load_config

    out = []
    for variant in sweep.variants():
        try:
            config = load_config(sweep.base, list(variant.overrides))
            states = runner.statuses(config, runner.Paths(root, config.run.name), until=sweep.until)
            todo = {name: s.state if s.state == "missing" else f"{s.state}: {s.reason}" for name, s in states.items() if not s.fresh}
        except LamicError as err:
            todo = {"(refused)": str(err)}
        out.append((variant, todo))
    return out


def run(sweep: Sweep, root: Path, *, scheduler: str | None = None, workers: int | None = None,
        on_done: Callable[[Variant, dict, int, int, float], None] | None = None,
        variants: list[Variant] | None = None) -> list[tuple[Variant, dict]]:
    """Run every variant on Dask, in the order they finish; ``on_done(variant, record, done,
    total, eta_seconds)`` after each, and a progress bar of the variants done with its ETA on a
    terminal (pipeline.progress). ``scheduler`` is the address of an existing cluster; without
    it, a LocalCluster of ``workers`` (default: one per core) single-threaded worker processes is
    started and stopped (pipeline.experiments.sweep_cluster). ``variants``: those of
    ``validated(sweep, root)``, if the caller has them. On Ctrl-C the local cluster is stopped at once,
    its workers' unfinished writes removed, and the KeyboardInterrupt goes on to the caller."""
    from dask.distributed import as_completed

    from pipeline import progress
    from pipeline.experiments import sweep_cluster

    variants = validated(sweep, root) if variants is None else variants
    root = Path(root).resolve()
    cluster = client = None
    futures = {}
    results = []
    try:
        cluster = sweep_cluster.local_cluster(workers or os.cpu_count() or 1) if scheduler is None else None
        client = sweep_cluster.connect(cluster, scheduler)
        started = time.perf_counter()
        futures = {client.submit(run_variant, str(root), str(sweep.base), v.overrides, sweep.until,
                                 key=f"lamic-{v.run}-{os.getpid()}-{time.time_ns()}", pure=False): v for v in variants}
        finished = progress.track(as_completed(futures), len(futures), f"sweep {sweep.name}: variants")
        for done, future in enumerate(finished, 1):
            variant = futures[future]
            try:
                record = future.result()
            except Exception as err:  # noqa: BLE001 - the task itself failed (its worker died): the others go on
                record = {"run": variant.run, "computed": [], "reused": [], "fresh": [], "seconds": 0.0,
                          "error": f"the task failed on its worker ({type(err).__name__}: {err})"}
            results.append((variant, record))
            if on_done is not None:
                elapsed = time.perf_counter() - started
                on_done(variant, record, done, len(variants), elapsed / done * (len(variants) - done))
        client.close()
        if cluster is not None:
            cluster.close()
    except BaseException as err:  # Ctrl-C, a refused scheduler, a failure of the client: no task may go on writing
        folders = [root / "runs" / sweep.name, root / "reports" / sweep.name, root / "runs" / ".cache"]
        sweep_cluster.stop_now(client, cluster, futures, folders)
        if isinstance(err, KeyboardInterrupt) and scheduler is not None:  # its workers are not lamic's to stop
            raise Interrupted(f"the sweep stopped; tasks already running on the cluster at {scheduler} may still finish "
                              "their variants; run it again to go on") from None
        raise
    return results


def _refuse_run_folder(root: Path, name: str) -> None:
    """A sweep's folders runs/<sweep>/ and reports/<sweep>/ hold variants (and its summary) only;
    a plain run of that name, whose files are there, would mix with them (pipeline.names.conflict)."""
    from pipeline.names import SWEEP_NOT_RUN, plain_run

    folder = plain_run(root, name)
    if folder is not None:
        shown = folder.relative_to(root) if folder.is_relative_to(root) else folder
        raise LamicError(f"{shown}: the folder of run {name}; {SWEEP_NOT_RUN} (nothing was written)")


def variants_table(results: list[tuple[Variant, dict]]) -> list[dict]:
    """The variants as pipeline.experiments.summary takes them: name, run, values, seed, error."""
    return [{"name": v.name, "run": v.run, "values": v.values, "seed": v.seed, "error": r.get("error")} for v, r in results]
