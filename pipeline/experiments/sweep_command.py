"""`lamic sweep` over pipeline.experiments.sweep: the sweep from a file or from options, the dry
run's lines, and the run with its progress lines and its summary (pipeline.experiments.summary).
Lines go to the caller's ``say`` (the CLI prints them); failures come back to it."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

from pipeline.errors import LamicError
from pipeline.experiments import sweep
from pipeline.experiments.messages import one_line


def plan_for(file: Path | None, config: Path | None, grid: list[str], zipped: list[str], seeds: str | None,
             name: str | None, sets: list[str], until: str | None) -> sweep.Sweep:
    """The sweep a command gives: a sweep file (its name, overrides and until replaced or extended
    by the options), or a base config with --grid, --zip and --seeds; not both."""
    if file is not None and (config is not None or grid or zipped or seeds):
        raise LamicError("give a sweep file, or --config with --grid/--zip/--seeds, not both")
    if file is not None:
        plan = sweep.read(file)
        plan = dataclasses.replace(plan, name=name or plan.name, sets=(*plan.sets, *sets), until=until or plan.until,
                                   until_from="--until" if until else plan.until_from)
        return sweep.checked(plan)
    if config is not None:
        from pipeline.config import load_config

        default = f"{load_config(config, sets).run.name}-sweep"
        return sweep.from_options(config, name or default, grid, zipped, seeds, sets, until)
    raise LamicError("give a sweep file (lamic sweep configs/sweeps/obstacles.yaml), or --config with --grid, --zip or --seeds")


def dry_run(plan: sweep.Sweep, root: Path) -> list[str]:
    """A line per variant saying what it would compute, and a count; runs nothing. A sweep that
    would be refused (sweep.validated) is refused here too."""
    sweep.validated(plan, root)
    todo = sweep.plan(plan, root)
    out = []
    for variant, stages in todo:
        what = "; ".join(f"{stage} ({why})" for stage, why in stages.items()) or "nothing (every stage is fresh)"
        out.append(f"{variant.run}: {what}")
    busy = sum(1 for _, stages in todo if stages)
    out.append(f"{len(todo)} variants, {busy} with stages to compute")
    return out


def run(plan: sweep.Sweep, root: Path, *, scheduler: str | None, workers: int | None,
        say: Callable[[str], None] | None) -> tuple[list[tuple[sweep.Variant, dict]], int]:
    """Run every variant (sweep.run) and write the sweep's summary. ``say`` gets a line before,
    one per finished variant (``progress_line``) and one after; None is quiet: no lines and no
    progress bar. Returns the variants that failed, with their records, and the number run."""
    from pipeline import progress
    from pipeline.experiments import summary

    progress.enabled = say is not None
    variants = sweep.validated(plan, root)  # before any line: a refused sweep is one line
    if scheduler is not None:  # its address and the user's certificates, before the first line too
        from pipeline.experiments import sweep_cluster

        sweep_cluster.security_for(sweep_cluster.checked_address(scheduler))
    if say is not None:
        where = scheduler or f"a local cluster of {workers or os.cpu_count()} worker process(es)"
        say(f"sweep {plan.name}: {len(variants)} variants of {plan.base} on {where}")
    on_done = None if say is None else lambda *args: say(progress_line(*args))
    results = sweep.run(plan, root, scheduler=scheduler, workers=workers, on_done=on_done, variants=variants)
    order = {v.run: i for i, v in enumerate(variants)}
    results.sort(key=lambda item: order[item[0].run])
    csv_path, html_path = summary.write(root, plan.name, sweep.variants_table(results), list(plan.metrics))
    computed = sum(len(r["computed"]) for _, r in results)
    reused = sum(len(r["reused"]) for _, r in results)
    if say is not None:
        say(f"{computed} stages computed, {reused} reused from the stage cache; summary in {csv_path} and {html_path}")
    return [(v, r) for v, r in results if r["error"]], len(results)


def progress_line(variant: sweep.Variant, record: dict, done: int, total: int, eta: float) -> str:
    """One line per finished variant: [k/N], its run, what it computed, its time and the ETA."""
    width = len(str(total))
    if record["error"]:
        what = "FAILED: " + one_line(record["error"], 200)
    else:
        parts = [f"{label} {', '.join(record[label])}" for label in ("computed", "reused") if record[label]]
        what = "; ".join(parts) or "fresh, nothing to do"
    left = f", ETA {duration(eta)}" if done < total else ""
    return f"[{done:>{width}}/{total}] {variant.run}: {what} ({record['seconds']:.1f} s{left})"


def duration(seconds: float) -> str:
    """'3 min 05 s', or '42 s' under a minute."""
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes} min {secs:02d} s" if minutes else f"{secs} s"
