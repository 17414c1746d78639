"""HDF5 artifacts: one file per stage output, published atomically, with provenance.

Layout of ``runs/<run>/<stage>.h5``:

* root attributes: ``schema``, ``stage``, ``config`` (the validated sections as canonical JSON),
  ``config_sha256``, ``inputs`` (JSON: input file name -> content hash), ``seed``,
  ``lamic_version``, ``created_utc``, ``files`` (JSON: report file -> sha256, for stages that also
  write files outside the run folder), ``content_sha256``, and ``complete`` written last;
* datasets under slash-separated names, each with a ``units`` attribute.

The content hash covers the datasets (name, dtype, shape, bytes, units) and the attributes that
describe what was computed. It leaves out ``created_utc``, ``lamic_version`` and ``seed``: two
identical computations have the same content hash, though their files differ byte-wise, and a
stage that draws no random numbers gives the same content whatever the seed.

numpy and h5py are imported by the functions that use them, not with this module: the CLI imports
it for every command, and `lamic --help` needs neither (issue 13, a fast start).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import pipeline
from pipeline.errors import LamicError, StageOrderError

if TYPE_CHECKING:
    import numpy as np

SCHEMA = 1
TMP_MARK = ".tmp-"
# Provenance, not content: a rerun with another seed that draws nothing yields the same content.
_NOT_CONTENT = {"created_utc", "lamic_version", "seed", "complete", "content_sha256"}
# Test hook: when set to a path, a writer creates that file half-way through writing its temp file
# and then waits, so tests can interrupt a stage at a known point. Unset in normal use.
HOLD_ENV = "LAMIC_TEST_HOLD_WRITE"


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
) -> str:
    """Write an artifact atomically and return its content hash.

    The file is written as ``<name>.tmp-<pid>`` in the same folder, flushed, closed and moved onto
    its final name with ``os.replace``; ``complete`` is the last attribute written. An interrupted
    write leaves at most the temp file, which no reader accepts and the next locked run removes.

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
        Report file path -> sha256 of its bytes, for files the stage wrote beside the artifact.
    """
    import h5py
    import numpy as np

    for key, value in (attrs or {}).items():
        if not isinstance(value, (str, bool, int, float, np.integer, np.floating, np.bool_)):
            raise TypeError(f"{stage}: attribute {key!r} is a {type(value).__name__}; store str, bool, int or float")
    for name, item in datasets.items():
        values = np.asarray(item.values)
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            raise LamicError(f"{stage}: refusing to write {path.name}: dataset {name} is not finite")
    config_text = canonical_json(config)
    root = {
        "schema": SCHEMA,
        "stage": stage,
        "config": config_text,
        "config_sha256": sha256_text(config_text),
        "inputs": canonical_json(inputs),
        "seed": int(seed),
        "files": canonical_json(files or {}),
        **(attrs or {}),
    }
    arrays = {name: (np.asarray(d.values), d.units) for name, d in datasets.items()}
    content = _content_hash(root, arrays)
    tmp = path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with h5py.File(tmp, "w") as f:
            for key, value in root.items():
                f.attrs[key] = value
            f.attrs["lamic_version"] = pipeline.__version__
            f.attrs["created_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            for i, (name, (values, units)) in enumerate(sorted(arrays.items())):
                dset = f.create_dataset(name, data=values)
                dset.attrs["units"] = units
                if i == 0:
                    _hold_for_tests()
            f.attrs["content_sha256"] = content
            f.flush()
            f.attrs["complete"] = True
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return content


def write_file_atomic(path: Path, data: bytes) -> str:
    """Write bytes to ``path`` through a temp file and ``os.replace``; return their sha256."""
    tmp, digest = stage_file(path, data)
    publish_file(tmp, path)
    return digest


def stage_file(path: Path, data: bytes) -> tuple[Path, str]:
    """Write bytes to a temp file beside ``path`` (not yet visible under its name); return the temp
    file and the bytes' sha256. ``publish_file`` moves it into place; a locked run removes strays."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp, sha256_bytes(data)


def publish_file(tmp: Path, path: Path) -> None:
    """Move a file written by ``stage_file`` onto its final name, atomically."""
    os.replace(tmp, path)


def _hold_for_tests() -> None:
    marker = os.environ.get(HOLD_ENV)
    if marker:
        Path(marker).touch()
        time.sleep(60)


class Artifact:
    """A validated, complete artifact opened for reading; datasets are read on request.

    Raises StageOrderError on construction if the file is missing, unreadable, incomplete, of
    another schema or of another stage.
    """

    def __init__(self, path: Path, stage: str):
        import h5py

        self.path = Path(path)
        self.stage = stage
        if not self.path.exists():
            raise StageOrderError(f"{self.path}: missing; run stage {stage} first")
        try:
            with h5py.File(self.path, "r") as f:
                attrs = _Reader(f).attrs()
        except OSError:
            raise StageOrderError(f"{self.path}: not a readable HDF5 file (truncated?); rerun stage {stage}") from None
        if not attrs.get("complete", False):
            raise StageOrderError(f"{self.path}: incomplete (the writer was interrupted); rerun stage {stage}")
        if attrs.get("schema") != SCHEMA:
            raise StageOrderError(
                f"{self.path}: schema {attrs.get('schema')!r}, this lamic reads schema {SCHEMA}; rerun stage {stage}"
            )
        if attrs.get("stage") != stage:
            raise StageOrderError(f"{self.path}: written by stage {attrs.get('stage')!r}, expected {stage!r}")
        self.attrs = attrs

    @property
    def config(self) -> dict:
        return json.loads(self.attrs["config"])

    @property
    def inputs(self) -> dict[str, str]:
        return json.loads(self.attrs["inputs"])

    @property
    def files(self) -> dict[str, str]:
        return json.loads(self.attrs.get("files", "{}"))

    def content_hash(self) -> str:
        """Recompute the content hash from the file's datasets and attributes."""
        import h5py

        with h5py.File(self.path, "r") as f:
            arrays = _Reader(f).datasets()
        return _content_hash(self.attrs, arrays)

    def dataset_names(self) -> list[str]:
        """Every dataset's slash-separated name, sorted."""
        import h5py

        names: list[str] = []
        with h5py.File(self.path, "r") as f:
            f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        return sorted(names)

    def units(self, name: str) -> str:
        """The unit attribute of dataset ``name``."""
        import h5py

        with h5py.File(self.path, "r") as f:
            if name not in f:
                raise LamicError(f"{self.path}: dataset {name!r} is missing; rerun stage {self.stage}")
            return str(_plain(f[name].attrs.get("units", "")))

    def array(self, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
        """Read dataset ``name`` and check its shape; None in ``shape`` matches any length."""
        import h5py
        import numpy as np

        try:
            with h5py.File(self.path, "r") as f:
                if name not in f or not isinstance(f[name], h5py.Dataset):
                    raise LamicError(f"{self.path}: dataset {name!r} is missing; rerun stage {self.stage}")
                values = f[name][()]
        except OSError as err:
            raise LamicError(f"{self.path}: cannot read dataset {name!r}: {err}") from None
        values = np.asarray(values)
        ok = values.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, values.shape))
        if not ok:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise LamicError(f"{self.path}: dataset {name!r} has shape {values.shape}, expected {want}")
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            raise LamicError(f"{self.path}: dataset {name!r} holds non-finite values")
        return values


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
            attrs[key] = _plain(f.attrs[key]) if value is _SLOW else value
        return attrs

    def datasets(self) -> dict[str, tuple[np.ndarray, str]]:
        """What ``f.visititems`` collecting ``(obj[()], _plain(obj.attrs.get("units", "")))`` for
        every h5py.Dataset ``obj`` gives, by name."""
        h5py, h5a, h5d, h5o, h5s, h5t = self.h5py, self.h5a, self.h5d, self.h5o, self.h5s, self.h5t
        fid, empty, zeros, numeric = self.f.id, self.np.empty, self.np.zeros, (h5t.TypeIntegerID, h5t.TypeFloatID)
        arrays: dict[str, tuple[np.ndarray, str]] = {}

        def visit(name: bytes, info):
            if info.type != h5o.TYPE_DATASET:
                return None
            dset = h5d.open(fid, name)
            space, kind = dset.get_space(), dset.get_type()
            extent = space.get_simple_extent_type()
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
    import h5py

    merged: dict = {}
    for path in sorted(Path(folder).glob("*.h5")):
        try:
            with h5py.File(path, "r") as f:
                if f.attrs.get("complete", False):
                    merged.update(json.loads(_plain(f.attrs["config"])))
        except (OSError, KeyError, ValueError, TypeError):
            continue  # a damaged artifact says nothing about parameters
    return merged
