"""Writing artifacts and report files: staged as temp files, published together or not at all.

``Publication`` holds the outputs of one stage: an artifact (checked and built in memory by
``_prepare`` and ``_image``, sealed by pipeline.store.userblock) and its report files are written
as temp files beside their final names (``<name>.tmp-<pid>``) and moved into place by one commit;
``write_artifact``, ``write_file_atomic`` and ``stage_file`` are its one-file forms. Every OSError
of writing is raised as a one-line LamicError naming the file.

The test hooks (HOLD_ENV, HOLD_AT_ENV) let tests interrupt a writer at a known point.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import pipeline
from pipeline.errors import LamicError
from pipeline.store.hashing import SCHEMA, canonical_json, content_hash, sha256_bytes, sha256_text
from pipeline.store.userblock import USERBLOCK, with_userblock

if TYPE_CHECKING:
    import numpy as np

TMP_MARK = ".tmp-"  # a temp file is <name>.tmp-<pid>: no reader accepts it, a locked run removes strays
# Test hook: when set to a path, a writer creates that file half-way through writing its temp file
# and then waits, so tests can interrupt a stage at a known point. Unset in normal use.
HOLD_ENV = "LAMIC_TEST_HOLD_WRITE"
# Where the hook waits: "write" (the default: half-way through an artifact's temp file) or
# "publish" (every temp file of a stage written, none yet under its name).
HOLD_AT_ENV = "LAMIC_TEST_HOLD_AT"


@dataclass(frozen=True)
class Data:
    """A dataset to write: values and their unit ("m", "rad", "s", "1" for dimensionless)."""

    values: np.ndarray
    units: str


def write_artifact(
    path: Path,
    *,
    stage: str,
    config: dict,
    inputs: dict[str, str],
    seed: int,
    datasets: dict[str, Data],
    attrs: dict | None = None,
    files: dict[str, str] | None = None,
    run: str | None = None,
) -> str:
    """Write an artifact atomically and return its content hash.

    The file is built in memory, written as ``<name>.tmp-<pid>`` in the same folder, flushed and
    moved onto its final name with ``os.replace``; ``complete`` is the last attribute written. An
    interrupted write leaves at most the temp file, which no reader accepts and the next locked run
    removes. A write the disk refuses (full, over quota, over the file size limit) is a LamicError
    naming the file, and leaves no temp file. ``Publication`` publishes an artifact together with
    report files.

    Parameters
    ----------
    path : Path
        Final location, ``runs/<run>/<stage>.h5``.
    stage, config, inputs, seed
        Provenance, see the layout in pipeline.store.
    datasets : dict
        Dataset name (slash-separated groups allowed) -> Data. Every value must be finite.
    attrs : dict, optional
        Extra root attributes, part of the content: str, bool, int or float (a value HDF5 would
        read back as another type would make the artifact's own content hash unreproducible).
    files : dict, optional
        Report file -> sha256 of its bytes, for files the stage wrote beside the artifact, named
        relative to the run's report folder (``metrics.json``, not ``reports/<run>/metrics.json``).
    run : str, optional
        The run the artifact belongs to; by default the name of its folder (``runs/<run>/``).
    """
    with Publication() as publication:
        content = publication.artifact(
            path, stage=stage, config=config, inputs=inputs, seed=seed, datasets=datasets, attrs=attrs, files=files, run=run
        )
        publication.commit()
    return content


def write_file_atomic(path: Path, data: bytes) -> str:
    """Write bytes to ``path`` through a temp file and ``os.replace``; return their sha256.
    A write the disk refuses is a LamicError naming the file, and leaves no temp file."""
    with Publication() as publication:
        digest = publication.file(path, data)
        publication.commit()
    return digest


def stage_file(path: Path, data: bytes) -> tuple[Path, str]:
    """Write bytes to a temp file beside ``path`` (not yet visible under its name); return the temp
    file and the bytes' sha256. ``Publication.commit`` moves it into place; a locked run removes strays.
    Raises the OSError of a write the disk refuses, with no temp file left (``Publication.file``
    turns it into a one-line LamicError)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    _write_new(tmp, data)
    return tmp, sha256_bytes(data)


def _tmp_name(path: Path) -> Path:
    return path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")


def _nofollow(name, flags):
    return os.open(name, flags | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)


def _write_new(tmp: Path, data: bytes) -> None:
    """Write ``data`` to the file ``tmp`` (created or truncated, never through a symlink), flush
    it to the disk and close it; on any failure remove it and raise."""
    try:
        # the builtin open (with os.open underneath): unbuffered, so that every write's error is
        # raised here and not at a close that may swallow it
        with open(tmp, "wb", buffering=0, opener=_nofollow) as fh:
            view = memoryview(data)
            while view:
                written = fh.write(view)
                if not written:
                    raise OSError(f"{tmp}: the write made no progress")
                view = view[written:]
            os.fsync(fh.fileno())
    except BaseException:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise


def _errno_name(err: OSError) -> str:
    import errno

    return errno.errorcode.get(err.errno, "") if err.errno else ""


def _write_error(path: Path, err: OSError, doing: str = "write") -> LamicError:
    """The one-line error of a write or rename the system refused (a full disk, a quota, the file
    size limit, a directory in the way...)."""
    name = _errno_name(err)
    reason = err.strerror or str(err) or type(err).__name__
    hint = {
        "ENOSPC": "; free some disk space and rerun",
        "EDQUOT": "; free some of your disk quota and rerun",
        "EFBIG": "; the file is over the file size limit (ulimit -f)",
        "EISDIR": "; remove the directory in its place and rerun",
        "EROFS": "; the file system is read-only",
    }.get(name, "")
    return LamicError(f"{path}: cannot {doing} it ({reason}{', ' + name if name else ''}){hint}; nothing was published")


class Publication:
    """The outputs of one stage, staged as temp files and published together.

    ``artifact`` and ``file`` write temp files beside their final names (an artifact is built in
    memory and checked first, so a refused one writes nothing at all); ``commit`` moves them all
    into place, the report files first and the artifact, which lists them, last. Leaving the
    ``with`` block without a commit (an error, a refusal, Ctrl-C) removes every temp file, so the
    files under their final names stay as they were; so does a commit that fails or is
    interrupted half-way, which puts back what it replaced (SIGINT is held during the commit and
    honoured by that rollback). Only SIGKILL can leave temp files, which the next locked run
    removes. Every OSError of writing is raised as a one-line LamicError naming the file.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path]] = []  # (temp file, final name), in publication order
        self._artifacts: list[tuple[Path, Path]] = []
        self._committed = False

    def __enter__(self) -> Publication:
        return self

    def __exit__(self, *exc) -> None:
        if not self._committed:
            self.abort()

    def abort(self) -> None:
        """Remove every temp file staged so far."""
        for tmp, _ in (*self._files, *self._artifacts):
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        self._files.clear()
        self._artifacts.clear()

    def _stage(self, staged: list, path: Path, data: bytes | None, build=None) -> None:
        tmp = _tmp_name(path)
        staged.append((tmp, path))  # listed before it exists: an interrupt at any point removes it
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            _check_target(path)
            if build is not None:
                data = build(tmp)
            _write_new(tmp, data)
        except OSError as err:
            raise _write_error(path, err) from None

    def file(self, path: Path, data: bytes) -> str:
        """Stage a report file; return the sha256 of its bytes."""
        self._stage(self._files, Path(path), bytes(data))
        return sha256_bytes(data)

    def artifact(self, path: Path, **provenance) -> str:
        """Check and build an artifact in memory (the arguments of ``write_artifact``), stage it;
        return its content hash. A refusal (non-finite values, a wrong attribute type) raises
        before anything is written."""
        path = Path(path)
        root, arrays, content = _prepare(path, **provenance)
        self._stage(self._artifacts, path, None, build=lambda tmp: _image(tmp, root, arrays, content))
        return content

    def commit(self) -> None:
        """Move every staged file onto its final name: the report files, then the artifact.

        All or nothing, short of SIGKILL: a file a rename replaces keeps a second name (a hard
        link, ``<name>.tmp-old-<pid>``) until every rename is done. A rename that fails, or a
        Ctrl-C that arrives during the renames, puts every replaced file back and removes the new
        ones, so that the stage wrote nothing; a SIGKILL leaves temp files, which the next locked
        run removes.
        """
        items = [*self._files, *self._artifacts]
        for _, path in items:
            try:
                _check_target(path)
            except OSError as err:
                raise _write_error(path, err, "publish") from None
        with _interrupts_held() as pending:
            _hold_for_tests("publish", pending)
            if pending:  # Ctrl-C before the first rename: publish nothing
                raise KeyboardInterrupt
            done: list[tuple[Path, Path | None]] = []  # (final name, the second name of the file it replaced)
            try:
                for tmp, path in items:
                    try:
                        old = _keep_old(path)
                        try:
                            os.replace(tmp, path)
                        except BaseException:
                            if not os.path.lexists(tmp):  # renamed after all: to be put back with the rest
                                done.append((path, old))
                            elif old is not None and not os.path.lexists(path):
                                os.replace(old, path)
                            elif old is not None:
                                old.unlink(missing_ok=True)
                            raise
                    except OSError as err:
                        raise _write_error(path, err, "publish") from None
                    done.append((path, old))
                    if pending:
                        raise KeyboardInterrupt
            except BaseException:  # a failed rename, Ctrl-C: put back what was there
                for path, old in reversed(done):
                    try:
                        if old is not None:
                            os.replace(old, path)
                        else:
                            path.unlink(missing_ok=True)
                    except OSError:
                        pass
                self.abort()
                raise
            self._committed = True
            self._files.clear()
            self._artifacts.clear()
            for _, old in done:
                if old is not None:
                    try:
                        old.unlink(missing_ok=True)
                    except OSError:
                        pass
            for folder in dict.fromkeys(path.parent for _, path in items):
                _fsync_folder(folder)


def _keep_old(path: Path) -> Path | None:
    """Give the file at ``path``, if any, a second name beside it, from which a rollback restores
    it: a hard link, or where the file system has none, the file itself moved there."""
    old = path.with_name(f"{path.name}{TMP_MARK}old-{os.getpid()}")
    try:
        os.lstat(path)
    except FileNotFoundError:
        return None
    old.unlink(missing_ok=True)
    try:
        os.link(path, old, follow_symlinks=False)
    except OSError:
        os.rename(path, old)
    return old


def _check_target(path: Path) -> None:
    """Raise IsADirectoryError if a directory holds a file's final name: no rename could replace it."""
    import errno
    import stat

    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, "a directory is in its place")


def _fsync_folder(folder: Path) -> None:
    """Flush a folder's entries (the renames) to the disk; a file system that cannot is no error."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def _interrupts_held():
    """Hold SIGINT for the duration: its arrivals are listed in the yielded list instead of raising
    KeyboardInterrupt at an arbitrary point. Only with Python's own SIGINT handler in place and in
    the main thread; anywhere else SIGINT behaves as it would."""
    import signal

    pending: list[int] = []
    previous = None
    try:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    except ValueError:  # not the main thread
        previous = None
    try:
        yield pending
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _prepare(
    path: Path,
    *,
    stage: str,
    config: dict,
    inputs: dict[str, str],
    seed: int,
    datasets: dict[str, Data],
    attrs: dict | None = None,
    files: dict[str, str] | None = None,
    run: str | None = None,
) -> tuple[dict, dict, str]:
    """The checked root attributes and arrays of an artifact, and its content hash."""
    import numpy as np

    for key, value in (attrs or {}).items():
        if not isinstance(value, (str, bool, int, float, np.integer, np.floating, np.bool_)):
            raise TypeError(f"{stage}: attribute {key!r} is a {type(value).__name__}; store str, bool, int or float")
    for name, item in datasets.items():
        values = np.asarray(item.values)
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            raise LamicError(f"{stage}: refusing to write {path.name}: dataset {name} is not finite")
    for rel in files or {}:
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise ValueError(f"{stage}: report file {rel!r}: name it relative to the run's report folder")
    config_text = canonical_json(config)
    root = {
        "schema": SCHEMA,
        "stage": stage,
        "run": run if run is not None else Path(path).parent.name,
        "config": config_text,
        "config_sha256": sha256_text(config_text),
        "inputs": canonical_json(inputs),
        "seed": int(seed),
        "files": canonical_json(files or {}),
        **(attrs or {}),
    }
    arrays = {name: (np.asarray(d.values), d.units) for name, d in datasets.items()}
    return root, arrays, content_hash(root, arrays)


def _image(tmp: Path, root: dict, arrays: dict, content: str) -> bytes:
    """The bytes of the artifact's HDF5 file, built in memory: no disk write can fail inside HDF5
    (which, on a full disk, errs at every object it closes and may crash). ``complete`` last."""
    import h5py

    f = h5py.File(str(tmp), "w", driver="core", backing_store=False, userblock_size=USERBLOCK)
    try:
        for key, value in root.items():
            f.attrs[key] = value
        f.attrs["lamic_version"] = pipeline.__version__
        f.attrs["created_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        for i, (name, (values, units)) in enumerate(sorted(arrays.items())):
            dset = f.create_dataset(name, data=values)
            dset.attrs["units"] = units
            if i == 0 and _holding("write"):
                f.flush()  # the temp file half-way through: what a killed writer leaves
                _write_new(tmp, with_userblock(f.id.get_file_image(), sealed=False))
                _hold_for_tests("write")
        f.attrs["content_sha256"] = content
        f.flush()
        f.attrs["complete"] = True
        f.flush()
        return with_userblock(f.id.get_file_image(), sealed=True)
    finally:
        f.close()


def _holding(point: str) -> bool:
    return bool(os.environ.get(HOLD_ENV)) and os.environ.get(HOLD_AT_ENV, "write") == point


def _hold_for_tests(point: str = "write", pending: list | None = None) -> None:
    """The test hook (HOLD_ENV): create the marker file and wait, at ``point`` only (HOLD_AT_ENV:
    "write", the default, half-way through an artifact's temp file; "publish", at the start of
    a commit, every temp file written and none published). At "publish" SIGINT is held, so the
    wait ends as soon as one arrives."""
    if not _holding(point):
        return
    Path(os.environ[HOLD_ENV]).touch()
    if pending is None:
        time.sleep(60)
        return
    deadline = time.monotonic() + 60
    while not pending and time.monotonic() < deadline:
        time.sleep(0.01)

