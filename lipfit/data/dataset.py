"""The training/test dataset: inputs, outputs, the domain they live on, and L_data.

A :class:`Dataset` is built only by :func:`make_dataset` (checked, duplicates merged, L_data
exact), by :func:`from_arrays` or by reading its HDF5 layout (:func:`read_dataset_group`, which
checks the file as strictly as an import); the layout is written by :func:`write_dataset_group`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import h5py
import numpy as np

from lipfit.data.lipdata import LDataResult, lipschitz_data, merge_duplicates
from lipfit.data.lipdata_dask import lipschitz_data_distributed
from lipfit.domain import Box, as_domain_spec, load_domain
from lipfit.errors import LipfitError, LipfitWarning
from lipfit.files.hdf5 import (
    DATASET,
    MODEL,
    check_format,
    get_array,
    get_attr,
    get_json,
    get_names,
    open_input,
    put_array,
    read_provenance,
    set_json,
    tag,
    write_output,
    write_provenance,
)
from lipfit.files.provenance import make_provenance
from lipfit.metric import EUCLIDEAN, METRICS, Metric
from lipfit.runtime.cluster import connect


@dataclass(frozen=True)
class Dataset:
    """N samples (x_i, y_i) with x_i in ``box``; ``noise_bound`` is eps-bar: ||y_i - g(x_i)|| <= it.

    ``lipschitz_data`` is exact (or, after a time-limited search, the lower end of the bracket
    ``[lipschitz_data, lipschitz_data_upper]``), in ``metric`` on the inputs (Euclidean on the
    outputs); a model's embedded dataset carries the metric of its fit (:meth:`in_metric`).
    """

    x: np.ndarray
    y: np.ndarray
    box: Box
    output_names: tuple[str, ...]
    noise_bound: float = 0.0
    generator: str | None = None
    domain_source: str = "given"
    noise_source: str = "given"
    """Where ``noise_bound`` came from: ``sampled`` (noise drawn inside it by lipfit), ``given``
    (by the user or the domain file), ``defaulted`` (nothing was given: 0 is an assumption), or
    ``unrecorded`` (a file written before lipfit recorded it)."""
    lipschitz_data: float = float("nan")
    lipschitz_data_upper: float = float("nan")
    lipschitz_pair: tuple[int, int] = (0, 0)
    lipschitz_method: str = ""
    design: dict[str, Any] = field(default_factory=dict)
    """How the inputs were chosen, e.g. {"grid": 3, "n": 500, "scheme": "uniform"} or {"imported": path}."""
    provenance: dict[str, Any] = field(default_factory=dict, compare=False)
    noise_bounds: np.ndarray | None = field(default=None, compare=False)
    """Per-sample noise bounds eps_i (||y_i - g(x_i)|| <= eps_i, their maximum is ``noise_bound``),
    or None when one bound holds for every sample (e.g. derivatives from trajectories carry their
    own, :mod:`lipfit.data.chords`)."""
    metric: Metric = EUCLIDEAN
    """The norm on the inputs that ``lipschitz_data`` (and every constant of a model fitted to
    these data) is measured in."""

    def in_metric(self, metric: Metric, time_limit: float | None = None) -> "Dataset":
        """The same data with L_data recomputed exactly in ``metric`` (self when it is already)."""
        if metric == self.metric:
            return self
        metric.check_inputs(self.n_in)
        if self.n_points >= 2:
            ld = lipschitz_data(self.x, self.y, time_limit=time_limit, metric=metric)
            return replace(self, metric=metric, lipschitz_data=ld.lower, lipschitz_data_upper=ld.upper,
                           lipschitz_pair=ld.pair, lipschitz_method=ld.method)
        return replace(self, metric=metric)

    @property
    def noise_assumed(self) -> bool:
        """True when eps-bar rests on nobody's word: defaulted, or unrecorded and 0."""
        return self.noise_source == "defaulted" or (self.noise_source == "unrecorded" and self.noise_bound == 0)

    @property
    def site_noise(self) -> np.ndarray | float:
        """The noise bound of each sample: the (N,) per-sample bounds, or eps-bar for all."""
        return self.noise_bound if self.noise_bounds is None else self.noise_bounds

    @property
    def n_points(self) -> int:
        return int(self.x.shape[0])

    @property
    def n_in(self) -> int:
        return int(self.x.shape[1])

    @property
    def n_out(self) -> int:
        return int(self.y.shape[1])

    @property
    def input_names(self) -> tuple[str, ...]:
        return self.box.names

    @classmethod
    def from_arrays(cls, x: Any, y: Any, domain: Any = None, noise_bound: float | None = None,
                    input_names: tuple[str, ...] = (), output_names: tuple[str, ...] = (),
                    generator: str | None = None) -> "Dataset":
        """A dataset from arrays: :func:`lipfit.from_arrays` (checked, L_data exact)."""
        return from_arrays(x, y, domain, noise_bound, input_names, output_names, generator)

    def save(self, path: str) -> str:
        """Write the dataset file ``lipfit sample -o`` writes (atomically), with its provenance."""
        return write_dataset(path, self, self.provenance)


def validate_arrays(x: Any, y: Any, box: Box | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Check shapes and finiteness; with ``box``, that every x lies in it (names the rows)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if y.ndim == 1:
        y = y[:, None]
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or y.ndim != 2:
        raise LipfitError(f"inputs must be (N, n) and outputs (N, m); got {x.shape} and {y.shape}")
    if x.shape[0] == 0:
        raise LipfitError("the dataset is empty (0 points)")
    if x.shape[0] != y.shape[0]:
        raise LipfitError(f"{x.shape[0]} input rows but {y.shape[0]} output rows")
    if x.shape[1] == 0 or y.shape[1] == 0:
        raise LipfitError("inputs and outputs need at least one column each")
    for name, arr in (("input", x), ("output", y)):
        bad = ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            rows = np.flatnonzero(bad)
            raise LipfitError(
                f"{name} contains NaN or inf in {rows.size} row(s), first at row {int(rows[0])} (0-based)"
            )
    if box is not None:
        if box.dim != x.shape[1]:
            raise LipfitError(f"the domain has {box.dim} coordinates but the inputs have {x.shape[1]}")
        outside = np.flatnonzero(~box.contains(x))
        if outside.size:
            shown = ", ".join(str(int(r)) for r in outside[:5])
            raise LipfitError(
                f"{outside.size} point(s) lie outside the domain, rows {shown}"
                + (" ..." if outside.size > 5 else "") + " (0-based)"
            )
    return np.ascontiguousarray(x), np.ascontiguousarray(y)


def make_dataset(
    x: Any,
    y: Any,
    box: Box,
    output_names: tuple[str, ...] = (),
    noise_bound: float | None = None,
    generator: str | None = None,
    domain_source: str = "given",
    time_limit: float | None = None,
    design: dict[str, Any] | None = None,
    noise_source: str | None = None,
    scheduler: str | None = None,
    noise_bounds: np.ndarray | None = None,
    metric: Metric = EUCLIDEAN,
) -> Dataset:
    """Validate, merge identical duplicates (with a warning) and compute L_data exactly (in ``metric``).

    ``noise_bound=None`` means none was given: it is 0 with ``noise_source`` "defaulted", and
    bounds that rest on it say so; a number is "given" unless ``noise_source`` says otherwise.
    With ``scheduler`` (a Dask scheduler address) L_data is computed by its workers
    (:mod:`lipfit.data.lipdata_dask`; the same value, or bracket with ``time_limit``).
    ``noise_bounds``: per-sample bounds eps_i (then eps-bar is their maximum)."""
    x, y = validate_arrays(x, y, box)
    if noise_bounds is not None:
        noise_bounds = check_noise_bounds(noise_bounds, x.shape[0], "noise_bounds")
        noise_bound = float(noise_bounds.max())
    if noise_source is None:
        noise_source = "defaulted" if noise_bound is None else "given"
    if noise_bound is None:
        noise_bound = 0.0
    if not noise_bound >= 0 or not np.isfinite(noise_bound):
        raise LipfitError(f"noise bound must be a finite number >= 0, got {noise_bound}")
    merged = merge_duplicates(x, y)
    x_all = x
    if merged.merged:
        warnings.warn(f"merged {merged.merged} identical duplicate point(s)", LipfitWarning, stacklevel=2)
        x, y = x[merged.keep], y[merged.keep]
        if noise_bounds is not None:
            noise_bounds = _least_per_input(x_all, noise_bounds, merged.keep)
    names = tuple(output_names) or tuple(f"y{k + 1}" for k in range(y.shape[1]))
    if len(names) != y.shape[1]:
        raise LipfitError(f"{len(names)} output names for {y.shape[1]} output columns")
    if x.shape[0] >= 2:
        metric.check_inputs(x.shape[1])
        ld: LDataResult = (lipschitz_data(x, y, time_limit=time_limit, metric=metric) if scheduler is None
                           else _distributed_lipschitz_data(x, y, scheduler, time_limit, metric))
        lo, hi, pair, method = ld.lower, ld.upper, ld.pair, ld.method
    else:
        lo = hi = 0.0
        pair, method = (0, 0), "single point"
    if noise_bounds is not None:
        noise_bound = float(noise_bounds.max())
    return Dataset(x, y, box, names, float(noise_bound), generator, domain_source, noise_source, lo, hi,
                   pair, method, dict(design or {}), noise_bounds=noise_bounds, metric=metric)


def check_noise_bounds(values: Any, n: int, where: str) -> np.ndarray:
    """Per-sample noise bounds as a (n,) float64 array of finite numbers >= 0 (one-line errors)."""
    eps = np.asarray(values, dtype=np.float64).ravel()
    if eps.size != n:
        raise LipfitError(f"{where}: {eps.size} per-sample noise bounds for {n} samples")
    if not (np.all(np.isfinite(eps)) and np.all(eps >= 0)):
        raise LipfitError(f"{where}: per-sample noise bounds must be finite numbers >= 0")
    return np.ascontiguousarray(eps)


def _least_per_input(x: np.ndarray, eps: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The kept rows' noise bounds after identical (x, y) repeats were merged: each repeat's bound
    holds for the same pair, so the least of them."""
    _, group = np.unique(x, axis=0, return_inverse=True)
    group = group.ravel()
    least = np.full(int(group.max()) + 1, np.inf)
    np.minimum.at(least, group, eps)
    return least[group[keep]]


def _distributed_lipschitz_data(x: np.ndarray, y: np.ndarray, scheduler: str, time_limit: float | None,
                                metric: Metric = EUCLIDEAN) -> LDataResult:

    client, _ = connect(scheduler, None)
    try:
        return lipschitz_data_distributed(x, y, client, time_limit=time_limit, metric=metric)
    finally:
        client.close()


def with_provenance(ds: Dataset, prov: dict[str, Any]) -> Dataset:
    return replace(ds, provenance=prov)


def from_arrays(x: Any, y: Any, domain: Any = None, noise_bound: float | None = None,
            input_names: tuple[str, ...] | list[str] = (), output_names: tuple[str, ...] | list[str] = (),
            generator: str | None = None) -> Dataset:
    """A dataset from arrays (``x`` (N, n), ``y`` (N, m) or (N,)): checked as an imported one,
    identical duplicates merged, L_data computed exactly.  ``domain`` is the box D (a YAML path,
    a :class:`Box` or a mapping); by default the data's bounding box.  ``noise_bound`` is eps-bar
    (None: 0, recorded as assumed, and bounds that rest on it are not certified)."""
    xa, ya = validate_arrays(x, y)
    spec = as_domain_spec(domain)
    if isinstance(spec, str):
        spec = load_domain(spec)
    names = tuple(input_names)
    if spec is not None:
        box, source = spec.box, "given"
        if names:
            box = Box(box.lower, box.upper, names)
        if noise_bound is None and spec.noise is not None:
            noise_bound = spec.noise
    else:
        box, source = Box.bounding(xa, names), "bounding box of the data"
    ds = make_dataset(xa, ya, box, tuple(output_names), noise_bound, generator, source,
                      design={"arrays": int(xa.shape[0])})
    prov = make_provenance("dataset", {"domain": domain if isinstance(domain, str) else None,
                                       "noise_bound": noise_bound, "generator": generator})
    return with_provenance(ds, prov)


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
    g.attrs["metric"] = ds.metric.name
    if ds.metric.weights is not None:
        g.attrs["input_weights"] = np.asarray(ds.metric.weights, dtype=np.float64)
    g.attrs["noise_bound"] = float(ds.noise_bound)
    g.attrs["noise_source"] = ds.noise_source
    if ds.noise_bounds is not None:
        put_array(g, "noise_bounds", ds.noise_bounds)
    g.attrs["generator"] = ds.generator or ""
    g.attrs["domain_source"] = ds.domain_source
    set_json(g, "design", ds.design)
    d = g.create_group("domain")
    d.attrs["names"] = list(ds.box.names)
    d.attrs["lower"] = np.asarray(ds.box.lower)
    d.attrs["upper"] = np.asarray(ds.box.upper)


NOISE_SOURCES = ("sampled", "given", "defaulted", "unrecorded", "trajectories")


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
    noise = get_attr(g, "noise_bound", float, where)
    per_sample = None
    if "noise_bounds" in g:
        per_sample = check_noise_bounds(get_array(g, "noise_bounds", where, ndim=1), x.shape[0], where)
        if float(per_sample.max()) != noise:
            raise LipfitError(f"{where}: attribute 'noise_bound' {noise:g} is not the largest per-sample "
                              f"bound {float(per_sample.max()):g} (the file is inconsistent)")
    ld = get_attr(g, "lipschitz_data", float, where)
    if not ld >= 0:
        raise LipfitError(f"{where}: attribute 'lipschitz_data' must be a number >= 0, got {ld}")
    return Dataset(
        x=x,
        y=y,
        box=box,
        output_names=get_names(g, "output_names", where, y.shape[1]),
        noise_bound=noise,
        generator=get_attr(g, "generator", str, where, default="") or None,
        domain_source=get_attr(g, "domain_source", str, where, default="given"),
        noise_source=_noise_source(g, where),
        lipschitz_data=ld,
        lipschitz_data_upper=get_attr(g, "lipschitz_data_upper", float, where, default=ld),
        lipschitz_pair=(int(pair[0]), int(pair[1])) if pair.size == 2 else (0, 0),
        lipschitz_method=get_attr(g, "lipschitz_data_method", str, where, default=""),
        design=_design(g, where),
        provenance=read_provenance(g),
        noise_bounds=per_sample,
        metric=_metric(g, where, x.shape[1]),
    )


def _metric(g: h5py.Group, where: str, n_in: int) -> Metric:
    """The recorded metric; files written before lipfit recorded one mean l2 with weights 1."""
    name = get_attr(g, "metric", str, where, default="l2")
    if name not in METRICS:
        raise LipfitError(f"{where}: attribute 'metric' is '{name}'; valid: {', '.join(METRICS)}")
    if "input_weights" not in g.attrs:
        return Metric(name)
    try:
        w = np.asarray(g.attrs["input_weights"], dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise LipfitError(f"{where}: attribute 'input_weights' is not numeric") from None
    if w.size != n_in or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise LipfitError(f"{where}: attribute 'input_weights' must be {n_in} finite numbers > 0")
    return Metric(name, tuple(float(v) for v in w))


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
