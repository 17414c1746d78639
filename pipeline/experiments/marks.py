"""lamic's marks: how `lamic clean` tells the folders lamic made from a user's own.

A folder under runs/ or reports/ is lamic's only if it holds one of these, each checked by its
content as well as its name (a user's file called demos.h5 or metrics.json is no mark):

* in runs/<run>/: a sealed artifact (``<name>.h5`` whose 512-byte user block names the sha256
  of the bytes after it, and they hash to it: pipeline.store.userblock), the
  run's provenance.json (a JSON object with the lamic version and the resolved config), or its
  run lock .lock (a regular file of at most 32 bytes, empty or a pid);
* in reports/<run>/: its metrics.json (a JSON object with "metrics" and "verdicts", as the
  evaluate stages write it), or a sweep's summary.csv (its header starting variant,run,seed);
* a sweep's folder, runs/<sweep>/ or reports/<sweep>/: a variant subfolder with such a mark.

A folder that holds none of them is the user's: clean keeps it and says so. reports/<run>/ also
goes with a run folder runs/<run>/ that is lamic's: the runner creates it for every run.
"""

from __future__ import annotations

import csv
import json
import os
import stat
from pathlib import Path

from pipeline.names import folders

LOCK = ".lock"
MAX_RECORD = 1 << 20  # bytes of a JSON mark read; lamic writes some 10 kB
SUMMARY_HEADER = ["variant", "run", "seed"]  # pipeline.experiments.summary.table's first columns
WHAT = "an artifact lamic sealed, provenance.json, a run lock, metrics.json or a sweep's summary.csv"


def lamic_folder(folder: Path) -> bool:
    """Whether ``folder`` (a run's or a sweep's, under runs/ or reports/) holds a mark of lamic's,
    itself or in a variant subfolder."""
    if folder.is_symlink() or not folder.is_dir():
        return False
    return _marked(folder) or any(_marked(sub) for sub in folders(folder))


def _marked(folder: Path) -> bool:
    """Whether ``folder`` itself holds a mark (the cheap ones first, the artifacts' hashes last)."""
    return (_is_lock(folder / LOCK) or _json_with(folder / "provenance.json", "lamic", "resolved")
            or _json_with(folder / "metrics.json", "metrics", "verdicts") or _summary(folder / "summary.csv")
            or any(_sealed(path) for path in sorted(folder.glob("*.h5"))))


def regular_bytes(path: Path, limit: int | None, first: int | None = None) -> bytes | None:
    """The bytes of ``path`` (its ``first`` bytes, if given) if it is a regular file, not through a
    symbolic link, of at most ``limit`` bytes (None: any size); else None. Never blocks: a FIFO
    is no regular file."""
    opened = _open_regular(path)
    if opened is None:
        return None
    fd, size = opened
    try:
        return None if limit is not None and size > limit else os.pread(fd, first if first is not None else size, 0)
    except OSError:
        return None
    finally:
        os.close(fd)


def _open_regular(path: Path) -> tuple[int, int] | None:
    """A read-only descriptor of ``path`` and its size if it is a regular file, not reached
    through a symbolic link (opening a FIFO does not block); else None. The caller closes it."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        info = os.fstat(fd)
    except OSError:
        info = None
    if info is None or not stat.S_ISREG(info.st_mode):
        os.close(fd)
        return None
    return fd, info.st_size


def _is_lock(path: Path) -> bool:
    data = regular_bytes(path, 32)
    return data is not None and (data.strip() == b"" or data.strip().isdigit())


def _json_with(path: Path, *keys: str) -> bool:
    data = regular_bytes(path, MAX_RECORD)
    try:
        record = json.loads(data) if data is not None else None
    except ValueError:
        return False
    return isinstance(record, dict) and all(key in record for key in keys)


def _summary(path: Path) -> bool:
    """A sweep's summary.csv: its header's first cells, quoted (as summary.csv_bytes writes them) or not."""
    data = regular_bytes(path, None, 256)
    if data is None:
        return False
    first = data.decode("utf-8", errors="replace").splitlines()[:1]
    return bool(first) and next(csv.reader(first))[: len(SUMMARY_HEADER)] == SUMMARY_HEADER


def _sealed(path: Path) -> bool:
    from pipeline.store.userblock import as_written

    opened = _open_regular(path)
    if opened is None:
        return False
    fd, size = opened
    try:
        return as_written(fd, size)
    except OSError:
        return False
    finally:
        os.close(fd)
