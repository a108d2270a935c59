"""lipfit 0.2's module paths, kept working after the move into subpackages (lipfit 0.3).

``import lipfit.model`` (and every other 0.2 module path) gives a module that serves the same
objects from their new home, with a :class:`DeprecationWarning` naming it; the 0.2 modules
whose names are packages now (``lipfit.bounds``, ``lipfit.certify``, ...) serve their 0.2
names from the package (:func:`package_getattr`).  Nothing here imports lipfit at module level.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings
from collections.abc import Callable
from typing import Any

#: 0.2 module (under lipfit.) -> the modules that hold its names now
MOVED: dict[str, tuple[str, ...]] = {old: tuple(new.split()) for old, new in {
    "dataset": "lipfit.data.dataset", "sampling": "lipfit.data.sampling", "importing": "lipfit.data.importing",
    "lipdata": "lipfit.data.lipdata", "lipdata_dask": "lipfit.data.lipdata_dask",
    "artifacts": "lipfit.files.hdf5 lipfit.data.dataset", "atomic": "lipfit.files.atomic",
    "provenance": "lipfit.files.provenance", "backend": "lipfit.fitting.backend",
    "autotune": "lipfit.fitting.autotune", "model": "lipfit.fitting.record",
    "empirical": "lipfit.certify.empirical", "metrics": "lipfit.certify.metrics",
    "covering": "lipfit.bounds.covering", "data_bound": "lipfit.bounds.data_bound",
    "contraction": "lipfit.bounds.contraction", "invariance": "lipfit.bounds.invariance",
    "assumptions": "lipfit.bounds.assumptions", "lg_estimate": "lipfit.bounds.lg_estimate",
    "system": "lipfit.systems.system", "system_library": "lipfit.systems.library",
    "integrate": "lipfit.dynamics.integrators", "simulate": "lipfit.dynamics.simulate",
    "trajectories": "lipfit.dynamics.trajectory_file", "stream": "lipfit.predict.stream",
    "export_onnx": "lipfit.export.onnx_graph", "export_torch": "lipfit_lipnet.export_torch",
    "sweep_spec": "lipfit.sweep.spec", "rigor": "lipfit.exact.rigor", "partition": "lipfit.exact.partition",
    "cones": "lipfit.exact.cones", "branch_bound": "lipfit.exact.branch_bound", "graph": "lipfit.exact.graph",
    "forward_error": "lipfit.exact.forward_error", "report": "lipfit.render.report",
    "describe": "lipfit.render.describe", "plots": "lipfit.render.plots",
    "interrupt": "lipfit.runtime.interrupt", "cluster": "lipfit.runtime.cluster",
}.items()}

#: 0.2 modules that are packages now -> the modules that hold their 0.2 names
PACKAGES: dict[str, tuple[str, ...]] = {
    "lipfit.bounds": ("lipfit.bounds.stage",),
    "lipfit.certify": ("lipfit.certify.stage", "lipfit.certify.certificates"),
    "lipfit.predict": ("lipfit.predict.stage",),
    "lipfit.export": ("lipfit.export.stage",),
    "lipfit.sweep": ("lipfit.sweep.run",),
    "lipfit.fitting": ("lipfit.fitting.stage",),
    "lipfit.systems": ("lipfit.systems.registry",),
}


def _lookup(homes: tuple[str, ...], name: str, old: str) -> Any:
    for home in homes:
        module = importlib.import_module(home)
        if hasattr(module, name):
            return getattr(module, name)
    raise AttributeError(f"module '{old}' has no attribute '{name}' (lipfit 0.3 moved it to {', '.join(homes)})")


class _Moved(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the 0.2 paths only; everything else is left to the other finders."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        prefix, _, old = fullname.partition(".")
        if prefix != "lipfit" or old not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        homes = MOVED[spec.name.partition(".")[2]]
        warnings.warn(f"{spec.name} is {' and '.join(homes)} since lipfit 0.3; the old path goes in 0.4",
                      DeprecationWarning, stacklevel=2)
        module = types.ModuleType(spec.name, f"lipfit 0.2's {spec.name}: see {', '.join(homes)}.")
        module.__getattr__ = lambda name: _lookup(homes, name, spec.name)  # type: ignore[method-assign]
        return module

    def exec_module(self, module: types.ModuleType) -> None:
        return None


def install() -> None:
    """Put the finder last on ``sys.meta_path`` (once): real modules always win."""
    if not any(isinstance(f, _Moved) for f in sys.meta_path):
        sys.meta_path.append(_Moved())


def package_getattr(package: str) -> Callable[[str], Any]:
    """A package's ``__getattr__`` serving its 0.2 module's names (with a DeprecationWarning).
    Submodules and dunder names are never forwarded, so ``from package import submodule`` and
    attribute probes import nothing."""
    homes = PACKAGES[package]

    def __getattr__(name: str) -> Any:
        if name.startswith("__") or importlib.util.find_spec(f"{package}.{name}") is not None:
            raise AttributeError(f"module '{package}' has no attribute '{name}'")
        value = _lookup(homes, name, package)
        warnings.warn(f"{package}.{name} is {value.__module__ if hasattr(value, '__module__') else homes[0]}"
                      f".{name} since lipfit 0.3; the old path goes in 0.4", DeprecationWarning, stacklevel=2)
        return value

    return __getattr__
