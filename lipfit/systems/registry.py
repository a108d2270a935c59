"""Generators g: R^n -> R^m, looked up by name.

Three sources, in this order:
1. the built-in systems of :mod:`lipfit.systems.library`;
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
from importlib.metadata import entry_points
from pathlib import Path

from lipfit.errors import LipfitError, LipfitWarning, unknown_choice
from lipfit.systems.library import BUILTIN_SYSTEMS
from lipfit.systems.system import Array, System, evaluate

__all__ = ["Array", "System", "evaluate", "registered_systems", "resolve_generator"]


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
