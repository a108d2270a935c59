"""The data-driven error bound b(x) and its certified maximum over D (beyond the paper).

For a model f, data y_i with ||y_i - g(x_i)|| <= eps_i (eps_i = eps-bar for every i unless the
dataset carries per-sample bounds), and g l_g-Lipschitz on the box D, every training point gives
||f(x) - g(x)|| <= ||f(x) - y_i|| + eps_i + l_g ||x - x_i||, so

    b(x) = min_i (||f(x) - y_i|| + eps_i + l_g ||x - x_i||)

bounds the error at each x in D.  It uses f's value at x itself, not l_f: at a point where the
model is evaluated (``predict --with-bound``) it bounds the error of the delivered value.  It is
never above Lemma 1's min_i ((l_f + l_g) ||x - x_i|| + r_i) + eps-bar, since
||f(x) - y_i|| <= r_i + l_f ||x - x_i||.

b is (l_f + l_g)-Lipschitz, and on a cell C with centre c and half-diagonal rho,
sup_C b <= min_i (||f(c) - y_i|| + eps_i + l_f rho + l_g maxdist(C, x_i)), which the branch and
bound of :mod:`lipfit.exact.branch_bound` uses (also taking, site by site, the smaller of that and
Lemma 1's (l_f + l_g) maxdist(C, x_i) + r_i + eps_i).  The result is a certified upper bound of
sup_D ||f - g|| for the model's function as its certificate l_f describes it (the network its
weights define, the exact extension), every float64 step of the bound itself rounded upwards,
and — with the backend's evaluation-error bound charged — of the values ``predict`` delivers.

||x - x_i|| is the model's :class:`~lipfit.metric.Metric` on the inputs (Euclidean by default) and
l_g, l_f are constants in it; outputs are Euclidean.  A cell's half-diagonal rho is then the
metric's norm of its half-widths.

**The envelope bar.**  Each output g_k of such a g is l_g-Lipschitz too and within eps_i of y_ik,
so it lies between the envelopes l_k(x) = max_i (y_ik - eps_i - l_g ||x - x_i||) and
u_k(x) = min_i (y_ik + eps_i + l_g ||x - x_i||), and for any value F delivered at x

    |F_k - g_k(x)| <= e_k(x) = max(u_k(x) - F_k, F_k - l_k(x)),   ||F - g(x)|| <= ||e(x)||.

For one output this is never above b (max of two minima against the minimum of maxima) and is up
to 2x below it; it is attained (u and l are themselves such truths), so no bar from l_g, eps and
the data alone is smaller.  For several outputs the smaller of the two bars is taken.  Any subset
of the data gives valid (wider) envelopes, which the kd-tree path uses: its nearest points.
:func:`pointwise_bars` is the lesser of b and the envelope bar; :func:`certified_sup` bounds the
sup of that lesser bar over D for one output, and of b for several (over a cell, the norm of
per-output envelope bars rarely beats b, and costs a second pass).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from lipfit.bounds.covering import _maxdist
from lipfit.domain import Box
from lipfit.exact.branch_bound import Bracket, maximise
from lipfit.exact.rigor import gamma
from lipfit.metric import EUCLIDEAN, Metric, l2_rows


def _step(width: int, budget: int = 2_000_000) -> int:
    """Rows per chunk so that a (rows, width) block stays near ``budget`` entries."""
    return max(1, budget // max(width, 1))


def _margin(n_in: int, n_out: int) -> float:
    # subtractions, squares, sums, roots, products and the final sums, each rounded once
    return 1.0 + gamma(max(n_in, n_out) + 10)


def _sites(noise: np.ndarray | float, n: int) -> np.ndarray:
    """The noise bound of each of the n data points: per-sample bounds, or eps-bar for all."""
    return np.broadcast_to(np.asarray(noise, dtype=np.float64), (n,))


def pointwise_data_bound(q: np.ndarray, fq: np.ndarray, x: np.ndarray, y: np.ndarray, lg: float,
                         noise: np.ndarray | float, metric: Metric = EUCLIDEAN) -> np.ndarray:
    """b at the rows of q, given the model's values fq there (exact min over every i, rounded up);
    ``noise``: eps-bar, or the (N,) per-sample bounds eps_i.

    Above :data:`TREE_ABOVE` data points (and l_g > 0) the min is found with a kd-tree, still
    exactly: the least cost c over the nearest points bounds the min, and only points within
    c / l_g (widened by 1e-9, so no rounding of a distance can leave one out) can cost less, since
    every eps_i >= 0."""
    eps = _sites(noise, x.shape[0])
    if x.shape[0] <= TREE_ABOVE or not lg > 0:
        return _dense_bars(q, fq, x, y, lg, eps, metric, envelopes=False)[0]
    return _tree_min(q, fq, x, y, lg, eps, metric=metric) * _margin(x.shape[1], y.shape[1])


def _dense_bars(q: np.ndarray, fq: np.ndarray, x: np.ndarray, y: np.ndarray, lg: float, eps: np.ndarray,
                metric: Metric, envelopes: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """b over every data point and, with ``envelopes``, the envelope bar, at the rows of q, in
    chunks that share one distance block: the same bits as computing each alone."""
    b = np.empty(q.shape[0])
    env = np.empty(q.shape[0]) if envelopes else None
    ymax, slack = (np.abs(y).max(axis=0), _envelope_slack(metric, x.shape[1])) if envelopes else (None, 0.0)
    step = _step(x.shape[0] * max(y.shape[1], 1))
    for s0 in range(0, q.shape[0], step):
        e = slice(s0, s0 + step)
        dx = metric.dist_sqsum(q[e, None, :], x[None, :, :])
        b[e] = (l2_rows(fq[e, None, :] - y[None, :, :]) + lg * dx + eps[None, :]).min(axis=1)
        if env is not None:
            s_ = eps[None, :] + lg * dx
            # one output at a time: contiguous reductions along the data (min and max are exact)
            up = np.stack([(s_ + y[:, k]).min(axis=1) for k in range(y.shape[1])], axis=1)
            lo = np.stack([(y[:, k] - s_).max(axis=1) for k in range(y.shape[1])], axis=1)
            env[e] = _envelope_norm(up, lo, fq[e], ymax, slack)
    return b * _margin(x.shape[1], y.shape[1]), env


TREE_ABOVE = 2048
#: nearest data points a certified sup's cell is bounded through above TREE_ABOVE points
CELL_SITES = 64
#: nearest data points whose envelopes the kd-tree path uses (any subset is valid, only wider)
ENVELOPE_NEIGHBOURS = 32


def _envelope_slack(metric: Metric, n_in: int) -> float:
    """2 gamma_c, c the rounded operations of one envelope term y + (eps + l_g d) (the distance's
    own and three more): the computed envelopes u~, l~ satisfy u <= u~ + slack (Y + |u~|) and
    l >= l~ - slack (Y + |l~|), Y the largest |y| (a term's error is at most gamma_c (|y_i| + s_i)
    and s_i <= |t_i| + Y; the factor 2 covers 1 / (1 - gamma_c))."""
    return 2 * gamma(metric.operations(n_in) + 4)


def _envelope_norm(up: np.ndarray, lo: np.ndarray, f: np.ndarray, ymax: np.ndarray, slack: float,
                   extra: np.ndarray | float = 0.0) -> np.ndarray:
    """||e|| over outputs, rounded up, from computed envelopes ``up``/``lo`` (rows, m) at values
    ``f`` (rows, m); ``extra`` (rows,) is added to every e_k (a cell's l_f rho + evaluation)."""
    e = np.maximum(np.maximum(up - f, f - lo), 0.0)
    e = (e + slack * (ymax[None, :] + np.abs(up) + np.abs(lo) + np.abs(f))) * (1 + gamma(4))
    e = e + np.asarray(extra, dtype=np.float64).reshape(-1, 1)
    return np.sqrt((e * e).sum(axis=1)) * (1 + gamma(f.shape[1] + 3))


def envelope_data_bound(q: np.ndarray, fq: np.ndarray, x: np.ndarray, y: np.ndarray, lg: float,
                        noise: np.ndarray | float, metric: Metric = EUCLIDEAN) -> np.ndarray:
    """The envelope bar ||e(x)|| at the rows of q for the delivered values fq (module docstring),
    rounded up: a certified bound on ||fq - g(q)|| for every g with l_g-Lipschitz outputs within
    eps_i of the data.  Above :data:`TREE_ABOVE` points (and l_g > 0) the envelopes of the
    :data:`ENVELOPE_NEIGHBOURS` nearest points are used (valid, possibly wider)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    fq = np.asarray(fq, dtype=np.float64).reshape(q.shape[0], -1)
    eps = _sites(noise, x.shape[0])
    ymax = np.abs(y).max(axis=0)
    slack = _envelope_slack(metric, x.shape[1])
    if x.shape[0] > TREE_ABOVE and lg > 0:
        tree = cKDTree(metric.scaled(x))
        _, near = tree.query(metric.scaled(q), k=min(ENVELOPE_NEIGHBOURS, x.shape[0]), p=metric.kdtree_p)
        near = np.asarray(near).reshape(q.shape[0], -1)
        s_near = eps[near] + lg * metric.dist_sqsum(q[:, None, :], x[near])
        ys = y[near]  # (rows, k, m)
        return _envelope_norm((ys + s_near[:, :, None]).min(axis=1), (ys - s_near[:, :, None]).max(axis=1),
                              fq, ymax, slack)
    return _dense_bars(q, fq, x, y, lg, eps, metric)[1]


def pointwise_bars(q: np.ndarray, fq: np.ndarray, x: np.ndarray, y: np.ndarray, lg: float,
                   noise: np.ndarray | float, metric: Metric = EUCLIDEAN) -> np.ndarray:
    """The certified pointwise bar of any model's values fq at the rows of q: the lesser of b
    (:func:`pointwise_data_bound`) and the envelope bar (:func:`envelope_data_bound`), each
    rounded up; it needs nothing of the model but its values."""
    if x.shape[0] <= TREE_ABOVE or not lg > 0:  # both from one distance block a chunk
        q = np.ascontiguousarray(q, dtype=np.float64)
        fq = np.asarray(fq, dtype=np.float64).reshape(q.shape[0], -1)
        b, env = _dense_bars(q, fq, x, y, lg, _sites(noise, x.shape[0]), metric)
        return np.minimum(b, env)
    return np.minimum(pointwise_data_bound(q, fq, x, y, lg, noise, metric),
                      envelope_data_bound(q, fq, x, y, lg, noise, metric))


def _tree_min(q: np.ndarray, fq: np.ndarray, x: np.ndarray, y: np.ndarray, lg: float, eps: np.ndarray,
              k: int = 16, metric: Metric = EUCLIDEAN) -> np.ndarray:
    tree = cKDTree(metric.scaled(x))
    zq = metric.scaled(q)
    _, near = tree.query(zq, k=min(k, x.shape[0]), p=metric.kdtree_p)
    near = np.asarray(near).reshape(q.shape[0], -1)

    def cost(rows: np.ndarray, idx: np.ndarray) -> np.ndarray:
        return (l2_rows(fq[rows, None, :] - y[idx])
                + lg * metric.dist_sqsum(q[rows, None, :], x[idx]) + eps[idx])

    best = cost(np.arange(q.shape[0]), near).min(axis=1)
    # the radius is widened by 1e-9 relative and, in weighted coordinates, by their rounding
    # (one product per coordinate, at most u |w_j x_j| each): no point within it is left out
    slack = 0.0 if metric.weights is None else 8 * x.shape[1] * gamma(2) * max(float(np.abs(zq).max()),
                                                                              float(np.abs(tree.data).max()))
    balls = tree.query_ball_point(zq, best / lg * (1 + 1e-9) + slack, p=metric.kdtree_p, return_sorted=False)
    out = best.copy()
    for r, ball in enumerate(balls):
        if len(ball) > near.shape[1]:
            idx = np.asarray(ball)
            out[r] = min(best[r], float(cost(np.array([r]), idx[None, :]).min()))
    return out


def certified_sup(predict, x: np.ndarray, y: np.ndarray, box: Box, l_f: float, lg: float, noise: np.ndarray | float,
                  residuals: np.ndarray, tolerance: float = 1e-2, max_cells: int = 300_000,
                  evaluation: float = 0.0, metric: Metric = EUCLIDEAN) -> Bracket:
    """Certified bracket of sup_D b (see the module docstring); ``predict`` maps (K, n) -> (K, m);
    ``noise``: eps-bar or the per-sample bounds eps_i; distances, l_f and l_g in ``metric``.

    ``residuals`` bound the certified function's residuals at the data and ``evaluation`` the
    distance of ``predict``'s float values to that function on D (:mod:`lipfit.exact.forward_error`):
    a cell's bound uses predict(c) + ``evaluation`` for f(c), and the upper end adds
    ``evaluation`` once more, so it bounds the error of the values predict delivers.

    The search stops at a relative gap ``tolerance`` or after ``max_cells`` cells (deterministic:
    no clock); the upper end holds either way."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    margin = _margin(x.shape[1], y.shape[1])
    eps = _sites(noise, x.shape[0])
    ymax, slack = np.abs(y).max(axis=0), _envelope_slack(metric, x.shape[1])
    last: list[np.ndarray] = []  # (points, model values) of the latest evaluation

    def values(p: np.ndarray) -> np.ndarray:
        fp = np.asarray(predict(p), dtype=np.float64)
        last[:] = [p, fp]
        # the value, not rounded up; the bar the cells bound (the envelope's for one output only,
        # so that the bracket's two ends describe one function and the gap can close)
        bar = pointwise_bars if y.shape[1] == 1 else pointwise_data_bound
        return bar(p, fp, x, y, lg, noise, metric) / margin

    # above TREE_ABOVE sites a cell is bounded through its centre's CELL_SITES nearest sites: the
    # min over any subset of the sites bounds the min over all from above, and the subset's
    # envelopes bound u from above and l from below, so every bound stays valid (only wider)
    tree = cKDTree(metric.scaled(x)) if x.shape[0] > TREE_ABOVE else None

    def cell_upper(lo, hi, centre, _values):
        assert last[0] is centre  # maximise() evaluates the centres just before bounding the cells
        fc = last[1]
        rho = metric.norm_sqsum(hi - lo) / 2  # halving is exact: the norm of the half-widths
        if tree is None:
            sites = (x[None, :, :], y[None, :, :], eps[None, :], residuals[None, :])
        else:
            _, near = tree.query(metric.scaled(centre), k=CELL_SITES, p=metric.kdtree_p)
            sites = (x[near], y[near], eps[near], residuals[near])
        out = np.empty(centre.shape[0])
        step = _step(sites[0].shape[1])
        for s in range(0, centre.shape[0], step):
            e = slice(s, s + step)
            xs, ys, es, rs = (a if a.shape[0] == 1 else a[e] for a in sites)
            far = _maxdist(lo[e], hi[e], xs, metric)
            dy = l2_rows(fc[e, None, :] - ys)
            site = np.minimum(dy + evaluation + l_f * rho[e, None] + lg * far, (l_f + lg) * far + rs)
            out[e] = ((site + es).min(axis=1) + evaluation) * margin
            if y.shape[1] > 1:
                continue
            # the envelope bar over the cell: u_k <= min_i (y_ik + eps_i + l_g far_i) there, l_k
            # likewise, and each f_k within l_f rho + evaluation of its value at the centre (and
            # the delivered value within evaluation of f)
            s_ = es + lg * far
            up = (ys + s_[:, :, None]).min(axis=1)
            down = (ys - s_[:, :, None]).max(axis=1)
            env = _envelope_norm(up, down, fc[e], ymax, slack, (l_f * rho[e] + 2 * evaluation) * (1 + gamma(2)))
            out[e] = np.minimum(out[e], env)
        return out

    return maximise(box, values, cell_upper, tolerance, max_cells=max_cells, initial_cells=max(64, x.shape[0]),
                    scale=None if metric.weights is None else metric.w(box.dim))


def data_bound_summary(br: Bracket) -> dict[str, Any]:
    return {"lower": br.lower, "upper": br.upper, "argmax": list(br.argmax), "cells": br.cells,
            "converged": br.converged}
