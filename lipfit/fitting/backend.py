"""Plugin discovery: which backends are installed, loading one, and loading a model's.

A backend is one object registered in the entry-point group ``lipfit.backends``.  So that
``lipfit backends`` and ``--method`` resolution need no import, a distribution also lists the
backend's methods and layers as entry-point *names* in the groups ``lipfit.methods`` and
``lipfit.layers``, written ``<backend>.<name>`` (their values are never loaded).  Only the backend
that a command uses is imported; a broken plugin warns and the others still work
(``LIPFIT_STRICT_PLUGINS=1`` re-raises instead).  What a backend is: :mod:`lipfit.fitting.sdk`.
"""

from __future__ import annotations

import os
import sys
import warnings
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import EntryPoint, entry_points
from typing import TYPE_CHECKING, Any

import numpy as np

from lipfit.errors import LipfitError, LipfitWarning, unknown_choice
from lipfit.fitting.corrected import ResidualCorrected
from lipfit.fitting.sdk import Backend, Predictor, Progress, Tuning, check_backend, check_predictor

if TYPE_CHECKING:
    from lipfit.fitting.record import ModelRecord

__all__ = ["Backend", "BackendInfo", "Predictor", "Progress", "Tuning", "backend_for_method", "backend_rows",
           "check_plugins", "discover", "evaluation_error", "load_backend", "load_predictor", "register_backend",
           "unregister_backend"]

def evaluation_error(pred: Predictor, lo: np.ndarray, hi: np.ndarray) -> float | None:
    """The predictor's proven bound on its float evaluation error over the box [lo, hi], or None
    when its backend offers none."""
    value = pred.evaluation_error(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    return None if value is None or not np.isfinite(value) else float(value)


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
    """Register a backend (a :class:`Backend` subclass or instance) directly, in this process
    (tests, notebooks); it is checked now (:func:`~lipfit.fitting.sdk.check_backend`), and
    :func:`unregister_backend` undoes it."""
    name = getattr(obj, "name", None)
    backend = check_backend(obj, name if isinstance(name, str) else "?")
    info = BackendInfo(backend.name, distribution, version or backend.version, backend.methods, backend.layers)
    _IN_PROCESS[backend.name] = (info, backend)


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


@lru_cache(maxsize=None)
def _loaded(name: str, ep: EntryPoint) -> Backend:
    """The checked backend of an entry point (imported and checked once per process)."""
    try:
        obj = ep.load()
    except Exception as exc:
        if os.environ.get("LIPFIT_STRICT_PLUGINS") == "1":
            raise
        raise LipfitError(f"backend '{name}' failed to load: {type(exc).__name__}: {exc}") from exc
    return check_backend(obj, name)


def load_backend(name: str) -> Backend:
    """Import, check and return the backend registered as ``name``: one that does not subclass
    :class:`Backend`, lacks a required method or attribute, or whose methods differ from those
    its package metadata lists, is a :class:`LipfitError` naming the problem."""
    if name in _IN_PROCESS:
        return _IN_PROCESS[name][1]
    infos = discover()
    if name not in infos:
        raise unknown_choice("backend", name, infos)
    info = infos[name]
    assert info.entry_point is not None
    backend = _loaded(name, info.entry_point)
    if set(backend.methods) != set(info.methods) or set(backend.layers) != set(info.layers):
        raise LipfitError(f"backend '{name}' has methods ({', '.join(backend.methods)}) and layers "
                          f"({', '.join(backend.layers)}) but its package metadata lists ({', '.join(info.methods)}) "
                          f"and ({', '.join(info.layers)}) under lipfit.methods / lipfit.layers; make them agree")
    return backend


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
    """Rebuild a model from its record through the backend that made it (with its residual
    extension added, if it has one: :mod:`lipfit.fitting.residual`).  A file naming a backend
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
        pred = check_predictor(impl.load(record), record.backend)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, RuntimeError) as exc:
        # everything load() reads comes from the file: a damaged file, not a bug, is the likely cause
        raise LipfitError(f"the model's configuration or parameters are invalid for backend "
                          f"'{record.backend}' ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from exc
    if record.residual is None:
        return pred
    return ResidualCorrected(pred, load_predictor(record.residual))
