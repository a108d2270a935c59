"""`predict`: model outputs at user points, optionally with certified pointwise error bars.

The bar at x is min_i [(l_f + l_g) ||x - x_i|| + r_i] + eps-bar (Lemma 1 with the residuals
r_i), and for a componentwise exact extension whose constant is at least l_g on noise-free data
also the envelope band: every such g lies between Whitney's l and McShane's u.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .bounds import generator_constant, pointwise_bound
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
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[1] != n_in:
        raise LipfitError(f"'{path}': points have {x.shape[1]} columns, the model takes {n_in} inputs")
    if x.shape[0] == 0 or not np.all(np.isfinite(x)):
        raise LipfitError(f"'{path}': points must be non-empty and finite")
    return x


def predict_with_bound(rec, x: np.ndarray, with_bound: bool, lg: float | None) -> dict[str, Any]:
    from .backend import load_predictor

    pred = load_predictor(rec)
    y = pred.predict(x)
    out: dict[str, Any] = {"y": y, "bound": None}
    if not with_bound:
        return out
    if pred.certified_lipschitz is None:
        raise LipfitError("--with-bound needs a model with a certified Lipschitz bound; this one has none")
    ds = rec.dataset
    gc = generator_constant(lg, ds.generator, ds.box, ds.lipschitz_data)
    r = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    bar = pointwise_bound(x, ds.x, r, pred.certified_lipschitz + gc.value, ds.noise_bound)
    band = getattr(pred, "band", None)
    if callable(band) and ds.noise_bound == 0 and rec.config.get("eps", 0) == 0:
        b = band(x)
        constants = np.asarray(rec.parameters.get("constants", []), dtype=float)
        if b is not None and constants.size and gc.value <= constants.min():
            b = b if rec.method == "midpoint" else 2 * b
            bar = np.minimum(bar, b)
    out.update(bound=bar, l_g=gc.value, l_g_source=gc.source, certified=gc.proven,
               outside=int((~ds.box.contains(x)).sum()))
    return out


def write_predictions(path: str, x: np.ndarray, y: np.ndarray, bound: np.ndarray | None,
                      in_names: tuple[str, ...], out_names: tuple[str, ...], prov: dict) -> list[str]:
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(list(in_names) + list(out_names) + (["bound"] if bound is not None else []))
        rows = np.hstack([x, y] + ([bound[:, None]] if bound is not None else []))
        w.writerows(rows.tolist())
        with atomic_path(p) as tmp, open(tmp, "w", newline="") as fh:
            fh.write(buf.getvalue())
        return [str(p)]
    if suffix == ".npy":
        written = [_save_npy(p, y)]
        if bound is not None:
            written.append(_save_npy(p.with_name(p.stem + ".bound.npy"), bound))
        return written
    if suffix in (".h5", ".hdf5"):
        from .artifacts import PREDICTIONS, put_array, tag, write_output, write_provenance

        def build(f):
            tag(f, PREDICTIONS)
            put_array(f, "x", x)
            put_array(f, "y", y)
            if bound is not None:
                put_array(f, "bound", bound)
            f.attrs["input_names"] = list(in_names)
            f.attrs["output_names"] = list(out_names)
            write_provenance(f, prov)

        return [write_output(str(p), build)]
    raise UsageError(f"'{path}': unknown output format '{suffix}'; valid: .csv, .npy, .h5")


def _save_npy(p: Path, arr: np.ndarray) -> str:
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        np.save(fh, arr, allow_pickle=False)
    return str(p)
