"""Reading a file the user named (a config, a metrics or baseline file) without trusting it.

The file is opened without blocking and checked before a byte is read, so that a FIFO, a device
or a directory is refused at once instead of hanging or reading without end, and a file larger
than its bound is refused before it is read, also if it grows while being read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from pipeline.errors import LamicError


def read_bounded(path: Path, limit: int, *, refusal: str, missing: str) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Every refusal is a LamicError "<path>: <refusal>: <reason>", except a missing file:
    "<path>: <missing>".
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise LamicError(f"{path}: {missing}") from None
    except IsADirectoryError:
        raise LamicError(f"{path}: {refusal}: it is a directory") from None
    except (OSError, ValueError) as err:  # ValueError: a NUL in the name
        raise LamicError(f"{path}: {refusal}: {getattr(err, 'strerror', None) or err}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise LamicError(f"{path}: {refusal}: it is a directory")
        if not stat.S_ISREG(info.st_mode):
            raise LamicError(f"{path}: {refusal}: not a regular file (a FIFO, socket or device)")
        if info.st_size > limit:
            raise LamicError(f"{path}: {refusal}: {info.st_size:,} bytes; at most {limit:,} allowed")
        chunks, size = [], 0
        while size <= limit:  # a file that grew since fstat stops one byte past the bound
            chunk = os.read(fd, limit + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as err:
        raise LamicError(f"{path}: {refusal}: {err.strerror or type(err).__name__}") from None
    finally:
        os.close(fd)
    if size > limit:
        raise LamicError(f"{path}: {refusal}: more than {limit:,} bytes; at most {limit:,} allowed")
    return b"".join(chunks)
