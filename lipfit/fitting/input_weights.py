"""``fit --input-weights auto``: the weights of the input metric, chosen by k-fold cross-validation.

A weight vector w defines the metric ||x|| = ||diag(w) x||_p, and an extension that is
1-Lipschitz in it satisfies |f(x) - f(x')| <= ||diag(w)(x - x')||_p: in l1, w_j is a per-input
Lipschitz constant.  So the weights carry both what matters (their ratios) and how smooth the fit
is (their scale), and the search scores each w by the K-fold CV MSE of the midpoint extension with
constant 1 in its metric, fitted within the least tolerance that constant allows,
eps = max_ijk (|y_ik - y_jk| - ||x_i - x_j||)_+ / 2 over the fold's training pairs, and the mean of
McShane's min_i (y_ik + eps + ||x - x_i||) and Whitney's max_i (y_ik - eps - ||x - x_i||) at the
held-out points — the extension backend's ``midpoint`` with ``--lipschitz 1``, computed here from
one matrix of pairwise distances per candidate that all folds share.  Above
:data:`MAX_POINTS` points the search runs on a seeded subsample of that many.

The search starts from the inputs' standard deviations (w_j = 1/sigma_j), brackets the overall
scale on a log grid, then runs two coordinate passes over log w_j (multipliers 1/256 to 16, the
smallest standing in for "irrelevant": weights stay > 0, so the metric stays a norm and L_data
stays finite), and refines the scale once more.  Every weight vector tried is recorded with its
score (``curve``).  The folds come from ``--seed``, so the choice is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lipfit.data.dataset import Dataset
from lipfit.data.lipdata import lipschitz_data
from lipfit.errors import UsageError
from lipfit.fitting import autotune
from lipfit.fitting.backend import Progress
from lipfit.metric import Metric, std_weights

#: the extension whose fits score a weight vector, and its constant
SCORED_BY = "midpoint"
_MULTIPLIERS = (1 / 256, 1 / 16, 1 / 4, 1 / 2, 2.0, 4.0, 16.0)
_SCALES = 13
#: the search's largest sample (a seeded subsample above it): the distance matrix is N^2
MAX_POINTS = 3000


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


def _midpoint_cv(d: np.ndarray, y: np.ndarray, parts: list[np.ndarray]) -> float:
    """The K-fold CV MSE of the constant-1 midpoint extension, from the distance matrix ``d``."""
    n = y.shape[0]
    errs = []
    for held in parts:
        tr = np.setdiff1d(np.arange(n), held)
        dtt, dh = d[np.ix_(tr, tr)], d[np.ix_(held, tr)]
        pred = np.empty((held.size, y.shape[1]))
        # one tolerance for every output, as the backend's fit with --lipschitz 1 takes it
        eps = max(float((np.abs(y[tr, k][:, None] - y[tr, k][None, :]) - dtt).max(initial=0.0))
                  for k in range(y.shape[1])) / 2 * (1 + 1e-9)
        for k in range(y.shape[1]):
            yk = y[tr, k]
            upper = (yk[None, :] + eps + dh).min(axis=1)
            lower = (yk[None, :] - eps - dh).max(axis=1)
            pred[:, k] = 0.5 * (upper + lower)
        errs.append(float(((pred - y[held]) ** 2).sum(axis=1).mean()))
    return float(np.mean(errs))


def search_weights(ds: Dataset, metric: str, folds: int, seed: int, progress: Progress) -> WeightSearch:
    """Cross-validate the weights of ``metric`` on ``ds`` (see the module docstring)."""
    x, y = ds.x, ds.y
    if ds.n_points > MAX_POINTS:
        keep = np.sort(np.random.default_rng([seed, 23]).choice(ds.n_points, MAX_POINTS, replace=False))
        x, y = x[keep], y[keep]
    parts = autotune.fold_indices(x.shape[0], folds, seed)
    result = WeightSearch(metric, folds, seed)
    done: dict[tuple[float, ...], float] = {}

    def score(w: np.ndarray) -> float:
        key = tuple(float(v) for v in w)
        if key in done:
            return done[key]
        m = Metric(metric, key)
        d = np.concatenate([m.dist(x[s : s + 256, None, :], x[None, :, :]) for s in range(0, x.shape[0], 256)])
        done[key] = _midpoint_cv(d, y, parts)
        result.weights.append(key)
        result.cv_mse.append(done[key])
        progress({"stage": "cross-validating input weights", "cv_mse": done[key], "step": len(done)})
        return done[key]

    def best_of(cands: list[np.ndarray], current: np.ndarray) -> np.ndarray:
        scores = [score(c) for c in cands]
        k = int(np.argmin(scores))
        return cands[k] if scores[k] < score(current) else current

    base = np.asarray(std_weights(x))
    top = float(lipschitz_data(x, y, metric=Metric(metric, tuple(base))).upper) or 1.0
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
