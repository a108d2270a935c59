"""`predict` over query files of any size: points read, predicted and written in chunks.

Memory is bounded by the chunk (default 100,000 rows), not the file: ``.npy`` inputs are memory
mapped, ``.h5`` datasets read by slices, CSV parsed a block of lines at a time; outputs go to
stdout or to a temporary file renamed at the end (CSV appended, ``.npy`` written through a
memory map, ``.h5`` datasets filled by slices).  Chunks may run on a Dask cluster
(``scheduler``): each worker loads the model file once and predicts the chunks it is sent, a
bounded number in flight, written in order.  The rows and their values are those of the
in-memory :func:`lipfit.predict.stage.predict_with_bound`.
"""

from __future__ import annotations

import csv
import errno
import io
import os
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lipfit.data.importing import _is_number
from lipfit.errors import LipfitError, UsageError
from lipfit.files.atomic import atomic_path
from lipfit.files.checksum import seal, verify
from lipfit.files.guarded import hdf5_writer
from lipfit.files.hdf5 import PREDICTIONS, label_dimensions, tag, write_provenance
from lipfit.fitting.record import read_model
from lipfit.predict.stage import (
    FORMATS,
    PredictContext,
    Prediction,
    bars_at,
    check_points,
    evaluate_points,
    prepare_predictions,
    table_header,
    table_rows,
)
from lipfit.runtime.cluster import connect

CHUNK = 100_000


# --- reading -----------------------------------------------------------------------------------
@contextmanager
def point_chunks(path: str, n_in: int, names: tuple[str, ...], chunk: int = CHUNK,
                 expect: str | None = None) -> Iterator[tuple[int, Iterator[np.ndarray]]]:
    """(number of rows, an iterator over (<= chunk, n_in) blocks of the points), checked as
    the in-memory reader checks them (:func:`lipfit.predict.stage.check_points`); ``expect``
    describes the columns a CSV file's error message asks for (default: the model's inputs)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in FORMATS and suffix != ".hdf5":
        raise UsageError(f"'{path}': unknown points format '{suffix}'; valid: .csv, .npy, .h5")
    if not p.is_file():
        raise LipfitError(f"'{path}': no such file")
    where = f"'{path}'"
    if suffix == ".npy":
        try:
            arr = np.load(p, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise LipfitError(f"{where}: cannot read ({str(exc).splitlines()[0]})") from None
        yield _array_rows(arr, where), _slices(arr, n_in, where, chunk)
    elif suffix == ".csv":
        with open(p, newline="") as fh:
            cols, first, rows = _csv_layout(fh, p, n_in, names, expect)
            fh.seek(0)
            yield rows, _csv_blocks(fh, p, cols, first, n_in, chunk)
    else:
        import h5py

        try:
            f = h5py.File(p, "r")
        except OSError:
            raise LipfitError(f"{where}: not an HDF5 file") from None
        with f:
            verify(f, where)
            keys = [k for k in f if isinstance(f[k], h5py.Dataset)]
            key = "x" if "x" in f else keys[0] if len(keys) == 1 else None
            if key is None:
                raise LipfitError(f"{where}: an HDF5 file of points needs a dataset 'x' or a single 2-D dataset")
            yield _array_rows(f[key], where), _slices(f[key], n_in, where, chunk)


def _array_rows(arr, where: str) -> int:
    if arr.dtype.kind not in "fiu":
        raise LipfitError(f"{where}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim not in (1, 2) or arr.shape[0] == 0:
        raise LipfitError(f"{where}: points must be a non-empty (N, n) array, got shape {arr.shape}")
    return int(arr.shape[0])


def _slices(arr, n_in: int, where: str, chunk: int) -> Iterator[np.ndarray]:
    for s in range(0, arr.shape[0], chunk):
        block = np.asarray(arr[s : s + chunk], dtype=np.float64)
        yield check_points(block[:, None] if block.ndim == 1 else block, n_in, where)


def _csv_layout(fh, p: Path, n_in: int, names: tuple[str, ...], expect: str | None = None) -> tuple[list[int], int, int]:
    """(columns to read, the first data line (1-based), the number of data rows)."""
    reader = csv.reader(fh)
    header = next((r for r in reader if r and any(c.strip() for c in r)), None)
    if header is None:
        raise LipfitError(f"'{p}': the CSV file is empty")
    named = not all(_is_number(c) for c in header)
    cols = list(range(len(header)))
    if named:
        heads = [c.strip() for c in header]
        if all(n in heads for n in names):
            cols = [heads.index(n) for n in names]
    if len(cols) != n_in:
        raise LipfitError(f"'{p}': {len(cols)} columns, " + (expect or f"the model takes {n_in} inputs"))
    rows = sum(1 for r in reader if r and any(c.strip() for c in r)) + (0 if named else 1)
    if rows == 0:
        raise LipfitError(f"'{p}': the CSV file has a header but no data rows")
    return cols, 2 if named else 1, rows


def _csv_blocks(fh, p: Path, cols: list[int], first: int, n_in: int, chunk: int) -> Iterator[np.ndarray]:
    reader = csv.reader(fh)
    skip_header = first == 2
    block: list[list[str]] = []
    line, start = 0, 1
    for row in reader:
        line += 1
        if not row or not any(c.strip() for c in row):
            continue
        if skip_header:
            skip_header, start = False, line + 1
            continue
        block.append(row)
        if len(block) == chunk:
            yield _parse(block, p, cols, start, n_in)
            block, start = [], line + 1
    if block:
        yield _parse(block, p, cols, start, n_in)


def _parse(block: list[list[str]], p: Path, cols: list[int], start: int, n_in: int) -> np.ndarray:
    width = max(cols) + 1
    out = np.empty((len(block), len(cols)))
    for r, row in enumerate(block):
        if len(row) < width:
            raise LipfitError(f"'{p}': a row near line {start + r} has {len(row)} fields, expected {width}")
        for c, k in enumerate(cols):
            try:
                out[r, c] = float(row[k])
            except ValueError:
                raise LipfitError(f"'{p}': a row near line {start + r}: '{row[k]}' is not a number") from None
    return check_points(out, n_in, f"'{p}'")


# --- computing ---------------------------------------------------------------------------------
_LOADED: dict[str, Any] = {}


def _remote_chunk(model_path: str, digest: str, with_bound: bool, lg, lg_global: bool, hessian_bound,
                  hessian_global: bool, x: np.ndarray) -> Prediction:
    """A chunk's predictions on a Dask worker: the model is read and prepared once per worker."""
    key = f"{digest}:{with_bound}:{lg}:{lg_global}:{hessian_bound}:{hessian_global}"
    if key not in _LOADED:
        rec, _ = read_model(model_path)
        _LOADED[key] = prepare_predictions(rec, with_bound, lg, lg_global, hessian_bound=hessian_bound,
                                           hessian_global=hessian_global)
    return evaluate_points(_LOADED[key], x)


def _results(ctx, blocks: Iterator[np.ndarray], client, model: tuple[str, str] | None,
             lg, hessian_bound, window: int) -> Iterator[tuple[np.ndarray, Prediction]]:
    if client is None:
        for x in blocks:
            yield x, evaluate_points(ctx, x)
        return
    from collections import deque

    queue: deque = deque()
    for x in blocks:
        queue.append((x, client.submit(_remote_chunk, *model, ctx.with_bound, lg, ctx.lg_global, hessian_bound,
                                        ctx.hessian_global, x, pure=False)))
        if len(queue) >= window:
            x0, fut = queue.popleft()
            yield x0, fut.result()
    while queue:
        x0, fut = queue.popleft()
        yield x0, fut.result()


# --- writing -----------------------------------------------------------------------------------
def stream_predict(rec, points: str, output: str | None, with_bound: bool, lg: float | None = None,
                   lg_global: bool = False, prov=None, chunk: int = CHUNK,
                   scheduler: str | None = None, model_file: tuple[str, str] | None = None,
                   hessian_bound: float | str | None = None, hessian_global: bool = False) -> dict[str, Any]:
    """Predict every row of ``points`` into ``output`` (None or '-': CSV on stdout); returns the
    files written and the totals for the bar note (rows, certified rows, outside D, rows whose
    bar is second-order).  ``prov`` is a function giving the provenance of an output file
    (called once the points are open)."""
    if chunk < 1:
        raise UsageError(f"--chunk must be >= 1, got {chunk}")
    ds = rec.dataset
    in_names = ds.input_names
    target = _target(output)
    if scheduler is not None and model_file is None:
        raise UsageError("--scheduler needs the model as a file the workers can read")
    ctx = prepare_predictions(rec, with_bound, lg, lg_global, hessian_bound=hessian_bound,
                              hessian_global=hessian_global)
    with ExitStack() as stack:
        n_rows, blocks = stack.enter_context(point_chunks(points, ds.n_in, in_names, chunk))
        client, window = None, 1
        if scheduler is not None:
            client, _ = connect(scheduler, None)
            stack.callback(client.close)
            window = 2 * max(1, len(client.scheduler_info().get("workers", {})))
        results = _results(ctx, blocks, client, model_file, lg, hessian_bound, window)
        return _drain(stack, ctx, n_rows, results, target, prov)


def stream_bars(ctx: PredictContext, source: str, output: str | None, given: bool, prov=None,
                chunk: int = CHUNK) -> dict[str, Any]:
    """``lipfit bars``: bars from ``ctx``'s dataset at every row of ``source`` into ``output``, as
    :func:`stream_predict` writes them.  ``given``: ``source`` holds each point's inputs and then
    its values (a CSV file, columns named as the data's inputs and outputs or in that order);
    otherwise it holds points and ``ctx.pred`` gives the values."""
    ds = ctx.ds
    target = _target(output)
    n_in, n_out = ds.n_in, ds.n_out
    with ExitStack() as stack:
        if given:
            if Path(source).suffix.lower() != ".csv":
                raise UsageError(f"'{source}': --predictions takes a CSV file (inputs, then the predictions)")
            expect = (f"expected the {n_in} input(s) then the {n_out} prediction(s), or columns named "
                      f"{', '.join(ds.input_names + ds.output_names)}")
            n_rows, blocks = stack.enter_context(point_chunks(source, n_in + n_out, ds.input_names + ds.output_names,
                                                              chunk, expect))
            results = ((b[:, :n_in], bars_at(ctx, np.ascontiguousarray(b[:, :n_in]), b[:, n_in:])) for b in blocks)
        else:
            n_rows, points = stack.enter_context(point_chunks(source, n_in, ds.input_names, chunk))
            results = ((x, evaluate_points(ctx, x)) for x in points)
        return _drain(stack, ctx, n_rows, results, target, prov)


def _target(output: str | None) -> Path | None:
    target = None if output in (None, "-") else Path(output)
    if target is not None and target.suffix.lower() not in FORMATS and target.suffix.lower() != ".hdf5":
        raise UsageError(f"'{output}': unknown output format '{target.suffix.lower()}'; valid: .csv, .npy, .h5")
    return target


def _drain(stack: ExitStack, ctx: PredictContext, n_rows: int, results: Iterator[tuple[np.ndarray, Prediction]],
           target: Path | None, prov) -> dict[str, Any]:
    """Write every (points, result) block to ``target`` and total the rows for the bar note."""
    ds, with_bound = ctx.ds, ctx.with_bound
    totals: dict[str, Any] = {"rows": 0, "certified": 0, "outside": 0, "second_order": 0, "files": []}
    sink = _Sink(stack, target, n_rows, ds.input_names, ds.output_names, with_bound,
                 prov() if (prov is not None and target is not None) else {}, ctx.curvature is not None)
    for x, res in results:
        sink.write(x, res)
        totals["rows"] += x.shape[0]
        if with_bound:
            totals["certified"] += int(res.certified_rows.sum())
            totals["outside"] += res.outside
            totals["second_order"] += res.second_order
    totals["files"] = sink.finish()
    if with_bound:
        totals.update(l_g=ctx.gc.value, l_g_source=ctx.gc.source, metric=ds.metric.label,
                      certified_all=ctx.labels["certified"],
                      reason=ctx.labels["not_certified_because"], lg_global=ctx.lg_global,
                      hessian_global=ctx.hessian_global,
                      hessian=None if ctx.curvature is None else ctx.curvature.to_json())
    return totals


def _memmap(tmp: str, dtype: Any, shape: tuple[int, ...]) -> np.memmap:
    """A ``.npy`` file written through a memory map, its blocks allocated up front: a full disk
    is then an error here, not a SIGBUS when a page is written later."""
    arr = np.lib.format.open_memmap(tmp, mode="w+", dtype=dtype, shape=shape)
    with open(tmp, "r+b") as fh:
        try:
            os.posix_fallocate(fh.fileno(), 0, os.fstat(fh.fileno()).st_size)
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):  # a file system without it
                raise
    return arr


class _Sink:
    """Where the chunks go, by the output's kind; temporary files are renamed by ``finish``."""

    def __init__(self, stack: ExitStack, target: Path | None, n_rows: int, in_names, out_names,
                 with_bound: bool, prov: dict, with_order: bool = False):

        self.target, self.with_bound, self.row = target, with_bound, 0
        self.with_order = with_bound and with_order
        self.kind = "stdout" if target is None else target.suffix.lower()
        self.in_names, self.out_names = tuple(in_names), tuple(out_names)
        m = len(out_names)
        header = table_header(in_names, out_names, with_bound, self.with_order)
        if self.kind == "stdout":
            self.fh = sys.stdout
            csv.writer(self.fh, lineterminator="\n").writerow(header)
        elif self.kind == ".csv":
            tmp = stack.enter_context(atomic_path(target))
            self.fh = stack.enter_context(open(tmp, "w", newline=""))
            csv.writer(self.fh, lineterminator="\n").writerow(header)
        elif self.kind == ".npy":
            paths = [target] + ([target.with_name(target.stem + ".bound.npy"),
                                 target.with_name(target.stem + ".certified.npy")] if with_bound else [])
            paths += [target.with_name(target.stem + ".order.npy")] if self.with_order else []
            self.written = [str(q) for q in paths]
            tmps = [stack.enter_context(atomic_path(q)) for q in paths]
            self.arrays = [_memmap(tmps[0], np.float64, (n_rows, m))]
            if with_bound:
                self.arrays += [_memmap(tmps[1], np.float64, (n_rows,)), _memmap(tmps[2], np.bool_, (n_rows,))]
            if self.with_order:
                self.arrays.append(_memmap(tmps[3], np.int8, (n_rows,)))
        else:
            tmp = stack.enter_context(atomic_path(target))
            f = stack.enter_context(hdf5_writer(tmp, target))
            tag(f, PREDICTIONS)
            self.h5 = f
            f.create_dataset("x", shape=(n_rows, len(in_names)), dtype=np.float64)
            f.create_dataset("y", shape=(n_rows, m), dtype=np.float64)
            if with_bound:
                f.create_dataset("bound", shape=(n_rows,), dtype=np.float64)
                f.create_dataset("certified", shape=(n_rows,), dtype=np.int8)
            if self.with_order:
                f.create_dataset("order", shape=(n_rows,), dtype=np.int8)
            f.attrs["input_names"] = list(in_names)
            f.attrs["output_names"] = list(out_names)
            write_provenance(f, prov)

    def write(self, x: np.ndarray, res: Prediction) -> None:
        y, bound, rows = res.y, res.bound, res.certified_rows
        s, e = self.row, self.row + x.shape[0]
        if self.kind in ("stdout", ".csv"):
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerows(table_rows(x, y, bound, rows, res.order))
            self.fh.write(buf.getvalue())
        elif self.kind == ".npy":
            self.arrays[0][s:e] = y
            if self.with_bound:
                self.arrays[1][s:e] = bound
                self.arrays[2][s:e] = rows
            if self.with_order:
                self.arrays[3][s:e] = res.order
        else:
            self.h5["x"][s:e] = x
            self.h5["y"][s:e] = y
            if self.with_bound:
                self.h5["bound"][s:e] = bound
                self.h5["certified"][s:e] = rows.astype(np.int8)
            if self.with_order:
                self.h5["order"][s:e] = res.order
        self.row = e

    def finish(self) -> list[str]:
        if self.kind == "stdout":
            self.fh.flush()
            return []
        if self.kind == ".npy":
            for a in self.arrays:
                a.flush()
            del self.arrays
            return self.written
        if self.kind in (".h5", ".hdf5"):
            dims = {"x": ("point", "input"), "y": ("point", "output")}
            if self.with_bound:
                dims.update(bound=("point",), certified=("point",))
            if self.with_order:
                dims.update(order=("point",))
            label_dimensions(self.h5, {"point": np.arange(self.row), "input": list(self.in_names),
                                       "output": list(self.out_names)}, dims)
            seal(self.h5)
        return [str(self.target)]
