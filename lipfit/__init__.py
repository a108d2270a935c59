"""lipfit: Lipschitz-minimal interpolation with certified Lipschitz constants and error bounds.

Every CLI stage is a plain function here (imported lazily, so ``import lipfit`` stays cheap)::

    from lipfit import load_domain, plan_sample, sample, fit, certify_record, bound_model
    ds = sample(plan_sample(load_domain("examples/box.yaml"), None, False, 3, 500, "uniform", None, 0))
    model = fit(ds, "kirszbraun")
    row = certify_record(model)
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from ._version import __version__

_EXPORTS = {
    "Box": "domain", "load_domain": "domain", "parse_domain": "domain",
    "System": "systems", "resolve_generator": "systems", "registered_systems": "systems",
    "SampleRequest": "sampling", "plan_sample": "sampling", "sample": "sampling",
    "import_dataset": "sampling",
    "Dataset": "dataset", "make_dataset": "dataset",
    "lipschitz_data": "lipdata", "lipschitz_data_reference": "lipdata",
    "read_dataset": "artifacts", "write_dataset": "artifacts",
    "ModelRecord": "model", "Certificate": "model", "read_model": "model", "write_model": "model",
    "fit": "fitting",
    "discover": "backend", "load_backend": "backend", "load_predictor": "backend",
    "register_backend": "backend", "unregister_backend": "backend",
    "certify_record": "certify",
    "empirical_lipschitz": "empirical",
    "simulate_dynamics": "simulate:simulate",
    "covering_radius": "covering", "weighted_covering": "covering",
    "bound_model": "bounds", "pointwise_bound": "bounds", "plan_samples": "bounds",
    "probable_covering_radius": "bounds",
    "predict_with_bound": "predict",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module, _, attr = _EXPORTS[name].partition(":")
        return getattr(import_module(f".{module}", __name__), attr or name)
    raise AttributeError(f"module 'lipfit' has no attribute '{name}'")
