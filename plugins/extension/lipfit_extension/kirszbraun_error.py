"""A proven bound on the distance of a computed Kirszbraun value to the exact extension F(q).

F(q) = L * (the y-part of w*), where w* maximises the strongly concave dual of the simplex QP of
:mod:`.kirszbraun` (in the original coordinates, c_i = ||x_i||^2 - ||y_i||^2 / L^2 - 4 <x_i, q>,
z_i = (x_i, y_i / L)):

    Q(lambda) = sum_i lambda_i c_i + ||Z^T lambda||^2              (the QP, lambda in the simplex)
    P(w)      = -||w||^2 + min_i (c_i + 2 <w, z_i>)                (its dual; max P = min Q)

P is 2-strongly concave, so for any w and any lambda in the simplex,
||w - w*||^2 <= P(w*) - P(w) <= Q(lambda) - P(w).  Taking w = Z^T lambda~ for the computed weights
lambda~ (any signs, any sum) and lambda = lambda~_+ / sum(lambda~_+), the value delivered,
anchor + lambda~ . (y_S - anchor), is within

    L sqrt(Q(lambda) - P(w)) + |1 - sum lambda~| ||anchor|| + (its own rounding)

of F(q).  Every float64 quantity in that expression is bounded with its rounding charged
(gamma_k terms, Higham 2002), so the bound holds in exact arithmetic.  :func:`budget` is the
a-priori bound that every delivered value is checked against (the evaluator refuses a value
that fails it), which makes it a proven bound over a box for the sup error bounds.
"""

from __future__ import annotations

import numpy as np

from lipfit.plugin import gamma, inflate_array

#: the budget's allowance for the QP's KKT residual, in units of its acceptance tolerance
KKT_ALLOWANCE = 64
#: the budget's allowance for the charged rounding, in units of one gamma_{n+m+8} x scale
ROUNDING_ALLOWANCE = 64


def _row_norms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", a, a)) * (1 + gamma(a.shape[1] + 2))


class ValueErrorBound:
    """Per-extension constants of the bound (data norms), computed once."""

    def __init__(self, x: np.ndarray, y: np.ndarray, L: float, kkt_tolerance: float, scale: float):
        self.x, self.y, self.L = x, y, L
        self.z = np.hstack([x, y / L])
        self.nx, self.nz = _row_norms(x), _row_norms(self.z)
        self.ny = _row_norms(y)
        self.sq = self.nx**2 + (self.ny / L) ** 2
        self.g = gamma(x.shape[1] + y.shape[1] + 8)
        self.kkt, self.scale = kkt_tolerance, scale
        self.spread = float(self.ny.max()) * 2
        self.a = np.einsum("ij,ij->i", x, x) - np.einsum("ij,ij->i", y, y) / L**2  # c_i without the q term
        self._max = (float(self.nx.max()), float(self.sq.max()), float(self.nz.max()), float(self.ny.max()))

    def _tau_c(self, rq: float) -> np.ndarray:
        """|c~_i - c_i|: the computed c_i against the exact ones, for ||q|| <= rq."""
        return self.g * (self.sq + 4 * self.nx * rq)

    def error(self, q: np.ndarray, support: np.ndarray, lam: np.ndarray, anchor: np.ndarray) -> float:
        """A proven bound on ||value - F(q)|| for the value anchor + lam . (y_S - anchor)."""
        return float(self.errors(q[None, :], support[None, :], lam[None, :], anchor[None, :])[0])

    def errors(self, q: np.ndarray, support: np.ndarray, lam: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        """:meth:`error` for the rows of q (G, n), each with its own support (G, k) of indices,
        weights lam (G, k) and anchor (G, m); a support padded with repeats of its own indices at
        weight 0 has the same bound.  Every bound below is per row; the gamma_k terms hold for
        any summation order."""
        L, g = self.L, self.g
        rq = np.sqrt(np.einsum("gi,gi->g", q, q)) * (1 + gamma(q.shape[1] + 2))
        c = self.a[None, :] - 4.0 * (q @ self.x.T)
        tau_c = self.g * (self.sq[None, :] + 4 * self.nx[None, :] * rq[:, None])
        k = support.shape[1]
        zs, abs_lam, nzs = self.z[support], np.abs(lam), self.nz[support]
        # w = Z_S^T lam (exact) against its float value v
        v = np.einsum("gk,gkp->gp", lam, zs)
        dv = gamma(k + 2) * np.einsum("gk,gk->g", abs_lam, nzs)
        nv = np.sqrt(np.einsum("gi,gi->g", v, v)) * (1 + gamma(v.shape[1] + 2))
        # P(w) from below: min_i (c_i + 2 <w, z_i>) - ||w||^2
        gi = c + 2.0 * (v @ self.z.T)
        err_g = tau_c + 2 * self.nz[None, :] * (dv + g * nv)[:, None] + g * np.abs(gi)
        p_low = (gi - err_g).min(axis=1) - (nv + dv) ** 2
        # Q(lambda) from above, lambda = lam_+ / sum(lam_+) (exactly in the simplex)
        lp = np.maximum(lam, 0.0)
        lh = lp / lp.sum(axis=1, keepdims=True)
        drift = gamma(k + 4)  # |lh - lambda| <= drift * lambda componentwise, and sum(lh) within k u of 1
        cs = np.take_along_axis(c, support, axis=1)
        ts = np.take_along_axis(tau_c, support, axis=1)
        q_c = (np.einsum("gk,gk->g", lh, cs) + np.einsum("gk,gk->g", lh, ts)
               + drift * (np.einsum("gk,gk->g", lh, np.abs(cs)) + np.abs(cs).max(axis=1)))
        vh = np.einsum("gk,gkp->gp", lh, zs)
        nvh = np.sqrt(np.einsum("gi,gi->g", vh, vh)) + gamma(k + 4) * (np.einsum("gk,gk->g", lh, nzs) + nzs.max(axis=1))
        q_up = q_c + nvh**2
        gap = inflate_array(np.maximum(q_up - p_low, 0.0) * (1 + 8 * g) + 8 * g * (np.abs(q_up) + np.abs(p_low)), 2)
        # the delivered value against L * w_y = sum lam_i y_i
        s = lam.sum(axis=1)
        sum_err = np.abs(1.0 - s) + gamma(k + 2) * abs_lam.sum(axis=1)
        na = np.sqrt(np.einsum("gi,gi->g", anchor, anchor)) * (1 + gamma(anchor.shape[1] + 2))
        dy = self.y[support] - anchor[:, None, :]
        spread = np.einsum("gk,gk->g", abs_lam, np.sqrt(np.einsum("gkm,gkm->gk", dy, dy)) * (1 + gamma(dy.shape[2] + 2)))
        form = sum_err * na + gamma(k + 4) * (na + spread)
        return inflate_array(L * np.sqrt(gap) * (1 + gamma(2)) + form, 3)

    def budget(self, rq: float) -> float:
        """The a-priori bound every delivered value at a query with ||q|| <= rq must meet."""
        return float(self.budgets(np.array([rq], dtype=np.float64))[0])

    def budgets(self, rq: np.ndarray) -> np.ndarray:
        """:meth:`budget` elementwise."""
        nx, sq, nz, ny = self._max
        scale = self.scale + 4 * nx * rq
        gap = KKT_ALLOWANCE * self.kkt * scale + ROUNDING_ALLOWANCE * self.g * (sq + 4 * nx * rq + 8 * nz**2)
        form = ROUNDING_ALLOWANCE * gamma(64) * (ny + self.spread)
        return inflate_array(self.L * np.sqrt(gap) + form, 3)
