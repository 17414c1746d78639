"""`lamic clean`: remove runs, their artifacts (runs/RUN/) and their reports (reports/RUN/).

Only what holds lamic's own marks goes (pipeline.experiments.marks: a sealed artifact, a run's
provenance.json or lock, its metrics.json, a sweep's summary.csv, or a sweep's variant with one
of them): a folder under runs/ or reports/ holding none of them is a user's, which --all keeps
and says so, and which a name given is refused for. reports/<run>/ goes with a run folder
runs/<run>/ that is lamic's. reports/baseline/ holds the committed CI baselines (`make
baseline`) and is never removed; neither is a file directly in runs/ or reports/ (such as
reports/sensitivity.md), nor a symbolic link in place of a run folder.

A run another lamic process is using is refused, and then nothing is removed: every run's lock
is taken before the first folder goes. A refusal leaves nothing behind either: a lock this
command created to hold a run is removed again (``_hold``).
"""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path

from pipeline.errors import LamicError
from pipeline.experiments.completion import checked, held, top_names
from pipeline.experiments.locks import open_lock
from pipeline.experiments.marks import LOCK, WHAT, lamic_folder
from pipeline.names import run_names


def targets(names: list[str], all_: bool, root: Path = Path(".")) -> dict[str, list[Path]]:
    """The folders to remove, by run (``plan``)."""
    return plan(names, all_, root)[0]


def plan(names: list[str], all_: bool, root: Path = Path(".")) -> tuple[dict[str, list[Path]], list[Path]]:
    """The folders to remove, by run: the named runs, or with ``all_`` every run or sweep folder
    under runs/ and reports/ that is lamic's (pipeline.experiments.marks); and the folders kept
    because they are not. Refuses (removing nothing) a name that is no run name, a run with
    neither folder, a named run whose folders are not lamic's, a symbolic link,
    reports/baseline/, and neither or both of names and --all."""
    runs, reports = root / "runs", root / "reports"
    baselines = reports / "baseline"
    if all_ == bool(names):
        raise LamicError("name the runs to remove (lamic clean RUN...) or give --all, not both" if all_ else
                         f"name the runs to remove (lamic clean RUN...) or give --all; {held(run_names(runs), 'runs/')}")
    chosen = sorted(set(top_names(runs)) | set(top_names(reports)) - {baselines.name}) if all_ else list(dict.fromkeys(names))
    out: dict[str, list[Path]] = {}
    kept: list[Path] = []
    for name in chosen:
        checked(name, root)
        folders = [folder for folder in (runs / name, reports / name) if folder != baselines]
        for folder in folders:
            if folder.is_symlink():
                raise LamicError(f"{folder}: a symbolic link, not a run folder lamic made; remove it yourself (nothing was removed)")
        folders = [folder for folder in folders if folder.is_dir()]
        if not folders:
            if reports / name == baselines:
                raise LamicError(f"{baselines}: the committed CI baselines (`make baseline`), which lamic clean never removes")
            raise LamicError(f"run {name}: neither {runs / name} nor {reports / name} exists; {held(run_names(runs), 'runs/')}")
        # the run folder marks its reports as lamic's; a report folder alone needs a mark of its own
        run_is_lamic = runs / name in folders and lamic_folder(runs / name)
        ours = [f for f in folders if run_is_lamic or lamic_folder(f)]
        theirs = [f for f in folders if f not in ours]
        if theirs and not all_:
            raise LamicError(f"{theirs[0]}: holds nothing lamic writes ({WHAT}), so it is no run folder of lamic's; "
                             f"remove it yourself (nothing was removed)")
        kept += theirs
        if ours:
            out[name] = ours
    return out, kept


def clean(names: list[str], all_: bool, *, dry_run: bool, say: Callable[[str], None], root: Path = Path(".")) -> None:
    """Remove the runs ``targets`` names (with ``dry_run``, only say what would go), holding their
    locks; ``say`` gets a line per run, as it goes."""
    runs, reports = root / "runs", root / "reports"
    baselines = reports / "baseline"
    chosen, kept = plan(names, all_, root)
    with ExitStack() as stack:
        created: list[Path] = []  # the locks this command made, removed again if it is refused
        try:
            for name, folders in chosen.items():  # every lock first: a run in use removes nothing at all
                if runs / name in folders:
                    _hold(runs / name, dry_run, stack, created)
        except BaseException:
            for lock in created:  # still held, so no other process holds or waits on it meanwhile
                try:
                    lock.unlink()
                except OSError:
                    pass
            raise
        for folders in chosen.values():
            shown = " and ".join(f"{folder}/" for folder in folders)
            if dry_run:
                say(f"would remove {shown}")
                continue
            for folder in reversed(folders):  # the reports first, the run folder (and its lock) last
                try:
                    shutil.rmtree(folder)
                except FileNotFoundError:  # gone meanwhile (a refused command tidying its empty run)
                    pass
            say(f"removed {shown}")
    for folder in kept:
        say(f"kept {folder}/: it holds nothing lamic writes ({WHAT})")
    if not chosen:
        say(f"nothing to clean: {runs}/ and {reports}/ hold no runs")
    if all_ and baselines.is_dir():
        say(f"kept {baselines}/ (the committed CI baselines)")


def _hold(folder: Path, dry_run: bool, stack: ExitStack, created: list[Path]) -> None:
    """Lock a run folder's lock and, for a sweep, its variants' (released as ``stack`` closes), or
    refuse at once naming the holder. The run's own lock is created if missing, so that no
    command starts in it meanwhile, and listed in ``created`` (the caller removes it if the
    command is refused); a dry run creates none."""
    locks = [folder / LOCK, *sorted(folder.glob(f"*/{LOCK}"))]
    for lock in locks:
        existed = os.path.lexists(lock)
        if not existed and (dry_run or lock != locks[0]):
            continue
        fd = open_lock(lock)
        stack.callback(os.close, fd)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise LamicError(f"{lock.parent}: in use by lamic process {holder}; wait for it to finish (nothing was removed)") from None
        if not existed:  # only a lock held may be removed: a process that opened it meanwhile sees it gone
            created.append(lock)
