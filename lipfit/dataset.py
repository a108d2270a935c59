"""The training/test dataset: inputs, outputs, the domain they live on, and L_data."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .domain import Box
from .errors import LipfitError, LipfitWarning
from .lipdata import LDataResult, lipschitz_data, merge_duplicates


@dataclass(frozen=True)
class Dataset:
    """N samples (x_i, y_i) with x_i in ``box``; ``noise_bound`` is eps-bar: ||y_i - g(x_i)|| <= it.

    ``lipschitz_data`` is exact (or, after a time-limited search, the lower end of the bracket
    ``[lipschitz_data, lipschitz_data_upper]``).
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

    @property
    def noise_assumed(self) -> bool:
        """True when eps-bar rests on nobody's word: defaulted, or unrecorded and 0."""
        return self.noise_source == "defaulted" or (self.noise_source == "unrecorded" and self.noise_bound == 0)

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
        from .api import from_arrays

        return from_arrays(x, y, domain, noise_bound, input_names, output_names, generator)

    def save(self, path: str) -> str:
        """Write the dataset file ``lipfit sample -o`` writes (atomically), with its provenance."""
        from .artifacts import write_dataset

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
) -> Dataset:
    """Validate, merge identical duplicates (with a warning) and compute L_data exactly.

    ``noise_bound=None`` means none was given: it is 0 with ``noise_source`` "defaulted", and
    bounds that rest on it say so; a number is "given" unless ``noise_source`` says otherwise.
    With ``scheduler`` (a Dask scheduler address) L_data is computed by its workers
    (:mod:`lipfit.lipdata_dask`; the same value, or bracket with ``time_limit``)."""
    x, y = validate_arrays(x, y, box)
    if noise_source is None:
        noise_source = "defaulted" if noise_bound is None else "given"
    if noise_bound is None:
        noise_bound = 0.0
    if not noise_bound >= 0 or not np.isfinite(noise_bound):
        raise LipfitError(f"noise bound must be a finite number >= 0, got {noise_bound}")
    merged = merge_duplicates(x, y)
    if merged.merged:
        warnings.warn(f"merged {merged.merged} identical duplicate point(s)", LipfitWarning, stacklevel=2)
        x, y = x[merged.keep], y[merged.keep]
    names = tuple(output_names) or tuple(f"y{k + 1}" for k in range(y.shape[1]))
    if len(names) != y.shape[1]:
        raise LipfitError(f"{len(names)} output names for {y.shape[1]} output columns")
    if x.shape[0] >= 2:
        ld: LDataResult = (lipschitz_data(x, y, time_limit=time_limit) if scheduler is None
                           else _distributed_lipschitz_data(x, y, scheduler, time_limit))
        lo, hi, pair, method = ld.lower, ld.upper, ld.pair, ld.method
    else:
        lo = hi = 0.0
        pair, method = (0, 0), "single point"
    return Dataset(x, y, box, names, float(noise_bound), generator, domain_source, noise_source, lo, hi,
                   pair, method, dict(design or {}))


def _distributed_lipschitz_data(x: np.ndarray, y: np.ndarray, scheduler: str, time_limit: float | None) -> LDataResult:
    from .cluster import connect
    from .lipdata_dask import lipschitz_data_distributed

    client, _ = connect(scheduler, None)
    try:
        return lipschitz_data_distributed(x, y, client, time_limit=time_limit)
    finally:
        client.close()


def with_provenance(ds: Dataset, prov: dict[str, Any]) -> Dataset:
    return replace(ds, provenance=prov)
