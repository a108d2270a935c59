"""Exact L_data on a Dask cluster. The serial branch and bound of :mod:`lipfit.data.lipdata` is
cut into tile-pair tasks.

The kd-tree is built here; the node pairs of one of its levels (the tiles) are pruned by the
same box bound, and each surviving tile pair is a task that runs
:func:`lipfit.data.lipdata.refine_pairs` below it with the best ratio known when it is sent.  Tasks
go out largest bound first, a few per worker at a time, so the best ratio rises as they return
and later tasks prune more.  The maximum over tile pairs is the maximum over all pairs, so the
value equals the serial one (recomputed by the same formula on the caller's arrays).  With
``time_limit`` no task starts after the deadline and running ones stop at it; the result is then
the certified bracket [best found, largest bound of any pair not examined].
"""

from __future__ import annotations

import time

import numpy as np

from lipfit.data.lipdata import (
    LDataResult,
    _block_bounds,
    _check,
    level_boxes,
    lipschitz_data,
    pair_ratios,
    refine_pairs,
    seeded_tree,
)
from lipfit.metric import EUCLIDEAN, Metric


def _task(xs, ys, starts, boxes, depth: int, level: int, a: int, b: int, best: float, seconds: float | None,
          metric: Metric = EUCLIDEAN):
    deadline = None if seconds is None else time.perf_counter() + seconds
    return refine_pairs(xs, ys, starts, depth, level, np.array([a]), np.array([b]), best, deadline=deadline,
                        boxes=boxes, metric=metric)


def lipschitz_data_distributed(x: np.ndarray, y: np.ndarray, client, leaf_size: int = 12, tile_level: int = 5,
                               time_limit: float | None = None, metric: Metric = EUCLIDEAN) -> LDataResult:
    """L_data of (x, y) in ``metric``, computed by the workers of ``client`` (a dask.distributed Client)."""
    from dask.distributed import wait

    x, y = _check(x, y)
    if x.shape[1] == 1 or x.shape[0] <= 2000:
        return lipschitz_data(x, y, time_limit=time_limit, metric=metric)
    t0 = time.perf_counter()
    tree = seeded_tree(x, y, leaf_size, metric)
    depth, perm, starts, xs, ys = tree.depth, tree.perm, tree.starts, tree.xs, tree.ys
    best, pair = tree.best, tree.pair
    level = min(depth, tile_level)
    a, b = np.triu_indices(2**level)
    boxes = level_boxes(xs, ys, starts)
    ub = _block_bounds(*boxes[level], a, b, metric)
    order = np.argsort(-ub, kind="stable")
    todo = [(int(a[k]), int(b[k]), float(ub[k])) for k in order if ub[k] > best]
    shared = client.scatter([xs, ys, starts, boxes], broadcast=True)
    window = 2 * max(1, len(client.scheduler_info().get("workers", {})))
    running: dict = {}
    upper = best
    stopped = False

    def remaining() -> float | None:
        return None if time_limit is None else max(0.0, time_limit - (time.perf_counter() - t0))

    while todo or running:
        while todo and len(running) < window and not stopped:
            ta, tb, bound = todo.pop(0)
            if bound <= best:
                continue
            left = remaining()
            if left is not None and left <= 0:
                stopped = True
                break
            fut = client.submit(_task, *shared, depth, level, ta, tb, best, left, metric, pure=False)
            running[fut] = bound
        if stopped and todo:
            upper = max([upper] + [t[2] for t in todo if t[2] > best])
            todo = []
        if not running:
            continue
        done, _ = wait(list(running), return_when="FIRST_COMPLETED")
        for fut in done:
            del running[fut]
            found, positions, unfinished = fut.result()
            if positions is not None and found > best:
                best, pair = found, tuple(sorted((int(perm[positions[0]]), int(perm[positions[1]]))))
            if unfinished is not None:
                stopped = True
                upper = max(upper, unfinished)
    if stopped and upper > best:
        return LDataResult(best, upper, pair, "distributed branch-and-bound (stopped at time limit)")
    value = float(pair_ratios(x, y, np.array([pair[0]]), np.array([pair[1]]), metric)[0])
    return LDataResult(value, value, pair, "distributed branch-and-bound")
