"""Fitting within a tolerance: exact maxima over point pairs of slopes less a tolerance.

* :func:`tolerant_lower_bound` — max (||y_i - y_j|| - eps_i - eps_j)_+ / d(x_i, x_j): with
  ||y_i - g(x_i)|| <= eps_i it bounds Lip(g) from below (with eps = 0 it is L_data);
* :func:`gap_ratio` — max (p_i - q_j)_+ / d(x_i, x_j) over ordered pairs, for scalars: the least
  constant whose McShane envelope of q stays above p at the data (an eps-fit's envelopes).

Both are exact.  Up to 2,000 points every pair is evaluated (in memory-bounded chunks); above,
:func:`pair_maximum` runs the dual-tree branch and bound of :func:`lipfit.data.lipdata.refine_pairs`
with the objective's own node bounds, memory O(N): a pair of kd-tree nodes is dropped only when a
bound on every term it holds (inflated by 1e-12 against rounding) does not exceed a term already
found, and the leaf pairs left are evaluated by the same formula as the all-pairs loop, so the
two paths return the same value bit for bit.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from lipfit.data.lipdata import _SAFETY, _seed, refine_pairs, upper_pairs
from lipfit.exact.partition import balanced_tree, depth_for, node_boxes
from lipfit.exact.rigor import gamma
from lipfit.metric import EUCLIDEAN, Metric


def noisy_slopes(dy: np.ndarray, dx: np.ndarray, eps: float | np.ndarray, n_in: int, n_out: int,
                 round_down: bool = False) -> np.ndarray:
    """(dy - 2 eps)_+ / dx per pair, from the float64 norms dy = ||y_i - y_j||, dx = ||x_i - x_j||
    (any :class:`~lipfit.metric.Metric`: its distances round at most n + 3 times, within the charge).

    With ``round_down`` each slope is at most the exact one: dy is lowered and dx raised by the
    rounding of the norms that made them (gamma_{m+4}, gamma_{n+4}) *before* 2 eps is taken off,
    so the cancellation of dy - 2 eps cannot lift the result, then the subtraction and the
    division are charged (gamma_3)."""
    if not round_down:
        return np.maximum(dy - 2 * eps, 0.0) / dx
    num = np.maximum(dy * (1 - gamma(n_out + 4)) - 2 * eps, 0.0)
    return num / (dx * (1 + gamma(n_in + 4))) * (1 - gamma(3))


class PairTerms(ABC):
    """A pair objective for :func:`refine_pairs`: a symmetric term t(i, j) of two points, bounded
    over a pair of kd-tree nodes from per-node summaries (``boxes``, per level).  ``best`` evaluates
    every pair of a batch of leaf pairs with :meth:`terms` itself, so the search's maximum is the
    all-pairs maximum of :meth:`terms` bit for bit."""

    def __init__(self, x: np.ndarray, metric: Metric):
        self.x, self.metric = x, metric

    @abstractmethod
    def terms(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """The term of each pair (i_k, j_k), by the formula every path uses."""

    @abstractmethod
    def summaries(self, edges: np.ndarray) -> tuple[np.ndarray, ...]:
        """Per node of a level (its ``edges``), what :meth:`numerators` needs beside the x box."""

    @abstractmethod
    def numerators(self, box: tuple[np.ndarray, ...], a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Per node pair (a_k, b_k), a number at or above every pair's numerator there."""

    @abstractmethod
    def permuted(self, perm: np.ndarray) -> PairTerms:
        """The same objective on the points reordered by ``perm`` (the tree's order)."""

    def boxes(self, edges: np.ndarray) -> tuple[np.ndarray, ...]:
        return node_boxes(self.x, edges) + self.summaries(edges)

    def bounds(self, box: tuple[np.ndarray, ...], a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Above every term of the node pairs (a_k, b_k): the numerators' bound over the least
        distance of the nodes' boxes (a gap distance, never above a point distance)."""
        xlo, xhi = box[0], box[1]
        mind = self.metric.gap_norm(np.maximum(0.0, np.maximum(xlo[b] - xhi[a], xlo[a] - xhi[b])))
        num = self.numerators(box, a, b)
        with np.errstate(divide="ignore", invalid="ignore"):
            ub = np.where(num > 0, np.where(mind > 0, num / mind, np.inf), 0.0)
        return ub * _SAFETY

    def best(self, idx: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, tuple[int, int]]:
        shape = (a.size, idx.shape[1], idx.shape[1])
        ii = np.broadcast_to(idx[a][:, :, None], shape).ravel()
        jj = np.broadcast_to(idx[b][:, None, :], shape).ravel()
        keep = ii != jj
        lo, hi = np.minimum(ii[keep], jj[keep]), np.maximum(ii[keep], jj[keep])
        if lo.size == 0:
            return -1.0, (0, 0)
        r = self.terms(lo, hi)
        k = int(np.argmax(r))
        return float(r[k]), (int(lo[k]), int(hi[k]))


class TolerantSlopes(PairTerms):
    """(||y_i - y_j|| - eps_i - eps_j)_+ / d(x_i, x_j) (:func:`noisy_slopes`; ``eps`` a number or
    one per sample)."""

    def __init__(self, x: np.ndarray, y: np.ndarray, eps: float | np.ndarray, round_down: bool, metric: Metric):
        super().__init__(x, metric)
        self.y, self.eps, self.round_down = y, eps, round_down
        self.per_sample = np.ndim(eps) > 0

    def permuted(self, perm: np.ndarray) -> TolerantSlopes:
        eps = self.eps[perm] if self.per_sample else self.eps  # type: ignore[index]
        return TolerantSlopes(self.x[perm], self.y[perm], eps, self.round_down, self.metric)

    def terms(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        dy = np.sqrt(((self.y[i] - self.y[j]) ** 2).sum(axis=1))
        dx = self.metric.dist_sqsum(self.x[i], self.x[j])
        e = np.nextafter((self.eps[i] + self.eps[j]) / 2, np.inf) if self.per_sample else self.eps  # type: ignore[index]
        return noisy_slopes(dy, dx, e, self.x.shape[1], self.y.shape[1], self.round_down)

    def summaries(self, edges: np.ndarray) -> tuple[np.ndarray, ...]:
        e = self.eps if self.per_sample else np.full(self.x.shape[0], float(self.eps))
        return node_boxes(self.y, edges) + (np.minimum.reduceat(e, edges[:-1]),)

    def numerators(self, box, a, b):
        _, _, ylo, yhi, emin = box
        span = np.maximum(yhi[a] - ylo[b], yhi[b] - ylo[a])
        return np.sqrt(np.einsum("ij,ij->i", span, span)) - (emin[a] + emin[b])


class GapSlopes(PairTerms):
    """max((p_i - q_j)_+, (p_j - q_i)_+) / d(x_i, x_j), for scalars p <= q (an envelope pair's
    lower and upper targets)."""

    def __init__(self, x: np.ndarray, p: np.ndarray, q: np.ndarray, metric: Metric):
        super().__init__(x, metric)
        self.p, self.q = p, q

    def permuted(self, perm: np.ndarray) -> GapSlopes:
        return GapSlopes(self.x[perm], self.p[perm], self.q[perm], self.metric)

    def terms(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        d = self.metric.dist_sqsum(self.x[i], self.x[j])
        gap = np.maximum(self.p[i] - self.q[j], self.p[j] - self.q[i])
        return np.maximum(gap, 0.0) / d

    def summaries(self, edges: np.ndarray) -> tuple[np.ndarray, ...]:
        return np.maximum.reduceat(self.p, edges[:-1]), np.minimum.reduceat(self.q, edges[:-1])

    def numerators(self, box, a, b):
        _, _, pmax, qmin = box
        return np.maximum(pmax[a] - qmin[b], pmax[b] - qmin[a])


def pair_maximum(terms: PairTerms, leaf_size: int = 12, batch_pairs: int = 500_000) -> float:
    """max over i < j of ``terms`` (0 when every term is 0), exact: the same value as evaluating
    every pair, by the branch and bound of :func:`refine_pairs` from the best of each point's 8
    nearest neighbours."""
    x = terms.x
    n = x.shape[0]
    if n < 2:
        return 0.0
    best = max(0.0, _seed(x, terms.terms, k=8, metric=terms.metric)[0])
    depth = max(1, depth_for(n, leaf_size))
    perm, starts = balanced_tree(x, depth)
    d = min(depth, 6)
    a, b = np.triu_indices(2**d)
    found, _, _ = refine_pairs(None, None, starts, depth, d, a, b, best, batch_pairs, objective=terms.permuted(perm))
    return max(best, found)



def tolerant_lower_bound(x: np.ndarray, y: np.ndarray, eps: float | np.ndarray, chunk_pairs: int = 4_000_000,
                         round_down: bool = False, metric: Metric = EUCLIDEAN) -> float:
    """max_{i<j} (||y_i - y_j|| - 2 eps)_+ / ||x_i - x_j|| over all pairs (exact); with
    per-sample tolerances ``eps`` (N,), eps_i + eps_j in place of 2 eps.

    With ||y_i - g(x_i)|| <= eps_i for every i, each term is at most ||g(x_i) - g(x_j)|| / ||x_i - x_j||,
    so the value bounds the Lipschitz constant of g from below; with eps = 0 it is L_data.  With
    ``round_down`` the float64 value is never above the exact one (:func:`noisy_slopes`; the half
    sums (eps_i + eps_j) / 2 are rounded up)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    e = np.asarray(eps, dtype=np.float64) if np.ndim(eps) > 0 else eps
    return _all_pairs_or_tree(TolerantSlopes(x, y, e, round_down, metric), chunk_pairs)


def gap_ratio(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, chunk_pairs: int = 4_000_000,
              metric: Metric = EUCLIDEAN) -> float:
    """max_{i != j} (lower_i - upper_j)_+ / ||x_i - x_j|| for scalars (exact, in ``metric``): the
    least L for which the McShane envelope of ``upper`` stays above ``lower`` at every datum (and
    Whitney's of ``lower`` below ``upper``)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    lo, up = (np.ascontiguousarray(v, dtype=np.float64) for v in (lower, upper))
    return _all_pairs_or_tree(GapSlopes(x, lo, up, metric), chunk_pairs)


def _all_pairs_or_tree(terms: PairTerms, chunk_pairs: int) -> float:
    if terms.x.shape[0] > 2000:
        return pair_maximum(terms)
    return max((float(terms.terms(i, j).max(initial=0.0)) for i, j in upper_pairs(terms.x.shape[0], chunk_pairs)),
               default=0.0)
