"""An artifact opened for reading: its root attributes validated, its datasets read on request.

``Artifact(path, stage)`` refuses, with one line naming the file, an artifact that is missing,
incomplete, of another schema or of another stage, or whose root attributes are not of their
types; every read goes through pipeline.store.integrity.reading, so a damaged dataset is a
Damaged error too, and an array is checked for its shape and size before it is allocated.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.errors import LamicError, StageOrderError
from pipeline.store.hashing import SCHEMA, content_hash
from pipeline.store.integrity import check_file, damaged, missing, one_line, reading
from pipeline.store.lowlevel import Reader, check_size, plain

if TYPE_CHECKING:
    import numpy as np

# The largest dataset a read allocates, bytes: the largest stage working set config.py allows.
MAX_DATASET_BYTES = 4 * 2**30


def _scalar(value) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


def shown(value) -> str:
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
        raise damaged(path, stage, f"attribute {key!r} is not JSON: {one_line(err)}") from None
    if not isinstance(data, dict) or (values is not None and not all(isinstance(v, values) for v in data.values())):
        raise damaged(path, stage, f"attribute {key!r} is not a JSON object of the kind an artifact records")
    return data


class Artifact:
    """A validated, complete artifact opened for reading; datasets are read on request.

    Raises StageOrderError on construction if the file is missing, unreadable, incomplete, of
    another schema or of another stage, and Damaged (a StageOrderError) if it is not a regular
    file, not HDF5, or its root attributes cannot be read or are not of their types. Every later
    read goes through ``reading``: a damaged dataset is a Damaged error too, never a traceback.
    ``known``: the file's identity as ``check_file`` gave it just before (pipeline.store.loader
    read the stage from it), so that it is not checked twice.
    """

    def __init__(self, path: Path, stage: str, known: tuple | None = None):
        self.path = Path(path)
        self.stage = stage
        if not self.path.exists() and not self.path.is_symlink():
            raise missing(self.path, stage)
        # (device, inode, size, times) as checked: a later read of the same file is not checked again
        self.identity = check_file(self.path, stage, known)
        with reading(self.path, stage, self.identity) as f:
            attrs = Reader(f).attrs()
            if not all(isinstance(key, str) for key in attrs):
                raise ValueError("an attribute name is not UTF-8")
        self.attrs = self._validated(attrs)

    def _validated(self, attrs: dict) -> dict:
        path, stage = self.path, self.stage
        complete = attrs.get("complete", False)
        if not isinstance(complete, bool):
            raise damaged(path, stage, f"attribute 'complete' is {shown(complete)}, not true or false")
        if not complete:
            raise StageOrderError(f"{path}: incomplete (the writer was interrupted); rerun stage {stage}")
        schema = attrs.get("schema")
        if not (type(schema) is int and schema == SCHEMA):
            if not _scalar(schema):
                raise damaged(path, stage, f"attribute 'schema' is {shown(schema)}")
            raise StageOrderError(f"{path}: schema {shown(schema)}, this lamic reads schema {SCHEMA}; rerun stage {stage}")
        written_by = attrs.get("stage")
        if not _scalar(written_by):
            raise damaged(path, stage, f"attribute 'stage' is {shown(written_by)}")
        if written_by != stage:
            raise StageOrderError(f"{path}: written by stage {shown(written_by)}, expected {stage!r}")
        for key, kind in _TYPES.items():
            if key not in attrs:
                if key in _OPTIONAL:
                    continue
                raise damaged(path, stage, f"attribute {key!r} is missing")
            value = attrs[key]
            if not isinstance(value, kind) or isinstance(value, bool):
                raise damaged(path, stage, f"attribute {key!r} is {shown(value)}, not a {kind.__name__}")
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
        with reading(self.path, self.stage, self.identity) as f:
            arrays = Reader(f).datasets()
            return content_hash(self.attrs, arrays)  # inside: a name or unit that is no text is damage

    def dataset_names(self) -> list[str]:
        """Every dataset's slash-separated name, sorted."""
        import h5py

        names: list[str] = []
        with reading(self.path, self.stage, self.identity) as f:
            f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
            return sorted(names)

    def units(self, name: str) -> str:
        """The unit attribute of dataset ``name``."""
        with reading(self.path, self.stage, self.identity) as f:
            if name not in f:
                raise LamicError(f"{self.path}: dataset {name!r} is missing; rerun stage {self.stage}")
            units = plain(f[name].attrs.get("units", ""))
            if not isinstance(units, str):
                raise damaged(self.path, self.stage, f"the units of dataset {name!r} are {shown(units)}")
            return units

    def array(self, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
        """Read dataset ``name`` and check its shape; None in ``shape`` matches any length."""
        import h5py
        import numpy as np

        with reading(self.path, self.stage, self.identity) as f:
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
            check_size(dset.id, dset.shape, dset.dtype, f.id.get_filesize())
            values = np.asarray(dset[()])
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            raise LamicError(f"{self.path}: dataset {name!r} holds non-finite values")
        return values

