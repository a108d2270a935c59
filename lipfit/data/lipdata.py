"""L_data = max_{i<j} ||y_i - y_j|| / ||x_i - x_j||, computed exactly.

Two exact algorithms that return the same value bit for bit (both evaluate a pair's ratio with
:func:`pair_ratios`, from direct differences, never from ||a||^2 + ||b||^2 - 2 a.b, which cancels
on the close pairs that decide L_data):

* :func:`lipschitz_data_reference` — every pair, in memory-bounded chunks, O(N^2);
* :func:`lipschitz_data` — an exact branch-and-bound over the leaves of a kd-partition of X: a
  pair of leaves is skipped only when an upper bound on every ratio it holds,
  maxdist(Ybox_A, Ybox_B) / mindist(Xbox_A, Xbox_B), is no larger than a ratio already found.
  For n = 1 the maximum is attained by points adjacent in x, so sorting suffices.

Every distance is in a :class:`~lipfit.metric.Metric` on the inputs (the Euclidean norm unless
one is given), the outputs' always Euclidean; the box bounds use the metric's gap distances, which
are never above the point distances they bound (:mod:`lipfit.metric`).

Inputs must be free of duplicate x (see :func:`merge_duplicates`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.errors import LipfitError
from lipfit.exact.partition import balanced_tree, depth_for, node_boxes, padded_leaves
from lipfit.metric import EUCLIDEAN, Metric
from lipfit.runtime.interrupt import signals_wait

#: an upper bound of a block is inflated by this factor before it is compared with the best ratio
#: found, so that rounding in the box distances can never prune a block that holds the maximum.
_SAFETY = 1.0 + 1e-12
#: threads of the nearest-neighbour queries that seed the search (scipy's cKDTree; the result
#: does not depend on them)
_QUERY_WORKERS = max(1, min(4, os.cpu_count() or 1))


@dataclass(frozen=True)
class LDataResult:
    """``lower <= L_data <= upper``; they are equal (``exact``) unless a time limit stopped the search.

    ``pair`` are the indices (i, j) of a pair attaining ``lower``.
    """

    lower: float
    upper: float
    pair: tuple[int, int]
    method: str

    @property
    def exact(self) -> bool:
        return self.lower == self.upper

    @property
    def value(self) -> float:
        return self.lower


def pair_ratios(x: np.ndarray, y: np.ndarray, i: np.ndarray, j: np.ndarray,
                metric: Metric = EUCLIDEAN) -> np.ndarray:
    """||y_i - y_j||_2 / ||x_i - x_j|| for index arrays i, j (direct differences)."""
    dy = np.take(y, i, axis=0) - np.take(y, j, axis=0)  # np.take: rows several times quicker than y[i]
    return np.sqrt(np.einsum("ij,ij->i", dy, dy)) / metric.dist(np.take(x, i, axis=0), np.take(x, j, axis=0))


def _check(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0]:
        raise LipfitError(f"L_data needs x (N, n) and y (N, m) with equal N; got {x.shape}, {y.shape}")
    if x.shape[0] < 2:
        raise LipfitError(f"L_data needs at least 2 points, got {x.shape[0]}")
    return x, y


def upper_pairs(n: int, chunk_pairs: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Every pair i < j of n points as index arrays (i, j), row by row, in chunks of whole rows
    holding about ``chunk_pairs`` pairs (so memory stays bounded)."""
    rows = max(1, chunk_pairs // max(n, 1))
    for s in range(0, n - 1, rows):
        i = np.arange(s, min(s + rows, n - 1))
        yield np.repeat(i, n - 1 - i), np.concatenate([np.arange(k + 1, n) for k in i])


def lipschitz_data_reference(x: np.ndarray, y: np.ndarray, chunk_pairs: int = 2_000_000,
                             metric: Metric = EUCLIDEAN) -> LDataResult:
    """Exact L_data over all pairs (in ``metric``), chunked so memory stays bounded."""
    x, y = _check(x, y)
    best, pair = -1.0, (0, 1)
    for i_arr, j_arr in upper_pairs(x.shape[0], chunk_pairs):
        r = pair_ratios(x, y, i_arr, j_arr, metric)
        k = int(np.argmax(r))
        if r[k] > best:
            best, pair = float(r[k]), (int(i_arr[k]), int(j_arr[k]))
    return LDataResult(best, best, pair, "all pairs")


def _sorted_1d(x: np.ndarray, y: np.ndarray, metric: Metric = EUCLIDEAN) -> LDataResult:
    order = np.argsort(x[:, 0], kind="stable")
    r = pair_ratios(x, y, order[:-1], order[1:], metric)
    k = int(np.argmax(r))
    i, j = sorted((int(order[k]), int(order[k + 1])))
    return LDataResult(float(r[k]), float(r[k]), (i, j), "sorted (n = 1)")


def _seed(x: np.ndarray, terms, k: int = 8, rows: int = 500_000,
          metric: Metric = EUCLIDEAN) -> tuple[float, tuple[int, int]]:
    """The best pair term ``terms(i, j)`` over each point's k nearest neighbours in ``metric``
    (queried ``rows`` points at a time, so memory stays bounded for large N)."""
    from scipy.spatial import cKDTree

    k = min(k + 1, x.shape[0])
    z = metric.scaled(x)
    tree = cKDTree(z)
    best, pair = -1.0, (0, 1)
    for s in range(0, x.shape[0], rows):
        with signals_wait():  # the query's threads must not take a Ctrl-C
            _, nbr = tree.query(z[s : s + rows], k=k, p=metric.kdtree_p, workers=_QUERY_WORKERS)
        i = np.repeat(np.arange(s, s + nbr.shape[0]), k - 1)
        j = nbr[:, 1:].ravel()
        keep = i != j
        i, j = i[keep], j[keep]
        r = terms(i, j)
        m = int(np.argmax(r))
        if r[m] > best:
            best, pair = float(r[m]), tuple(sorted((int(i[m]), int(j[m]))))
    return best, pair  # type: ignore[return-value]


def _order_seed(xs: np.ndarray, ys: np.ndarray, perm: np.ndarray, metric: Metric = EUCLIDEAN,
                offsets: int = 2, rows: int = 1_000_000) -> tuple[float, tuple[int, int]]:
    """The best ratio over the pairs of points at most ``offsets`` apart in a kd-tree's order
    (``xs``, ``ys`` permuted by ``perm``), and that pair in the caller's numbering.  Neighbours in
    the order are mostly neighbours in space, so this is as good a start for the branch and bound
    as the k-nearest-neighbour seed at 10-30x less cost (docs/performance.md has the figures);
    ``rows`` pairs at a time keep the memory bounded."""
    n = xs.shape[0]
    best, pair = -1.0, (0, 1)
    for o in range(1, min(offsets, n - 1) + 1):
        for s in range(0, n - o, rows):
            i = np.arange(s, min(s + rows, n - o))
            r = pair_ratios(xs, ys, i, i + o, metric)
            m = int(np.argmax(r))
            if r[m] > best:
                best, pair = float(r[m]), tuple(sorted((int(perm[i[m]]), int(perm[i[m] + o]))))
    return best, pair  # type: ignore[return-value]


@dataclass(frozen=True)
class SeededTree:
    """The branch and bound's start: the balanced kd-tree (``perm``, level ``starts``), the points
    in its order, and the best ratio of the order seed with its pair (the caller's numbering)."""

    depth: int
    perm: np.ndarray
    starts: list[np.ndarray]
    xs: np.ndarray
    ys: np.ndarray
    best: float
    pair: tuple[int, int]


def seeded_tree(x: np.ndarray, y: np.ndarray, leaf_size: int, metric: Metric = EUCLIDEAN) -> SeededTree:
    """The tree of leaves of at most ``leaf_size`` points and :func:`_order_seed` over it (serial
    and distributed L_data start alike)."""
    depth = max(1, depth_for(x.shape[0], leaf_size))
    perm, starts = balanced_tree(x, depth)
    xs, ys = x[perm], y[perm]
    return SeededTree(depth, perm, starts, xs, ys, *_order_seed(xs, ys, perm, metric))


def _block_bounds(xlo, xhi, ylo, yhi, a: np.ndarray, b: np.ndarray, metric: Metric = EUCLIDEAN) -> np.ndarray:
    gap = np.maximum(0.0, np.maximum(xlo[b] - xhi[a], xlo[a] - xhi[b]))
    mind = metric.gap_norm(gap)
    span = np.maximum(yhi[a] - ylo[b], yhi[b] - ylo[a])
    maxd = np.sqrt(np.einsum("ij,ij->i", span, span))
    with np.errstate(divide="ignore", invalid="ignore"):
        ub = np.where(mind > 0, maxd / mind, np.inf)
    return ub * _SAFETY


def _best_in_blocks(x, y, idx, a, b, metric: Metric = EUCLIDEAN) -> tuple[float, tuple[int, int]]:
    """Largest ratio over all point pairs of the leaf pairs (a_k, b_k), vectorised (in the
    Euclidean norm by squared ratios, in another metric by the ratios themselves)."""
    ia, ib = idx[a], idx[b]                      # (B, s)
    dx = np.take(x, ia, axis=0)[:, :, None, :] - np.take(x, ib, axis=0)[:, None, :, :]
    dy = np.take(y, ia, axis=0)[:, :, None, :] - np.take(y, ib, axis=0)[:, None, :, :]
    num = np.einsum("bijk,bijk->bij", dy, dy)  # squared ratios in l2 (no roots), the ratios otherwise
    if metric.euclidean:
        den = np.einsum("bijk,bijk->bij", dx, dx)
    else:
        den, num = metric.norm(dx), np.sqrt(num)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(den > 0, num / den, -1.0)
    top = r2.max()
    if top < 0:
        return -1.0, (0, 0)
    # re-evaluate the near-maximal pairs with the reference formula so the value is bit-identical
    kb, ki, kj = np.nonzero(r2 >= top * (1 - 1e-9))
    i_arr, j_arr = ia[kb, ki], ib[kb, kj]
    lo, hi = np.minimum(i_arr, j_arr), np.maximum(i_arr, j_arr)
    r = pair_ratios(x, y, lo, hi, metric)
    k = int(np.argmax(r))
    return float(r[k]), (int(lo[k]), int(hi[k]))


def _children(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Child node pairs (a' <= b') of node pairs (a <= b) one level down."""
    same = a == b
    ad, bd = a[~same], b[~same]
    ca = np.concatenate([2 * ad, 2 * ad, 2 * ad + 1, 2 * ad + 1])
    cb = np.concatenate([2 * bd, 2 * bd + 1, 2 * bd, 2 * bd + 1])
    s = a[same]
    ca = np.concatenate([ca, 2 * s, 2 * s, 2 * s + 1])
    cb = np.concatenate([cb, 2 * s, 2 * s + 1, 2 * s + 1])
    return ca, cb


def level_boxes(xs: np.ndarray, ys: np.ndarray, starts: list[np.ndarray]) -> list[tuple[np.ndarray, ...]]:
    """Per tree level, the nodes' (x lower, x upper, y lower, y upper) boxes."""
    return [node_boxes(xs, e) + node_boxes(ys, e) for e in starts]


class _Ratios:
    """L_data's pair objective ||y_i - y_j|| / d(x_i, x_j) for :func:`refine_pairs` (on the tree
    order's ``xs``, ``ys``)."""

    def __init__(self, xs: np.ndarray, ys: np.ndarray, metric: Metric):
        self.xs, self.ys, self.metric = xs, ys, metric

    def boxes(self, edges: np.ndarray) -> tuple[np.ndarray, ...]:
        return node_boxes(self.xs, edges) + node_boxes(self.ys, edges)

    def bounds(self, box: tuple[np.ndarray, ...], a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _block_bounds(*box, a, b, self.metric)

    def best(self, idx: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, tuple[int, int]]:
        return _best_in_blocks(self.xs, self.ys, idx, a, b, self.metric)


def refine_pairs(xs: np.ndarray | None, ys: np.ndarray | None, starts: list[np.ndarray], depth: int, d: int,
                 a: np.ndarray, b: np.ndarray, best: float, batch_pairs: int = 2_000_000,
                 deadline: float | None = None, boxes: list | None = None, metric: Metric = EUCLIDEAN,
                 objective: Any = None) -> tuple[float, tuple[int, int] | None, float | None]:
    """The largest ratio above ``best`` among point pairs under the node pairs (a_k <= b_k) of
    level ``d`` of the tree (``xs``, ``ys`` in tree order, ``starts`` its level edges, ``boxes``
    its :func:`level_boxes`, computed here when not given) — or, with ``objective`` (a
    :class:`lipfit.data.tolerant.PairTerms` on the tree order's points), the largest of its pair terms.

    Returns (the best ratio, the positions of a pair attaining it or None when nothing beats
    ``best``, None) — or, when ``deadline`` (a ``time.perf_counter()`` reading) passes first,
    (best so far, its positions or None, an upper bound on every ratio not yet examined)."""
    positions = None
    obj = objective if objective is not None else _Ratios(xs, ys, metric)  # type: ignore[arg-type]
    if boxes is None:
        boxes = [None] * d + [obj.boxes(e) for e in starts[d:]]
    idx = padded_leaves(starts[depth])
    # node pairs still to refine, each group with a bound on every ratio under it; breadth first
    # while the live pairs fit in MAX_LIVE_PAIRS, depth first past it (the groups with the
    # largest bounds first), so the memory stays bounded where little is pruned (linear data)
    pending: list[tuple[int, np.ndarray, np.ndarray, float]] = [(d, a, b, np.inf)]

    def unexamined(now: float) -> float:
        return max([now] + [group[3] for group in pending])

    while pending:
        d, a, b, _ = pending.pop()
        ub = obj.bounds(boxes[d], a, b)
        live = ub > best
        a, b, ub = a[live], b[live], ub[live]
        if not a.size:
            continue
        if d < depth:
            if deadline is not None and time.perf_counter() > deadline:
                return best, positions, unexamined(float(ub.max()))
            pending.extend(_split(a, b, ub, d + 1))
            continue
        best, positions, stopped = _leaf_pass(obj, idx, a, b, ub, best, positions, batch_pairs, deadline)
        if stopped is not None:
            return best, positions, unexamined(stopped)
    return best, positions, None


#: node pairs refined level by level at once; more are refined in groups, one after another
MAX_LIVE_PAIRS = 2_000_000


def _split(a: np.ndarray, b: np.ndarray, ub: np.ndarray, level: int) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
    """The child pairs of (a, b) one level down as pending groups of at most MAX_LIVE_PAIRS: one
    group when they fit, else groups of parents by increasing bound (the list's last, the first
    popped, holds the largest bounds), each with its parents' largest bound."""
    if 4 * a.size <= MAX_LIVE_PAIRS:
        return [(level, *_children(a, b), float(ub.max()))]
    order = np.argsort(ub, kind="stable")
    per = max(1, MAX_LIVE_PAIRS // 4)
    groups = []
    for s in range(0, order.size, per):
        sel = order[s : s + per]
        groups.append((level, *_children(a[sel], b[sel]), float(ub[sel].max())))
    return groups


def _leaf_pass(obj, idx: np.ndarray, a: np.ndarray, b: np.ndarray, ub: np.ndarray, best: float,
               positions, batch_pairs: int, deadline: float | None):
    """Every point pair of the leaf pairs (a, b) whose bound exceeds ``best``, largest bound first:
    (best, its positions, None) — or, past ``deadline``, the bound of the first pair not examined
    in place of None."""
    order = np.argsort(-ub, kind="stable")
    a, b, ub = a[order], b[order], ub[order]
    per_batch = max(1, batch_pairs // idx.shape[1] ** 2)
    pos = 0
    while pos < a.size and ub[pos] > best:
        if deadline is not None and time.perf_counter() > deadline:
            return best, positions, float(ub[pos])
        stop = pos + int(np.searchsorted(-ub[pos : pos + per_batch], -best, side="left"))
        r, p = obj.best(idx, a[pos:stop], b[pos:stop])
        if r > best:
            best, positions = r, p
        pos = max(stop, pos + 1)
    return best, positions, None


def lipschitz_data(
    x: np.ndarray,
    y: np.ndarray,
    leaf_size: int = 12,
    batch_pairs: int = 2_000_000,
    time_limit: float | None = None,
    metric: Metric = EUCLIDEAN,
) -> LDataResult:
    """Exact L_data by dual-tree branch-and-bound; equal to :func:`lipschitz_data_reference`
    (both in ``metric`` on the inputs).

    Node pairs of a balanced kd-tree are refined level by level (in groups, depth first, past
    MAX_LIVE_PAIRS live pairs); a pair is dropped when
    maxdist(Ybox_A, Ybox_B) / mindist(Xbox_A, Xbox_B) (inflated by 1e-12 against rounding) does not
    exceed the best ratio found, which starts from neighbours in the tree's order.  The surviving leaf
    pairs are evaluated exhaustively, largest bound first.

    With ``time_limit`` (seconds) the search may stop early and return a certified bracket
    ``lower <= L_data <= upper`` instead.
    """
    x, y = _check(x, y)
    n_pts = x.shape[0]
    metric.check_inputs(x.shape[1])
    if x.shape[1] == 1:
        return _sorted_1d(x, y, metric)
    if n_pts <= 2000:
        return lipschitz_data_reference(x, y, metric=metric)
    t0 = time.perf_counter()
    tree = seeded_tree(x, y, leaf_size, metric)
    depth, perm, starts, xs, ys = tree.depth, tree.perm, tree.starts, tree.xs, tree.ys
    best, pair = tree.best, tree.pair
    d = min(depth, 6)
    a, b = np.triu_indices(2**d)
    deadline = None if time_limit is None else t0 + time_limit
    found, positions, upper = refine_pairs(xs, ys, starts, depth, d, a, b, best, batch_pairs, deadline,
                                           metric=metric)
    if positions is not None:
        best, pair = found, tuple(sorted((int(perm[positions[0]]), int(perm[positions[1]]))))  # type: ignore[assignment]
    if upper is not None:
        return LDataResult(best, max(upper, best), pair, "branch-and-bound (stopped at time limit)")
    # recompute on the caller's arrays so the value matches the reference bit for bit
    value = float(pair_ratios(x, y, np.array([pair[0]]), np.array([pair[1]]), metric)[0])
    return LDataResult(value, value, pair, "branch-and-bound")


@dataclass(frozen=True)
class MergeReport:
    """Rows kept after merging identical duplicates, and how many were dropped."""

    keep: np.ndarray
    merged: int


def rows_certainly_distinct(x: np.ndarray) -> bool:
    """True when no two rows of x are equal because no two values of its first column are (one
    sort of a column, 10x quicker than comparing whole rows); False means "compare the rows"."""
    return x.shape[0] < 2 or np.unique(x[:, 0]).size == x.shape[0]


def merge_duplicates(x: np.ndarray, y: np.ndarray) -> MergeReport:
    """Find repeated inputs.  Identical (x, y) repeats are merged; a repeated x with different y
    makes L_data infinite and raises a :class:`LipfitError` naming the rows (0-based)."""
    if rows_certainly_distinct(x):
        return MergeReport(np.arange(x.shape[0]), 0)
    _, first, inverse, counts = np.unique(x, axis=0, return_index=True, return_inverse=True,
                                          return_counts=True)
    inverse = inverse.ravel()
    if np.all(counts == 1):
        return MergeReport(np.arange(x.shape[0]), 0)
    for g in np.flatnonzero(counts > 1):
        rows = np.flatnonzero(inverse == g)
        ref = y[rows[0]]
        diff = rows[np.any(y[rows] != ref, axis=1)]
        if diff.size:
            raise LipfitError(
                f"rows {int(rows[0])} and {int(diff[0])} (0-based) have the same input but different "
                "outputs, so L_data would be infinite; remove or average them"
            )
    keep = np.sort(first)
    return MergeReport(keep, int(x.shape[0] - keep.size))
