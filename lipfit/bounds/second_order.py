"""Second-order pointwise error bars, for a truth whose derivative is M-Lipschitz on D.

If Dg is M-Lipschitz on the box D (||Dg(z) - Dg(z')|| <= M ||z - z'||, operator norm, so vector
outputs are covered in the 2-norm), Taylor's theorem along the segment from x to x_i (inside D,
which is convex) gives g(x_i) = g(x) + Dg(x)(x_i - x) + R_i with ||R_i|| <= (M/2) r_i^2,
r_i = ||x_i - x||.  For any weights w with s = sum_i w_i and d = sum_i w_i (x_i - x), and data
||y_i - g(x_i)|| <= eps_i:

    g(x) - sum_i w_i y_i = (1 - s) g(x) - Dg(x) d - sum_i w_i R_i - sum_i w_i (y_i - g(x_i)),

so for the value f(x) a model delivers (any model: nothing about f is used)

    ||f(x) - g(x)|| <= ||f(x) - sum_i w_i y_i|| + sum_i |w_i| (eps_i + (M/2) r_i^2)
                       + |1 - s| G + l_g ||d||,

with G >= ||g(x)|| and l_g >= ||Dg(x)||.  Affine weights (s = 1, d = 0) make the last two terms
vanish in exact arithmetic; the float64 weights lipfit computes are checked instead of trusted:
their residuals |1 - s| and ||d|| are bounded with their rounding and charged, with l_g the
first-order bound's constant and G = ||f(x)|| + b(x) (b: the first-order bar, certified under the
same assumptions), so a solver's tolerance can widen a bar but never make it wrong.  Every
float64 step of the bar is rounded upwards.

Weights: the Delaunay simplex containing x (barycentric coordinates, non-negative: the best
choice inside the hull, where the bound is sharp for g = (M/2)||x||^2) for up to 4 inputs; outside
the hull, the barycentric coordinates of x in a simplex at its nearest data point (some
negative, still valid); above 4 inputs, a linear program over the nearest points minimising
sum_i |w_i| (eps_i + (M/2) r_i^2).  Where no weights exist (degenerate data) the second-order bar is
infinite and the first-order one stands.  M is declared on D: a row uses the second-order bar
only when the query and its weights' data points lie in D (each Taylor segment is then in the
convex D), unless M is declared global (``--hessian-global``); elsewhere the first-order bar stands.  The bars are pointwise: no certified sup over D is
claimed for them.

The data also bound M from below: leave-one-out weights w for x_j give
M >= 2 (||y_j - sum_i w_i y_i|| - eps_j - sum_i |w_i| eps_i - |1 - s| G_j - l_g ||d||) /
sum_i |w_i| r_i^2, a certified lower bound under the noise bound and l_g; a given M below it is
contradicted by the data.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from lipfit.bounds.assumptions import Assumption, labelled
from lipfit.bounds.data_bound import pointwise_bars
from lipfit.bounds.lg_estimate import endpoint_estimate
from lipfit.errors import LipfitError, UsageError, number_or_keyword
from lipfit.exact.rigor import UNIT_ROUNDOFF, deflate_array, gamma, inflate_array

#: above this many inputs the weights come from a linear program per point
DELAUNAY_MAX_INPUTS = 4
#: points of the leave-one-out lower bound on M (a seeded subset above it)
LOWER_BOUND_POINTS = 2000


def check_metric(metric) -> None:
    """Second-order bars are derived in the plain Euclidean norm of the raw inputs (M and l_g in
    it); refuse a model whose constants are in another metric."""
    if not metric.euclidean:
        raise UsageError(f"--hessian-bound is defined in the Euclidean norm of the raw inputs; this model's "
                         f"constants are in the {metric.label} metric (fit with --metric l2 and no input weights "
                         "for second-order bars)")


def parse_hessian_bound(value: Any) -> float | str | None:
    """A number >= 0, ``"estimate"``, or None."""
    return number_or_keyword("hessian-bound", value, "estimate")


@dataclass(frozen=True)
class Weights:
    """Per query row: data indices (Q, K) and weights (Q, K); rows with ``ok`` False have none."""

    index: np.ndarray
    weight: np.ndarray
    ok: np.ndarray


def _nearest_k(n_in: int, n_points: int) -> int:
    return min(n_points, max(3 * (n_in + 1), 16))


def _lp_weights(points: np.ndarray, q: np.ndarray, cost: np.ndarray) -> np.ndarray | None:
    """min sum |w_i| cost_i subject to sum w_i = 1, sum w_i points_i = q (None: infeasible)."""
    from scipy.optimize import linprog  # here: scipy.optimize (0.14 s) stays off the start-up path

    k = points.shape[0]
    a_eq = np.vstack([np.ones(k), points.T])
    a_eq = np.hstack([a_eq, -a_eq])
    b_eq = np.concatenate([[1.0], q])
    res = linprog(np.concatenate([cost, cost]), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    if res.status != 0:
        return None
    return res.x[:k] - res.x[k:]


class WeightFinder:
    """Affine weights for query points over one dataset's inputs (the triangulation is built once)."""

    def __init__(self, x: np.ndarray):
        self.x = np.ascontiguousarray(x, dtype=np.float64)
        n, dim = self.x.shape
        self.tree = cKDTree(self.x)
        self.tri: Delaunay | None = None
        self.order = np.argsort(self.x[:, 0], kind="stable") if dim == 1 else None
        if 2 <= dim <= DELAUNAY_MAX_INPUTS and n > dim:
            try:
                self.tri = Delaunay(self.x)
            except QhullError:  # degenerate (e.g. collinear) inputs: the linear programs decide
                self.tri = None

    def weights(self, q: np.ndarray, cost_of: Any) -> Weights:
        """Weights at the rows of q; ``cost_of(r2)`` maps squared distances (K,) to the LP's
        costs (used only where there is no triangulation)."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        n, dim = self.x.shape
        if self.order is not None and np.unique(self.x[:, 0]).size >= 2:
            return self._interval_weights(q[:, 0])
        if self.tri is not None:
            simplex = self.tri.find_simplex(q)
            outside = simplex < 0
            if outside.any():  # the simplex at the nearest data point: valid, if not the best
                _, near = self.tree.query(q[outside])
                simplex[outside] = self.tri.vertex_to_simplex[np.asarray(near)]
            t = self.tri.transform[simplex]
            bary = np.einsum("qij,qj->qi", t[:, :dim, :], q - t[:, dim, :])
            w = np.hstack([bary, 1.0 - bary.sum(axis=1, keepdims=True)])
            ok = np.all(np.isfinite(w), axis=1)
            return Weights(self.tri.simplices[simplex], np.where(ok[:, None], w, 0.0), ok)
        k = _nearest_k(dim, n)
        _, idx = self.tree.query(q, k=k)
        idx = np.asarray(idx).reshape(q.shape[0], k)
        w = np.zeros((q.shape[0], k))
        ok = np.zeros(q.shape[0], dtype=bool)
        for r in range(q.shape[0]):
            pts = self.x[idx[r]]
            sol = _lp_weights(pts, q[r], cost_of(((pts - q[r]) ** 2).sum(axis=1)))
            if sol is not None:
                w[r], ok[r] = sol, True
        return Weights(idx, w, ok)


    def _interval_weights(self, q: np.ndarray) -> Weights:
        """One input: the two data points around q (or the two nearest, outside their range),
        whose linear interpolation weights are the Delaunay ones."""
        xs = self.x[self.order, 0]
        distinct = np.flatnonzero(np.diff(xs) > 0)  # xs[i] < xs[i + 1]
        left = distinct[np.clip(np.searchsorted(xs[distinct], q, side="right") - 1, 0, distinct.size - 1)]
        lo, hi = xs[left], xs[left + 1]
        t = (q - lo) / (hi - lo)
        w = np.stack([1.0 - t, t], axis=1)
        idx = np.stack([self.order[left], self.order[left + 1]], axis=1)
        return Weights(idx, w, np.all(np.isfinite(w), axis=1))


def _residual_terms(w: np.ndarray, xi: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds on |1 - sum w| and ||sum w_i (x_i - q)|| of the exact weights given."""
    k, dim = w.shape[1], q.shape[1]
    aw = np.abs(w)
    s = w.sum(axis=1)
    one_minus = inflate_array(np.abs(1.0 - s), 1) + inflate_array(gamma(k) * aw.sum(axis=1), k + 2)
    diff = xi - q[:, None, :]
    d = np.einsum("qk,qkj->qj", w, diff)
    d_err = inflate_array(gamma(k + 2) * np.einsum("qk,qkj->qj", aw, np.abs(diff)), k + 4)
    d_norm = inflate_array(np.sqrt(((np.abs(d) + d_err) ** 2).sum(axis=1)), dim + 2)
    return one_minus, d_norm


def second_order_bars(q: np.ndarray, fq: np.ndarray, x: np.ndarray, y: np.ndarray, weights: Weights, m: float,
                      noise: float, lg: float, first_order: np.ndarray) -> np.ndarray:
    """The second-order bar at the rows of q (see the module docstring): an upper bound on
    ||fq - g(q)|| for every g with M-Lipschitz derivative, l_g-Lipschitz, within ``noise`` of
    the data; inf where there are no weights or the first-order bar is infinite."""
    idx, w = weights.index, weights.weight
    k, dim, out = w.shape[1], q.shape[1], y.shape[1]
    xi, yi = x[idx], y[idx]
    aw = np.abs(w)
    yw = np.einsum("qk,qkm->qm", w, yi)
    yw_err = inflate_array(gamma(k) * np.einsum("qk,qkm->qm", aw, np.abs(yi)), k + 2)
    gap = inflate_array(np.sqrt(((np.abs(fq - yw) + yw_err) ** 2).sum(axis=1)), out + 3)
    r2 = ((xi - q[:, None, :]) ** 2).sum(axis=2)
    taylor = inflate_array((aw * (noise + 0.5 * m * r2)).sum(axis=1), dim + k + 6)
    one_minus, d_norm = _residual_terms(w, xi, q)
    g_bound = inflate_array(np.sqrt((fq ** 2).sum(axis=1)), out + 2) + first_order
    charge = inflate_array(one_minus * g_bound + lg * d_norm, 3)
    with np.errstate(invalid="ignore", over="ignore"):
        bar = inflate_array(gap + taylor + charge, 3)
    return np.where(weights.ok & np.isfinite(first_order) & np.isfinite(bar), bar, np.inf)


def taylor_rows(q: np.ndarray, weights: Weights, box, data_inside: np.ndarray, declared_global: bool) -> np.ndarray:
    """Rows whose second-order bar may be used: Taylor's remainder along the segment from q to
    each weighted data point needs M there, so with M declared on D only (the default) q and
    every one of its weights' points must lie in the convex D (then each segment does); with M
    declared global (``declared_global``, ``--hessian-global``) every row.  ``data_inside``:
    ``box.contains`` of the data's inputs."""
    if declared_global:
        return np.ones(q.shape[0], dtype=bool)
    return box.contains(q) & np.all(data_inside[weights.index], axis=1)


@dataclass(frozen=True)
class CurvatureLower:
    """The data's lower bound on M, where it is attained, and the leave-one-out ratios (for the estimate)."""

    value: float
    point: int | None
    ratios: np.ndarray
    points: int


def lower_bound(x: np.ndarray, y: np.ndarray, noise: float, lg: float, seed: int = 0,
                limit: int = LOWER_BOUND_POINTS) -> CurvatureLower:
    """The leave-one-out lower bound on M (module docstring), rounded down: each point's weights
    over its nearest other points minimise sum |w_i| r_i^2 (a linear program; any feasible
    weights give a valid bound).  At most ``limit`` points (a seeded subset) are used."""
    n, dim = x.shape
    if n < dim + 2:
        return CurvatureLower(0.0, None, np.zeros(0), 0)
    rows = np.arange(n) if n <= limit else np.sort(np.random.default_rng([seed, 13]).choice(n, limit, replace=False))
    tree = cKDTree(x)
    k = min(n, _nearest_k(dim, n) + 1)
    _, nb = tree.query(x[rows], k=k)
    best, where, ratios = 0.0, None, []
    for r, j in enumerate(rows):
        idx = np.asarray(nb[r])
        idx = idx[idx != j][: k - 1]
        pts = x[idx]
        w = _lp_weights(pts, x[j], ((pts - x[j]) ** 2).sum(axis=1))
        if w is None:
            continue
        one_minus, d_norm = _residual_terms(w[None], pts[None], x[j][None])
        yw = w @ y[idx]
        yw_err = inflate_array(gamma(len(idx)) * (np.abs(w) @ np.abs(y[idx])), len(idx) + 2)
        # a lower bound on ||y_j - sum w y|| (the rounding of the sum and the norm taken off)
        gap = np.sqrt((np.maximum(np.abs(y[j] - yw) * (1 - UNIT_ROUNDOFF) - yw_err, 0.0) ** 2).sum())
        gap = float(deflate_array(gap, y.shape[1] + 3))
        aw = np.abs(w)
        g_j = float(inflate_array(np.sqrt((y[j] ** 2).sum()), y.shape[1] + 2)) + noise
        minus = float(inflate_array(noise * (1 + aw.sum()) + one_minus[0] * g_j + lg * d_norm[0], len(idx) + 6))
        denom = float(inflate_array((aw * ((pts - x[j]) ** 2).sum(axis=1)).sum(), dim + len(idx) + 4))
        if denom <= 0:
            continue
        ratio = float(deflate_array(2 * (gap - minus) / denom, 3)) if gap > minus else 0.0
        ratios.append(max(2 * (np.linalg.norm(y[j] - yw) - noise * (1 + aw.sum())) / denom, 0.0))
        if ratio > best:
            best, where = ratio, int(j)
    return CurvatureLower(best, where, np.asarray(ratios), int(rows.size))


@dataclass(frozen=True)
class Curvature:
    """M for the second-order bars: its value, where it came from, and the data's lower bound."""

    value: float
    source: str  # "user" or "estimated"
    lower: CurvatureLower
    note: str = ""

    @property
    def contradicted(self) -> bool:
        return self.value < self.lower.value

    def assumption(self) -> Assumption:
        text = f"the true g's derivative is {self.value:.6g}-Lipschitz on D"
        if self.contradicted:
            return Assumption("hessian", text, "violated",
                              f"the data imply M >= {self.lower.value:.6g} (leave-one-out at row {self.lower.point})")
        if self.source == "user":
            return Assumption("hessian", text, "given", self.note)
        return Assumption("hessian", text, "unknown", f"not certified: M estimated ({self.note})")

    def to_json(self) -> dict[str, Any]:
        return {"value": self.value, "source": self.source, "note": self.note,
                "lower_from_data": {"value": self.lower.value, "point": self.lower.point,
                                    "points": self.lower.points,
                                    "assumes": "the noise bound and l_g of the first-order bound"},
                "contradicted": self.contradicted, "pointwise_only": True}


def curvature(m: float | str, x: np.ndarray, y: np.ndarray, noise: float, lg: float, seed: int = 0) -> Curvature:
    """The M of ``--hessian-bound`` (a number, or ``estimate``: the leave-one-out ratios' extreme-value
    endpoint, never below the data's lower bound, labelled not certified)."""
    lower = lower_bound(x, y, noise, lg, seed)
    if isinstance(m, str):
        if lower.ratios.size == 0:
            raise LipfitError("--hessian-bound estimate needs more points than inputs + 1 in general position")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            est = endpoint_estimate(lower.ratios, lower.value, seed)
        return Curvature(float(est["value"]), "estimated", lower,
                         f"reverse-Weibull endpoint of {lower.ratios.size} leave-one-out curvature ratios")
    return Curvature(float(m), "user", lower, "given with --hessian-bound")


def summary(predict: Any, ds: Any, curv: Curvature, lg: float, base: list[Assumption], seed: int = 0,
            n: int = 2000, truth: Any = None) -> dict[str, Any]:
    """``bound --hessian-bound``: M with the data's lower bound on it, and the pointwise bars at
    ``n`` uniform points of D, first- and second-order (their medians: how much the second-order
    bar gains here; each bar is certified under the assumptions listed, the medians are a
    description of the sample).  No certified sup over D is claimed for the second-order bar.
    With ``truth`` (a callable), the bars are checked against it at those points."""
    rng = np.random.default_rng([seed, 17])
    q = ds.box.lo + rng.random((n, ds.n_in)) * ds.box.widths
    fq = predict(q)
    first = pointwise_bars(q, fq, ds.x, ds.y, lg, ds.noise_bound)
    finder = WeightFinder(ds.x)
    m, noise = curv.value, ds.noise_bound
    weights = finder.weights(q, lambda r2: noise + 0.5 * m * r2)
    second = second_order_bars(q, fq, ds.x, ds.y, weights, m, noise, lg, first)
    second = np.where(taylor_rows(q, weights, ds.box, ds.box.contains(ds.x), False), second, np.inf)
    best = np.minimum(first, second)
    out: dict[str, Any] = {**curv.to_json(), "points": n,
                           "median_bar_first_order": float(np.median(first)),
                           "median_bar_second_order": float(np.median(best)),
                           "second_order_tighter": int((second < first).sum()),
                           "note": "pointwise bars (predict --with-bound --hessian-bound M); no certified sup over D "
                                   "is claimed for the second-order bar"}
    if truth is not None:
        out["check_violations"] = int((np.linalg.norm(fq - truth(q), axis=1) > best).sum())
    out.update(labelled([*base, curv.assumption()]))
    return out
