"""The data's proven lower bound on the truth's curvature M = Lip(grad g), in exact arithmetic.

It needs no bound on the gradient.

For any g with Lip(Dg) <= M (operator norm, inputs in l2) Taylor's theorem gives
g(x_i) = g(z) + Dg(z)(x_i - z) + R_i with ||R_i|| <= (M/2) ||x_i - z||^2.  Affine weights lambda
(sum lambda_i = 1, sum lambda_i x_i = z) cancel the unknown value and gradient:
sum lambda_i g(x_i) - g(z) = sum lambda_i R_i.  With z a data point x_j and every
||g(x_i) - y_i|| <= eps_i,

    M >= 2 (||sum lambda_i y_i - y_j|| - eps_j - sum |lambda_i| eps_i) / sum |lambda_i| ||x_i - x_j||^2.

The leave-one-out bound of :mod:`lipfit.bounds.second_order` uses float weights, whose residuals
(sum lambda != 1 by rounding) it charges with a Lipschitz constant of g.  Here the float linear
programs only *choose* each point's support (n + 1 neighbours); for the most promising points the
weights are then solved exactly over that support (a square rational system) and the ratio is
evaluated in fractions and rounded down, so no constant of g enters.  Every M consistent with the
data, the truth's and any C^{1,1} interpolant's within the eps_i, is at least the value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy.spatial import cKDTree

from lipfit.bounds.second_order import LOWER_BOUND_POINTS, _lp_weights, _nearest_k

#: points whose float ratio is largest that are re-solved exactly
EXACT_CHECKS = 16


@dataclass(frozen=True)
class ExactCurvatureLower:
    """The proven lower bound on M (0 when the data imply none) and the data point it is at."""

    value: float
    point: int | None
    support: tuple[int, ...]


def exact_curvature_lower(x: np.ndarray, y: np.ndarray, eps: np.ndarray | float = 0.0, seed: int = 0,
                          limit: int = LOWER_BOUND_POINTS, checks: int = EXACT_CHECKS,
                          weights: Sequence[float] | None = None) -> ExactCurvatureLower:
    """The largest proven ratio (module docstring) over at most ``limit`` points (a seeded subset
    above it), each leaving itself out against the support its least-cost affine weights over its
    nearest neighbours use; ``eps`` a bound or per-sample bounds on ||g(x_i) - y_i||.  With
    ``weights`` w the inputs' norm is ||diag(w) x||_2 (M in that metric): the points are the exact
    products w_j x_ij in the exact ratios (their float64 roundings only choose the supports)."""
    exact_w = None if weights is None else [Fraction(float(v)) for v in weights]
    x_raw = np.ascontiguousarray(x, dtype=np.float64)
    x = x_raw if weights is None else x_raw * np.asarray(weights, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64).reshape(x.shape[0], -1)
    n, dim = x.shape
    e = np.broadcast_to(np.asarray(eps, dtype=np.float64), (n,))
    if n < dim + 2:
        return ExactCurvatureLower(0.0, None, ())
    rows = np.arange(n) if n <= limit else np.sort(np.random.default_rng([seed, 29]).choice(n, limit, replace=False))
    k = min(n, _nearest_k(dim, n) + 1)
    _, nb = cKDTree(x).query(x[rows], k=k)
    candidates = []
    for r, j in enumerate(rows):
        idx = np.asarray(nb[r])
        idx = idx[idx != j][: k - 1]
        sq = ((x[idx] - x[j]) ** 2).sum(axis=1)
        w = _lp_weights(x[idx], x[j], sq)
        if w is None:
            continue
        used = np.flatnonzero(np.abs(w) > 1e-12 * np.abs(w).max())
        if used.size != dim + 1:  # only a square system has exact weights on the same support
            continue
        aw = np.abs(w[used])
        gap = np.linalg.norm(y[j] - w[used] @ y[idx[used]]) - e[j] - aw @ e[idx[used]]
        denom = aw @ sq[used]
        if gap > 0 and denom > 0:
            candidates.append((2 * gap / denom, int(j), tuple(int(i) for i in idx[used])))
    best = ExactCurvatureLower(0.0, None, ())
    for _, j, support in sorted(candidates, reverse=True)[:checks]:
        value = _exact_ratio(x_raw, y, e, j, support, exact_w)
        if value > best.value:
            best = ExactCurvatureLower(value, j, support)
    return best


def _exact_ratio(x: np.ndarray, y: np.ndarray, eps: np.ndarray, j: int, support: tuple[int, ...],
                 weights: list[Fraction] | None = None) -> float:
    """The module's ratio at data point j over ``support``, in exact arithmetic, rounded down
    (0 when the system is singular or the ratio is not positive); the points scaled exactly by
    ``weights`` when given."""
    w = weights or [Fraction(1)] * x.shape[1]

    def point(i: int) -> list[Fraction]:
        return [Fraction(v) * wc for v, wc in zip(x[i], w)]

    pj = point(j)
    pts = {i: point(i) for i in support}
    lam = _affine_weights([pts[i] for i in support], pj)
    if lam is None:
        return 0.0
    outputs = y.shape[1]
    diff = [sum((lam[t] * Fraction(y[i, c]) for t, i in enumerate(support)), Fraction(0)) - Fraction(y[j, c])
            for c in range(outputs)]
    norm = _sqrt_down(sum((d * d for d in diff), Fraction(0)))
    gap = norm - Fraction(eps[j]) - sum((abs(lam[t]) * Fraction(eps[i]) for t, i in enumerate(support)), Fraction(0))
    denom = sum((abs(lam[t]) * sum(((a - b) ** 2 for a, b in zip(pts[i], pj)), Fraction(0))
                 for t, i in enumerate(support)), Fraction(0))
    if gap <= 0 or denom <= 0:
        return 0.0
    return _float_down(2 * gap / denom)


def _affine_weights(points: list[list[Fraction]], z: list[Fraction]) -> list[Fraction] | None:
    """lambda with sum lambda_i = 1 and sum lambda_i p_i = z for n + 1 points in n dimensions,
    by exact Gaussian elimination (None when they are affinely dependent)."""
    m = len(points)
    rows = [[Fraction(1)] * m + [Fraction(1)]]
    rows += [[p[c] for p in points] + [z[c]] for c in range(len(z))]
    for col in range(m):
        pivot = next((r for r in range(col, m) if rows[r][col] != 0), None)
        if pivot is None:
            return None
        rows[col], rows[pivot] = rows[pivot], rows[col]
        for r in range(m):
            if r != col and rows[r][col] != 0:
                f = rows[r][col] / rows[col][col]
                rows[r] = [a - f * b for a, b in zip(rows[r], rows[col])]
    return [rows[r][m] / rows[r][r] for r in range(m)]


def _float_down(q: Fraction) -> float:
    """The largest float at most q (q >= 0)."""
    f = float(q)
    while Fraction(f) > q:
        f = math.nextafter(f, -math.inf)
    return f


def _sqrt_down(s: Fraction) -> Fraction:
    """A float at most sqrt(s), as a fraction (s >= 0)."""
    r = math.sqrt(_float_down(s))
    while Fraction(r) ** 2 > s:
        r = math.nextafter(r, 0.0)
    return Fraction(r)
