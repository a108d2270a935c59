"""The true function's Lipschitz constant l_g from data: a certified lower bound and an estimate.

* **Certified lower bound.** With ||y_i - g(x_i)|| <= eps-bar for every i,
  ||g(x_i) - g(x_j)|| >= ||y_i - y_j|| - 2 eps-bar, so max_{i<j} (||y_i - y_j|| - 2 eps-bar)_+ /
  ||x_i - x_j|| <= l_g on any set holding the x_i (computed exactly over all pairs, then rounded
  down by the float64 margin of its operations).  It is proven, but only a lower bound.
* **Estimate** (statistical, not certified), after Wood & Zhang, "Estimation of the Lipschitz
  constant of a function", J. Global Optimization 8 (1996): slopes of many short pairs are
  grouped in batches, the batch maxima follow (asymptotically) a reverse Weibull law whose upper
  endpoint is the constant, and a three-parameter fit (``scipy.stats.weibull_max``) estimates that
  endpoint.  Here the pairs are each point with its k nearest neighbours (the data are fixed, not
  drawn where one likes), slopes are taken noise-corrected as above, and the estimate is never
  below the certified lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from lipfit.bounds.assumptions import labelled, noise_bound
from lipfit.data.tolerant import noisy_slopes, tolerant_lower_bound
from lipfit.metric import EUCLIDEAN, Metric

ESTIMATOR = "reverse-Weibull fit to batch maxima of nearest-neighbour slopes (after Wood & Zhang 1996)"


def certified_lower_bound(x: np.ndarray, y: np.ndarray, noise: float | np.ndarray,
                          metric: Metric = EUCLIDEAN, exact_limit: int = 20_000) -> float:
    """max (||y_i - y_j|| - 2 eps-bar)_+ / ||x_i - x_j|| (with per-sample bounds ``noise`` (N,),
    eps_i + eps_j in place of 2 eps-bar), every pair's rounding charged before the noise is taken
    off (:func:`lipfit.data.lipdata.noisy_slopes`): at most l_g *if* every ||y_i - g(x_i)|| <= eps_i;
    a lower bound on l_g only under that noise bound.  Distances in ``metric``.  Above
    ``exact_limit`` points, each point's 16 nearest neighbours only (still a lower bound)."""
    if x.shape[0] < 2:
        return 0.0
    if x.shape[0] > exact_limit:  # O(N^2) is too much: nearest-neighbour pairs, still a lower bound
        i, j = _neighbour_pairs(x, 16, metric)
        d = metric.dist_sqsum(x[i], x[j])
        ok = d > 0
        dy = np.linalg.norm(y[i] - y[j], axis=1)[ok]
        e = noise if np.ndim(noise) == 0 else np.nextafter((noise[i] + noise[j])[ok] / 2, np.inf)  # type: ignore[index]
        return float(noisy_slopes(dy, d[ok], e, x.shape[1], y.shape[1], round_down=True).max(initial=0.0))
    return tolerant_lower_bound(x, y, noise, round_down=True, metric=metric)


def _neighbour_pairs(x: np.ndarray, k: int, metric: Metric) -> tuple[np.ndarray, np.ndarray]:
    """(i, j): each point and its k nearest neighbours in ``metric``."""
    k = min(k + 1, x.shape[0])
    _, nb = cKDTree(metric.scaled(x)).query(metric.scaled(x), k=k, p=metric.kdtree_p)
    return np.repeat(np.arange(x.shape[0]), k - 1), np.asarray(nb)[:, 1:].ravel()


#: up to this many points the data's lower bound on l_g behind a refutation is over every pair
#: (O(N^2)); above, over each point's nearest neighbours and the L_data pair (still a lower bound)
REFUTATION_EXACT_POINTS = 3000


@dataclass(frozen=True)
class DataLower:
    """A lower bound on l_g that the data prove (under their noise bound), for refuting a given
    l_g: ``value`` (rounded down, in the dataset's metric) and ``what`` it is, for messages."""

    value: float
    what: str


def data_lower_bound(ds, metric: Metric | None = None) -> DataLower:
    """The largest lower bound on the truth's Lipschitz constant (in ``ds.metric``) that lipfit
    proves cheaply from the data: noise-free, L_data itself (its attaining pair re-evaluated and
    rounded down, so a tampered attribute cannot raise it); with noise, the noise-corrected
    slopes of :func:`certified_lower_bound` (every pair up to :data:`REFUTATION_EXACT_POINTS`
    points, nearest neighbours and the L_data pair above).  Every value is at most the true
    constant of any g within the noise bounds of the data, so an l_g below it is false.
    ``metric`` (default the dataset's) is the input norm of the slopes; in another one than the
    dataset's, L_data's pair is not the largest, so the search runs as with noise."""
    n = ds.n_points
    if n < 2:
        return DataLower(0.0, "no pair of data")
    own = metric is None or metric == ds.metric
    metric = ds.metric if metric is None else metric
    noise = ds.site_noise
    i, j = (int(v) for v in ds.lipschitz_pair)
    best = 0.0
    if 0 <= i < n and 0 <= j < n and i != j:
        dy = np.linalg.norm(ds.y[i] - ds.y[j])
        dx = metric.dist_sqsum(ds.x[i:i + 1], ds.x[j:j + 1])
        e = noise if np.ndim(noise) == 0 else np.nextafter((noise[i] + noise[j]) / 2, np.inf)
        if dx[0] > 0:
            best = float(noisy_slopes(np.array([dy]), dx, e, ds.n_in, ds.n_out, round_down=True)[0])
    noisy = np.any(np.asarray(noise) > 0)
    if noisy or best == 0.0 or not own:
        best = max(best, certified_lower_bound(ds.x, ds.y, noise, metric, REFUTATION_EXACT_POINTS))
    if not noisy:
        return DataLower(best, f"L_data = {best:.6g}, which the data prove")
    return DataLower(best, f"the lower bound {best:.6g} on l_g that the data prove under their noise bound "
                           f"(largest {ds.noise_bound:g})")


def lower_bound_summary(ds) -> dict[str, Any]:
    """The data's lower bound on l_g with what it assumes: ``certified`` only when the dataset's
    noise bound holds (given or sampled by lipfit), never on a noise bound of 0 nobody gave."""

    out = {"value": certified_lower_bound(ds.x, ds.y, ds.site_noise, ds.metric), "metric": ds.metric.label}
    out.update(labelled([noise_bound(ds)]))
    return out


def estimate(x: np.ndarray, y: np.ndarray, noise: float, seed: int = 0, k: int = 8,
             batches: int = 40, metric: Metric = EUCLIDEAN) -> dict[str, Any]:
    """{"value", "lower_certified", "estimator", "pairs", "batches", "fit"} (see the module
    docstring), slopes in ``metric``."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    lower = certified_lower_bound(x, y, noise, metric)
    i, j = _neighbour_pairs(x, k, metric)
    keep = i < j
    i, j = i[keep], j[keep]
    d = metric.dist_sqsum(x[i], x[j])
    ok = d > 0
    slopes = np.maximum(np.linalg.norm(y[i] - y[j], axis=1)[ok] - 2 * noise, 0.0) / d[ok]
    out: dict[str, Any] = {"lower_certified": lower, "estimator": ESTIMATOR, "pairs": int(slopes.size)}
    out.update(endpoint_estimate(slopes, lower, seed, batches))
    return out


def endpoint_estimate(samples: np.ndarray, lower: float, seed: int = 0, batches: int = 40) -> dict[str, Any]:
    """{"value", "batches", "fit"}: the upper endpoint of the law of ``samples`` (slopes, or
    any quantity whose supremum is sought), estimated from batch maxima by a reverse-Weibull fit
    (after Wood & Zhang 1996), never below ``lower``.  An estimate, not a bound."""
    from scipy.stats import weibull_max

    out: dict[str, Any] = {"batches": 0, "fit": None}
    b = min(batches, samples.size // 5)
    if b < 8:
        out["value"] = max(lower, float(samples.max(initial=0.0)))
        out["fit"] = "too few samples for the extreme-value fit: the largest one is used"
        return out
    rng = np.random.default_rng([seed, 11])
    maxima = np.array([part.max() for part in np.array_split(rng.permutation(samples), b)])
    out["batches"] = b
    try:
        c, loc, scale = weibull_max.fit(maxima)
        endpoint = float(loc)
        fitted = np.isfinite(endpoint) and endpoint >= maxima.max() and endpoint <= 10 * maxima.max() + 1e-300
    except (ValueError, RuntimeError, FloatingPointError):
        fitted, endpoint, c, scale = False, float("nan"), float("nan"), float("nan")
    if fitted:
        out["fit"] = {"shape": float(c), "location": endpoint, "scale": float(scale)}
        out["value"] = max(lower, endpoint)
    else:
        out["fit"] = "the extreme-value fit did not give an endpoint above the batch maxima: the largest sample is used"
        out["value"] = max(lower, float(maxima.max()))
    return out
