"""Balanced kd-partitions of a point set, the shared skeleton of lipfit's exact searches."""

from __future__ import annotations

import numpy as np


def balanced_tree(x: np.ndarray, depth: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """A balanced kd-tree: a permutation of the points and, per level, the node edges, so node k
    of level d holds ``perm[edges[d][k]:edges[d][k + 1]]`` (sizes differ by at most one).
    Each node is split at the median of its widest coordinate."""
    perm = np.arange(x.shape[0])
    xs = np.array(x, dtype=np.float64)
    n = xs.shape[1]
    # the rows of xs as single items (a view): moving rows as one item each is ~5x quicker than
    # fancy indexing on a 2-D array, with the same bytes moved
    rows = xs.view(np.dtype((np.void, 8 * n))).reshape(-1)
    flat = xs.reshape(-1)
    levels = [np.array([0, x.shape[0]])]
    for _ in range(depth):
        edges = levels[-1]
        starts, sizes = edges[:-1], np.diff(edges)
        # each node's widest coordinate, from its contiguous run of the permuted points (xs,
        # kept in step with perm by local moves: a global gather per level costs more)
        widest = np.argmax(np.maximum.reduceat(xs, starts, axis=0) - np.minimum.reduceat(xs, starts, axis=0), axis=1)
        # the nodes of a level have at most two sizes: split each size's nodes in one batch
        for size in np.unique(sizes):
            if size < 2:
                continue
            sel = sizes == size
            pos = starts[sel][:, None] + np.arange(size)[None, :]  # (nodes, size) positions
            key = np.take(flat, pos * n + widest[sel][:, None])  # xs[pos, widest]
            src = np.take_along_axis(pos, np.argpartition(key, size // 2, axis=1), axis=1).ravel()
            dst = pos.ravel()
            perm[dst], rows[dst] = perm[src], rows[src]
        new = np.empty(2 * starts.size + 1, dtype=np.int64)
        new[0] = 0
        new[1::2] = starts + sizes // 2
        new[2::2] = edges[1:]
        levels.append(new)
    return perm, levels


def depth_for(n_points: int, leaf_size: int) -> int:
    """Tree depth whose leaves hold at most ``leaf_size`` points."""
    return max(0, int(np.ceil(np.log2(max(n_points, 1) / leaf_size))))


def padded_leaves(edges: np.ndarray) -> np.ndarray:
    """(L, size) positions of the leaves [edges[k], edges[k+1]); a short leaf is padded by
    repeating its first position, so a min or max over a padded row is unchanged."""
    sizes = np.diff(edges)
    size = int(sizes.max())
    cols = np.arange(size)[None, :]
    return edges[:-1, None] + np.where(cols < sizes[:, None], cols, 0)


def node_boxes(v: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-node min and max of the (already permuted) rows of v."""
    return np.minimum.reduceat(v, edges[:-1], axis=0), np.maximum.reduceat(v, edges[:-1], axis=0)
