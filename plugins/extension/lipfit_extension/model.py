"""What every extension method shares: the fit's tolerances, and the loaded model's checks.

Each method is one :class:`ExtensionModel` subclass (the ``{method: class}`` map is in
:mod:`.backend`): its ``fit_parameters`` makes the stored parameters and certificate from a
dataset, and an instance is the loaded model, which re-derives its certificate from those
parameters and refuses a file whose targets or constants are not what its fit makes.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from lipfit.plugin import Certificate, Dataset, LipfitError, ModelRecord, Predictor, Progress, UsageError


def per_sample_tolerance(ds: Dataset, factor: float) -> np.ndarray:
    """``--eps data:F``: F times each sample's noise bound eps_i (eps-bar where the dataset has
    no per-sample bounds), the same float64 numbers at the fit and on every load."""
    return factor * np.broadcast_to(np.asarray(ds.site_noise, dtype=np.float64), (ds.n_points,))


def recorded_tolerance(rec: ModelRecord) -> np.ndarray:
    """Each sample's tolerance as the record states it (``eps``, or ``eps_data`` times the
    dataset's eps_i), checked to be consistent; a file where it is not is refused."""
    eps = float(rec.config.get("eps", 0.0))
    if not (np.isfinite(eps) and eps >= 0):
        raise LipfitError(f"{rec.name}: the recorded eps {eps!r} is not a number >= 0 (the file is inconsistent)")
    factor = rec.config.get("eps_data")
    if factor is None:
        return np.full(rec.dataset.n_points, eps)
    if not (isinstance(factor, (int, float)) and np.isfinite(factor) and factor >= 0):
        raise LipfitError(f"{rec.name}: the recorded eps_data {factor!r} is not a number >= 0 (the file is inconsistent)")
    tol = per_sample_tolerance(rec.dataset, float(factor))
    if float(tol.max()) != eps:
        raise LipfitError(f"{rec.name}: the recorded eps {eps:g} is not the largest per-sample tolerance "
                          "(the file is inconsistent)")
    return tol


def chosen_constant(user_l: Any, needed: float, what: str) -> float:
    """``--lipschitz L`` when given (refused below what the data need), else the least constant."""
    if user_l is None:
        return float(needed)
    L = float(user_l)
    if not L >= needed * (1 - 1e-12):
        raise UsageError(f"--lipschitz {L:g} is below {what} = {needed:.6g}; an interpolant needs L >= it")
    return max(L, float(needed))


@dataclass(frozen=True)
class FitRequest:
    """What every method's fit gets: the data, each sample's tolerance (``tol``, its maximum
    ``eps``), the output norm, the user's ``--lipschitz`` (or None) and the backend's settings."""

    dataset: Dataset
    tol: np.ndarray | float
    eps: float
    output_norm: str
    lipschitz: Any
    options: Mapping[str, Any]
    progress: Progress


@dataclass(frozen=True)
class Fitted:
    """A method's fit: its configuration entries, stored parameters and certificate."""

    config: dict[str, Any]
    parameters: dict[str, np.ndarray]
    certificate: Certificate


class ExtensionModel(Predictor):
    """A loaded extension: the stored data points, targets and constants, checked on loading."""

    target_keys: ClassVar[tuple[str, ...]]
    """The parameters holding targets, each of the dataset's y shape."""
    supported_metrics: ClassVar[tuple[str, ...]]
    """The input metrics the method is exact and certified in (any weights)."""

    def __init__(self, rec: ModelRecord):
        ds = rec.dataset
        self.method, self.metric = rec.method, ds.metric
        self.n_in, self.n_out = ds.n_in, ds.n_out
        p = rec.parameters
        constants = np.asarray(p.get("constants", np.empty(0)), dtype=np.float64).ravel()
        for key in self.target_keys:
            if key not in p or np.shape(p[key]) != ds.y.shape:
                raise LipfitError(f"{rec.name}: extension parameter '{key}' is missing or has the wrong shape")
        if constants.size != self.n_constants() or not np.all(constants >= 0):
            raise LipfitError(f"{rec.name}: extension parameter 'constants' does not match the dataset")
        self.check_targets(rec, recorded_tolerance(rec))
        self._x, self._params, self._constants = ds.x, p, constants
        self._noisy = ds.noise_bound != 0 or bool(rec.config.get("eps", 0))
        self._certified = self.certificate_of(rec.name, ds.x, p, constants, ds.metric)

    @property
    def certified_lipschitz(self) -> float | None:
        return self._certified

    @classmethod
    @abstractmethod
    def fit_parameters(cls, req: FitRequest) -> Fitted:
        """The method's fit of ``req.dataset``."""

    @abstractmethod
    def n_constants(self) -> int:
        """How many constants the model stores."""

    @abstractmethod
    def check_targets(self, rec: ModelRecord, tol: np.ndarray) -> None:
        """Refuse a file whose stored targets are not what the fit makes of its dataset."""

    @staticmethod
    @abstractmethod
    def certificate_of(name: str, x: np.ndarray, params: dict, constants: np.ndarray, metric: Any) -> float:
        """The model's Lipschitz certificate from its own parameters, never read from the file."""
