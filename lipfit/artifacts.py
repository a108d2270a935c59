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
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .atomic import atomic_path
from .dataset import Dataset
from .domain import Box
from .errors import LipfitError, UsageError
from .provenance import sha256_bytes, sha256_file

FORMAT_VERSION = "1.0"
DATASET = "lipfit.dataset"
MODEL = "lipfit.model"
TRAJECTORIES = "lipfit.trajectories"
PREDICTIONS = "lipfit.predictions"
KNOWN_FORMATS = (DATASET, MODEL, TRAJECTORIES, PREDICTIONS)
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_COMPRESS_ABOVE = 200_000  # elements; gzip makes small arrays bigger


# --- small attribute helpers ------------------------------------------------------------------
def set_json(obj: h5py.HLObject, key: str, value: Any) -> None:
    obj.attrs[key] = json.dumps(value, sort_keys=True)


def json_safe(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones and non-finite floats as None (strict JSON)."""
    if isinstance(obj, dict):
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
    """An open, read-only HDF5 input and its checksum."""

    name: str
    sha256: str
    file: h5py.File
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
    truncated or unreadable files."""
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
        yield InputFile(name, digest, f, buf)
    except (KeyError, OSError, RuntimeError, TypeError, ValueError) as exc:
        # h5py raises these for damaged or retyped objects inside an otherwise valid file
        raise LipfitError(f"'{name}': corrupt or malformed file ({str(exc).splitlines()[0]})") from exc
    finally:
        f.close()


# --- writing -----------------------------------------------------------------------------------
def refuse_terminal(target: str | None) -> None:
    """Fail early (before any work) when HDF5 would go to a terminal."""
    if (target is None or target == "-") and sys.stdout.isatty():
        raise UsageError("refusing to write HDF5 to a terminal; use -o PATH or a pipe")


def write_output(target: str | None, build: Callable[[h5py.File], None]) -> str:
    """Write an HDF5 file built by ``build`` to ``target`` atomically, or to stdout for None/'-'.

    A path is written to a temporary file in the same directory, fsync'ed and renamed over the
    target, so readers see either the old complete file or the new complete file, never a part.
    """
    if target is None or target == "-":
        refuse_terminal(target)
        buf = io.BytesIO()
        with h5py.File(buf, "w", track_order=True) as f:
            build(f)
        sys.stdout.buffer.write(buf.getvalue())
        sys.stdout.buffer.flush()
        return "-"
    with atomic_path(target) as tmp:
        with h5py.File(tmp, "w", track_order=True, locking=False) as f:
            build(f)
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


# --- datasets ----------------------------------------------------------------------------------
def write_dataset_group(g: h5py.Group, ds: Dataset) -> None:
    """The dataset layout, at the root of a dataset file or in /dataset of a model file."""
    put_array(g, "x", ds.x)
    put_array(g, "y", ds.y)
    g.attrs["input_names"] = list(ds.input_names)
    g.attrs["output_names"] = list(ds.output_names)
    g.attrs["lipschitz_data"] = float(ds.lipschitz_data)
    g.attrs["lipschitz_data_upper"] = float(ds.lipschitz_data_upper)
    g.attrs["lipschitz_data_pair"] = np.asarray(ds.lipschitz_pair, dtype=np.int64)
    g.attrs["lipschitz_data_method"] = ds.lipschitz_method
    g.attrs["noise_bound"] = float(ds.noise_bound)
    g.attrs["noise_source"] = ds.noise_source
    g.attrs["generator"] = ds.generator or ""
    g.attrs["domain_source"] = ds.domain_source
    set_json(g, "design", ds.design)
    d = g.create_group("domain")
    d.attrs["names"] = list(ds.box.names)
    d.attrs["lower"] = np.asarray(ds.box.lower)
    d.attrs["upper"] = np.asarray(ds.box.upper)


NOISE_SOURCES = ("sampled", "given", "defaulted", "unrecorded")


def _noise_source(g: h5py.Group, where: str) -> str:
    """The recorded origin of the noise bound; files from before it was recorded: ``sampled``
    when a generator made them, else ``unrecorded``."""
    default = "sampled" if get_attr(g, "generator", str, where, default="") else "unrecorded"
    v = get_attr(g, "noise_source", str, where, default=default)
    if v not in NOISE_SOURCES:
        raise LipfitError(f"{where}: attribute 'noise_source' is '{v}'; valid: {', '.join(NOISE_SOURCES)}")
    return v


def read_dataset_group(g: h5py.Group, where: str) -> Dataset:
    x = get_array(g, "x", where, ndim=2).astype(np.float64)
    y = get_array(g, "y", where, ndim=2).astype(np.float64)
    if x.shape[0] != y.shape[0]:
        raise LipfitError(f"{where}: x has {x.shape[0]} rows but y has {y.shape[0]}")
    if x.shape[0] == 0 or x.shape[1] == 0 or y.shape[1] == 0:
        raise LipfitError(f"{where}: the dataset is empty")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise LipfitError(f"{where}: x or y contains NaN or inf")
    dom = g.get("domain")
    if not isinstance(dom, h5py.Group):
        raise LipfitError(f"{where}: missing group 'domain'")
    try:
        lower = np.asarray(dom.attrs["lower"], dtype=np.float64).ravel()
        upper = np.asarray(dom.attrs["upper"], dtype=np.float64).ravel()
    except (KeyError, TypeError, ValueError) as exc:
        raise LipfitError(f"{where}: domain bounds missing or not numeric") from exc
    if lower.size != x.shape[1] or upper.size != x.shape[1]:
        raise LipfitError(f"{where}: domain has {lower.size} bounds for {x.shape[1]} input columns")
    box = Box.from_arrays(lower, upper, get_names(dom, "names", where, x.shape[1]))
    outside = np.flatnonzero(~box.contains(x))
    if outside.size:
        raise LipfitError(f"{where}: {outside.size} point(s) lie outside the file's own domain, "
                          f"first at row {int(outside[0])}")
    pair = np.asarray(g.attrs.get("lipschitz_data_pair", [0, 0])).ravel()
    ld = get_attr(g, "lipschitz_data", float, where)
    if not ld >= 0:
        raise LipfitError(f"{where}: attribute 'lipschitz_data' must be a number >= 0, got {ld}")
    return Dataset(
        x=x,
        y=y,
        box=box,
        output_names=get_names(g, "output_names", where, y.shape[1]),
        noise_bound=get_attr(g, "noise_bound", float, where),
        generator=get_attr(g, "generator", str, where, default="") or None,
        domain_source=get_attr(g, "domain_source", str, where, default="given"),
        noise_source=_noise_source(g, where),
        lipschitz_data=ld,
        lipschitz_data_upper=get_attr(g, "lipschitz_data_upper", float, where, default=ld),
        lipschitz_pair=(int(pair[0]), int(pair[1])) if pair.size == 2 else (0, 0),
        lipschitz_method=get_attr(g, "lipschitz_data_method", str, where, default=""),
        design=_design(g, where),
        provenance=read_provenance(g),
    )


def _design(g: h5py.Group, where: str) -> dict[str, Any]:
    design = get_json(g, "design", where, default={})
    if not isinstance(design, dict):
        raise LipfitError(f"{where}: attribute 'design' should be a JSON object")
    return design


def write_dataset(target: str | None, ds: Dataset, prov: dict[str, Any]) -> str:
    def build(f: h5py.File) -> None:
        tag(f, DATASET)
        write_dataset_group(f, ds)
        write_provenance(f, prov)

    return write_output(target, build)


def read_dataset(path: str | None) -> tuple[Dataset, str]:
    """Read a dataset file, or the training dataset embedded in a model file.
    Returns the dataset and the input's sha256."""
    with open_input(path) as inp:
        fmt = check_format(inp.file, (DATASET, MODEL), inp.name)
        if fmt == DATASET:
            return read_dataset_group(inp.file, inp.name), inp.sha256
        g = inp.file.get("dataset")
        if not isinstance(g, h5py.Group):
            raise LipfitError(f"{inp.name}: model file has no 'dataset' group")
        return read_dataset_group(g, inp.name), inp.sha256
