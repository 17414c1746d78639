"""Reading an open artifact through h5py's low-level API, as h5py's high-level calls would.

`lamic status` checks the content hash of every artifact of a run and of its companion runs (36
files, 1200 datasets for icub_transport), and h5py's high-level objects cost some 70 us per
attribute and per dataset read: most of the command's time. ``Reader`` gives exactly what the
high-level calls in its docstrings give, in about half the time (tests/test_startup.py holds it
to it): it takes the low-level path for the values artifacts hold (scalar strings and numbers,
whole integer and float arrays) and leaves anything else to the high-level call itself.

Nothing here checks that a file is safe to parse: pipeline.store.integrity does, before any of
these runs on it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

_SLOW = object()  # "not a value the fast path reads": use the high-level call


def check_size(dset, shape, dtype, filesize: int) -> None:
    """Refuse a contiguous dataset whose dataspace claims more bytes than the whole file holds
    (damaged dimensions): reading it would allocate that much before HDF5 found out."""
    from h5py import h5d

    count = 1
    for n in shape or ():
        count *= int(n)
    if count * dtype.itemsize > filesize and dset.get_create_plist().get_layout() == h5d.CONTIGUOUS:
        raise OSError(f"a dataset claims {count * dtype.itemsize} bytes, more than the file's {filesize}")


def plain(value):
    """An attribute's value as Python has it: bytes decoded, a numpy scalar as its item."""
    if isinstance(value, bytes):
        return value.decode()
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    return value


def _name(raw: bytes):
    """An HDF5 name as h5py's high-level objects decode it (h5py._hl.base.CommonStateObject._d)."""
    try:
        return raw.decode("utf8")
    except UnicodeDecodeError:
        return raw


class Reader:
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
        """``plain(obj.attrs[name])`` for a scalar string or number attribute of the low-level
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
        """``{k: plain(v) for k, v in f.attrs.items()}``, in the same order."""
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
                value = plain(f.attrs[key])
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
        """What ``f.visititems`` collecting ``(obj[()], plain(obj.attrs.get("units", "")))`` for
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
                check_size(dset, space.shape, self.dtype(kind), filesize)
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
                    units = plain(h5py.Dataset(dset).attrs["units"])
            arrays[_name(name)] = (values, units)
            return None

        h5o.visit(fid, visit, info=True)
        return arrays

