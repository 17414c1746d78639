"""The run lock: one lamic process at a time in a run folder (an flock on runs/<run>/.lock).

A run the command was named for is refused at once when another lamic process holds it (two
commands on the same run are a mistake the user should hear of). A companion run (report.setups,
report.seeds) is shared by design: the runs whose reports show it may run at once, so a command
waits for it, up to a bound, saying so once (``locked(..., wait=..., waiting=...)``).
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from pipeline import store
from pipeline.errors import LamicError
from pipeline.names import conflict
from pipeline.experiments.layout import Paths


POLL = 0.1  # s between two tries at a busy lock while waiting for it


@contextmanager
def locked(paths: Paths, wait: float | None = None, waiting: Callable[[str], None] | None = None):
    """Hold the run folder's lock, or refuse at once if another lamic process holds it; with
    ``wait`` (seconds), wait for it that long first, calling ``waiting`` once with a line that says
    so, and then refuse.

    The lock is an flock on runs/<run>/.lock: the kernel drops it when its holder dies, so a lock
    left by a killed process never blocks a later run. The lock file is opened without following a
    symlink and without truncating it, and must be a regular file with no other name that holds
    nothing but a pid: lamic writes its own pid there only once it holds the lock, and never
    touches a file that is not its lock. Holding it, any temp file in the run or report folder is
    a leftover of an interrupted writer and is removed.

    A command that leaves the run folder holding nothing but the lock (it was refused before it
    wrote anything) removes the lock and the folders it created, so a refused command leaves
    nothing behind. The lock is removed while held, so a process that locks a lock file checks
    that the file is still the one under that name, and tries again if not.

    A run whose name collides with a sweep's, or a sweep's variant with a plain run's
    (pipeline.names.conflict), is refused before the lock creates anything.
    """
    problem = conflict(paths.root, paths.name)
    if problem is not None:
        raise LamicError(f"{problem} (nothing was written)")
    created = [*_missing(paths.runs, paths.root), *_missing(paths.reports, paths.root)]
    fd = _acquire(paths, wait, waiting)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        for folder in (paths.runs, paths.reports):
            if folder.is_dir():
                for stray in folder.glob(f"*{store.TMP_MARK}*"):
                    if not stray.is_dir() or stray.is_symlink():
                        try:
                            stray.unlink(missing_ok=True)
                        except OSError:
                            pass
        yield
    finally:
        try:
            _tidy(paths, created)
        finally:
            os.close(fd)


def _acquire(paths: Paths, wait: float | None = None, waiting: Callable[[str], None] | None = None) -> int:
    """Open and flock runs/<run>/.lock, creating the folder; the locked descriptor. A busy lock is
    refused at once, or with ``wait`` tried again every POLL seconds until ``wait`` is over."""
    lock_path = paths.runs / ".lock"
    deadline = None
    removed = 0  # times the lock file went away under us (another process's _tidy)
    while True:
        try:
            paths.runs.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise LamicError(f"{paths.runs}: cannot create the run folder: {err.strerror or err}") from None
        try:
            fd = open_lock(lock_path)
        except FileNotFoundError:
            removed += 1
            if removed >= 100:
                break
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            if wait is None:
                raise LamicError(f"{paths.runs}: in use by lamic process {holder}; wait for it to finish") from None
            if deadline is None:
                deadline = time.monotonic() + wait
                if waiting is not None:
                    waiting(f"waiting for {paths.runs} (in use by lamic process {holder}), up to {wait:g} s")
            if time.monotonic() >= deadline:
                raise LamicError(
                    f"{paths.runs}: still in use by lamic process {holder} after waiting {wait:g} s; nothing was "
                    "changed there; run again once it has finished (lamic run --wait SECONDS waits longer)"
                ) from None
            time.sleep(min(POLL, max(deadline - time.monotonic(), 0.0)))
            continue
        except OSError as err:
            os.close(fd)
            raise LamicError(f"{lock_path}: cannot lock the run: {err.strerror or err}") from None
        try:
            current = os.stat(lock_path, follow_symlinks=False).st_ino
        except FileNotFoundError:
            current = None
        if current != os.fstat(fd).st_ino:  # removed (or replaced) before we locked it
            os.close(fd)
            removed += 1
            if removed >= 100:
                break
            continue
        held = os.pread(fd, 64, 0).strip()
        if held and not held.isdigit():
            os.close(fd)
            raise LamicError(f"{lock_path}: holds something other than a lamic pid, so it is not lamic's run lock; remove it")
        return fd
    raise LamicError(f"{lock_path}: the run lock keeps being removed by another process; try again")


def _missing(folder: Path, root: Path) -> list[Path]:
    """The folders from ``folder`` up to (not including) ``root`` that do not exist, deepest first:
    those a command creates for its run (runs/, runs/<sweep>/, runs/<run>/)."""
    out = []
    while folder != root and folder.parent != folder and not folder.exists():
        out.append(folder)
        folder = folder.parent
    return out


def _tidy(paths: Paths, created: list[Path]) -> None:
    """Remove the lock of a run folder that holds nothing else, and the empty folders this
    command created (call holding the lock)."""
    try:
        if {p.name for p in paths.runs.iterdir()} != {".lock"}:
            return
        (paths.runs / ".lock").unlink()
    except OSError:
        return
    for folder in created:
        try:
            folder.rmdir()  # only if empty
        except OSError:
            pass


def open_lock(lock_path: Path) -> int:
    """Open (or create) the run lock file: never through a symlink, never truncating, and only a
    regular file with a single name (a hard link to another file would have lamic overwrite it)."""
    import errno
    import stat

    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except FileNotFoundError:  # the run folder was removed meanwhile: the caller tries again
        raise
    except OSError as err:
        try:
            mode = os.lstat(lock_path).st_mode
        except OSError:
            mode = stat.S_IFREG
        if err.errno == errno.ELOOP or stat.S_ISLNK(mode):
            raise LamicError(f"{lock_path}: a symbolic link where lamic keeps the run lock; remove it") from None
        if not stat.S_ISREG(mode):
            raise LamicError(f"{lock_path}: {store.file_kind(mode)} where lamic keeps the run lock; remove it") from None
        raise LamicError(f"{lock_path}: cannot open the run lock: {err.strerror or err}") from None
    info = os.fstat(fd)
    problem = None
    if not stat.S_ISREG(info.st_mode):
        problem = f"{store.file_kind(info.st_mode)} where lamic keeps the run lock"
    elif info.st_nlink != 1:
        problem = f"a file with {info.st_nlink} names (hard links) where lamic keeps the run lock"
    elif info.st_size > 32:
        problem = "a file of more than a pid where lamic keeps the run lock"
    if problem:
        os.close(fd)
        raise LamicError(f"{lock_path}: {problem}; remove it")
    return fd
