"""HDF5 artifacts: one file per stage output, published atomically, with provenance.

Layout of ``runs/<run>/<stage>.h5``:

* a 512-byte user block (HDF5 skips it) naming the sha256 of every byte after it: a reader that
  finds it matching knows the file holds the bytes lamic wrote (see ``_checked``);
* root attributes: ``schema``, ``stage``, ``run`` (the run the artifact belongs to), ``config``
  (the validated sections as canonical JSON), ``config_sha256``, ``inputs`` (JSON: input file
  name -> content hash), ``seed``, ``lamic_version``, ``created_utc``, ``files`` (JSON: report
  file, relative to reports/<run>/ -> sha256, for stages that also write files outside the run
  folder), ``code`` (JSON: lamic file -> hash of the code the stage ran, pipeline.experiments.codehash),
  ``content_sha256``, and ``complete`` written last;
* datasets under slash-separated names, each with a ``units`` attribute.

The content hash covers the datasets (name, dtype, shape, bytes, units) and the attributes that
describe what was computed. It leaves out ``created_utc``, ``lamic_version``, ``seed`` and
``run``: two identical computations have the same content hash, though their files differ
byte-wise, a stage that draws no random numbers gives the same content whatever the seed, and
equal computations in two runs are equal (the stage cache, pipeline.experiments.cache).

Writing goes through ``Publication``: a stage's artifact (built in memory and checked) and its
report files are staged as temp files and published together, or not at all. Reading goes
through ``reading``, the one place where a file that is not what belongs there (not a regular
file, unreadable, not HDF5, damaged) becomes a one-line StageOrderError naming it.

Reading an artifact from Python takes one line: ``load`` returns every dataset as a numpy array
with its unit, through ``Artifact`` (so a damaged or incomplete file is refused with one line)::

    from pipeline.store import load; data = load("runs/toy/cdmp.h5")
    values, unit = data["rollouts/fajen/x"]          # an ndarray (201, 2) and "m"

pandas cannot open these files itself (``pd.read_hdf`` needs PyTables, and the layout is plain
h5py datasets, not a pandas store); make a DataFrame per dataset instead, e.g.
``pd.DataFrame(data["rollouts/fajen/x"][0], columns=["x_0", "x_1"])``, or write the CSV files
`lamic export RUN STAGE --csv DIR` makes (pipeline/experiments/export.py: one per dataset, units in the
header) and ``pd.read_csv`` them.

numpy and h5py are imported by the functions that use them, not with this module: the CLI imports
it for every command, and `lamic --help` needs neither (issue 13, a fast start).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import pipeline
from pipeline.errors import LamicError, StageOrderError

if TYPE_CHECKING:
    import numpy as np

SCHEMA = 2  # 2: the content hash leaves out the run name (the stage cache), artifacts record their code
TMP_MARK = ".tmp-"
# Provenance, not content: a rerun with another seed that draws nothing yields the same content.
# Nor is the run's name: equal computations in two runs have equal content (the stage cache).
_NOT_CONTENT = {"created_utc", "lamic_version", "seed", "complete", "content_sha256", "run"}
# Test hook: when set to a path, a writer creates that file half-way through writing its temp file
# and then waits, so tests can interrupt a stage at a known point. Unset in normal use.
HOLD_ENV = "LAMIC_TEST_HOLD_WRITE"
# Where the hook waits: "write" (the default: half-way through an artifact's temp file) or
# "publish" (every temp file of a stage written, none yet under its name).
HOLD_AT_ENV = "LAMIC_TEST_HOLD_AT"
# An artifact starts with a user block of this size (HDF5 ignores it) holding _MAGIC and the
# sha256 of the rest of the file: the bytes as lamic wrote them (see _checked).
USERBLOCK = 512
_MAGIC = b"lamic artifact; sha256 of the bytes after this block: "


@dataclass(frozen=True)
class Data:
    """A dataset to write: values and their unit ("m", "rad", "s", "1" for dimensionless)."""

    values: np.ndarray
    units: str


def canonical_json(value) -> str:
    """JSON with sorted keys and no whitespace: equal data gives equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _content_hash(attrs: dict, datasets: dict[str, tuple[np.ndarray, str]]) -> str:
    import numpy as np

    digest = hashlib.sha256()
    for key in sorted(attrs):
        if key not in _NOT_CONTENT:
            digest.update(f"attr:{key}={_attr_text(attrs[key])}\n".encode())
    for name in sorted(datasets):
        values, units = datasets[name]
        values = np.ascontiguousarray(values)
        digest.update(f"data:{name}:{values.dtype.str}:{values.shape}:{units}\n".encode())
        digest.update(values.tobytes())
    return digest.hexdigest()


def _attr_text(value) -> str:
    import numpy as np

    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return repr(value.item())
    return repr(value)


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
        Provenance, see the module docstring.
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
    file and the bytes' sha256. ``publish_file`` moves it into place; a locked run removes strays.
    Raises the OSError of a write the disk refuses, with no temp file left (``Publication.file``
    turns it into a one-line LamicError)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    _write_new(tmp, data)
    return tmp, sha256_bytes(data)


def publish_file(tmp: Path, path: Path) -> None:
    """Move a file written by ``stage_file`` onto its final name, atomically."""
    os.replace(tmp, path)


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
    return root, arrays, _content_hash(root, arrays)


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
                _write_new(tmp, _with_userblock(f.id.get_file_image(), sealed=False))
                _hold_for_tests("write")
        f.attrs["content_sha256"] = content
        f.flush()
        f.attrs["complete"] = True
        f.flush()
        return _with_userblock(f.id.get_file_image(), sealed=True)
    finally:
        f.close()


def _with_userblock(image: bytes, sealed: bool) -> bytes:
    """The file's bytes: the user block, which names the sha256 of the HDF5 bytes after it (when
    ``sealed``: a finished artifact), then those bytes. HDF5 leaves the user block alone, and a
    reader that finds the digest matching knows the file holds the bytes lamic wrote."""
    body = image[USERBLOCK:] if image[:USERBLOCK].strip(b"\0") == b"" and len(image) > USERBLOCK else image
    head = _MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" if sealed else b""
    return head.ljust(USERBLOCK, b"\0") + body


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


class Damaged(StageOrderError):
    """A file that cannot be read as what belongs at its place: unreadable, not a regular file,
    not HDF5, or HDF5 whose attributes or objects are damaged. ``message`` is the text after
    ``"<path>: "``."""

    def __init__(self, path: Path, message: str):
        super().__init__(f"{path}: {message}")
        self.path = Path(path)
        self.message = message


# What reading a damaged file can raise, from the OS, from HDF5 through h5py, or from a value of
# the wrong type or shape where another belongs. Never a LamicError: that is a refusal already.
_READ_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError, AttributeError,
                OverflowError, MemoryError, UnicodeError, RecursionError, EOFError)

_KINDS = (("S_ISDIR", "a directory"), ("S_ISFIFO", "a FIFO"), ("S_ISSOCK", "a socket"),
          ("S_ISCHR", "a character device"), ("S_ISBLK", "a block device"), ("S_ISLNK", "a symbolic link"))


def _kind(mode: int) -> str:
    import stat

    for test, name in _KINDS:
        if getattr(stat, test)(mode):
            return name
    return "not a regular file"


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def damaged(path: Path, stage: str, detail: str) -> Damaged:
    """The one error of a damaged file of stage ``stage``: it names the file and says what to do."""
    return Damaged(path, f"damaged ({detail}); rerun stage {stage}")


def _identity(info: os.stat_result) -> tuple:
    return (info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns)


def _checked(path: Path, stage: str, known: tuple | None = None) -> tuple:
    """Check, before HDF5 opens it, that ``path`` is a regular file this process can read and
    that HDF5 can parse it without crashing or hanging; return its identity (device, inode,
    size, times). With ``known``, the identity of a file checked before: if it still has it, it
    is the same file, and the check is not repeated.

    A FIFO would block an open and a directory or a device is no file: both are refused here, as
    is a file the OS does not let us read. A file whose bytes are those lamic wrote (the digest in
    its user block matches) is safe to parse; any other, one edited or damaged since or never
    written by lamic, is first parsed by a forked copy of this process (``_sandboxed``), so that
    bytes that crash HDF5 or send it into a loop (a flipped bit in an object header) are a
    Damaged error and not a crash or a hang of lamic.
    """
    import stat

    if known is not None:
        try:
            if _identity(os.stat(path)) == known:
                return known
        except OSError:
            pass
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise StageOrderError(f"{path}: missing; run stage {stage} first") from None
    except OSError as err:
        try:
            mode = os.stat(path).st_mode
        except OSError:
            mode = stat.S_IFREG
        what = f"{_kind(mode)}, not a file" if not stat.S_ISREG(mode) else f"cannot be read: {err.strerror or err}"
        raise damaged(path, stage, what) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise damaged(path, stage, f"{_kind(info.st_mode)}, not a file")
        try:
            trusted = _as_written(fd, info.st_size)
        except OSError as err:
            raise damaged(path, stage, f"cannot be read: {err.strerror or err}") from None
    finally:
        os.close(fd)
    if not trusted:
        problem = _sandboxed(path)
        if problem:
            raise damaged(path, stage, problem)
    return _identity(info)


def _as_written(fd: int, size: int) -> bool:
    """Whether an open file holds exactly the bytes lamic wrote: its user block names the sha256
    of everything after it, and that is what the rest hashes to."""
    head = os.pread(fd, USERBLOCK, 0)
    if len(head) < USERBLOCK or not head.startswith(_MAGIC):
        return False
    recorded = head[len(_MAGIC):len(_MAGIC) + 64]
    digest = hashlib.sha256()
    offset = USERBLOCK
    while offset < size:
        chunk = os.pread(fd, min(1 << 22, size - offset), offset)
        if not chunk:
            return False
        digest.update(chunk)
        offset += len(chunk)
    return digest.hexdigest().encode() == recorded


# How long a forked copy may take to parse a file lamic did not write as it is before the file
# counts as damaged (HDF5 in a loop). A real artifact parses in well under a second.
SANDBOX_SECONDS = 20.0


def _sandboxed(path: Path) -> str | None:
    """Parse ``path`` with HDF5 in a forked copy of this process, as every reader here would
    (``_sandbox_read``); return why that failed if the copy crashed or did not finish, else None
    (an exception in the copy is left for the reader itself to raise, as one line)."""
    import select
    import signal

    import h5py  # noqa: F401  (loaded before the fork, not in the copy)

    pid = os.fork()
    if pid == 0:  # the copy: parse, say nothing, leave no core file, exit
        code = 1
        try:
            try:
                import faulthandler
                import resource

                faulthandler.disable()
                resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, 1)
                os.dup2(null, 2)
            except Exception:
                pass
            _sandbox_read(path)
            code = 0
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    status = None
    try:
        try:
            pidfd = os.pidfd_open(pid)
        except (AttributeError, OSError):
            pidfd = None
        deadline = time.monotonic() + SANDBOX_SECONDS
        delay = 0.001
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                status = None
                break
            # wait for the copy to end (not time.sleep, which tests replace)
            select.select([pidfd] if pidfd is not None else [], [], [], min(left, delay if pidfd is None else left))
            delay = min(delay * 2, 0.05)
        if pidfd is not None:
            os.close(pidfd)
    finally:
        if status is None:  # timed out, or interrupted while waiting
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except OSError:
                pass
    if status is None:
        return f"HDF5 did not finish reading it in {SANDBOX_SECONDS:g} s"
    if os.WIFSIGNALED(status):
        try:
            name = signal.Signals(os.WTERMSIG(status)).name
        except ValueError:
            name = f"signal {os.WTERMSIG(status)}"
        return f"HDF5 crashed reading it ({name})"
    return None


def _sandbox_read(path: Path) -> None:
    """Everything the readers here read of a file: its root attributes and every dataset with its
    attributes, through the low-level reader and h5py's high-level calls."""
    import h5py

    with h5py.File(path, "r", locking=False) as f:
        reader = _Reader(f)
        reader.attrs()
        reader.datasets()

        def visit(name, obj):
            dict(obj.attrs)
            if isinstance(obj, h5py.Dataset):
                _check_size(obj.id, obj.shape, obj.dtype, f.id.get_filesize())
                obj[()]

        f.visititems(visit)


@contextmanager
def reading(path: Path, stage: str, known: tuple | None = None):
    """Open an artifact with h5py for reading: the one place where a file's damage becomes an error.

    The file must be a readable regular file that HDF5 can parse (``_checked``: before HDF5 opens
    it, so that a FIFO never blocks and damaged bytes never crash lamic), open as HDF5 (else "not
    a readable HDF5 file"), and every HDF5, OS or type failure of what is read inside the block is
    raised as a Damaged error naming the file. A LamicError raised inside (a refusal: a dataset
    missing, a shape) passes unchanged. ``known``: see ``_checked``.
    """
    import h5py

    path = Path(path)
    _checked(path, stage, known)
    try:
        # No HDF5 file lock: lamic never writes into a published file (it replaces it whole), and
        # the lock fails on network file systems without lock support (SCALING.md).
        f = h5py.File(path, "r", locking=False)
    except _READ_ERRORS:
        raise Damaged(path, f"not a readable HDF5 file (truncated?); rerun stage {stage}") from None
    try:
        try:
            yield f
        finally:
            f.close()
    except LamicError:
        raise
    except _READ_ERRORS as err:
        raise damaged(path, stage, _one_line(err)) from None


def file_digest(path: Path, stage: str) -> str:
    """sha256 of a report file's bytes. A missing file raises FileNotFoundError; anything else
    that is not a readable regular file raises Damaged, without blocking (a FIFO is opened
    non-blocking and refused, as is a directory or a device)."""
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise
    except OSError as err:
        raise damaged(path, stage, f"cannot be read: {err.strerror or err}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise damaged(path, stage, f"{_kind(info.st_mode)}, not a file")
        digest = hashlib.sha256()
        while chunk := os.read(fd, 1 << 20):
            digest.update(chunk)
        return digest.hexdigest()
    except OSError as err:
        raise damaged(path, stage, f"cannot be read: {err.strerror or err}") from None
    finally:
        os.close(fd)


def _scalar(value) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


def _shown(value) -> str:
    """A value for a one-line message: its repr, shortened; an array by its shape."""
    if not _scalar(value):
        shape = getattr(value, "shape", None)
        return f"an array of shape {shape}" if shape is not None else f"a {type(value).__name__}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# Root attributes every artifact has, and their types; "files" and "run" may be absent (an
# artifact that lists no report files; one written before artifacts named their run).
_TYPES = {"config": str, "config_sha256": str, "inputs": str, "seed": int, "lamic_version": str,
          "created_utc": str, "content_sha256": str, "files": str, "run": str}
_OPTIONAL = {"files", "run"}


def _json_map(path: Path, stage: str, attrs: dict, key: str, values: type | None) -> dict:
    """Root attribute ``key``: canonical JSON of an object (of ``values``, if given), parsed."""
    try:
        data = json.loads(attrs.get(key, "{}"))
    except ValueError as err:
        raise damaged(path, stage, f"attribute {key!r} is not JSON: {_one_line(err)}") from None
    if not isinstance(data, dict) or (values is not None and not all(isinstance(v, values) for v in data.values())):
        raise damaged(path, stage, f"attribute {key!r} is not a JSON object of the kind an artifact records")
    return data


class Artifact:
    """A validated, complete artifact opened for reading; datasets are read on request.

    Raises StageOrderError on construction if the file is missing, unreadable, incomplete, of
    another schema or of another stage, and Damaged (a StageOrderError) if it is not a regular
    file, not HDF5, or its root attributes cannot be read or are not of their types. Every later
    read goes through ``reading``: a damaged dataset is a Damaged error too, never a traceback.
    """

    def __init__(self, path: Path, stage: str):
        self.path = Path(path)
        self.stage = stage
        if not self.path.exists() and not self.path.is_symlink():
            raise StageOrderError(f"{self.path}: missing; run stage {stage} first")
        self._identity = _checked(self.path, stage)
        with reading(self.path, stage, self._identity) as f:
            attrs = _Reader(f).attrs()
            if not all(isinstance(key, str) for key in attrs):
                raise ValueError("an attribute name is not UTF-8")
        self.attrs = self._validated(attrs)

    def _validated(self, attrs: dict) -> dict:
        path, stage = self.path, self.stage
        complete = attrs.get("complete", False)
        if not isinstance(complete, bool):
            raise damaged(path, stage, f"attribute 'complete' is {_shown(complete)}, not true or false")
        if not complete:
            raise StageOrderError(f"{path}: incomplete (the writer was interrupted); rerun stage {stage}")
        schema = attrs.get("schema")
        if not (type(schema) is int and schema == SCHEMA):
            if not _scalar(schema):
                raise damaged(path, stage, f"attribute 'schema' is {_shown(schema)}")
            raise StageOrderError(f"{path}: schema {_shown(schema)}, this lamic reads schema {SCHEMA}; rerun stage {stage}")
        written_by = attrs.get("stage")
        if not _scalar(written_by):
            raise damaged(path, stage, f"attribute 'stage' is {_shown(written_by)}")
        if written_by != stage:
            raise StageOrderError(f"{path}: written by stage {_shown(written_by)}, expected {stage!r}")
        for key, kind in _TYPES.items():
            if key not in attrs:
                if key in _OPTIONAL:
                    continue
                raise damaged(path, stage, f"attribute {key!r} is missing")
            value = attrs[key]
            if not isinstance(value, kind) or isinstance(value, bool):
                raise damaged(path, stage, f"attribute {key!r} is {_shown(value)}, not a {kind.__name__}")
        self._config = _json_map(path, stage, attrs, "config", None)
        self._inputs = _json_map(path, stage, attrs, "inputs", str)
        self._files = _json_map(path, stage, attrs, "files", str)
        return attrs

    @property
    def config(self) -> dict:
        return json.loads(self.attrs["config"])

    @property
    def inputs(self) -> dict[str, str]:
        return dict(self._inputs)

    @property
    def files(self) -> dict[str, str]:
        """Report file (relative to the run's report folder) -> sha256 of its bytes."""
        return dict(self._files)

    @property
    def run(self) -> str | None:
        """The run the artifact was written for, or None for one written before artifacts said."""
        return self.attrs.get("run")

    def content_hash(self) -> str:
        """Recompute the content hash from the file's datasets and attributes."""
        with reading(self.path, self.stage, self._identity) as f:
            arrays = _Reader(f).datasets()
            return _content_hash(self.attrs, arrays)  # inside: a name or unit that is no text is damage

    def dataset_names(self) -> list[str]:
        """Every dataset's slash-separated name, sorted."""
        import h5py

        names: list[str] = []
        with reading(self.path, self.stage, self._identity) as f:
            f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
            return sorted(names)

    def units(self, name: str) -> str:
        """The unit attribute of dataset ``name``."""
        with reading(self.path, self.stage, self._identity) as f:
            if name not in f:
                raise LamicError(f"{self.path}: dataset {name!r} is missing; rerun stage {self.stage}")
            units = _plain(f[name].attrs.get("units", ""))
            if not isinstance(units, str):
                raise damaged(self.path, self.stage, f"the units of dataset {name!r} are {_shown(units)}")
            return units

    def array(self, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
        """Read dataset ``name`` and check its shape; None in ``shape`` matches any length."""
        import h5py
        import numpy as np

        with reading(self.path, self.stage, self._identity) as f:
            if name not in f or not isinstance(f[name], h5py.Dataset):
                raise LamicError(f"{self.path}: dataset {name!r} is missing; rerun stage {self.stage}")
            dset = f[name]
            # shape and size from the header, before anything is allocated
            found = tuple(dset.shape or ())
            if len(found) != len(shape) or not all(s is None or s == n for s, n in zip(shape, found)):
                want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
                raise LamicError(f"{self.path}: dataset {name!r} has shape {found}, expected {want}")
            size = int(np.prod(found, dtype=object)) * dset.dtype.itemsize
            if size > MAX_DATASET_BYTES:
                raise LamicError(f"{self.path}: dataset {name!r} of shape {found} needs {size:,} bytes; "
                                 f"at most {MAX_DATASET_BYTES:,} are read")  # fmt: skip
            _check_size(dset.id, dset.shape, dset.dtype, f.id.get_filesize())
            values = np.asarray(dset[()])
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            raise LamicError(f"{self.path}: dataset {name!r} holds non-finite values")
        return values


# The largest dataset a read allocates, bytes: the largest stage working set config.py allows.
MAX_DATASET_BYTES = 4 * 2**30


def _check_size(dset, shape, dtype, filesize: int) -> None:
    """Refuse a contiguous dataset whose dataspace claims more bytes than the whole file holds
    (damaged dimensions): reading it would allocate that much before HDF5 found out."""
    from h5py import h5d

    count = 1
    for n in shape or ():
        count *= int(n)
    if count * dtype.itemsize > filesize and dset.get_create_plist().get_layout() == h5d.CONTIGUOUS:
        raise OSError(f"a dataset claims {count * dtype.itemsize} bytes, more than the file's {filesize}")


def _plain(value):
    if isinstance(value, bytes):
        return value.decode()
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    return value


# --------------------------------------------------------------------------------------------
# Reading through h5py's low-level API. `lamic status` checks the content hash of every artifact
# of a run and of its companion runs (36 files, 1200 datasets for icub_transport), and h5py's
# high-level objects cost some 70 us per attribute and per dataset read: most of the command's
# time. The readers below give exactly what the high-level calls in their docstrings give, in
# about half the time (tests/test_startup.py holds them to it): they take the low-level path for
# the values artifacts hold (scalar strings and numbers, whole integer and float arrays) and
# leave anything else to the high-level call itself.

_SLOW = object()  # "not a value the fast path reads": use the high-level call


def _name(raw: bytes):
    """An HDF5 name as h5py's high-level objects decode it (h5py._hl.base.CommonStateObject._d)."""
    try:
        return raw.decode("utf8")
    except UnicodeDecodeError:
        return raw


class _Reader:
    """Low-level reads from one open h5py.File ``f``."""

    def __init__(self, f):
        import h5py
        import numpy as np
        from h5py import h5, h5a, h5d, h5o, h5p, h5s, h5t

        self.f, self.h5py, self.np = f, h5py, np
        self.h5, self.h5a, self.h5d, self.h5o, self.h5p, self.h5s, self.h5t = h5, h5a, h5d, h5o, h5p, h5s, h5t
        self._dtypes: list = []

    def dtype(self, tid):
        """``tid.dtype``, which costs ~10 us, looked up among the file's few datatypes (H5Tequal,
        ~1 us: the same datatype, so the same dtype)."""
        for known, dtype in self._dtypes:
            if known == tid:
                return dtype
        dtype = tid.dtype
        self._dtypes.append((tid, dtype))
        return dtype

    def scalar_attr(self, oid, name: bytes):
        """``_plain(obj.attrs[name])`` for a scalar string or number attribute of the low-level
        object ``oid``, read as h5py's AttributeManager.__getitem__ reads it; _SLOW for any other."""
        h5t = self.h5t
        attr = self.h5a.open(oid, name)
        if attr.get_space().get_simple_extent_type() != self.h5s.SCALAR:
            return _SLOW
        dtype = self.dtype(attr.get_type())  # = attr.dtype
        if dtype.kind in "biuf":
            value = self.np.zeros((), dtype=dtype)
            attr.read(value, mtype=h5t.py_create(dtype))
            return value[()].item()
        if dtype.kind == "O":
            info = h5t.check_string_dtype(dtype)
            if info is not None and info.length is None:  # variable-length string: bytes, decoded
                value = self.np.zeros((), dtype=dtype)
                attr.read(value, mtype=h5t.py_create(dtype))
                return value[()].decode("utf-8", "surrogateescape")
        return _SLOW

    def attrs(self) -> dict:
        """``{k: _plain(v) for k, v in f.attrs.items()}``, in the same order."""
        f, h5 = self.f, self.h5
        root = self.h5o.open(f.id, b"/")  # File.attrs is the root group's
        plist = root.get_create_plist()
        tracked = plist.get_attr_creation_order() & self.h5p.CRT_ORDER_TRACKED
        plist.close()
        raw: list[bytes] = []
        self.h5a.iterate(root, lambda name, *_: raw.append(name), index_type=h5.INDEX_CRT_ORDER if tracked else h5.INDEX_NAME)
        attrs = {}
        for name in raw:
            key = _name(name)
            value = self.scalar_attr(root, name)
            if value is _SLOW:
                self.check_attr_size(root, name)
                value = _plain(f.attrs[key])
            attrs[key] = value
        return attrs

    def check_attr_size(self, oid, name: bytes) -> None:
        """Refuse an attribute whose dataspace claims more bytes than the file holds (damaged)."""
        attr = self.h5a.open(oid, name)
        space = attr.get_space()
        if space.get_simple_extent_type() == self.h5s.SIMPLE:
            count = 1
            for n in space.shape:
                count *= int(n)
            size = count * attr.get_type().get_size()
            if size > self.f.id.get_filesize():
                raise OSError(f"attribute {_name(name)!r} claims {size} bytes, more than the file's {self.f.id.get_filesize()}")

    def datasets(self) -> dict[str, tuple[np.ndarray, str]]:
        """What ``f.visititems`` collecting ``(obj[()], _plain(obj.attrs.get("units", "")))`` for
        every h5py.Dataset ``obj`` gives, by name."""
        h5py, h5a, h5d, h5o, h5s, h5t = self.h5py, self.h5a, self.h5d, self.h5o, self.h5s, self.h5t
        fid, empty, zeros, numeric = self.f.id, self.np.empty, self.np.zeros, (h5t.TypeIntegerID, h5t.TypeFloatID)
        arrays: dict[str, tuple[np.ndarray, str]] = {}
        filesize = fid.get_filesize()

        def visit(name: bytes, info):
            if info.type != h5o.TYPE_DATASET:
                return None
            dset = h5d.open(fid, name)
            space, kind = dset.get_space(), dset.get_type()
            extent = space.get_simple_extent_type()
            if extent == h5s.SIMPLE:
                _check_size(dset, space.shape, self.dtype(kind), filesize)
            if extent == h5s.SIMPLE and isinstance(kind, numeric):
                # Dataset.__getitem__'s own fast path (Dataset._fast_read_ok): the whole array
                values = empty(space.shape, dtype=self.dtype(kind))
                if values.size:
                    dset.read(h5s.ALL, h5s.ALL, values)
            elif extent == h5s.SCALAR and isinstance(kind, numeric):
                # its scalar-dataspace path: read into a 0-d array, hand back the numpy scalar
                dtype = self.dtype(kind)
                values = zeros((), dtype=dtype)
                dset.read(h5s.ALL, h5s.ALL, values, h5t.py_create(dtype))
                values = values[()]
            else:
                values = h5py.Dataset(dset)[()]
            units = ""
            if h5a.exists(dset, b"units"):
                units = self.scalar_attr(dset, b"units")
                if units is _SLOW:
                    units = _plain(h5py.Dataset(dset).attrs["units"])
            arrays[_name(name)] = (values, units)
            return None

        h5o.visit(fid, visit, info=True)
        return arrays


def artifact_configs(folder: Path) -> dict:
    """The config sections every complete artifact in a run folder was computed with, merged."""
    merged: dict = {}
    for path in sorted(Path(folder).glob("*.h5")):
        try:
            with reading(path, path.stem) as f:
                if not f.attrs.get("complete", False):
                    continue
                config = json.loads(_plain(f.attrs["config"]))
            if isinstance(config, dict):
                merged.update(config)
        except (StageOrderError, *_READ_ERRORS):
            continue  # a damaged artifact says nothing about parameters
    return merged


def load(path: Path | str, stage: str | None = None) -> dict[str, tuple[np.ndarray, str]]:
    """Every dataset of an artifact, by its slash-separated name (sorted), as (values, unit):
    ``values, unit = load("runs/toy/cdmp.h5")["rollouts/fajen/x"]``.

    ``stage`` is the stage that wrote it; by default the one whose artifact has the file's name
    (cdmp.h5 -> train-cdmp), so a renamed copy needs it given. The file is read through
    ``Artifact``: one missing, incomplete, of another stage or damaged is a LamicError (a
    StageOrderError) naming it, never a traceback. Whether the content is still what was written
    (``Artifact.content_hash`` against its ``content_sha256``) is not checked here.
    """
    path = Path(path)
    if stage is None:
        from pipeline.stages import PIPELINES

        by_file = {s.output: s.name for stages in PIPELINES.values() for s in stages}
        if path.name not in by_file:
            raise LamicError(f"{path}: not the name of a stage's artifact ({', '.join(sorted(by_file))}); "
                             f"name the stage that wrote it: load(path, stage='train-cdmp')")
        stage = by_file[path.name]
    art = Artifact(path, stage)
    names = art.dataset_names()
    with reading(art.path, stage, art._identity) as f:
        ranks = {name: len(f[name].shape or ()) for name in names}
    return {name: (art.array(name, (None,) * ranks[name]), art.units(name)) for name in names}
