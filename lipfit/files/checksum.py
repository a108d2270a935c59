"""Content checksums of lipfit's HDF5 files: every dataset and every attribute, verified on read.

A file written by lipfit 0.4 or later (``format_version`` 1.1) carries the root attribute
``checksums``: JSON ``{"algorithm": "sha256", "items": {item: hex digest}}`` with one entry per
dataset (``/x``, ``/provenance/...``) and one per attribute (``/@lipschitz_data``,
``/domain@lower``).  Each digest is the SHA-256 of a canonical encoding of the item's value (its
kind, shape and bytes, little-endian), so it covers what a reader gets, not how HDF5 laid it out.

:func:`verify` recomputes every digest and refuses a file in which any item differs, is missing
or was not covered: a damaged number cannot pass as a good one.  Files of format 1.0 (written
before checksums) carry none and are read as before; a 1.1 file without one is refused, so a
damaged attribute name cannot make a new file pass as an old one.

Two kinds of attribute are left out, neither read by lipfit: HDF5 dimension-scale bookkeeping
(object references: ``DIMENSION_LIST``, ``REFERENCE_LIST``) and the table itself.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

import h5py
import numpy as np

from lipfit.errors import LipfitError

ATTRIBUTE = "checksums"
ALGORITHM = "sha256"
FIRST_VERSION = (1, 1)
"""The first ``format_version`` whose files must carry a checksum table."""
_UNCOVERED = frozenset({ATTRIBUTE, "DIMENSION_LIST", "REFERENCE_LIST"})


def _text(value: Any) -> str:
    return value.decode("utf-8", "surrogateescape") if isinstance(value, bytes) else str(value)


def _encode(value: Any) -> bytes:
    """A canonical byte string for an attribute's or a dataset's value: equal values give equal
    bytes, and a change of kind, shape or any element changes them."""
    if isinstance(value, h5py.Empty):
        return b"empty|" + str(value.dtype).encode()
    arr = np.asarray(value)
    if arr.dtype.kind in "OSU":
        head, body = "text", json.dumps([_text(v) for v in arr.ravel().tolist()]).encode()
    else:
        little = arr.dtype.newbyteorder("<")
        head, body = little.str, np.ascontiguousarray(arr, dtype=little).tobytes()
    return f"{head}|{arr.shape}|".encode() + body


def _digest(value: Any) -> str:
    return hashlib.sha256(_encode(value)).hexdigest()


_SLAB_BYTES = 1 << 26  # 64 MiB: a numeric dataset is hashed a slab of rows at a time


def _dataset_digest(ds: h5py.Dataset) -> str:
    """:func:`_digest` of the dataset's value, read a slab of rows at a time for numeric arrays
    (their C-order bytes are the slabs' bytes in order), so memory stays bounded for files of
    any size (``predict`` streams them)."""
    if ds.dtype.kind in "OSU" or ds.ndim == 0 or ds.size * ds.dtype.itemsize <= _SLAB_BYTES:
        return _digest(ds[()])
    little = ds.dtype.newbyteorder("<")
    h = hashlib.sha256(f"{little.str}|{ds.shape}|".encode())
    rows = max(1, _SLAB_BYTES // max(1, (ds.size // ds.shape[0]) * ds.dtype.itemsize))
    for start in range(0, ds.shape[0], rows):
        h.update(np.ascontiguousarray(ds[start:start + rows], dtype=little).tobytes())
    return h.hexdigest()


def _items(f: h5py.File) -> dict[str, str]:
    """{item: digest} for every dataset and covered attribute of ``f``."""
    out: dict[str, str] = {}

    def attrs(obj: h5py.HLObject, path: str) -> None:
        for key in obj.attrs:
            if key not in _UNCOVERED:
                out[f"{path}@{key}"] = _digest(obj.attrs[key])

    def visit(name: str, obj: h5py.HLObject) -> None:
        path = "/" + name
        if isinstance(obj, h5py.Dataset):
            out[path] = _dataset_digest(obj)
        attrs(obj, path)

    attrs(f, "/")
    f.visititems(visit)
    return out


def seal(f: h5py.File) -> None:
    """Store the checksum table of everything now in ``f`` (call it last, after every write)."""
    f.attrs[ATTRIBUTE] = json.dumps({"algorithm": ALGORITHM, "items": _items(f)}, sort_keys=True)


@dataclass(frozen=True)
class Checksum:
    """What :func:`verify` found: whether the file carries a table, and how many items it covers
    (all of them verified)."""

    present: bool
    items: int = 0

    def to_json(self) -> dict[str, Any]:
        return {"present": self.present, "algorithm": ALGORITHM if self.present else None,
                "items_verified": self.items}


def _requires_table(f: h5py.File) -> bool:
    raw = f.attrs.get("format_version")
    try:
        major, minor = (int(p) for p in _text(raw).split(".")[:2])
    except (TypeError, ValueError):
        return False
    return (major, minor) >= FIRST_VERSION


def _table(f: h5py.File, where: str) -> dict[str, str]:
    try:
        doc = json.loads(_text(f.attrs[ATTRIBUTE]))
        items = doc["items"]
        if doc.get("algorithm") != ALGORITHM or not isinstance(items, dict):
            raise ValueError
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in items.items()):
            raise ValueError
    except (ValueError, TypeError, KeyError, UnicodeDecodeError):
        raise LipfitError(f"{where}: damaged file: its checksum table cannot be read") from None
    return items


def verify(f: h5py.File, where: str) -> Checksum:
    """Check every item of ``f`` against its checksum table; a file of format 1.0 without one is
    accepted (``present`` False).  Raises a one-line :class:`LipfitError` naming the file and the
    first damaged, missing or uncovered item."""
    if ATTRIBUTE not in f.attrs:
        if _requires_table(f):
            raise LipfitError(f"{where}: damaged file: format {_text(f.attrs['format_version'])} "
                              f"requires a checksum table and it has none")
        return Checksum(present=False)
    expected = _table(f, where)
    try:
        found = _items(f)
    except (OSError, KeyError, RuntimeError, TypeError, ValueError) as exc:  # h5py on damaged storage
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise LipfitError(f"{where}: damaged file: an item cannot be read ({reason})") from None
    for item in sorted(expected.keys() | found.keys()):
        if item not in found:
            raise LipfitError(f"{where}: damaged file: '{item}' is listed in its checksum table but missing")
        if item not in expected:
            raise LipfitError(f"{where}: damaged file: '{item}' is not covered by its checksum table")
        if expected[item] != found[item]:
            raise LipfitError(f"{where}: damaged file: '{item}' does not match its checksum")
    return Checksum(present=True, items=len(expected))
