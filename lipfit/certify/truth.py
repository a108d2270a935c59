"""The true function, when one is known: which it is, and the largest error observed against it.

What :func:`check_bound` reports is observed (dense uniform points and a local search): a lower
bound on the sup error, never a certificate.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lipfit.domain import Box
from lipfit.systems.registry import evaluate, registered_systems, resolve_generator


def check_bound(pred, system, box: Box, seed: int = 0, n: int = 20000) -> dict[str, Any]:
    """Observed sup error: a dense uniform test set, then a local search from its worst points."""
    rng = np.random.default_rng(seed)
    pts = np.vstack([box.lo + rng.random((n, box.dim)) * box.widths, box.vertices()])
    err = np.linalg.norm(pred.predict(pts) - evaluate(system, pts), axis=1)
    worst = pts[np.argsort(-err)[:16]]
    w_err = np.sort(err)[::-1][:16]
    step = 0.05 * box.widths
    for _ in range(40):  # random local search: keep moves that increase the error
        cand = np.clip(worst + rng.normal(size=worst.shape) * step, box.lo, box.hi)
        ce = np.linalg.norm(pred.predict(cand) - evaluate(system, cand), axis=1)
        better = ce > w_err
        worst[better], w_err[better] = cand[better], ce[better]
        step = step * 0.9
    k = int(np.argmax(w_err))
    observed = max(float(err.max()), float(w_err[k]))
    return {"n": int(pts.shape[0]), "observed_sup_error": observed,
            "argmax": (worst[k] if w_err[k] >= err.max() else pts[int(np.argmax(err))]).tolist()}


def true_function(generator: str | None, recorded: str | None):
    """The true function a bound is checked against: the one the caller named (user code is
    imported, since it was named), else the dataset's recorded generator when it is registered;
    None when neither is known."""
    if generator is not None:
        return resolve_generator(generator, allow_import=True)
    return registered_systems().get(recorded) if recorded else None
