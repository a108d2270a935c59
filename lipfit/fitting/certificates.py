"""A model's proven global Lipschitz bounds: its backend's certificate and any extra ones.

Each bound is global (valid on all of R^n) and proven by the backend in the arithmetic it
states; :func:`best_certificate` is the least of them.
"""

from __future__ import annotations

from typing import Any

from lipfit.fitting.sdk import Predictor


def certified_bounds(pred: Predictor) -> list[dict[str, Any]]:
    bounds = []
    if pred.certified_lipschitz is not None:
        bounds.append({"value": float(pred.certified_lipschitz), "method": "backend certificate",
                       "domain": "global", "certified": True})
    for b in pred.certificates():
        if b.get("value") is not None:
            bounds.append({**b, "domain": "global", "certified": True})
    return bounds


def best_certificate(pred: Predictor) -> dict[str, Any] | None:
    """The least proven global Lipschitz bound of a model, among its backend certificate and any
    extra ones it offers (an MLP's product / ECLipsE-Fast / LipSDP-Neuron), or None."""
    return min(certified_bounds(pred), key=lambda b: b["value"], default=None)
