"""Empirical lower bounds on a model's Lipschitz constant over the domain D (estimates, never
certificates).

Every number reported is a ratio ||f(a) - f(b)|| / ||a - b|| of actual evaluations, or the
spectral norm of an autodiff Jacobian (a limit of such ratios), so it can never exceed the true
Lipschitz constant.  Four searches, keeping the best and the points that attain it:

1. all pairs of the given points (training and test inputs), exactly (:mod:`lipfit.data.lipdata`);
2. Jacobian spectral norms at many uniform points of D (batched), when the model has a Jacobian;
3. projected random-perturbation ascent on ||J(x)||_2 from the best of those points;
4. projected ascent on the pair ratio from the best pairs (the only search that moves for ReLU
   networks, whose Jacobian is piecewise constant); backends without a Jacobian use central
   differences for the ascent direction, the ratio itself is always evaluated exactly.

Input distances and Jacobian norms are in the model's metric (its ``metric``, Euclidean when it
has none): the operator norm from the metric to l2, exact for l1 and l2 and a value below it
for l-inf (:meth:`~lipfit.metric.Metric.operator_norms_lower`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lipfit.data.lipdata import lipschitz_data
from lipfit.domain import Box
from lipfit.fitting.sdk import Predictor
from lipfit.metric import EUCLIDEAN, Metric


@dataclass
class Estimate:
    value: float = 0.0
    method: str = ""
    points: list[list[float]] = field(default_factory=list)
    by_method: dict[str, float] = field(default_factory=dict)

    def offer(self, value: float, method: str, points: list[np.ndarray]) -> None:
        value = float(value)
        self.by_method[method] = max(self.by_method.get(method, 0.0), value)
        if value > self.value:
            self.value, self.method = value, method
            self.points = [np.asarray(p, dtype=float).tolist() for p in points]


def _pair_ratio(f_a: np.ndarray, f_b: np.ndarray, a: np.ndarray, b: np.ndarray,
                metric: Metric = EUCLIDEAN) -> np.ndarray:
    return np.linalg.norm(f_a - f_b, axis=1) / metric.dist(a, b)


def _jac_fd(predict, x: np.ndarray, box: Box) -> np.ndarray:
    h = 1e-6 * np.maximum(1.0, np.abs(x)).max(axis=1, keepdims=True)
    cols = []
    for k in range(x.shape[1]):
        e = np.zeros(x.shape[1])
        e[k] = 1.0
        cols.append((predict(x + h * e) - predict(x - h * e)) / (2 * h))
    return np.stack(cols, axis=2)


def _jacobian(model: Predictor, x: np.ndarray, box: Box) -> np.ndarray:
    """The model's own Jacobians at the rows of x, or central differences where it offers none."""
    j = model.jacobian(x)
    return j if j is not None else _jac_fd(model.predict, x, box)


def _spectral(j: np.ndarray, metric: Metric = EUCLIDEAN) -> np.ndarray:
    return np.linalg.norm(j, ord=2, axis=(1, 2)) if metric.euclidean else metric.operator_norms_lower(j)


def _jacobian_ascent(model: Predictor, box: Box, x0: np.ndarray, iters: int, rng: np.random.Generator,
                     tries: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Projected random-perturbation ascent on ||J(x)||_2 (works where the Jacobian is only
    piecewise constant, as for ReLU networks): each start tries ``tries`` perturbations per
    iteration, keeps the best improvement, and grows or shrinks its radius."""
    x = x0.copy()
    metric = model.metric
    val = _spectral(model.jacobian(x), metric)
    step = 0.05 * box.widths.min() * np.ones(len(x))
    for _ in range(iters):
        cand = x[:, None, :] + step[:, None, None] * rng.normal(size=(len(x), tries, box.dim))
        cand = np.clip(cand, box.lo, box.hi).reshape(-1, box.dim)
        cval = _spectral(model.jacobian(cand), metric).reshape(len(x), tries)
        k = np.argmax(cval, axis=1)
        best = cval[np.arange(len(x)), k]
        better = best > val
        x[better] = cand.reshape(len(x), tries, box.dim)[better, k[better]]
        val[better] = best[better]
        step = np.where(better, step * 1.5, step * 0.7)
    return x, val


def _pair_ascent(model: Predictor, box: Box, a: np.ndarray, b: np.ndarray, iters: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Projected ascent on ||f(a) - f(b)|| / ||a - b|| over both points of each pair."""
    metric = model.metric
    fa, fb = model.predict(a), model.predict(b)
    val = _pair_ratio(fa, fb, a, b, metric)
    step = 0.1 * np.linalg.norm(a - b, axis=1) + 1e-9
    for _ in range(iters):
        d = fa - fb
        dn = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
        dx = a - b
        dxn = metric.dist(a, b)
        ja, jb = _jacobian(model, a, box), _jacobian(model, b, box)
        u = d / dn[:, None]
        gx = metric.norm_gradient(dx)  # d||a - b|| / da
        ga = np.einsum("nm,nmk->nk", u, ja) / dxn[:, None] - val[:, None] * gx / dxn[:, None]
        gb = -np.einsum("nm,nmk->nk", u, jb) / dxn[:, None] + val[:, None] * gx / dxn[:, None]
        norm = np.maximum(np.sqrt((ga**2).sum(1) + (gb**2).sum(1)), 1e-300)[:, None]
        na = np.clip(a + step[:, None] * ga / norm, box.lo, box.hi)
        nb = np.clip(b + step[:, None] * gb / norm, box.lo, box.hi)
        ok = np.linalg.norm(na - nb, axis=1) > 0
        fna, fnb = model.predict(na), model.predict(nb)
        nval = np.where(ok, _pair_ratio(fna, fnb, na, nb + (~ok)[:, None], metric), -np.inf)
        better = nval > val
        a[better], b[better], fa[better], fb[better], val[better] = na[better], nb[better], fna[better], fnb[better], nval[better]
        step = np.where(better, step * 1.5, step * 0.5)
    return a, b, val


def empirical_lipschitz(model: Predictor, box: Box, points: list[np.ndarray], seed: int = 0,
                        n_uniform: int = 20000, n_starts: int = 16, iters: int = 30) -> Estimate:
    """The best lower bound found by the four searches; deterministic given ``seed``."""
    rng = np.random.default_rng(seed)
    est = Estimate()
    pts = np.vstack([p for p in points if p.size])
    pts = np.unique(pts, axis=0)
    fp = model.predict(pts)
    metric = model.metric
    ld = lipschitz_data(pts, fp, metric=metric)
    est.offer(ld.value, "pairs of data points", [pts[ld.pair[0]], pts[ld.pair[1]]])
    u = box.lo + rng.random((n_uniform, box.dim)) * box.widths
    jac = model.jacobian(u)
    starts: np.ndarray
    if jac is not None:  # a model that offers Jacobians: search their norm too
        norms = _spectral(jac, metric)
        k = int(np.argmax(norms))
        est.offer(norms[k], "Jacobian norm at uniform points", [u[k]])
        starts = u[np.argsort(-norms)[:n_starts]]
        xa, va = _jacobian_ascent(model, box, starts.copy(), iters, rng)
        k = int(np.argmax(va))
        est.offer(va[k], "ascent on the Jacobian norm", [xa[k]])
        # pairs straddling the best points along random directions
        centre = np.vstack([xa, starts])
    else:
        centre = u[:n_starts]
    # pair starts: the best data pair, and short pairs around the centres
    i, j = ld.pair
    delta = 0.01 * box.widths.min()
    dirs = rng.normal(size=centre.shape)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    a = np.clip(np.vstack([pts[i], centre - delta * dirs]), box.lo, box.hi)
    b = np.clip(np.vstack([pts[j], centre + delta * dirs]), box.lo, box.hi)
    keep = np.linalg.norm(a - b, axis=1) > 0
    pa, pb, pv = _pair_ascent(model, box, a[keep], b[keep], iters)
    k = int(np.argmax(pv))
    est.offer(pv[k], "ascent on the pair ratio", [pa[k], pb[k]])
    return est


def summary(est: Estimate) -> dict[str, Any]:
    return {"value": est.value, "method": est.method, "domain": "D", "points": est.points,
            "by_method": est.by_method}
