"""Reading a file safely: the one place where a file that is not what belongs there becomes an error.

Before HDF5 opens a file, ``check_file`` makes sure it is a readable regular file (a FIFO never
blocks, a directory or a device is no file) and that HDF5 can parse it without crashing or
hanging: a file sealed as lamic wrote it (pipeline.store.userblock) is parsed directly, any other
first by a forked copy of this process (``_sandboxed``). ``reading`` opens it with h5py and turns
every HDF5, OS or type failure inside its block into a one-line ``Damaged`` error naming the file;
``file_digest`` hashes a report file under the same rules.

Every message names the stage to rerun; a reader that does not know the stage yet (pipeline.store
.loader reads it from the file) passes None and the message says "the stage that wrote it".
"""

from __future__ import annotations

import hashlib
import os
import time
from contextlib import contextmanager
from pathlib import Path

from pipeline.errors import LamicError, StageOrderError
from pipeline.store.lowlevel import Reader, check_size
from pipeline.store.userblock import as_written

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
READ_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError, AttributeError,
               OverflowError, MemoryError, UnicodeError, RecursionError, EOFError)

_KINDS = (("S_ISDIR", "a directory"), ("S_ISFIFO", "a FIFO"), ("S_ISSOCK", "a socket"),
          ("S_ISCHR", "a character device"), ("S_ISBLK", "a block device"), ("S_ISLNK", "a symbolic link"))


def file_kind(mode: int) -> str:
    """What a file of mode ``mode`` (``st_mode``) is, for a message: "a directory", "a FIFO"..."""
    import stat

    for test, name in _KINDS:
        if getattr(stat, test)(mode):
            return name
    return "not a regular file"


def one_line(err: BaseException) -> str:
    """An exception's text on one line of at most 200 characters, for a message."""
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def damaged(path: Path, stage: str | None, detail: str) -> Damaged:
    """The one error of a damaged file of stage ``stage``: it names the file and says what to do."""
    return Damaged(path, f"damaged ({detail}); {_rerun(stage)}")


def missing(path: Path, stage: str | None) -> StageOrderError:
    """The one error of a file of stage ``stage`` that is not there."""
    return StageOrderError(f"{path}: missing; run stage {stage} first" if stage is not None else f"{path}: missing")


def _rerun(stage: str | None) -> str:
    # None: a reader that has yet to learn the stage from the file itself (pipeline.store.loader)
    return f"rerun stage {stage}" if stage is not None else "rerun the stage that wrote it"


def _identity(info: os.stat_result) -> tuple:
    return (info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns)


def check_file(path: Path, stage: str | None, known: tuple | None = None) -> tuple:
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
        raise missing(path, stage) from None
    except OSError as err:
        try:
            mode = os.stat(path).st_mode
        except OSError:
            mode = stat.S_IFREG
        what = f"{file_kind(mode)}, not a file" if not stat.S_ISREG(mode) else f"cannot be read: {err.strerror or err}"
        raise damaged(path, stage, what) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise damaged(path, stage, f"{file_kind(info.st_mode)}, not a file")
        try:
            trusted = as_written(fd, info.st_size)
        except OSError as err:
            raise damaged(path, stage, f"cannot be read: {err.strerror or err}") from None
    finally:
        os.close(fd)
    if not trusted:
        problem = _sandboxed(path)
        if problem:
            raise damaged(path, stage, problem)
    return _identity(info)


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
        reader = Reader(f)
        reader.attrs()
        reader.datasets()

        def visit(name, obj):
            dict(obj.attrs)
            if isinstance(obj, h5py.Dataset):
                check_size(obj.id, obj.shape, obj.dtype, f.id.get_filesize())
                obj[()]

        f.visititems(visit)


@contextmanager
def reading(path: Path, stage: str | None, known: tuple | None = None):
    """Open an artifact with h5py for reading: the one place where a file's damage becomes an error.

    The file must be a readable regular file that HDF5 can parse (``check_file``: before HDF5 opens
    it, so that a FIFO never blocks and damaged bytes never crash lamic), open as HDF5 (else "not
    a readable HDF5 file"), and every HDF5, OS or type failure of what is read inside the block is
    raised as a Damaged error naming the file. A LamicError raised inside (a refusal: a dataset
    missing, a shape) passes unchanged. ``known``: see ``check_file``.
    """
    import h5py

    path = Path(path)
    check_file(path, stage, known)
    try:
        # No HDF5 file lock: lamic never writes into a published file (it replaces it whole), and
        # the lock fails on network file systems without lock support (SCALING.md).
        f = h5py.File(path, "r", locking=False)
    except READ_ERRORS:
        raise Damaged(path, f"not a readable HDF5 file (truncated?); {_rerun(stage)}") from None
    try:
        try:
            yield f
        finally:
            f.close()
    except LamicError:
        raise
    except READ_ERRORS as err:
        raise damaged(path, stage, one_line(err)) from None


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
            raise damaged(path, stage, f"{file_kind(info.st_mode)}, not a file")
        digest = hashlib.sha256()
        while chunk := os.read(fd, 1 << 20):
            digest.update(chunk)
        return digest.hexdigest()
    except OSError as err:
        raise damaged(path, stage, f"cannot be read: {err.strerror or err}") from None
    finally:
        os.close(fd)
