"""McShane (upper) and Whitney (lower) cone envelopes, evaluated exactly and fast.

For data (x_i, y_i) and L >= the data's Lipschitz constant,
``u(x) = min_i (y_i + L ||x - x_i||)`` and ``l(x) = max_i (y_i - L ||x - x_i||)`` interpolate, are
L-Lipschitz, and bracket every L-Lipschitz interpolant (McShane 1934, Whitney 1934).

Exact fast evaluation (:meth:`ConeEnvelope.upper`): the data are cut into the leaves of a
balanced kd-tree, each with its bounding box and its smallest y.  A first value U(q) comes from
the nearest data points; every point of a leaf is at least ``ymin_leaf + L * mindist(q, box)``,
so only leaves where that is below U(q) are searched, exhaustively.  The result equals brute
force (:func:`upper_bruteforce`) exactly, which the tests check.

The norm ||.|| is any :class:`~lipfit.metric.Metric` on the inputs (Euclidean by default): McShane's
and Whitney's constructions hold in every metric space, and the leaf bound uses the metric's gap
distance, never above a computed point distance.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.spatial import cKDTree

from lipfit.exact.partition import balanced_tree, depth_for, node_boxes, padded_leaves
from lipfit.metric import EUCLIDEAN, Metric

_WORKERS = max(1, min(4, os.cpu_count() or 1))
#: at most this many (query, datum) pairs are evaluated by brute force rather than by the tree: for
#: a handful of queries (an ODE step of a few trajectories) the tree's per-level overhead dominates
BRUTE_PAIRS = 65_536
#: with at most this many data every query goes by brute force (blocks of BRUTE_PAIRS pairs):
#: faster than the tree's descent there, and the same bits
BRUTE_DATA = 64


def upper_bruteforce(xd: np.ndarray, yd: np.ndarray, L: float, q: np.ndarray, chunk: int = 2048,
                     metric: Metric = EUCLIDEAN) -> np.ndarray:
    """min_i (y_i + L ||q - x_i||) over all i, in chunks (the reference)."""
    out = np.empty(q.shape[0])
    for s in range(0, q.shape[0], chunk):
        d = metric.dist(q[s : s + chunk, None, :], xd[None, :, :])
        out[s : s + chunk] = (yd[None, :] + L * d).min(axis=1)
    return out


class ConeEnvelope:
    """u and l of scalar data (xd (N, n), yd (N,)) with constant L in ``metric``."""

    k_init = 4

    def __init__(self, xd: np.ndarray, yd: np.ndarray, L: float, leaf_size: int = 8, metric: Metric = EUCLIDEAN):
        self.metric = metric
        self.x = np.ascontiguousarray(xd, dtype=np.float64)
        metric.check_inputs(self.x.shape[1])
        self.y = np.ascontiguousarray(yd, dtype=np.float64).ravel()
        self.L = float(L)
        perm, self._levels = balanced_tree(self.x, depth_for(self.x.shape[0], leaf_size))
        self._xs, self._ys = self.x[perm], self.y[perm]
        self._boxes = [node_boxes(self._xs, e) for e in self._levels]
        self._ymin = [np.minimum.reduceat(self._ys, e[:-1]) for e in self._levels]
        self._ymax = [np.maximum.reduceat(self._ys, e[:-1]) for e in self._levels]
        self._leaves = padded_leaves(self._levels[-1])
        self._tree = cKDTree(metric.scaled(self.x))

    def upper(self, q: np.ndarray, distances: np.ndarray | None = None) -> np.ndarray:
        """McShane's u at the rows of q, exactly (``distances``: :meth:`distances` of q, to share
        between envelopes on the same points)."""
        return self._envelope(q, +1.0, distances)

    def lower(self, q: np.ndarray, distances: np.ndarray | None = None) -> np.ndarray:
        """Whitney's l at the rows of q, exactly."""
        return -self._envelope(q, -1.0, distances)

    def distances(self, q: np.ndarray) -> np.ndarray | None:
        """All distances (Q, N) from the rows of q to the data when there are at most
        :data:`BRUTE_PAIRS` of them (then the envelopes are evaluated by brute force, the same
        formula as :func:`upper_bruteforce`, so the same bits as the tree), else None."""
        q = np.atleast_2d(q)
        if q.shape[0] * self.x.shape[0] > BRUTE_PAIRS:
            return None
        return self.metric.dist(np.asarray(q, dtype=np.float64)[:, None, :], self.x[None, :, :])

    def _envelope(self, q: np.ndarray, sign: float, distances: np.ndarray | None = None, chunk: int = 4096) -> np.ndarray:
        """Chunks of queries are independent; numpy releases the GIL in the heavy operations,
        so they run on a thread per core.  A handful of queries (an ODE step of a few
        trajectories) goes by brute force, where the tree's per-level overhead would dominate."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=np.float64)
        if distances is None:
            distances = self.distances(q)
        if distances is not None:
            return (sign * self.y[None, :] + self.L * distances).min(axis=1)
        if self.x.shape[0] <= BRUTE_DATA:  # few data: brute force a block of queries at a time
            rows = max(1, BRUTE_PAIRS // self.x.shape[0])
            return np.concatenate([self._envelope(q[s : s + rows], sign) for s in range(0, q.shape[0], rows)])
        out = np.empty(q.shape[0])
        starts = range(0, q.shape[0], chunk)

        def run(s: int) -> None:
            out[s : s + chunk] = self._envelope_chunk(q[s : s + chunk], sign)

        if len(starts) > 1 and _WORKERS > 1:
            with ThreadPoolExecutor(_WORKERS) as pool:
                list(pool.map(run, starts))
        else:
            for s in starts:
                run(s)
        return out

    def _envelope_chunk(self, q: np.ndarray, sign: float) -> np.ndarray:
        L, ys = self.L, sign * self._ys
        ymins = self._ymin if sign > 0 else [-m for m in self._ymax]
        k0 = min(self.k_init, self.x.shape[0])
        dist = self.metric.dist
        _, j = self._tree.query(self.metric.scaled(q), k=k0, p=self.metric.kdtree_p)
        j = j.reshape(q.shape[0], -1)
        best = (sign * self.y[j] + L * dist(q[:, None, :], self.x[j])).min(axis=1)
        # descend the tree level by level, keeping (query, node) pairs that could still win
        depth = len(self._levels) - 1
        start = min(depth, 3)
        n0 = 2**start
        qi = np.repeat(np.arange(q.shape[0]), n0)
        node = np.tile(np.arange(n0), q.shape[0])
        for level in range(start, depth + 1):
            lo, hi = self._boxes[level]
            gap = np.maximum(0.0, np.maximum(lo[node] - q[qi], q[qi] - hi[node]))
            lb = ymins[level][node] + L * self.metric.gap_norm(gap)
            keep = lb < best[qi]
            qi, node = qi[keep], node[keep]
            if level < depth:
                qi = np.repeat(qi, 2)
                node = (2 * node[:, None] + np.array([0, 1])[None, :]).ravel()
        if qi.size:
            pts = self._leaves[node]
            vals = (ys[pts] + L * dist(q[qi][:, None, :], self._xs[pts])).min(axis=1)
            np.minimum.at(best, qi, vals)
        return best

