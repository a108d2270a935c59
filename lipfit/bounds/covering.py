"""The covering radius h(X, D) as a certified bracket. The covering radius (fill distance) is
h(X, D) = sup_{x in D} min_i ||x - x_i|| of points X in a box D; it is bracketed [lower, upper]
by branch-and-bound over box cells.

More generally :func:`weighted_covering` brackets sup_{x in D} min_i (c ||x - x_i|| + r_i) with
offsets r_i >= 0 (the tighter global error bound); h is the case c = 1, r = 0.

* lower bound: the value at actual points of D (cell centres and the box's corners), evaluated
  exactly (kd-tree / exact cone envelope);
* upper bound of a cell: min over a few candidate sites s of c * maxdist(cell, s) + r_s, valid for
  every point of the cell, raised by a rounding margin (:func:`weighted_covering`).  Cells whose upper bound is at most the lower bound are dropped; the
  others are split along their longest side.  The bracket holds at every stage, so stopping
  early (tolerance, cell or time budget) stays sound.
Monte Carlo sampling gives only a lower bound and is never reported as h.

Distances are in the model's :class:`~lipfit.metric.Metric` (Euclidean by default); a cell's
farthest corner from a site is the per-coordinate farther end in every weighted p-norm.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lipfit.domain import Box
from lipfit.exact.branch_bound import Bracket, maximise
from lipfit.exact.cones import ConeEnvelope
from lipfit.exact.rigor import gamma
from lipfit.metric import EUCLIDEAN, Metric

__all__ = ["Bracket", "covering_radius", "voronoi_covering_radius", "weighted_covering"]


def _maxdist(lo: np.ndarray, hi: np.ndarray, s: np.ndarray, metric: Metric = EUCLIDEAN) -> np.ndarray:
    """(C, K): distance from each of K sites per cell to the cell's farthest corner."""
    far = np.maximum(np.abs(s - lo[:, None, :]), np.abs(s - hi[:, None, :]))
    return metric.norm_sqsum(far)


def weighted_covering(x: np.ndarray, box: Box, c: float = 1.0, r: np.ndarray | None = None,
                      tolerance: float = 1e-3, max_cells: int = 1_000_000, time_limit: float | None = None,
                      k: int = 8, metric: Metric = EUCLIDEAN) -> Bracket:
    """Certified bracket of sup_{x in D} min_i (c ||x - x_i|| + r_i), distances in ``metric``.

    The search stops at the relative gap ``tolerance`` or after ``max_cells`` cells (a work
    count, so the result does not depend on the machine's speed or load; ``time_limit`` adds a
    clock only when a caller asks for one); the upper end holds either way.

    A cell's upper bound, min over its k nearest sites of c * maxdist + r_s, is raised by
    gamma_{n+6} relative: the float64 subtractions, squares, sum, root, product and sum that
    form it each round once (:mod:`lipfit.exact.rigor`; a weighted metric's product adds one),
    so the bound holds for the exact distances."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    metric.check_inputs(x.shape[1])
    r = np.zeros(x.shape[0]) if r is None else np.asarray(r, dtype=np.float64)
    tree = cKDTree(metric.scaled(x))
    k = min(k, x.shape[0])
    env = ConeEnvelope(x, r, c, metric=metric) if np.any(r > 0) else None
    margin = 1.0 + gamma(box.dim + 7)

    def value(p: np.ndarray) -> np.ndarray:
        if env is not None:
            return env.upper(p)
        if metric.euclidean:
            return c * tree.query(p)[0]
        _, nb = tree.query(metric.scaled(p), k=min(2, x.shape[0]), p=metric.kdtree_p)
        nb = nb.reshape(p.shape[0], -1)
        return c * metric.dist(p[:, None, :], x[nb]).min(axis=1)

    def cell_upper(lo, hi, centre, _values):
        _, nb = tree.query(metric.scaled(centre), k=k, p=metric.kdtree_p)
        nb = nb.reshape(centre.shape[0], -1)
        return (c * _maxdist(lo, hi, x[nb], metric) + r[nb]).min(axis=1) * margin

    return maximise(box, value, cell_upper, tolerance, max_cells=max_cells, time_limit=time_limit,
                    initial_cells=max(64, x.shape[0]), scale=None if metric.weights is None else metric.w(box.dim))


def covering_radius(x: np.ndarray, box: Box, tolerance: float = 1e-3, **kw) -> Bracket:
    """Certified bracket [lower, upper] of h(X, D) (in ``metric=``, Euclidean by default)."""
    return weighted_covering(x, box, 1.0, None, tolerance, **kw)


def voronoi_covering_radius(x: np.ndarray, box: Box) -> float:
    """Exact h for n <= 3 by reflecting X across the box's facets (a cross-check for tests):
    the maximiser is a Voronoi vertex inside D or a corner of D."""
    from scipy.spatial import Voronoi

    pts = [x]
    for d in range(box.dim):
        for bound in (box.lo[d], box.hi[d]):
            refl = x.copy()
            refl[:, d] = 2 * bound - refl[:, d]
            pts.append(refl)
    vor = Voronoi(np.vstack(pts))
    v = vor.vertices[box.contains(vor.vertices, atol=1e-12)]
    cand = np.vstack([v, box.vertices()])
    return float(cKDTree(x).query(cand)[0].max())
