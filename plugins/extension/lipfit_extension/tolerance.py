"""Fitting within a tolerance eps: the least Lipschitz constant of a function with
||f(x_i) - y_i|| <= eps, and data targets z_i that realise it.

* Scalar outputs (closed form): L* = max_{i<j} (|y_i - y_j| - 2 eps)_+ / ||x_i - x_j||, and the
  McShane envelope of the shifted data y + eps with constant L* lies within eps of every y_i
  (likewise Whitney with y - eps, and their midpoint).
* Vector outputs: the same pair formula is a lower bound on L*; targets z_i in the balls
  B(y_i, eps) are found by minimising a smoothed maximum of the pair ratios by projected gradient
  steps, and the constant reached, L_data(z), is computed exactly.  Both numbers are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lipfit.plugin import EUCLIDEAN, Metric, gap_ratio, lipschitz_data, tolerant_lower_bound

__all__ = ["envelope_gap_ratio", "smooth_targets", "tolerant_lower_bound"]


def envelope_gap_ratio(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, chunk_pairs: int = 4_000_000,
                       metric: Metric = EUCLIDEAN) -> float:
    """max_{i != j} (lower_i - upper_j)_+ / ||x_i - x_j|| for scalar targets (exact, in ``metric``;
    memory O(N)): the least L for which McShane's envelope of ``upper`` stays above ``lower`` at
    every datum (and Whitney's of ``lower`` below ``upper``).  With lower = upper = y it is L_data."""
    if np.array_equal(lower, upper):
        return lipschitz_data(x, upper[:, None], metric=metric).upper if x.shape[0] > 1 else 0.0
    return gap_ratio(x, lower, upper, chunk_pairs, metric)


@dataclass(frozen=True)
class Smoothed:
    """Targets z with ||z_i - y_i|| <= eps; ``lipschitz`` = L_data(z) exactly; ``lower`` a lower
    bound on the best constant any eps-fit can have."""

    z: np.ndarray
    lipschitz: float
    lower: float


def smooth_targets(x: np.ndarray, y: np.ndarray, eps: float | np.ndarray, steps: int = 600,
                   seed: int = 0) -> Smoothed:
    """Vector case: move each y_i within its eps-ball (eps_i: per-sample tolerances) to reduce the
    largest pair ratio."""
    n = x.shape[0]
    lower = tolerant_lower_bound(x, y, eps)
    radius = np.broadcast_to(np.asarray(eps, dtype=np.float64), (n,))[:, None]
    if not np.any(radius > 0) or n < 2:
        return Smoothed(y.copy(), lipschitz_data(x, y).value if n >= 2 else 0.0, lower)
    i, j = np.triu_indices(n, k=1)
    if i.size > 3_000_000:  # large N: the pairs of a k-nearest-neighbour graph plus the worst pairs
        from scipy.spatial import cKDTree

        _, nb = cKDTree(x).query(x, k=min(33, n))
        i = np.repeat(np.arange(n), nb.shape[1] - 1)
        j = nb[:, 1:].ravel()
    dx = np.sqrt(((x[i] - x[j]) ** 2).sum(axis=1))
    z = y.copy()
    best_z, best_l = z.copy(), lipschitz_data(x, z).value
    lr = float(radius.max()) / 10
    m1 = np.zeros_like(z)
    for t in range(steps):
        diff = z[i] - z[j]
        dist = np.sqrt((diff**2).sum(axis=1)) + 1e-300
        r = dist / dx
        temp = max(r.max() * 2e-3 * (1 - t / steps), 1e-9 * r.max())
        w = np.exp((r - r.max()) / temp)
        w /= w.sum()
        coef = (w / (dx * dist))[:, None] * diff
        grad = np.zeros_like(z)
        np.add.at(grad, i, coef)
        np.add.at(grad, j, -coef)
        gn = np.sqrt((grad**2).sum()) + 1e-300
        m1 = 0.9 * m1 + grad / gn
        z = z - lr * (1 - t / steps) * m1
        off = z - y
        norm = np.sqrt((off**2).sum(axis=1, keepdims=True))
        z = y + off * np.minimum(1.0, radius * (1 - 1e-12) / np.maximum(norm, 1e-300))
        if t % 50 == 49 or t == steps - 1:
            l_now = lipschitz_data(x, z).value
            if l_now < best_l:
                best_z, best_l = z.copy(), l_now
    return Smoothed(best_z, best_l, lower)
