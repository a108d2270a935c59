"""`lipfit next`: where to measure next, chosen where the certified bound is largest.

With a model the bound is b(x) = min_i (||f(x) - y_i|| + l_g ||x - x_i||) + eps-bar (the
data-driven bound of :mod:`lipfit.bounds.data_bound`); with only a dataset it is the covering term
min_i ||x - x_i||.  The points are chosen greedily: the largest value of the bound over
candidates in D (a scrambled Sobol set and the maximiser of the certified branch and bound),
then the bound updated as if that point had been measured — with a model, a new site at x
whose value is the model's (its term ||f(x) - f(x*)|| + eps-bar + l_g ||x - x*|| joins the min),
with a dataset, a new site — and so on K times.  Each point's ``removes`` is the bound there
before it was chosen (certified pointwise).

``sup_before`` is the certified sup over D of the current bound (the least of ``bound``'s
certified sup bounds with a model; the covering radius's certified bracket with a dataset).
``sup_after`` is the same computation on the data plus the chosen points; with a model it is
*predicted*: it assumes each new measurement equals the model's value there (the measurements
will differ), with a dataset it is exact (the covering radius depends on the inputs only).
"""

from __future__ import annotations

import csv
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from lipfit.bounds.covering import covering_radius
from lipfit.bounds.data_bound import pointwise_data_bound
from lipfit.bounds.stage import certified_sup_bound, generator_constant, parse_lg
from lipfit.data.dataset import Dataset, make_dataset, read_dataset_group
from lipfit.domain import Box
from lipfit.errors import UsageError
from lipfit.files.atomic import atomic_path
from lipfit.files.hdf5 import (
    DATASET,
    MODEL,
    POINTS,
    check_format,
    open_input,
    put_array,
    tag,
    write_output,
    write_provenance,
)
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.record import ModelRecord, model_from_file
from lipfit.metric import EUCLIDEAN, Metric

#: what ``sup_after`` carries with a model: a prediction, never a certificate
PREDICTION = {"certified": False, "predicted": "assuming each new measurement equals the model's value there",
              "not_certified_because": "a prediction: it assumes each new measurement equals the model's value there "
                                       "(the measurements will differ)"}

#: candidate points per chosen one (at least 8,192, at most 2^18)
CANDIDATES_PER_POINT = 64


@dataclass(frozen=True)
class NextPoints:
    points: np.ndarray
    removes: np.ndarray
    """The bound at each point just before it was chosen."""
    sup_before: dict[str, Any]
    sup_after: dict[str, Any]
    kind: str
    """``data-driven bound b(x)`` (a model) or ``covering radius`` (a dataset)."""

    def sup_values(self) -> tuple[float, float]:
        """The sup before and the one after (predicted, with a model), as numbers."""
        def value(d: dict[str, Any]) -> float:
            return d["sup_error_bound"] if "sup_error_bound" in d else d["covering_radius"]["upper"]

        return value(self.sup_before), value(self.sup_after)

    def message(self) -> str:
        """The one-line summary, worded as the JSON labels the two sups (certified or not,
        predicted or not)."""
        before, after = self.sup_values()

        def label(d: dict[str, Any], value: float) -> str:
            if "predicted" in d:
                return f"predicted sup {value:.6g} (not certified: a prediction)"
            if d.get("certified"):
                return f"certified sup {value:.6g}"
            return f"sup {value:.6g} (NOT certified: {d.get('not_certified_because')})"

        return (f"{self.kind}: {label(self.sup_before, before)} now, {label(self.sup_after, after)} "
                f"with the {self.points.shape[0]} points")

    def to_json(self) -> dict[str, Any]:
        return {"k": int(self.points.shape[0]), "bound": self.kind, "points": self.points.tolist(),
                "removes": self.removes.tolist(), "sup_before": self.sup_before, "sup_after": self.sup_after}


def candidates(box: Box, k: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    m = int(np.clip(np.ceil(np.log2(max(8192, CANDIDATES_PER_POINT * k))), 13, 18))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        u = qmc.Sobol(d=box.dim, scramble=True, seed=np.random.default_rng([seed, 19])).random_base2(m)
    return np.vstack([box.lo + u * box.widths, box.vertices()])


def _covering_json(x: np.ndarray, box: Box, metric: Metric = EUCLIDEAN) -> dict[str, Any]:
    h = covering_radius(x, box, metric=metric)
    return {"covering_radius": {"lower": h.lower, "upper": h.upper}, "certified": True, "argmax": list(h.argmax)}


def next_points(source: ModelRecord | Dataset, k: int, lg: float | str | None = None, seed: int = 0,
                sups: bool = True, include: Any = None, pred: Any = None, enough: float | None = None) -> NextPoints:
    """K new inputs in D where the certified bound is largest (see the module docstring).
    ``sups=False`` skips the certified sups before and after (a caller that has them: the
    adaptive loop); ``include`` is one more candidate point (its maximiser of the bound);
    ``pred`` is the model's predictor, if the caller has loaded it.  With ``enough`` (a model
    only) fewer than K may come back: the choice stops once the bound predicted over the
    candidates is at most ``enough`` (at least one point is chosen)."""
    if not (isinstance(k, (int, np.integer)) and k >= 1):
        raise UsageError(f"--k must be an integer >= 1, got {k}")
    if isinstance(source, ModelRecord):
        return _with_model(source, int(k), lg, seed, sups, include, pred, enough)
    if lg is not None:
        raise UsageError("--lg applies to a model's bound; a dataset's points are chosen by the covering radius")
    return _with_dataset(source, int(k), seed)


def _greedy(bound: np.ndarray, cand: np.ndarray, k: int, update,
            enough: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    picked, removes = [], []
    bound = bound.copy()
    for _ in range(k):
        if picked and enough is not None and bound.max() <= enough:
            break
        j = int(np.argmax(bound))
        picked.append(cand[j])
        removes.append(float(bound[j]))
        bound = np.minimum(bound, update(j))
        bound[j] = -np.inf  # never twice
    return np.array(picked), np.array(removes)


def _with_dataset(ds: Dataset, k: int, seed: int) -> NextPoints:
    before = _covering_json(ds.x, ds.box, ds.metric)
    cand = np.vstack([candidates(ds.box, k, seed), np.array(before["argmax"])[None, :]])
    dist, _ = cKDTree(ds.x).query(cand)
    pts, removes = _greedy(np.asarray(dist), cand, k, lambda j: np.linalg.norm(cand - cand[j], axis=1))
    after = _covering_json(np.vstack([ds.x, pts]), ds.box, ds.metric)
    return NextPoints(pts, removes, before, after, "covering radius")


def _sup_json(rec: ModelRecord, pred: Any, lg, seed: int, data: Dataset | None = None) -> dict[str, Any]:
    b = certified_sup_bound(rec, lg, seed, data=data, pred=pred)
    return {"sup_error_bound": b["sup_error_bound_best"], "certified": b["certified"],
            "not_certified_because": b["not_certified_because"], "l_g": b["l_g"], "l_g_norm": b["l_g_norm"],
            "argmax": b["sup_error_bound_data"].get("argmax")}


def _with_model(rec: ModelRecord, k: int, lg, seed: int, sups: bool = True, include: Any = None,
                pred: Any = None, enough: float | None = None) -> NextPoints:
    ds = rec.dataset
    pred = load_predictor(rec) if pred is None else pred
    before = _sup_json(rec, pred, lg, seed) if sups else {}
    gc = generator_constant(parse_lg(lg), ds.generator, ds.box, ds.lipschitz_data, seed, data=ds)
    cand = candidates(ds.box, k, seed)
    for extra in (before.get("argmax"), include):
        if extra:
            cand = np.vstack([cand, np.clip(np.array(extra, dtype=np.float64), ds.box.lo, ds.box.hi)[None, :]])
    fc = pred.predict(cand)
    bound = pointwise_data_bound(cand, fc, ds.x, ds.y, gc.value, ds.site_noise, ds.metric)

    def update(j: int) -> np.ndarray:  # a site at cand[j] measured as the model's value there
        return pointwise_data_bound(cand, fc, cand[j][None, :], fc[j][None, :], gc.value, ds.noise_bound, ds.metric)

    pts, removes = _greedy(bound, cand, k, update, enough)
    if not sups:
        return NextPoints(pts, removes, {}, {}, "data-driven bound b(x)")
    per_sample = None if ds.noise_bounds is None else np.concatenate([ds.noise_bounds, np.full(len(pts), ds.noise_bound)])
    virtual = make_dataset(np.vstack([ds.x, pts]), np.vstack([ds.y, pred.predict(pts)]), ds.box, ds.output_names,
                           ds.noise_bound, ds.generator, ds.domain_source, noise_source=ds.noise_source,
                           noise_bounds=per_sample)
    after = _sup_json(rec, pred, lg, seed, virtual)
    after.update(PREDICTION)
    return NextPoints(pts, removes, before, after, "data-driven bound b(x)")


@dataclass(frozen=True)
class NextRun:
    """`lipfit next` on a file: the result and the names of the inputs."""

    next: NextPoints
    input_names: tuple[str, ...]
    source: dict[str, str]

    def points_table(self) -> tuple[list[str], np.ndarray]:
        return [*self.input_names, "removes"], np.hstack([self.next.points, self.next.removes[:, None]])


def read_source(path: str | None, k: int, lg: float | str | None = None, seed: int = 0) -> NextRun:
    """`lipfit next` as a function: a model file (its bound b) or a dataset file (the covering
    radius), None for stdin."""
    with open_input(path) as inp:
        fmt = check_format(inp.file, (MODEL, DATASET), inp.name)
        source: ModelRecord | Dataset = (model_from_file(inp.file, inp.name) if fmt == MODEL
                                         else read_dataset_group(inp.file, inp.name))
        digest = {inp.name: inp.sha256}
    ds = source.dataset if isinstance(source, ModelRecord) else source
    return NextRun(next_points(source, k, lg, seed), tuple(ds.input_names), digest)


def write_points(target: str | None, table: tuple[list[str], np.ndarray], prov: dict[str, Any] | None = None) -> str:
    """The points as CSV (None or '-': stdout), ``.npy`` (an (K, n + 1) array: the inputs, then
    the bound each removes) or ``.h5`` (``x`` and ``removes``, readable by ``lipfit predict``,
    with ``prov`` as its provenance), written atomically."""
    header, rows = table
    suffix = "" if target in (None, "-") else Path(target).suffix.lower()
    if suffix not in ("", ".csv", ".npy", ".h5", ".hdf5"):
        raise UsageError(f"'{target}': unknown points format '{suffix}'; valid: .csv, .npy, .h5")
    if suffix == "":
        w = csv.writer(sys.stdout, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows.tolist())
        return "-"
    if suffix in (".h5", ".hdf5"):
        def build(f) -> None:
            tag(f, POINTS)
            put_array(f, "x", rows[:, :-1])
            put_array(f, "removes", rows[:, -1])
            f.attrs["input_names"] = list(header[:-1])
            write_provenance(f, prov or {})

        return write_output(target, build)
    with atomic_path(target) as tmp:
        if suffix == ".npy":
            with open(tmp, "wb") as fh:
                np.save(fh, rows, allow_pickle=False)
        else:
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh, lineterminator="\n")
                w.writerow(header)
                w.writerows(rows.tolist())
    return str(target)
