"""One global L-Lipschitz extension of vector data (Kirszbraun), evaluated exactly.

Azagra, Le Gruyer and Mudarra (arXiv 1810.10288) give an explicit formula for an extension with
the same Lipschitz constant.  For finitely many data every piece of their convex envelope is a
quadratic with one common Hessian, which reduces the value at a query x to a quadratic programme
over the simplex (derivation in docs/algorithms.md):

    lambda* = argmin_{lambda in simplex}  sum_i lambda_i c_i(x) + || sum_i lambda_i z_i ||^2,
    c_i(x) = ||x_i||^2 - ||y_i||^2 / L^2 - 4 <x_i, x>,    z_i = (x_i, y_i / L),
    F(x)   = sum_i lambda*_i y_i.

F interpolates, has Lipschitz constant L on all of R^n, and is one function: its value at x
does not depend on which other points are queried (unlike per-query minimax centres).  The
primal of this QP is strongly concave in the output, so F(x) is unique even when lambda* is not.

The QP is solved exactly (up to floating point) on a small candidate set (the query's nearest
data points): for a whole batch of queries at once, a face guessed by an interior-point method and
accepted by the KKT conditions over all N points (:mod:`.faces`); where that fails, by a primal
active-set method grown by constraint generation until the KKT conditions hold for all N points.
Either way the final value is recomputed from the final face's affine map alone, so it is a
deterministic function of x.  The candidates' QP is posed in coordinates centred at
the query and the nearest datum (the extension commutes with both translations), which keeps
near-duplicate data (1e-10 apart) distinguishable in float64; see docs/algorithms.md.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from .faces import FaceMaps, combine, face_maps, kkt_accepts, map_weights, padded_faces, row_blocks, simplex_qp_batch
from .kirszbraun_error import ValueErrorBound

#: KKT conditions (primal feasibility, complementarity) are accepted to this tolerance relative to
#: the problem's scale; the label of a Kirszbraun model's certificate quotes it
KKT_TOLERANCE = 1e-12


@lru_cache(maxsize=256)
def _null_basis(k: int) -> np.ndarray:
    """Orthonormal basis (k, k-1) of {p : sum(p) = 0} (cached, read-only)."""
    q, _ = np.linalg.qr(np.ones((k, 1)), mode="complete")
    basis = np.ascontiguousarray(q[:, 1:])
    basis.flags.writeable = False
    return basis


def _eqp_step(hf: np.ndarray, gf: np.ndarray, tol: float) -> tuple[np.ndarray, bool]:
    """Minimiser step p of g.p + p.H.p over sum(p) = 0.  Returns (p, is_ray): for a ray (a
    direction of zero curvature and descent) the caller moves to the nearest bound."""
    k = gf.size
    if k == 1:
        return np.zeros(1), False
    nb = _null_basis(k)
    red = nb.T @ hf @ nb
    r = nb.T @ gf
    evals, evecs = np.linalg.eigh((red + red.T) / 2)
    rt = evecs.T @ r
    # scale-free tests: centred problems of near-duplicate data have entries of size 1e-14
    flat = evals <= tol * max(evals.max(initial=0.0), np.abs(hf).max(initial=0.0))
    if np.any(flat & (np.abs(rt) > tol * np.abs(gf).max())):
        wt = np.where(flat, -rt, 0.0)
        return nb @ (evecs @ wt), True
    wt = np.where(flat, 0.0, -rt / np.where(flat, 1.0, 2 * evals))
    return nb @ (evecs @ wt), False


def simplex_qp(c: np.ndarray, z: np.ndarray, max_iter: int = 500) -> np.ndarray:
    """argmin over the simplex of c.lam + ||z^T lam||^2 by a primal active-set method."""
    k = c.size
    h = z @ z.T
    abs_c, abs_h = np.abs(c), np.abs(h)
    tol = 1e-13
    lam = np.zeros(k)
    j = int(np.argmin(c + np.diag(h)))
    lam[j] = 1.0
    free = np.zeros(k, dtype=bool)
    free[j] = True
    at_min = True  # a single vertex is the minimiser on its own face
    best, best_lam = np.inf, lam
    for _ in range(max_iter):
        g = c + 2 * h @ lam
        f_idx = np.flatnonzero(free)
        if at_min:
            # In exact arithmetic each face minimiser strictly lowers the objective; a face
            # minimiser that does not means rounding (near-duplicate data, curvatures 1e-14)
            # has the method cycling between equally good points: the best one is the answer.
            value = 0.5 * float(lam @ (g + c))  # = c.lam + lam.H.lam
            if value >= best:
                return best_lam
            best, best_lam = value, lam.copy()
            # stationary on the current face: a negative multiplier frees one more point
            nu = float(lam[f_idx] @ g[f_idx])
            mu = np.where(free, np.inf, g - nu)
            # each multiplier against the rounding its own terms can carry (no absolute floor)
            bound = abs_c + 2 * abs_h @ lam
            slack = 1e-13 * (bound + lam[f_idx] @ bound[f_idx])
            j = int(np.argmin(mu + slack))
            if mu[j] + slack[j] >= 0:
                return lam
            free[j] = True
            at_min = False
            continue
        p, ray = _eqp_step(h[np.ix_(f_idx, f_idx)], g[f_idx], tol)
        neg = p < 0
        steps = np.where(neg, -lam[f_idx] / np.where(neg, p, -1.0), np.inf)
        block = int(np.argmin(steps))
        alpha = steps[block] if ray else min(1.0, steps[block])
        lam[f_idx] = lam[f_idx] + alpha * p
        if alpha == steps[block]:
            lam[f_idx[block]] = 0.0
            free[f_idx[block]] = False
        else:
            at_min = True  # a full Newton step reached the face's minimiser
        lam[f_idx] = np.maximum(lam[f_idx], 0.0)
        lam /= lam.sum()
    raise RuntimeError("Kirszbraun QP: active-set method did not converge")


def _affine_weights(x: np.ndarray, y: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """On a fixed support the minimiser is affine in the query q: lambda(q) = l0 + l1 (q - x0)
    (:func:`.faces.face_maps`), here for a batch of supports of one size (x (G, k, n), y (G, k, m)).

    Solving for both right-hand sides once makes F(q) an explicit affine map on the support, so
    values at nearby queries differ by an exactly linear amount (no solver noise in differences).
    The system is set up about the support's centroid (x0, y0), which the extension commutes
    with: l0 is then a weight vector of size O(1) instead of a difference of large numbers, so
    rounding does not leak into F(q) - F(q').  Returns (x0, l0, l1, regular), one row a support.
    """
    x0 = x.mean(axis=1)
    dx = x - x0[:, None, :]
    dy = (y - y.mean(axis=1)[:, None, :]) / L
    a = np.einsum("gij,gij->gi", dx, dx) - np.einsum("gij,gij->gi", dy, dy)
    l0, l1, regular = face_maps(np.concatenate([dx, dy], axis=2), a, 4.0 * dx)
    return x0, l0, l1, regular


class Kirszbraun:
    """The extension F of data x (N, n) -> y (N, m) with constant L (L >= L_data required)."""

    def __init__(self, x: np.ndarray, y: np.ndarray, L: float, n_candidates: int = 24):
        self.x = np.ascontiguousarray(x, dtype=np.float64)
        self.y = np.ascontiguousarray(y, dtype=np.float64)
        self.constant: np.ndarray | None = None
        if L <= 0:  # constant data (or one point): the only 0-Lipschitz extension is that constant
            if L < 0 or not np.all(self.y == self.y[0]):
                raise ValueError("Kirszbraun extension needs L > 0 unless all targets are equal")
            self.constant = self.y[0].copy()
            return
        self.L = float(L)
        self.z = np.hstack([self.x, self.y / self.L])
        self.a = np.einsum("ij,ij->i", self.x, self.x) - np.einsum("ij,ij->i", self.y, self.y) / self.L**2
        self.k = min(n_candidates, self.x.shape[0])
        self._tree = cKDTree(self.x)
        self.scale = max(1.0, float(np.abs(self.a).max()), float(np.einsum("ij,ij->i", self.z, self.z).max()))
        self._maps = FaceMaps(self._affine_maps)
        self.errors = ValueErrorBound(self.x, self.y, self.L, KKT_TOLERANCE, self.scale)

    def budget(self, radius: float) -> float:
        """A proven bound on ||value - F(q)|| for every value this evaluator delivers at a query
        with ||q|| <= radius (each is checked against it: :mod:`.kirszbraun_error`); 0 for
        constant data."""
        return 0.0 if self.constant is not None else self.errors.budget(radius)

    def _affine_maps(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The affine maps of the supports idx (G, k) (:class:`.faces.FaceMaps`)."""
        return _affine_weights(self.x[idx], self.y[idx], self.L)

    def _weights_on(self, support: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """The affine map's weights at q on this support, and whether the map is regular."""
        x0, l0, l1, regular = self._maps.get([tuple(int(i) for i in support)])[0]
        return map_weights(l0, l1, (q - x0)[None, :])[0], regular

    def weights(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Support indices and weights lambda* at one query point q (n,)."""
        c_all = self.a - 4.0 * (self.x @ q)
        near = np.atleast_1d(self._tree.query(q, k=self.k)[1])
        cand = np.unique(near)
        for _ in range(200):
            lam_qp = simplex_qp(*self._local_qp(cand, q, int(near[0])))
            support = cand[lam_qp > 0]
            lam, regular = self._weights_on(support, q)
            if not regular or lam.min() < -1e-9:  # degenerate support: keep the active-set solution
                lam = lam_qp[lam_qp > 0]
            v = combine(lam[None, :], self.z[support])[0]
            g = c_all + 2.0 * (self.z @ v)
            nu = float(lam @ g[support])
            # the candidates were settled by the centred QP (finer than this check can be)
            viol = g < nu - KKT_TOLERANCE * self.scale
            viol[cand] = False
            if not viol.any():
                return self._with_near_ties(q, support, lam, g, nu)
            worst = np.argsort(g)[: 8]
            cand = np.union1d(cand, worst[viol[worst]])
        raise RuntimeError("Kirszbraun QP: constraint generation did not converge")

    def _local_qp(self, cand: np.ndarray, q: np.ndarray, anchor: int) -> tuple[np.ndarray, np.ndarray]:
        """The QP on the candidates in coordinates centred at the query (inputs) and at the
        nearest datum's value (outputs).  The extension commutes with both translations (the
        objective changes by a constant on the simplex), and centred terms carry no cancellation:
        a vertex's objective is 2||x_i - q||^2 up to a constant, exact even for data a hair
        apart, where the uncentred expansion ||x_i||^2 - 4<x_i, q> rounds them to a tie."""
        dx = self.x[cand] - q
        dy = (self.y[cand] - self.y[anchor]) / self.L
        c = np.einsum("ij,ij->i", dx, dx) - np.einsum("ij,ij->i", dy, dy)
        return c, np.hstack([dx, dy])

    def _with_near_ties(self, q: np.ndarray, support: np.ndarray, lam: np.ndarray, g: np.ndarray,
                        nu: float) -> tuple[np.ndarray, np.ndarray]:
        """Constraints within the acceptance tolerance of being active (near ties, as at a
        query a hair away from a data point) belong to the support when the affine map on the
        enlarged support keeps every weight >= 0: otherwise the evaluation would be locally
        constant where the exact extension moves at slope L."""
        tie = np.flatnonzero(np.abs(g - nu) <= KKT_TOLERANCE * self.scale)
        extra = np.setdiff1d(tie, support)
        if extra.size == 0:
            return support, lam
        wider = np.union1d(support, extra)
        wide_lam, regular = self._weights_on(wider, q)
        if regular and wide_lam.min() >= 0 and abs(wide_lam.sum() - 1) <= 1e-12:
            return wider, wide_lam
        return support, lam

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """F at the rows of q (Q, n) -> (Q, m).  All rows at once first: each row's face guessed by
        a batched interior-point solve on its candidates and accepted by the exact KKT check over
        all data (:mod:`.faces`); the rows it leaves by the active-set method one at a time.
        Either way the value comes from the face's affine map and is checked against the error
        budget, so it is the same value whichever path, and whatever batch, produced it."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=np.float64)
        if self.constant is not None:
            return np.tile(self.constant, (q.shape[0], 1))
        out = np.empty((q.shape[0], self.y.shape[1]))
        for rows in row_blocks(q.shape[0], self.x.shape[0]):
            done = self._batch(q[rows], out, rows)
            for r in rows[~done]:
                support, lam = self.weights(q[r])
                out[r] = self._deliver(q[r : r + 1], support[None, :], lam[None, :])[0]
        return out

    def _batch(self, q: np.ndarray, out: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Evaluate the rows of q whose guessed face passes the KKT check into out[rows]; the mask
        of those evaluated."""
        near = self._tree.query(q, k=self.k)[1].reshape(q.shape[0], -1)
        cand = np.sort(near, axis=1)
        dx = self.x[cand] - q[:, None, :]
        dy = (self.y[cand] - self.y[near[:, 0]][:, None, :]) / self.L
        c = np.einsum("gkd,gkd->gk", dx, dx) - np.einsum("gkd,gkd->gk", dy, dy)
        guess = simplex_qp_batch(c, np.concatenate([dx, dy], axis=2))
        support, lam, real = padded_faces(cand, guess, q, self._maps.weights)
        v = combine(lam, self.z[support])
        g = (self.a[None, :] - 4.0 * (q @ self.x.T)) + 2.0 * (v @ self.z.T)
        ok = kkt_accepts(g, lam, support, real, KKT_TOLERANCE * self.scale)
        if ok.any():
            out[rows[ok]] = self._deliver(q[ok], support[ok], lam[ok])
        return ok

    def _deliver(self, q: np.ndarray, support: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """The values at the rows of q (G, n) with weights lam (G, k) on supports (G, k), each
        checked against the budget (:meth:`_verify`)."""
        # centred on one support value, so rounding in sum(lam) = 1 is not multiplied by |y|
        anchor = self.y[support[:, 0]]
        values = anchor + combine(lam, self.y[support] - anchor[:, None, :])
        self._verify(q, support, lam, anchor)
        return values

    def _verify(self, q: np.ndarray, support: np.ndarray, lam: np.ndarray, anchor: np.ndarray) -> None:
        """Refuse values whose proven distance to F(q) exceeds the a-priori budget: the sup error
        bounds charge that budget for every value delivered (rows of q, weights lam)."""
        err = self.errors.errors(q, support, lam, anchor)
        allowed = self.errors.budgets(np.sqrt(np.einsum("gi,gi->g", q, q)))
        bad = np.flatnonzero(~(err <= allowed))
        if bad.size:
            r = int(bad[0])
            raise RuntimeError(f"Kirszbraun value at {q[r].tolist()} is proven only within {err[r]:.3g} of the exact "
                               f"extension, above the {allowed[r]:.3g} its error bounds charge")
