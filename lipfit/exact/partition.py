"""Balanced kd-partitions of a point set, the shared skeleton of lipfit's exact searches."""

from __future__ import annotations

import numpy as np


def balanced_tree(x: np.ndarray, depth: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """A balanced kd-tree: a permutation of the points and, per level, the node edges, so node k
    of level d holds ``perm[edges[d][k]:edges[d][k + 1]]`` (sizes differ by at most one).
    Each node is split at the median of its widest coordinate."""
    perm = np.arange(x.shape[0])
    levels = [np.array([0, x.shape[0]])]
    for _ in range(depth):
        edges = levels[-1]
        new = [0]
        for s, e in zip(edges[:-1], edges[1:]):
            seg = perm[s:e]
            pts = x[seg]
            dim = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
            half = (e - s) // 2
            perm[s:e] = seg[np.argpartition(pts[:, dim], half)]
            new += [s + half, e]
        levels.append(np.array(new))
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
