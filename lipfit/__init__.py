"""lipfit: Lipschitz-minimal interpolation with certified Lipschitz constants and error bounds.

The object API (imported lazily, so ``import lipfit`` stays cheap; torch loads only when a
LipNet is used)::

    import lipfit
    ds = lipfit.sample("examples/box.yaml", n=500, grid=3, seed=0)
    model = lipfit.fit(ds, method="kirszbraun")
    model.certified_lipschitz, model.certify()["lipschitz"], model.bound(check=True)
    y, bar, certified = model.predict([[0.1, 0.2]], return_bound=True)
    model.save("model.h5"); lipfit.load("model.h5")

Data from arrays: ``lipfit.from_arrays(x, y, domain=..., noise_bound=...)``; scikit-learn
estimators: :mod:`lipfit.sklearn`; the record-level stage functions (what each command calls):
:mod:`lipfit.stages`; what a backend plugin imports: :mod:`lipfit.plugin`.  These four modules are
lipfit's public surface; every other module is internal and may change between releases.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from lipfit._version import __version__

if TYPE_CHECKING:  # the same names, statically, for type checkers and IDEs
    from lipfit.api import fit, from_arrays, load, next_points, sample
    from lipfit.data.dataset import Dataset
    from lipfit.domain import Box
    from lipfit.errors import LipfitError, LipfitWarning, UsageError
    from lipfit.fitted import Model

#: the object API: name -> module that defines it
_API = {
    "sample": "lipfit.api", "fit": "lipfit.api", "load": "lipfit.api", "from_arrays": "lipfit.api",
    "next_points": "lipfit.api",
    "Model": "lipfit.fitted", "Dataset": "lipfit.data.dataset", "Box": "lipfit.domain",
    "LipfitError": "lipfit.errors", "UsageError": "lipfit.errors", "LipfitWarning": "lipfit.errors",
}

__all__ = ["__version__", "sample", "fit", "load", "from_arrays", "next_points", "Model", "Dataset", "Box",
           "LipfitError", "UsageError", "LipfitWarning"]


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(import_module(_API[name]), name)
    raise AttributeError(f"module 'lipfit' has no attribute '{name}' (the record-level functions are in "
                         "lipfit.stages, the plugin SDK in lipfit.plugin)")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
