"""``fit --input-weights auto``: the weights of the input metric, chosen by k-fold cross-validation.

A weight vector w defines the metric ||x|| = ||diag(w) x||_p, and an extension that is
1-Lipschitz in it satisfies |f(x) - f(x')| <= ||diag(w)(x - x')||_p: in l1, w_j is a per-input
Lipschitz constant.  So the weights carry both what matters (their ratios) and how smooth the fit
is (their scale), and the search scores each w by the K-fold CV MSE of the midpoint extension with
constant 1 in its metric, fitted within the least tolerance that constant allows (exact and fast:
milliseconds a fold for a few hundred points).

The search starts from the inputs' standard deviations (w_j = 1/sigma_j), brackets the overall
scale on a log grid, then runs two coordinate passes over log w_j (multipliers 1/256 to 16, the
smallest standing in for "irrelevant": weights stay > 0, so the metric stays a norm and L_data
stays finite), and refines the scale once more.  Every weight vector tried is recorded with its
score (``curve``).  The folds come from ``--seed``, so the choice is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from lipfit.data.dataset import Dataset
from lipfit.errors import UsageError
from lipfit.fitting import autotune
from lipfit.fitting.backend import Progress
from lipfit.metric import Metric, std_weights

#: the extension whose fits score a weight vector, and its constant
SCORED_BY = "midpoint"
_MULTIPLIERS = (1 / 256, 1 / 16, 1 / 4, 1 / 2, 2.0, 4.0, 16.0)
_SCALES = 13


@dataclass
class WeightSearch:
    """A finished search: every weight vector tried and its CV MSE."""

    metric: str
    folds: int
    seed: int
    weights: list[tuple[float, ...]] = field(default_factory=list)
    cv_mse: list[float] = field(default_factory=list)

    @property
    def best(self) -> int:
        return int(np.argmin(self.cv_mse))

    @property
    def chosen(self) -> tuple[float, ...]:
        return self.weights[self.best]

    def to_json(self) -> dict[str, Any]:
        return {"parameter": "input_weights", "metric": self.metric, "chosen": list(self.chosen),
                "folds": self.folds, "seed": self.seed, "cv_mse": self.cv_mse[self.best],
                "scored_by": f"{SCORED_BY} extension with constant 1 in the weighted metric",
                "curve": {"weights": [list(w) for w in self.weights], "cv_mse": list(self.cv_mse)}}


def search_weights(ds: Dataset, metric: str, folds: int, seed: int,
                   fit_fn: Callable[[Dataset, str, dict[str, Any]], Any], progress: Progress) -> WeightSearch:
    """Cross-validate the weights of ``metric`` on ``ds`` (see the module docstring);
    ``fit_fn(dataset, method, options)`` fits one fold and returns its predict function."""
    parts = autotune.fold_indices(ds.n_points, folds, seed)
    train = [np.setdiff1d(np.arange(ds.n_points), f) for f in parts]
    result = WeightSearch(metric, folds, seed)
    done: dict[tuple[float, ...], float] = {}

    def score(w: np.ndarray) -> float:
        key = tuple(float(v) for v in w)
        if key in done:
            return done[key]
        m = Metric(metric, key)
        errs = []
        for tr, held in zip(train, parts):
            sub = autotune._subset(replace(ds, metric=m), tr)
            eps = autotune._tolerance_for(sub.x, sub.y, 1.0, 0.0, m)
            pred = fit_fn(sub, SCORED_BY, {"lipschitz": 1.0, "eps": eps})
            errs.append(float(((pred(ds.x[held]) - ds.y[held]) ** 2).sum(axis=1).mean()))
        done[key] = float(np.mean(errs))
        result.weights.append(key)
        result.cv_mse.append(done[key])
        progress({"stage": "cross-validating input weights", "cv_mse": done[key], "step": len(done)})
        return done[key]

    def best_of(cands: list[np.ndarray], current: np.ndarray) -> np.ndarray:
        scores = [score(c) for c in cands]
        k = int(np.argmin(scores))
        return cands[k] if scores[k] < score(current) else current

    base = np.asarray(std_weights(ds.x))
    top = float(ds.in_metric(Metric(metric, tuple(base))).lipschitz_data_upper) or 1.0
    # the overall scale: constant 1 in metric s w is constant s in metric w
    scales = np.geomspace(1e-3 * top, top, _SCALES)
    w = best_of([s * base for s in scales], scales[-1] * base)
    for _ in range(2):
        for j in range(ds.n_in):
            cands = []
            for f in _MULTIPLIERS:
                c = w.copy()
                c[j] *= f
                cands.append(c)
            w = best_of(cands, w)
    w = best_of([f * w for f in (0.5, 2 ** -0.5, 2 ** 0.5, 2.0)], w)
    if not np.isfinite(min(result.cv_mse)):
        raise UsageError("no input weights could be cross-validated")
    return result
