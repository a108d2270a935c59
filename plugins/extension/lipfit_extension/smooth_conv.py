"""The C^{1,1} extension of a jet, evaluated: conv(h) at many queries, every value bracketed.

With the pieces M|x - z_i|^2 + w_i of h (:func:`pieces`; :mod:`.smooth` derives them),
conv(h)(q) = min over the simplex of M|q - Z lam|^2 + w.lam: the parametric simplex QP of
:mod:`.faces` with c_i(q) = w_i / M - 2 <z_i, q> (divided by M).  A batch of queries is evaluated
as Kirszbraun's is: each query's face guessed by the batched interior-point solve on its 24 least
pieces, its weights from the face's affine map, accepted when the KKT conditions hold over all N
pieces and the bracket closes; the rest one at a time by the active-set method (Clarabel where ties
stall it).  Every value is bracketed by the QP's primal value and a dual value (any dual point
gives a lower bound), so its gap is known, not trusted, and both paths end on the same face map,
so a value does not depend on the batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from lipfit.plugin import LipfitError

from .faces import FaceMaps, combine, face_maps, kkt_accepts, padded_faces, row_blocks, simplex_qp_batch

#: candidate pieces per query (the least at the query)
CANDIDATES = 24
#: a bracket is closed when primal - dual <= this times (|primal| + 1)
CLOSED = 1e-12


@dataclass(frozen=True)
class Pieces:
    """The pieces M |x - z_i|^2 + w_i of h for a jet and an M >= its Gamma, and the affine maps of
    the faces met so far (:func:`_face_maps`; a pure function of the pieces)."""

    z: np.ndarray
    w: np.ndarray
    m: float
    maps: FaceMaps = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "maps", FaceMaps(partial(_face_maps, self)))


def pieces(x: np.ndarray, f: np.ndarray, g: np.ndarray, m: float) -> Pieces:
    """z_i = x_i / 2 - g_i / (2M), w_i = f_i - <g_i, x_i> + (M/2)|x_i|^2 - M |z_i|^2."""
    z = x / 2 - g / (2 * m)
    w = f - np.einsum("nd,nd->n", g, x) + 0.5 * m * np.einsum("nd,nd->n", x, x) - m * np.einsum("nd,nd->n", z, z)
    return Pieces(z, w, m)


def _rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise inner products summed in a fixed order (the same bits alone or in a batch)."""
    out = a[:, 0] * b[:, 0]
    for j in range(1, a.shape[1]):
        out = out + a[:, j] * b[:, j]
    return out


def _face_maps(pc: Pieces, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The affine maps of faces idx (G, k): the weights minimising |D^T lam - (q - z0)|^2 +
    (w_S - mean w_S) / M . lam on sum(lam) = 1, D = z_S - z0 about the face's centroid z0."""
    zs, ws = pc.z[idx], pc.w[idx]
    z0 = zs.mean(axis=1)
    d = zs - z0[:, None, :]
    l0, l1, regular = face_maps(d, (ws - ws.mean(axis=1, keepdims=True)) / pc.m, 2.0 * d)
    return z0, l0, l1, regular


def _brackets(pc: Pieces, q: np.ndarray, support: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For rows of q with weights lam (G, k) on supports (G, k): (primal values of lam, dual values
    at the dual point pi = 2M (q - p) that lam implies, p = Z lam)."""
    p = combine(lam, pc.z[support])
    r = q - p
    primal = pc.m * _rowdot(r, r) + _rowdot(lam, pc.w[support])
    pi = 2 * pc.m * r
    dual = _rowdot(pi, q) - _rowdot(pi, pi) / (4 * pc.m) - (pi @ pc.z.T - pc.w[None, :]).max(axis=1)
    return primal, dual, p


def _batch(pc: Pieces, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(primal, dual, p, accepted) for the rows of q whose guessed face passes the KKT check and
    closes its bracket; the other rows' entries are meaningless."""
    z, w, m = pc.z, pc.w, pc.m
    k = min(CANDIDATES, z.shape[0])
    # M |z_i - q|^2 + w_i, for choosing candidates only (no value is taken from it): one product
    # and two passes over the (rows, N) block
    value = q @ (-2.0 * m * z.T)
    value += (m * np.einsum("nd,nd->n", z, z) + w)[None, :]
    value += (m * np.einsum("gd,gd->g", q, q))[:, None]
    cand = np.sort(np.argpartition(value, k - 1, axis=1)[:, :k], axis=1)
    near = np.take_along_axis(cand, np.take_along_axis(value, cand, axis=1).argmin(axis=1)[:, None], axis=1)[:, 0]
    d = z[cand] - q[:, None, :]
    guess = simplex_qp_batch((w[cand] - w[near][:, None]) / m, d)
    support, lam, real = padded_faces(cand, guess, q, pc.maps.weights)
    v = combine(lam, z[support]) - q
    cost = w[None, :] + 2 * m * (v @ z.T - _rowdot(q, v)[:, None])
    # a violation beyond the one-at-a-time method's tie tolerance rejects the face; near ties do
    # not (the closed bracket below is what certifies the value)
    tie = 1e-13 * (np.abs(value).max(axis=1) + float(np.abs(w).max()) + 1.0)
    ok = kkt_accepts(cost, lam, support, real, -tie)
    primal, dual, p = _brackets(pc, q, support, lam)
    ok &= primal - dual <= CLOSED * (np.abs(primal) + 1.0)
    return primal, dual, p, ok


def conv_point_cone(pc: Pieces, q: np.ndarray) -> tuple[float, float, np.ndarray]:
    """:func:`conv_point_local`'s bracket by an interior-point method (Clarabel) on the dual QP: minimise
    |pi|^2 / (4M) - <pi, q> + t subject to t >= <pi, z_i> - w_i; its multipliers are lam.  Slower,
    but unaffected by the degenerate ties (many pieces on one hyperplane) that stall the active
    set; the bracket is recomputed from lam and pi, not trusted."""
    import clarabel
    from scipy import sparse

    z, w, m = pc.z, pc.w, pc.m
    n, d = z.shape
    p_mat = sparse.csc_matrix(sparse.diags(np.concatenate([np.full(d, 1 / (2 * m)), [0.0]])))
    c = np.concatenate([-q, [1.0]])
    a = sparse.csc_matrix(np.hstack([z, -np.ones((n, 1))]))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-13
    settings.max_iter = 400
    sol = clarabel.DefaultSolver(p_mat, c, a, w.astype(np.float64), [clarabel.NonnegativeConeT(n)], settings).solve()
    lam = np.clip(np.asarray(sol.z, dtype=np.float64), 0.0, None)
    if lam.size != n or not np.isfinite(lam).all() or lam.sum() <= 0:
        raise LipfitError(f"the smooth model's evaluation QP failed ({sol.status})")
    lam = lam / lam.sum()
    p = lam @ z
    r = q - p
    primal = float(m * (r @ r) + lam @ w)
    pi = np.asarray(sol.x, dtype=np.float64)[:d]
    dual = float(pi @ q - (pi @ pi) / (4 * m) - np.max(z @ pi - w))
    pi2 = 2 * m * r  # the dual point the primal lam implies: keep the better lower bound
    dual = max(dual, float(pi2 @ q - (pi2 @ pi2) / (4 * m) - np.max(z @ pi2 - w)))
    return primal, dual, p


def conv_point_local(pc: Pieces, q: np.ndarray, k: int = CANDIDATES) -> tuple[float, float, np.ndarray]:
    """conv(h)(q) bracketed: (primal value, dual value, p = Z lam), on a candidate set: the k pieces
    least at q, grown by constraint generation until no piece has a lower reduced cost, each QP
    posed centred at q and at the least piece's w (the objective changes by a constant on the
    simplex) and solved by the Kirszbraun extension's active-set method
    (:func:`.kirszbraun.simplex_qp`: the same QP, c.lam + ||Z^T lam||^2 over the simplex, with
    c = (w - w_0) / M and Z the pieces' z - q).  The weights are then those of the face's affine
    map where it is regular and positive, as in the batched path."""
    from .kirszbraun import simplex_qp

    z, w, m = pc.z, pc.w, pc.m
    diff = z - q[None, :]
    value = m * np.einsum("nd,nd->n", diff, diff) + w
    order = np.argsort(value, kind="stable")
    cand = np.sort(order[: min(k, order.size)])
    anchor = float(w[order[0]])
    tie = 1e-13 * float(np.abs(value).max() + np.abs(w).max() + 1.0)
    for _ in range(100):
        lam_c = simplex_qp((w[cand] - anchor) / m, diff[cand])
        keep = lam_c > 0
        support, lam = cand[keep], lam_c[keep] / lam_c[keep].sum()
        v = lam @ diff[support]
        cost = w + 2 * m * (diff @ v)
        nu = float(lam @ cost[support])
        viol = cost < nu - tie
        viol[cand] = False
        if not viol.any():
            break
        worst = np.argsort(cost)[:8]
        cand = np.union1d(cand, worst[viol[worst]])
    mapped, regular = pc.maps.weights([tuple(support.tolist())], np.zeros(1, dtype=np.int64), q[None, :])
    if regular[0] and mapped.min() > 0:
        lam = mapped[0]
    primal, dual, p = _brackets(pc, q[None, :], support[None, :], lam[None, :])
    return float(primal[0]), float(dual[0]), p[0]


def conv_values(pc: Pieces, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At the rows of q: F = conv(h) - (M/2)|q|^2 (the primal end), its gradient M q - 2M p, and
    each value's duality gap (conv(h) lies in [primal - gap, primal])."""
    g_n = q.shape[0]
    primal, dual, p = np.empty(g_n), np.empty(g_n), np.empty_like(q)
    for rows in row_blocks(g_n, pc.z.shape[0]):
        b_primal, b_dual, b_p, ok = _batch(pc, q[rows])
        primal[rows[ok]], dual[rows[ok]], p[rows[ok]] = b_primal[ok], b_dual[ok], b_p[ok]
        for r in rows[~ok]:
            one = conv_point_local(pc, q[r])
            if one[0] - one[1] > CLOSED * (abs(one[0]) + 1.0):  # stalled on ties: an interior-point solve
                alt = conv_point_cone(pc, q[r])
                if alt[0] - alt[1] < one[0] - one[1]:
                    one = alt
            primal[r], dual[r], p[r] = one
    values = primal - 0.5 * pc.m * _rowdot(q, q)
    return values, pc.m * q - 2 * pc.m * p, np.maximum(primal - dual, 0.0)
