"""`predict`: model outputs at user points, optionally with certified pointwise error bars.

The bar at x is the lesser of b(x) = min_i (||f(x) - y_i|| + l_g ||x - x_i||) + eps-bar (the
data-driven bound of the delivered value; it is never above Lemma 1's
min_i [(l_f + l_g) ||x - x_i|| + r_i] + eps-bar, so that one is not computed) and, for a
componentwise exact extension whose constant is at least l_g on noise-free data, the envelope
band: every such g lies between Whitney's l and McShane's u.  Each row says whether its bar is certified (outside D it is not,
unless l_g is declared global).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .bounds import generator_constant
from .errors import LipfitError, UsageError

FORMATS = (".csv", ".npy", ".h5")


def read_points(path: str, n_in: int, names: tuple[str, ...]) -> np.ndarray:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS and suffix != ".hdf5":
        raise UsageError(f"'{path}': unknown points format '{suffix}'; valid: .csv, .npy, .h5")
    from .importing import read_table

    table = read_table(path)
    if isinstance(table, tuple):
        x = table[0]
    else:
        cols = table.columns
        if all(n in cols for n in names):
            x = table.values[:, [cols.index(n) for n in names]]
        else:
            x = table.values
    return check_points(x, n_in, f"'{path}'")


def check_points(x: Any, n_in: int, where: str = "points") -> np.ndarray:
    """Points as a float64 (N, n_in) array: non-empty, finite, one column an input (a 1-D array
    is N points of a 1-input model, or one point of an n-input one)."""
    try:
        x = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LipfitError(f"{where}: not an array of numbers ({exc})") from None
    if x.ndim == 1:
        x = x[:, None] if n_in == 1 else x[None, :]
    if x.ndim != 2:
        raise LipfitError(f"{where}: expected an (N, {n_in}) array, got shape {x.shape}")
    if x.shape[1] != n_in:
        raise LipfitError(f"{where}: {x.shape[1]} columns, the model takes {n_in} inputs")
    if x.shape[0] == 0 or not np.all(np.isfinite(x)):
        raise LipfitError(f"{where}: points must be non-empty and finite")
    return np.ascontiguousarray(x)


def predict_with_bound(rec, x: np.ndarray, with_bound: bool, lg: float | None,
                       lg_global: bool = False) -> dict[str, Any]:
    """Predictions at the rows of x and, with ``with_bound``, an error bar per row and whether it
    is certified.

    The bar is the lesser of the data-driven b(x) (:mod:`lipfit.data_bound`, which bounds the
    error of the delivered value, needs no l_f and is never above Lemma 1's bar) and the envelope
    band of exact componentwise extensions.  A row's bar is certified when
    the bound's assumptions hold (:mod:`lipfit.assumptions`: l_g proven or given, the noise bound
    given) and the row lies in D, where l_g is known to hold, unless ``lg_global`` declares l_g
    valid everywhere (only with a user-given ``lg``)."""
    from .assumptions import labelled, lipschitz_of_truth, noise_bound
    from .backend import load_predictor
    from .data_bound import pointwise_data_bound

    if lg_global and lg is None:
        raise UsageError("--lg-global declares a user's --lg valid outside D; give --lg L with it")
    pred = load_predictor(rec)
    y = pred.predict(x)
    out: dict[str, Any] = {"y": y, "bound": None, "certified_rows": None}
    if not with_bound:
        return out
    ds = rec.dataset
    gc = generator_constant(lg, ds.generator, ds.box, ds.lipschitz_data)
    bar = pointwise_data_bound(x, y, ds.x, ds.y, gc.value, ds.noise_bound)
    band = getattr(pred, "band", None)
    if callable(band) and ds.noise_bound == 0 and rec.config.get("eps", 0) == 0:
        b = band(x)
        constants = np.asarray(rec.parameters.get("constants", []), dtype=float)
        if b is not None and constants.size and gc.value <= constants.min():
            b = b if rec.method == "midpoint" else 2 * b
            bar = np.minimum(bar, b)
    labels = labelled([lipschitz_of_truth(gc.value, gc.source, gc.note), noise_bound(ds)])
    inside = ds.box.contains(x)
    rows = np.full(x.shape[0], labels["certified"]) & (inside | lg_global)
    out.update(bound=bar, certified_rows=rows, l_g=gc.value, l_g_source=gc.source, certified=labels["certified"],
               reason=labels["not_certified_because"], outside=int((~inside).sum()), lg_global=lg_global)
    return out


def bound_note(res: dict[str, Any]) -> str:
    """The one-line stderr summary of ``predict --with-bound``."""
    n = res["certified_rows"].size
    k = int(res["certified_rows"].sum())
    text = f"error bars with l_g = {res['l_g']:.6g} ({res['l_g_source']}): {k} of {n} certified"
    if not res["certified"]:
        text += f"; NOT certified: {res['reason']}"
    elif res["outside"] and not res["lg_global"]:
        text += f"; {res['outside']} point(s) outside D, where l_g is not known to hold (--lg L --lg-global declares it global)"
    return text


def write_predictions(path: str, x: np.ndarray, y: np.ndarray, bound: np.ndarray | None,
                      in_names: tuple[str, ...], out_names: tuple[str, ...], prov: dict,
                      certified_rows: np.ndarray | None = None) -> list[str]:
    """Write predictions (and bars, and each bar's certified flag 1/0 after it) by extension."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        text = predictions_csv(x, y, bound, certified_rows, in_names, out_names)
        with atomic_path(p) as tmp, open(tmp, "w", newline="") as fh:
            fh.write(text)
        return [str(p)]
    if suffix == ".npy":
        written = [_save_npy(p, y)]
        if bound is not None:
            written.append(_save_npy(p.with_name(p.stem + ".bound.npy"), bound))
        if certified_rows is not None:
            written.append(_save_npy(p.with_name(p.stem + ".certified.npy"), certified_rows.astype(bool)))
        return written
    if suffix in (".h5", ".hdf5"):
        from .artifacts import PREDICTIONS, label_dimensions, put_array, tag, write_output, write_provenance

        def build(f):
            tag(f, PREDICTIONS)
            put_array(f, "x", x)
            put_array(f, "y", y)
            dims = {"x": ("point", "input"), "y": ("point", "output")}
            if bound is not None:
                put_array(f, "bound", bound)
                dims["bound"] = ("point",)
            if certified_rows is not None:
                put_array(f, "certified", certified_rows.astype(np.int8))
                dims["certified"] = ("point",)
            f.attrs["input_names"] = list(in_names)
            f.attrs["output_names"] = list(out_names)
            write_provenance(f, prov)
            label_dimensions(f, {"point": np.arange(x.shape[0]), "input": list(in_names),
                                 "output": list(out_names)}, dims)

        return [write_output(str(p), build)]
    raise UsageError(f"'{path}': unknown output format '{suffix}'; valid: .csv, .npy, .h5")


def predictions_csv(x: np.ndarray, y: np.ndarray, bound: np.ndarray | None, certified_rows: np.ndarray | None,
                    in_names: tuple[str, ...], out_names: tuple[str, ...]) -> str:
    """The CSV text of predictions: a header row, then one row a point; lines end with \\n."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(table_header(in_names, out_names, bound is not None))
    w.writerows(table_rows(x, y, bound, certified_rows))
    return buf.getvalue()


def table_header(in_names, out_names, with_bound: bool) -> list[str]:
    return list(in_names) + list(out_names) + (["bound", "certified"] if with_bound else [])


def table_rows(x: np.ndarray, y: np.ndarray, bound: np.ndarray | None, certified_rows: np.ndarray | None) -> list:
    cols = [x, y] + ([bound[:, None]] if bound is not None else [])
    rows = np.hstack(cols).tolist()
    if bound is not None and certified_rows is not None:
        for row, ok in zip(rows, certified_rows):
            row.append(int(ok))
    return rows


def _save_npy(p: Path, arr: np.ndarray) -> str:
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        np.save(fh, arr, allow_pickle=False)
    return str(p)
