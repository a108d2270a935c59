"""The backend protocol and plugin discovery.

A backend is one object registered in the entry-point group ``lipfit.backends``.  So that
``lipfit backends`` and ``--method`` resolution need no import, a distribution also lists the
backend's methods and layers as entry-point *names* in the groups ``lipfit.methods`` and
``lipfit.layers``, written ``<backend>.<name>`` (their values are never loaded).  Only the backend
that a command uses is imported; a broken plugin warns and the others still work
(``LIPFIT_STRICT_PLUGINS=1`` re-raises instead).
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from lipfit.errors import LipfitError, LipfitWarning, unknown_choice

if TYPE_CHECKING:
    from lipfit.data.dataset import Dataset
    from lipfit.fitting.record import ModelRecord

Progress = Callable[[dict[str, Any]], None]
"""Called by a backend during a fit with a dict of figures (e.g. {"step": 10, "eta": 4.9})."""


@runtime_checkable
class Predictor(Protocol):
    """A loaded model: batched evaluation, and what it can prove about itself."""

    n_in: int
    n_out: int

    def predict(self, x: np.ndarray) -> np.ndarray:
        """(N, n) float64 -> (N, m) float64."""
        ...

    @property
    def certified_lipschitz(self) -> float | None:
        """A proven global Lipschitz upper bound (Euclidean norms), or None."""
        ...

    # Optional: ``evaluation_error(lo, hi) -> float | None``, a proven bound on
    # sup_{x in [lo, hi]} ||predict(x) - f(x)||_2 with f the exact-arithmetic function the
    # certificate describes (:mod:`lipfit.exact.forward_error`).  A predictor without it (or returning
    # None) gets no certified sup error bound: its delivered values are not known to be close to
    # the certified function (:func:`evaluation_error`).


def evaluation_error(pred: Any, lo: np.ndarray, hi: np.ndarray) -> float | None:
    """The predictor's proven bound on its float evaluation error over the box [lo, hi], or None
    when its backend offers none."""
    fn = getattr(pred, "evaluation_error", None)
    if not callable(fn):
        return None
    value = fn(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    return None if value is None or not np.isfinite(value) else float(value)


@dataclass(frozen=True)
class Tuning:
    """How ``fit --eps auto`` and ``fit --lipschitz auto`` search one method (a backend declares
    one per method that takes either, in its ``tuning`` mapping; a method without one takes
    neither).

    A candidate value is scored by the K-fold CV MSE of fits of ``eps_scored_by``: the method
    itself, or a fast method of any backend standing in for it (a LipNet's eps is scored by the
    midpoint extension: one fit per candidate and fold would take minutes each).  The search is
    a log grid of ``grid`` values, widened while the best is at its top, then ``rounds``
    refinements of ``per_round`` values between the best one's neighbours (the scoring method's
    own declaration gives the shape); ``fold_options`` are added to every fold fit."""

    eps_scored_by: str | None = None
    """The method whose fits score a tolerance (None: ``--eps auto`` does not apply)."""
    lipschitz: bool = False
    """``--lipschitz auto`` applies (the method takes a Lipschitz constant)."""
    lipschitz_through_eps: bool = False
    """The least tolerance for a given constant has no closed form (Euclidean Kirszbraun):
    ``--lipschitz auto`` searches the same trade-off by eps and reports the constant reached."""
    grid: int = 13
    rounds: int = 2
    per_round: int = 5
    fold_options: dict[str, Any] = field(default_factory=dict)
    fold_keeps: tuple[str, ...] = ()
    """The user's options that every fold fit keeps (the others are the final fit's only)."""


class Backend(Protocol):
    """A fitting backend (see :mod:`lipfit.plugin` for the optional ``tuning`` mapping of
    {method: :class:`Tuning`} and ``setup_label(record)``)."""

    name: str
    methods: tuple[str, ...]
    """The first is the default when only ``--backend`` is given."""
    layers: tuple[str, ...]
    options: frozenset[str]
    """Fit options the backend understands (besides ``method``)."""

    def fit(self, dataset: "Dataset", method: str, options: dict[str, Any], progress: Progress) -> "ModelRecord":
        ...

    def load(self, record: "ModelRecord") -> Predictor:
        ...


@dataclass(frozen=True)
class BackendInfo:
    """What the entry-point metadata says about a backend (nothing imported)."""

    name: str
    distribution: str
    version: str
    methods: tuple[str, ...]
    layers: tuple[str, ...]
    entry_point: EntryPoint | None = None

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "distribution": self.distribution, "version": self.version,
                "methods": list(self.methods), "layers": list(self.layers)}


_IN_PROCESS: dict[str, tuple[BackendInfo, Any]] = {}


def register_backend(obj: Any, distribution: str = "(in-process)", version: str = "") -> None:
    """Register a backend object directly (tests, notebooks); :func:`unregister_backend` undoes it."""
    info = BackendInfo(obj.name, distribution, version, tuple(obj.methods), tuple(obj.layers))
    _IN_PROCESS[obj.name] = (info, obj)


def unregister_backend(name: str) -> None:
    _IN_PROCESS.pop(name, None)


def _names(eps, backend: str) -> tuple[str, ...]:
    prefix = backend + "."
    return tuple(sorted({ep.name[len(prefix):] for ep in eps if ep.name.startswith(prefix)}))


@lru_cache(maxsize=8)
def _installed(path: tuple[str, ...]) -> tuple[tuple[str, BackendInfo], ...]:
    """The entry-point backends visible on this ``sys.path`` (scanning the installed metadata
    takes about 0.1 s, so it is done once per path; a changed ``sys.path`` scans again)."""
    methods, layers = entry_points(group="lipfit.methods"), entry_points(group="lipfit.layers")
    found = []
    for ep in entry_points(group="lipfit.backends"):
        dist = getattr(ep, "dist", None)
        found.append((ep.name, BackendInfo(ep.name, dist.name if dist is not None else "?",
                                           dist.version if dist is not None else "?",
                                           _names(methods, ep.name), _names(layers, ep.name), ep)))
    return tuple(found)


def discover() -> dict[str, BackendInfo]:
    """All installed backends, from metadata only (and those registered in this process)."""
    found = dict(_installed(tuple(sys.path)))
    for name, (info, _) in _IN_PROCESS.items():
        found[name] = info
    return dict(sorted(found.items()))


def backend_for_method(method: str) -> str:
    """The backend that provides ``method`` (method names are unique across backends)."""
    owners = {m: b.name for b in discover().values() for m in b.methods}
    if method not in owners:
        raise unknown_choice("method", method, owners)
    return owners[method]


def load_backend(name: str) -> Backend:
    """Import and return the backend object registered as ``name``."""
    if name in _IN_PROCESS:
        return _IN_PROCESS[name][1]
    infos = discover()
    if name not in infos:
        raise unknown_choice("backend", name, infos)
    ep = infos[name].entry_point
    assert ep is not None
    try:
        obj = ep.load()
    except Exception as exc:
        if os.environ.get("LIPFIT_STRICT_PLUGINS") == "1":
            raise
        raise LipfitError(f"backend '{name}' failed to load: {type(exc).__name__}: {exc}") from exc
    return obj() if isinstance(obj, type) else obj


def tuning_of(impl: Any, method: str) -> Tuning | None:
    """The :class:`Tuning` a backend declares for ``method``, or None."""
    return (getattr(impl, "tuning", None) or {}).get(method)


def setup_label(impl: Any, rec: "ModelRecord") -> str:
    """The "setup" column of ``certify`` for a model: the backend's own ``setup_label(rec)``, or
    the method and its tolerance."""
    label = getattr(impl, "setup_label", None)
    if callable(label):
        return str(label(rec))
    eps, factor = rec.config.get("eps"), rec.config.get("eps_data")
    if factor is not None:  # per-sample tolerances (fit --eps data:F)
        return rec.method + (" eps=data" if factor == 1 else f" eps=data:{factor:g}")
    return rec.method + (f" eps={eps:g}" if eps else "")


def check_plugins() -> dict[str, str]:
    """Import every backend; warn about, and return {name: error} for, those that fail."""
    problems = {}
    for name in discover():
        try:
            load_backend(name)
        except LipfitError as exc:
            problems[name] = str(exc)
            warnings.warn(str(exc), LipfitWarning, stacklevel=2)
    return problems


def backend_rows(check: bool = False) -> list[dict[str, Any]]:
    """The `backends` command as a function: each installed backend (from plugin metadata); with
    ``check``, each is imported too and ``ok`` says whether that worked."""
    infos = discover()
    broken = set(check_plugins()) if check else set()
    return [dict(i.to_json(), **({"ok": i.name not in broken} if check else {})) for i in infos.values()]


def load_predictor(record: "ModelRecord") -> Predictor:
    """Rebuild a model from its record through the backend that made it.  A file naming a backend
    that is not installed, or a method its backend does not have, is bad data (exit 1)."""
    infos = discover()
    if record.backend not in infos and record.backend not in _IN_PROCESS:
        raise LipfitError(f"the model was made by backend '{record.backend}', which is not installed "
                          f"(installed: {', '.join(sorted(infos)) or 'none'})")
    impl = load_backend(record.backend)
    if record.method not in impl.methods:
        raise LipfitError(f"the model's method '{record.method}' is not a method of backend "
                          f"'{record.backend}' (it has: {', '.join(impl.methods)})")
    try:
        return impl.load(record)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, RuntimeError) as exc:
        # everything load() reads comes from the file: a damaged file, not a bug, is the likely cause
        raise LipfitError(f"the model's configuration or parameters are invalid for backend "
                          f"'{record.backend}' ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from exc
