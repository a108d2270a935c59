"""The covering radius (fill distance) h(X, D) = sup_{x in D} min_i ||x - x_i|| of points X in a
box D, as a certified bracket [lower, upper], by branch-and-bound over box cells.

More generally :func:`weighted_covering` brackets sup_{x in D} min_i (c ||x - x_i|| + r_i) with
offsets r_i >= 0 (the tighter global error bound); h is the case c = 1, r = 0.

* lower bound: the value at actual points of D (cell centres and the box's corners), evaluated
  exactly (kd-tree / exact cone envelope);
* upper bound of a cell: min over a few candidate sites s of c * maxdist(cell, s) + r_s, valid for
  every point of the cell.  Cells whose upper bound is at most the lower bound are dropped; the
  others are split along their longest side.  The bracket holds at every stage, so stopping
  early (tolerance, cell or time budget) stays sound.
Monte Carlo sampling gives only a lower bound and is never reported as h.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .cones import ConeEnvelope
from .domain import Box


@dataclass(frozen=True)
class Bracket:
    lower: float
    upper: float
    argmax: tuple[float, ...]
    cells: int
    seconds: float

    @property
    def relative_gap(self) -> float:
        return (self.upper - self.lower) / self.upper if self.upper > 0 else 0.0


def _maxdist(lo: np.ndarray, hi: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(C, K): distance from each of K sites per cell to the cell's farthest corner."""
    far = np.maximum(np.abs(s - lo[:, None, :]), np.abs(s - hi[:, None, :]))
    return np.sqrt((far**2).sum(axis=2))


def weighted_covering(x: np.ndarray, box: Box, c: float = 1.0, r: np.ndarray | None = None,
                      tolerance: float = 1e-3, max_cells: int = 4_000_000, time_limit: float = 60.0,
                      k: int = 8) -> Bracket:
    """Certified bracket of sup_{x in D} min_i (c ||x - x_i|| + r_i)."""
    t0 = time.perf_counter()
    x = np.ascontiguousarray(x, dtype=np.float64)
    r = np.zeros(x.shape[0]) if r is None else np.asarray(r, dtype=np.float64)
    tree = cKDTree(x)
    k = min(k, x.shape[0])
    env = ConeEnvelope(x, r, c) if np.any(r > 0) else None

    def value(p: np.ndarray) -> np.ndarray:
        if env is not None:
            return env.upper(p)
        return c * tree.query(p)[0]

    # initial grid, cells roughly cubical, about max(64, N) of them
    w = box.widths
    target = max(64, x.shape[0])
    side = (np.prod(w) / target) ** (1.0 / box.dim)
    m = np.maximum(1, np.round(w / side)).astype(int)
    edges = [np.linspace(box.lo[d], box.hi[d], m[d] + 1) for d in range(box.dim)]
    idx = np.stack(np.meshgrid(*[np.arange(v) for v in m], indexing="ij"), -1).reshape(-1, box.dim)
    lo = np.stack([edges[d][idx[:, d]] for d in range(box.dim)], axis=1)
    hi = np.stack([edges[d][idx[:, d] + 1] for d in range(box.dim)], axis=1)
    corners = box.vertices()
    cv = value(corners)
    best = float(cv.max())
    arg = corners[int(np.argmax(cv))]
    total = lo.shape[0]
    upper = np.inf
    while lo.shape[0]:
        centre = (lo + hi) / 2
        vc = value(centre)
        j = int(np.argmax(vc))
        if vc[j] > best:
            best, arg = float(vc[j]), centre[j]
        _, nb = tree.query(centre, k=k)
        nb = nb.reshape(centre.shape[0], -1)
        ub = (c * _maxdist(lo, hi, x[nb]) + r[nb]).min(axis=1)
        upper = float(ub.max())
        live = ub > best
        if upper - best <= tolerance * upper or not live.any():
            break
        if total > max_cells or time.perf_counter() - t0 > time_limit:
            break
        lo, hi = lo[live], hi[live]
        dim = np.argmax(hi - lo, axis=1)
        mid = (lo[np.arange(lo.shape[0]), dim] + hi[np.arange(lo.shape[0]), dim]) / 2
        lo2, hi2 = lo.copy(), hi.copy()
        hi[np.arange(lo.shape[0]), dim] = mid
        lo2[np.arange(lo.shape[0]), dim] = mid
        lo, hi = np.vstack([lo, lo2]), np.vstack([hi, hi2])
        total += lo.shape[0]
    upper = max(upper, best)
    return Bracket(best, upper, tuple(float(v) for v in arg), total, time.perf_counter() - t0)


def covering_radius(x: np.ndarray, box: Box, tolerance: float = 1e-3, **kw) -> Bracket:
    """Certified bracket [lower, upper] of h(X, D)."""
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
