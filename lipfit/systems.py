"""Generators g: R^n -> R^m, looked up by name.

Three sources, in this order:
1. the built-in systems of :mod:`lipfit.system_library`;
2. third-party systems registered in the entry-point group ``lipfit.systems`` (a :class:`System`
   or a plain callable);
3. a user's own callable named on the command line as ``module:function`` or
   ``path/to/file.py:function``.  Such a spec is imported only by :func:`resolve_generator` when
   the caller passes ``allow_import=True`` (the CLI does that only for a value the user typed);
   a name read from a file's metadata is never imported.

A generator takes an (N, n) float64 array and returns (N, m), or (N,) for a scalar output.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from .domain import Box
from .errors import LipfitError, LipfitWarning, unknown_choice

Array = np.ndarray


@dataclass(frozen=True)
class System:
    """A named generator with what is known about it.

    ``lipschitz(box)`` returns the *exact* Euclidean Lipschitz constant of ``func`` on ``box``
    where it is known in closed form (None otherwise); ``jacobian`` maps (N, n) -> (N, m, n).
    """

    name: str
    func: Callable[[Array], Array]
    n_in: int | None = None
    n_out: int | None = None
    domain: Box | None = None
    lipschitz: Callable[[Box], float | None] | None = None
    jacobian: Callable[[Array], Array] | None = None
    description: str = ""
    affine_jacobian: bool = False
    """True when the Jacobian is affine in x (vertex checks on a box are then exact)."""

    def __call__(self, x: Array) -> Array:
        return evaluate(self, x)

    def known_lipschitz(self, box: Box) -> float | None:
        return None if self.lipschitz is None else self.lipschitz(box)


def evaluate(system: System, x: Array) -> Array:
    """Evaluate ``system`` on (N, n) inputs and return a finite (N, m) float64 array."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if system.n_in is not None and x.shape[1] != system.n_in:
        raise LipfitError(
            f"generator '{system.name}' takes {system.n_in} inputs, the domain has {x.shape[1]}"
        )
    try:
        y = np.asarray(system.func(x), dtype=np.float64)
    except LipfitError:
        raise
    except Exception as exc:  # a user's function failed: report it as data, not a crash
        raise LipfitError(f"generator '{system.name}' failed: {type(exc).__name__}: {exc}") from exc
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != x.shape[0]:
        raise LipfitError(
            f"generator '{system.name}' returned shape {y.shape} for {x.shape[0]} points; "
            "expected (N, m) or (N,)"
        )
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(y), axis=1))[0])
        raise LipfitError(f"generator '{system.name}' returned a non-finite value at row {bad}")
    return y


_THIRD_PARTY: dict[str, System] | None = None


def _entry_point_systems() -> dict[str, System]:
    global _THIRD_PARTY
    if _THIRD_PARTY is None:
        found: dict[str, System] = {}
        for ep in entry_points(group="lipfit.systems"):
            try:
                obj = ep.load()
            except Exception as exc:  # a broken plugin must not break the others
                warnings.warn(f"lipfit: system plugin '{ep.name}' failed to load: {exc}", LipfitWarning, stacklevel=2)
                continue
            found[ep.name] = obj if isinstance(obj, System) else System(ep.name, obj)
        _THIRD_PARTY = found
    return _THIRD_PARTY


def registered_systems() -> dict[str, System]:
    """All systems that can be named without importing user code."""
    from .system_library import BUILTIN_SYSTEMS

    return {**_entry_point_systems(), **BUILTIN_SYSTEMS}


def _import_user_callable(spec: str) -> System:
    target, _, attr = spec.rpartition(":")
    if not target or not attr:
        raise LipfitError(f"generator '{spec}': expected module:function or file.py:function")
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise LipfitError(f"generator '{spec}': file '{path}' does not exist")
        mod_name = f"_lipfit_user_{abs(hash(str(path.resolve())))}"
        module_spec = importlib.util.spec_from_file_location(mod_name, path)
        if module_spec is None or module_spec.loader is None:
            raise LipfitError(f"generator '{spec}': cannot import '{path}'")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:
            raise LipfitError(f"generator '{spec}': importing '{path}' failed: {exc}") from exc
    else:
        try:
            module = importlib.import_module(target)
        except Exception as exc:
            raise LipfitError(f"generator '{spec}': cannot import module '{target}': {exc}") from exc
    func = getattr(module, attr, None)
    if func is None:
        raise LipfitError(f"generator '{spec}': '{target}' has no attribute '{attr}'")
    if isinstance(func, System):
        return func
    if not callable(func):
        raise LipfitError(f"generator '{spec}': '{attr}' is not callable")
    return System(spec, func)


def resolve_generator(name: str, allow_import: bool = False) -> System:
    """Look a generator up by registered name; import ``module:function`` only if allowed."""
    systems = registered_systems()
    if name in systems:
        return systems[name]
    if ":" in name:
        if not allow_import:
            raise LipfitError(
                f"generator '{name}' is user code; lipfit imports it only when named with --generator"
            )
        return _import_user_callable(name)
    raise unknown_choice("generator", name, list(systems) + ["module:function", "file.py:function"])
