"""The seal of an artifact: a 512-byte user block naming the sha256 of every byte after it.

HDF5 skips the user block. The writer (pipeline.store.publish) fills it in last; a reader
(pipeline.store.integrity) that finds the digest matching knows the file holds the bytes lamic
wrote, and parses it without a sandbox.
"""

from __future__ import annotations

import hashlib
import os

# An artifact starts with a user block of this size (HDF5 ignores it) holding _MAGIC and the
# sha256 of the rest of the file: the bytes as lamic wrote them (see as_written).
USERBLOCK = 512
_MAGIC = b"lamic artifact; sha256 of the bytes after this block: "


def with_userblock(image: bytes, sealed: bool) -> bytes:
    """The file's bytes: the user block, which names the sha256 of the HDF5 bytes after it (when
    ``sealed``: a finished artifact), then those bytes. HDF5 leaves the user block alone, and a
    reader that finds the digest matching knows the file holds the bytes lamic wrote."""
    body = image[USERBLOCK:] if image[:USERBLOCK].strip(b"\0") == b"" and len(image) > USERBLOCK else image
    head = _MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" if sealed else b""
    return head.ljust(USERBLOCK, b"\0") + body


def as_written(fd: int, size: int) -> bool:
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
