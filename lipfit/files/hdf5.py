"""HDF5 files: the schema, atomic writes, stdin/stdout streams, and strict reading.

Every file has root attrs ``format`` (``lipfit.dataset``, ``lipfit.model``,
``lipfit.trajectories``) and ``format_version`` ("MAJOR.MINOR"; a reader accepts its own major
version only) and a ``/provenance`` group.  Nested metadata is stored as JSON text and read back
with :func:`json.loads` only: reading a file never executes anything in it.  The full schema is in
``docs/file-format.md``.
"""

from __future__ import annotations

import io
import json
import math
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from lipfit.errors import LipfitError, UsageError
from lipfit.files.atomic import atomic_path, check_target
from lipfit.files.checksum import Checksum, seal, verify
from lipfit.files.guarded import hdf5_writer, write_error
from lipfit.files.provenance import sha256_bytes, sha256_file

FORMAT_VERSION = "1.1"  # 1.1: every file carries a checksum table (lipfit.files.checksum)
DATASET = "lipfit.dataset"
MODEL = "lipfit.model"
TRAJECTORIES = "lipfit.trajectories"
PREDICTIONS = "lipfit.predictions"
POINTS = "lipfit.points"
KNOWN_FORMATS = (DATASET, MODEL, TRAJECTORIES, PREDICTIONS, POINTS)
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_COMPRESS_ABOVE = 200_000  # elements; gzip makes small arrays bigger


# --- small attribute helpers ------------------------------------------------------------------
def set_json(obj: h5py.HLObject, key: str, value: Any) -> None:
    obj.attrs[key] = json.dumps(value, sort_keys=True)


def json_safe(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones and non-finite floats as None (strict JSON)."""
    if isinstance(obj, Mapping):  # a dict, or a typed result (lipfit.document.Document)
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def get_json(obj: h5py.HLObject, key: str, where: str, default: Any = ...) -> Any:
    if key not in obj.attrs:
        if default is not ...:
            return default
        raise LipfitError(f"{where}: missing attribute '{key}'")
    raw = obj.attrs[key]
    try:
        return json.loads(raw if isinstance(raw, str) else bytes(raw).decode())
    except (ValueError, TypeError, UnicodeDecodeError) as exc:
        raise LipfitError(f"{where}: attribute '{key}' is not valid JSON") from exc


def get_attr(obj: h5py.HLObject, key: str, kind: type, where: str, default: Any = ...) -> Any:
    """Read a scalar attribute and check its type (str, float, int or bool)."""
    if key not in obj.attrs:
        if default is not ...:
            return default
        raise LipfitError(f"{where}: missing attribute '{key}'")
    raw = obj.attrs[key]
    try:
        if kind is str:
            if isinstance(raw, bytes):
                return raw.decode()
            if isinstance(raw, str):
                return raw
            raise TypeError
        if np.ndim(raw) != 0:
            raise TypeError
        if kind is bool:
            return bool(raw)
        if kind is int:
            if not float(raw).is_integer():
                raise TypeError
            return int(raw)
        return float(raw)
    except (TypeError, ValueError, UnicodeDecodeError) as exc:
        raise LipfitError(f"{where}: attribute '{key}' should be a {kind.__name__}") from exc


def get_names(obj: h5py.HLObject, key: str, where: str, count: int) -> tuple[str, ...]:
    raw = obj.attrs.get(key)
    try:
        names = tuple(v.decode() if isinstance(v, bytes) else str(v) for v in np.atleast_1d(raw))
    except Exception as exc:
        raise LipfitError(f"{where}: attribute '{key}' should be a list of names") from exc
    if raw is None or len(names) != count:
        raise LipfitError(f"{where}: attribute '{key}' should hold {count} names")
    return names


def get_array(obj: h5py.Group, key: str, where: str, ndim: int | None = None) -> np.ndarray:
    item = obj.get(key)
    if not isinstance(item, h5py.Dataset):
        raise LipfitError(f"{where}: missing dataset '{key}'")
    try:
        arr = np.asarray(item[()])
    except Exception as exc:
        raise LipfitError(f"{where}: dataset '{key}' cannot be read ({exc})") from exc
    if arr.dtype.kind not in "fiub":
        raise LipfitError(f"{where}: dataset '{key}' is not numeric")
    if ndim is not None and arr.ndim != ndim:
        raise LipfitError(f"{where}: dataset '{key}' should have {ndim} dimensions, has {arr.ndim}")
    return arr


def put_array(group: h5py.Group, key: str, arr: np.ndarray) -> None:
    arr = np.asarray(arr)
    if arr.size > _COMPRESS_ABOVE and arr.ndim >= 1:
        group.create_dataset(key, data=arr, chunks=True, compression="gzip", compression_opts=4,
                             shuffle=True)
    else:
        group.create_dataset(key, data=arr)


def label_dimensions(f: h5py.File, coords: dict[str, Any], arrays: dict[str, tuple[str, ...]]) -> None:
    """Name the axes of ``arrays`` (path -> one dimension name per axis) with netCDF-4 dimension
    scales, so that ``xarray.open_dataset(path, engine="h5netcdf")`` opens the file with named
    dimensions.  ``coords`` gives each dimension's values (numbers, or names as strings); each
    becomes a root dataset of that name.  lipfit's own readers ignore these datasets."""
    for name, values in coords.items():
        if name not in f:
            text = not isinstance(values, np.ndarray) and any(isinstance(v, str) for v in values)
            if text:
                f.create_dataset(name, data=list(values), dtype=h5py.string_dtype())
            else:
                f.create_dataset(name, data=np.asarray(values))
            f[name].make_scale(name)
    for path, dims in arrays.items():
        ds = f[path]
        if len(dims) != ds.ndim:
            raise ValueError(f"{path}: {len(dims)} dimension names for {ds.ndim} axes")
        for axis, dim in enumerate(dims):
            ds.dims[axis].attach_scale(f[dim])


# --- format tag --------------------------------------------------------------------------------
def tag(f: h5py.File, fmt: str) -> None:
    f.attrs["format"] = fmt
    f.attrs["format_version"] = FORMAT_VERSION


def check_format(f: h5py.File, expected: str | tuple[str, ...], where: str) -> str:
    allowed = (expected,) if isinstance(expected, str) else expected
    fmt = get_attr(f, "format", str, where, default=None)
    if fmt is None:
        raise LipfitError(f"{where}: not a lipfit file (no 'format' attribute)")
    if fmt not in KNOWN_FORMATS:
        raise LipfitError(f"{where}: unknown format '{fmt}'; lipfit reads " + ", ".join(KNOWN_FORMATS))
    ver = get_attr(f, "format_version", str, where, default="")
    if ver.split(".")[0] != FORMAT_VERSION.split(".")[0]:
        raise LipfitError(
            f"{where}: unsupported format_version '{ver}' of {fmt}; this lipfit reads {FORMAT_VERSION[0]}.x"
        )
    if fmt not in allowed:
        raise LipfitError(f"{where}: is a {fmt} file, expected " + " or ".join(allowed))
    return fmt


# --- reading -----------------------------------------------------------------------------------
@dataclass
class InputFile:
    """An open, read-only HDF5 input, the SHA-256 of its bytes, and what its checksum table
    (every item verified on opening) covers."""

    name: str
    sha256: str
    file: h5py.File
    checksum: Checksum = field(default_factory=lambda: Checksum(present=False))
    _buffer: io.BytesIO | None = field(default=None, repr=False)


def _read_stdin() -> bytes:
    if sys.stdin is None or sys.stdin.isatty():
        raise UsageError("no input file given and stdin is a terminal; pass FILE or pipe one in")
    data = sys.stdin.buffer.read()
    if not data:
        raise LipfitError("no input on stdin (empty stream); pass FILE or pipe one in")
    return data


@contextmanager
def open_input(path: str | None) -> Iterator[InputFile]:
    """Open ``path`` (or stdin for None / '-') read-only, with a clear error for non-HDF5,
    truncated or unreadable files, and verify every item against the file's checksum table
    (:func:`lipfit.files.checksum.verify`: a damaged item is refused before anything reads it)."""
    if path is None or path == "-":
        data = _read_stdin()
        if not data.startswith(_HDF5_SIGNATURE):
            raise LipfitError("stdin: not an HDF5 file")
        buf = io.BytesIO(data)
        name, digest = "-", sha256_bytes(data)
        opener: Any = buf
    else:
        p = Path(path)
        if not p.exists():
            raise LipfitError(f"'{path}': no such file")
        if not p.is_file():
            raise LipfitError(f"'{path}': not a regular file")
        try:
            with open(p, "rb") as fh:
                head = fh.read(8)
        except OSError as exc:
            raise LipfitError(f"'{path}': cannot read ({exc.strerror})") from exc
        if head != _HDF5_SIGNATURE:
            raise LipfitError(f"'{path}': not an HDF5 file")
        buf, name, digest, opener = None, str(path), sha256_file(str(p)), str(p)
    try:
        f = h5py.File(opener, "r", locking=False)
    except Exception as exc:
        raise LipfitError(f"'{name}': truncated or corrupt HDF5 file ({str(exc).splitlines()[0]})") from exc
    try:
        yield InputFile(name, digest, f, verify(f, f"'{name}'"), buf)
    except (KeyError, OSError, RuntimeError, TypeError, ValueError) as exc:
        # h5py raises these for damaged or retyped objects inside an otherwise valid file
        raise LipfitError(f"'{name}': corrupt or malformed file ({str(exc).splitlines()[0]})") from exc
    finally:
        f.close()


# --- writing -----------------------------------------------------------------------------------
def check_output(target: str | None) -> None:
    """Fail early (before any work) when HDF5 would go to a terminal, or when the path cannot be
    written (:func:`lipfit.files.atomic.check_target`)."""
    if target is None or target == "-":
        if sys.stdout.isatty():
            raise UsageError("refusing to write HDF5 to a terminal; use -o PATH or a pipe")
        return
    check_target(target)


def write_output(target: str | None, build: Callable[[h5py.File], None]) -> str:
    """Write an HDF5 file built by ``build`` to ``target`` atomically, or to stdout for None/'-'.

    A path is written to a temporary file in the same directory, fsync'ed and renamed over the
    target, so readers see either the old complete file or the new complete file, never a part.
    The file is sealed with its checksum table last.  A write the system refuses (no space, a
    size limit, permissions) is one :class:`LipfitError` naming ``target``, raised after the
    HDF5 file is closed and its temporary file removed (:mod:`lipfit.files.guarded`).
    """

    def build_sealed(f: h5py.File) -> None:
        build(f)
        seal(f)

    if target is None or target == "-":
        check_output(target)
        buf = io.BytesIO()
        with h5py.File(buf, "w", track_order=True) as f:
            build_sealed(f)
        try:
            sys.stdout.buffer.write(buf.getbuffer())
            sys.stdout.buffer.flush()
        except OSError as exc:
            raise write_error(None, exc) from exc
        return "-"
    with atomic_path(target) as tmp, hdf5_writer(tmp, target, track_order=True) as f:
        build_sealed(f)
    return str(target)


# --- provenance --------------------------------------------------------------------------------
def write_provenance(parent: h5py.Group, prov: dict[str, Any]) -> None:
    g = parent.create_group("provenance")
    for key, value in prov.items():
        set_json(g, key, value)


def read_provenance(parent: h5py.Group) -> dict[str, Any]:
    g = parent.get("provenance")
    if not isinstance(g, h5py.Group):
        return {}
    return {k: get_json(g, k, "provenance") for k in g.attrs}
