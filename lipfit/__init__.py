"""lipfit: Lipschitz-minimal interpolation with certified Lipschitz constants and error bounds.

Every CLI stage is a function here with the CLI's options as keywords (imported lazily, so
``import lipfit`` stays cheap; torch loads only when a LipNet is used)::

    import lipfit
    ds = lipfit.sample("examples/box.yaml", n=500, grid=3, seed=0)
    model = lipfit.fit(ds, method="kirszbraun")
    model.certified_lipschitz, model.certify()["lipschitz"], model.bound(check=True)
    y, bar, certified = model.predict([[0.1, 0.2]], return_bound=True)
    model.save("model.h5"); lipfit.load("model.h5")

Data from arrays: ``lipfit.from_arrays(x, y, domain=..., noise_bound=...)``; scikit-learn
estimators: :mod:`lipfit.sklearn`.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from ._version import __version__

_EXPORTS = {
    "Box": "domain", "load_domain": "domain", "parse_domain": "domain",
    "System": "systems", "resolve_generator": "systems", "registered_systems": "systems",
    "SampleRequest": "sampling", "plan_sample": "sampling", "sample": "api",
    "from_arrays": "api", "load": "api", "Model": "fitted",
    "import_dataset": "sampling",
    "Dataset": "dataset", "make_dataset": "dataset",
    "lipschitz_data": "lipdata", "lipschitz_data_reference": "lipdata",
    "read_dataset": "artifacts", "write_dataset": "artifacts",
    "ModelRecord": "model", "Certificate": "model", "read_model": "model", "write_model": "model",
    "fit": "api",
    "discover": "backend", "load_backend": "backend", "load_predictor": "backend",
    "register_backend": "backend", "unregister_backend": "backend",
    "certify_record": "certify",
    "empirical_lipschitz": "empirical",
    "simulate_dynamics": "simulate:simulate",
    "covering_radius": "covering", "weighted_covering": "covering",
    "bound_model": "bounds", "pointwise_bound": "bounds", "plan_samples": "bounds",
    "probable_covering_radius": "bounds",
    "predict_with_bound": "predict",
    "LipfitError": "errors", "UsageError": "errors", "LipfitWarning": "errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module, _, attr = _EXPORTS[name].partition(":")
        return getattr(import_module(f".{module}", __name__), attr or name)
    raise AttributeError(f"module 'lipfit' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
