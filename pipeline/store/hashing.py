"""What an artifact's content is: canonical JSON, sha256 of text and bytes, the content hash rule.

The content hash covers the datasets (name, dtype, shape, bytes, units) and the root attributes
that describe what was computed; ``_NOT_CONTENT`` lists those it leaves out. ``SCHEMA`` names the
rule and the attributes an artifact has: a reader refuses an artifact of another schema.
"""

from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

SCHEMA = 2  # 2: the content hash leaves out the run name (the stage cache), artifacts record their code
# Provenance, not content: a rerun with another seed that draws nothing yields the same content.
# Nor is the run's name: equal computations in two runs have equal content (the stage cache).
_NOT_CONTENT = {"created_utc", "lamic_version", "seed", "complete", "content_sha256", "run"}


def canonical_json(value) -> str:
    """JSON with sorted keys and no whitespace: equal data gives equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def content_hash(attrs: dict, datasets: dict[str, tuple[np.ndarray, str]]) -> str:
    """The content hash of an artifact of root attributes ``attrs`` and datasets ``datasets``
    (name -> (values, units)): what the writer records as ``content_sha256`` and a reader checks."""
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
