"""Import a user's own measurements from CSV, NPY, NPZ or HDF5 (`lipfit sample --from`).

Nothing in an input file is executed: NPY/NPZ are read with ``allow_pickle=False`` and HDF5
datasets are read as plain numbers.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lipfit.errors import LipfitError, UsageError
from lipfit.files.hdf5 import get_array, open_input


@dataclass(frozen=True)
class Table:
    """A numeric table with column names."""

    columns: tuple[str, ...]
    values: np.ndarray


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def read_csv(path: Path) -> Table:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if not rows:
        raise LipfitError(f"'{path}': the CSV file is empty")
    header = rows[0]
    if all(_is_number(c) for c in header):
        names = tuple(f"c{k}" for k in range(len(header)))
        body, first_line = rows, 1
    else:
        names = tuple(c.strip() for c in header)
        body, first_line = rows[1:], 2
    if not body:
        raise LipfitError(f"'{path}': the CSV file has a header but no data rows")
    out = np.empty((len(body), len(names)))
    for r, row in enumerate(body):
        if len(row) != len(names):
            raise LipfitError(
                f"'{path}': line {r + first_line} has {len(row)} fields, expected {len(names)}"
            )
        for c, cell in enumerate(row):
            try:
                out[r, c] = float(cell)
            except ValueError:
                raise LipfitError(
                    f"'{path}': line {r + first_line}, column '{names[c]}': '{cell}' is not a number"
                ) from None
    return Table(names, out)


def _matrix(arr: np.ndarray, path: Path) -> Table:
    if arr.dtype.kind not in "fiu":
        raise LipfitError(f"'{path}': expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise LipfitError(f"'{path}': expected a 2-D array (rows = points), got shape {arr.shape}")
    return Table(tuple(f"c{k}" for k in range(arr.shape[1])), arr.astype(np.float64))


def read_table(path: str) -> Table | tuple[np.ndarray, np.ndarray]:
    """A table of columns, or directly (x, y) when the file names them (npz/h5 with 'x', 'y')."""
    p = Path(path)
    if not p.is_file():
        raise LipfitError(f"'{path}': no such file")
    suffix = p.suffix.lower()
    try:
        if suffix == ".csv":
            return read_csv(p)
        if suffix == ".npy":
            return _matrix(np.load(p, allow_pickle=False), p)
        if suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                if "x" in z and "y" in z:
                    return np.asarray(z["x"]), np.asarray(z["y"])
                if len(z.files) == 1:
                    return _matrix(z[z.files[0]], p)
                raise LipfitError(f"'{path}': an .npz file needs arrays 'x' and 'y' or a single array")
        if suffix in (".h5", ".hdf5"):
            import h5py

            with open_input(str(p)) as inp:
                f = inp.file
                if "x" in f and "y" in f:
                    return get_array(f, "x", str(p)), get_array(f, "y", str(p))
                keys = [k for k in f if isinstance(f[k], h5py.Dataset)]
                if len(keys) == 1:
                    return _matrix(get_array(f, keys[0], str(p)), p)
                raise LipfitError(f"'{path}': an HDF5 file needs datasets 'x' and 'y' or a single 2-D dataset")
    except (ValueError, OSError, EOFError) as exc:
        raise LipfitError(f"'{path}': cannot read ({str(exc).splitlines()[0] if str(exc) else exc})") from exc
    raise UsageError(f"'{path}': unknown file type '{suffix}'; valid types: .csv, .npy, .npz, .h5")


def select_columns(spec: str, columns: tuple[str, ...], option: str) -> list[int]:
    picked = []
    for token in (t.strip() for t in spec.split(",")):
        if token in columns:
            picked.append(columns.index(token))
        elif token.lstrip("-").isdigit() and -len(columns) <= int(token) < len(columns):
            picked.append(int(token) % len(columns))
        else:
            raise UsageError(f"{option}: no column '{token}'; columns are: " + ", ".join(columns))
    if len(set(picked)) != len(picked):
        raise UsageError(f"{option}: a column is named twice")
    return picked


@dataclass(frozen=True)
class Imported:
    x: np.ndarray
    y: np.ndarray
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    note: str


def import_measurements(path: str, inputs: str | None, outputs: str | None) -> Imported:
    """Split a file into inputs and outputs by column names or indices.

    Defaults: with neither option, the last column is the output; with one, the other takes the
    remaining columns.
    """
    table = read_table(path)
    if isinstance(table, tuple):
        x, y = table
        x = x[:, None] if x.ndim == 1 else x
        y = y[:, None] if y.ndim == 1 else y
        return Imported(x, y, (), (), "arrays 'x' and 'y'")
    cols = table.columns
    if len(cols) < 2:
        raise LipfitError(f"'{path}': needs at least two columns (inputs and outputs), has {len(cols)}")
    out_idx = select_columns(outputs, cols, "--outputs") if outputs else None
    in_idx = select_columns(inputs, cols, "--inputs") if inputs else None
    if out_idx is None and in_idx is None:
        out_idx = [len(cols) - 1]
    if out_idx is None:
        out_idx = [k for k in range(len(cols)) if k not in in_idx]
    if in_idx is None:
        in_idx = [k for k in range(len(cols)) if k not in out_idx]
    if not in_idx or not out_idx:
        raise UsageError("--inputs and --outputs must each name at least one column")
    if set(in_idx) & set(out_idx):
        raise UsageError("a column cannot be both an input and an output")
    names_in = tuple(cols[k] for k in in_idx)
    names_out = tuple(cols[k] for k in out_idx)
    note = f"inputs {', '.join(names_in)}; outputs {', '.join(names_out)}"
    return Imported(table.values[:, in_idx], table.values[:, out_idx], names_in, names_out, note)
