"""Many queries of one parametric simplex QP at once: guess each query's face, prove it, batched.

Both exact extensions of this backend that solve a QP per query (Kirszbraun's, and the C^{1,1}
extension of :mod:`.smooth_conv`) minimise, at a query q,

    c(q) . lam + ||Z^T lam||^2  over the simplex,   c_i(q) = a_i - <b_i, q>,

with Z, a and b fixed by the data.  On a face (a support S, the other weights 0) the minimiser
solves a linear KKT system whose right-hand side is affine in q, so it is an affine map
lam_S(q) = l0 + l1 (q - q0) (:func:`face_maps`).  A batch of queries is evaluated in three
vectorised steps: an interior-point method on every query's candidate QP at once
(:func:`simplex_qp_batch`) guesses its face; the face's affine map gives its weights
(:func:`padded_faces`); the KKT conditions over all N data accept or reject it
(:func:`kkt_accepts`).  The evaluators solve the rejected queries one at a time by their active-set
method, and take the weights of that method's face from the same affine map, so a query's value
does not depend on the path or on the other queries of its batch (the maps and the combinations
sum in fixed orders: :func:`map_weights`, :func:`combine`).  No value is taken from the
interior-point solver, and the evaluators' proven error checks run on every value.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: faces (supports) and solved query points kept per evaluator between calls
STORE_LIMIT = 50_000
#: a face is accepted only when every weight of its map exceeds this (a weight near 0 means the
#: query sits near the face's boundary, where the one-at-a-time method may settle on a subface)
POSITIVE = 1e-9
#: entries of a (rows x N) block of the KKT check
BLOCK_ENTRIES = 2_000_000


def face_maps(d: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each face of a batch of equal-size faces, the minimiser of (a - b q') . lam +
    ||D^T lam||^2 over {sum(lam) = 1} as l0 + l1 q' (d (G, k, p), a (G, k), b (G, k, n)).

    KKT: 2 D D^T lam - s nu 1 = -a + b q' and s 1^T lam = s, the border scaled by s = max|2 D D^T|
    so that the system's conditioning measures the face's own affine independence.  Returns (l0
    (G, k), l1 (G, k, n), regular (G,)); a face is regular when the system's singular values are
    all above 1e-13 of the largest.  A singular system (two support points with almost equal
    rows of D) has no unique minimiser on the face: its map must not be used (zeros are
    returned).  Each face's map is computed by itself (a batched LAPACK call loops over the
    matrices), so its bits do not depend on the batch."""
    g_n, k, _ = d.shape
    h2 = 2 * (d @ d.transpose(0, 2, 1))
    s = np.maximum(np.abs(h2).max(axis=(1, 2)), np.finfo(float).tiny)
    m = np.zeros((g_n, k + 1, k + 1))
    m[:, :k, :k] = h2
    m[:, :k, k] = -s[:, None]
    m[:, k, :k] = s[:, None]
    rhs = np.zeros((g_n, k + 1, 1 + b.shape[2]))
    rhs[:, :k, 0] = -a
    rhs[:, k, 0] = s
    rhs[:, :k, 1:] = b
    sv = np.linalg.svd(m, compute_uv=False)
    regular = sv[:, -1] > 1e-13 * sv[:, 0]
    sol = np.zeros_like(rhs)
    if regular.any():
        sol[regular] = np.linalg.solve(m[regular], rhs[regular])
    return sol[:, :k, 0], sol[:, :k, 1:], regular


def row_blocks(n_rows: int, n_data: int):
    """Consecutive index blocks of the query rows, each small enough that a (rows x N data) block
    of the KKT check holds at most :data:`BLOCK_ENTRIES` entries (and at most 4,096 rows)."""
    step = max(1, min(4096, BLOCK_ENTRIES // max(n_data, 1)))
    for lo in range(0, n_rows, step):
        yield np.arange(lo, min(lo + step, n_rows))


Face = tuple[int, ...]
FaceMap = tuple[np.ndarray, np.ndarray, np.ndarray, bool]


class FaceMaps:
    """The affine maps (q0, l0, l1, regular) of faces, computed where missing, in one batch per
    face size, by ``compute(faces (G, k) indices) -> (q0 (G, n), l0 (G, k), l1 (G, k, n), regular
    (G,))``, and cached.  At most ``limit`` are kept: a map is a pure function of its face, so
    forgetting one changes no value (a pickled copy starts empty; ``compute`` must pickle: a
    bound method or a module-level function, not a lambda)."""

    def __init__(self, compute: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                 limit: int = 65_536):
        self._compute, self._limit = compute, limit
        self._maps: dict[Face, FaceMap] = {}

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_maps": {}}

    def get(self, faces: list[Face]) -> list[FaceMap]:
        missing = [f for f in dict.fromkeys(faces) if f not in self._maps]
        if len(self._maps) + len(missing) > self._limit:
            self._maps.clear()
        for size in {len(f) for f in missing}:
            batch = [f for f in missing if len(f) == size]
            q0, l0, l1, regular = self._compute(np.asarray(batch, dtype=np.int64))
            for r, f in enumerate(batch):
                self._maps[f] = (q0[r], l0[r], l1[r], bool(regular[r]))
        return [self._maps[f] for f in faces]

    def weights(self, faces: list[Face], which: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row r's weights at q[r] on faces[which[r]] by the face's map, and whether the map is
        regular (the callback of :func:`padded_faces`)."""
        maps = self.get(faces)
        q0 = np.stack([mp[0] for mp in maps])[which]
        l0 = np.stack([mp[1] for mp in maps])[which]
        l1 = np.stack([mp[2] for mp in maps])[which]
        regular = np.array([mp[3] for mp in maps], dtype=bool)[which]
        return map_weights(l0, l1, q - q0), regular


def map_weights(l0: np.ndarray, l1: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """l0 + l1 dq for the rows of dq (G, n) -> (G, k), with one map (l0 (k,), l1 (k, n)) or one per
    row (l0 (G, k), l1 (G, k, n)), summed over n in a fixed order (the same bits for a query alone
    or in a batch)."""
    l0, l1 = np.atleast_2d(l0), (l1 if l1.ndim == 3 else l1[None])
    lam = np.broadcast_to(l0, (dq.shape[0], l0.shape[1])).copy()
    for j in range(dq.shape[1]):
        lam += dq[:, j, None] * l1[:, :, j]
    return lam


def combine(lam: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """sum_k lam[:, k] rows[:, k] for lam (G, k) and rows (G, k, p) (or (k, p), shared), summed
    over k in a fixed order: a row's bits do not depend on the batch, and trailing terms of
    weight 0 (padding) change none of them."""
    r = rows if rows.ndim == 3 else rows[None]
    out = lam[:, 0, None] * r[:, 0, :]
    for k in range(1, lam.shape[1]):
        out = out + lam[:, k, None] * r[:, k, :]
    return out


def kkt_accepts(g: np.ndarray, lam: np.ndarray, support: np.ndarray, real: np.ndarray, tol: np.ndarray | float) -> np.ndarray:
    """Rows whose weights lam (G, k) on their supports (G, k) satisfy the QP's KKT conditions:
    every real weight (``real`` masks the padding) above :data:`POSITIVE` times the largest, and
    every reduced cost g_i (G, N) outside the support above nu + tol, nu = lam . g_S (tol > 0: no
    violation and no near tie; tol < 0: no violation beyond |tol|)."""
    nu = np.einsum("gk,gk->g", lam, np.take_along_axis(g, support, axis=1))
    outside = g - nu[:, None]
    np.put_along_axis(outside, support, np.inf, axis=1)
    smallest = np.where(real, lam, np.inf).min(axis=1)
    return real.any(axis=1) & (smallest > POSITIVE * lam.max(axis=1)) & (outside.min(axis=1) > tol)


def padded_faces(cand: np.ndarray, guess: np.ndarray, q: np.ndarray,
                 weights: Callable[[list[tuple[int, ...]], np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row's guessed face cand[r][guess[r]] with its weights at q[r], padded to one width.

    ``weights(faces, which, q)`` gives, for a list of distinct faces of one size and each row's
    index into that list, the rows' weights (G, k) by the faces' affine maps and whether each
    map is regular.  Returns (support (G, k) indices, the padding repeating the row's first
    index; lam (G, k), 0 in the padding and on rows whose map is singular or whose face is empty;
    real (G, k), the mask of actual support entries)."""
    g_n = cand.shape[0]
    sizes = guess.sum(axis=1)
    width = max(1, int(sizes.max(initial=1)))
    support = np.repeat(cand[:, :1], width, axis=1)
    lam = np.zeros((g_n, width))
    real = np.zeros((g_n, width), dtype=bool)
    for k in np.unique(sizes[sizes > 0]):
        rows = np.flatnonzero(sizes == k)
        faces_k = cand[rows][guess[rows]].reshape(rows.size, k)
        distinct, which = np.unique(faces_k, axis=0, return_inverse=True)
        w, regular = weights([tuple(f) for f in distinct.tolist()], which.reshape(-1), q[rows])
        rows, faces_k, w = rows[regular], faces_k[regular], w[regular]
        support[rows, :k] = faces_k
        support[rows, k:] = faces_k[:, :1]
        lam[rows, :k] = w
        real[rows, :k] = True
    return support, lam, real


def _matvec(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """a[g] @ v[g] for every g: (G, r, c) by (G, c) -> (G, r)."""
    return (a @ v[:, :, None])[:, :, 0]


class _Newton:
    """The Newton systems (2 D D^T + diag(delta)) x - nu 1 = r, 1.x = t of a batch of problems
    (delta (G, K) > 0, d (G, K, p)), solved by the Sherman-Morrison-Woodbury identity: only one
    p x p matrix a problem is inverted (p = the rank bound of D D^T, small), once for every
    right-hand side of an iteration."""

    def __init__(self, delta: np.ndarray, d: np.ndarray):
        self.inv = 1.0 / delta
        self.d = d
        self.dt_inv = d.transpose(0, 2, 1) * self.inv[:, None, :]      # D^T diag(1/delta)  (G, p, K)
        m = self.dt_inv @ d + 0.5 * np.eye(d.shape[2])[None]            # 1/2 I + D^T diag(1/delta) D
        self.m_inv = np.linalg.inv(m)
        self.ones = self._apply(np.ones(delta.shape))
        self.ones_sum = self.ones.sum(axis=1)

    def _apply(self, v: np.ndarray) -> np.ndarray:
        """(2 D D^T + diag(delta))^-1 v, row by row."""
        # batched matrix-vector products (matmul: ~3x einsum's speed at these small sizes)
        w = _matvec(self.m_inv, _matvec(self.dt_inv, v))
        return self.inv * (v - _matvec(self.d, w))

    def solve(self, r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x_r = self._apply(r)
        nu = (t - x_r.sum(axis=1)) / self.ones_sum
        return x_r + nu[:, None] * self.ones, nu


def _step_length(lam: np.ndarray, s: np.ndarray, dl: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """The largest step in [0, 1] that keeps lam + a dl and s + a ds non-negative, per problem."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a_l = np.where(dl < 0, -lam / dl, np.inf).min(axis=1)
        a_s = np.where(ds < 0, -s / ds, np.inf).min(axis=1)
    return np.minimum(1.0, np.minimum(a_l, a_s))


def simplex_qp_batch(c: np.ndarray, d: np.ndarray, iterations: int = 30, tol: float = 1e-10) -> np.ndarray:
    """Approximate minimisers of c_g . lam + ||D_g^T lam||^2 over the simplex for a batch of
    problems (c (G, K), d (G, K, p)), by a primal-dual interior-point method (Mehrotra's
    predictor-corrector, the problems in lock step, each dropped from the batch once its
    complementarity is below ``tol`` of its scale).  Returns the boolean mask (G, K) of the
    weights the method ends with above their dual slacks: a guess of each optimal face, for the
    exact check (:func:`face_maps`, :func:`kkt_accepts`); no value is taken from this solver."""
    g_n, k = c.shape
    scale = np.maximum(np.abs(c).max(axis=1), 2 * np.einsum("gkp,gkp->gk", d, d).max(axis=1))
    scale = np.maximum(scale, np.finfo(float).tiny)
    c = c / scale[:, None]
    d = d / np.sqrt(scale)[:, None, None]
    lam_all = np.full((g_n, k), 1.0 / k)
    s_all = np.ones((g_n, k))
    nu_all = np.zeros(g_n)
    live = np.arange(g_n)
    tiny = np.finfo(float).tiny
    for _ in range(iterations):
        lam, s, nu, cl, dl_ = lam_all[live], s_all[live], nu_all[live], c[live], d[live]
        r_d = 2 * _matvec(dl_, (lam[:, None, :] @ dl_)[:, 0, :]) + cl - nu[:, None] - s
        r_p = lam.sum(axis=1) - 1.0
        mu = np.einsum("gk,gk->g", lam, s) / k
        newton = _Newton(np.clip(s / lam, 1e-14, 1e14), dl_)
        # predictor (affine scaling), then the centred corrector
        r_c = lam * s
        dl, dnu = newton.solve(-r_d - r_c / lam, -r_p)
        ds = (-r_c - s * dl) / lam
        a = _step_length(lam, s, dl, ds)
        mu_aff = np.einsum("gk,gk->g", lam + a[:, None] * dl, s + a[:, None] * ds) / k
        sigma = np.clip((mu_aff / np.maximum(mu, tiny)) ** 3, 0.0, 1.0)
        r_c = lam * s + dl * ds - (sigma * mu)[:, None]
        dl, dnu = newton.solve(-r_d - r_c / lam, -r_p)
        ds = (-r_c - s * dl) / lam
        a = 0.99 * _step_length(lam, s, dl, ds)
        lam_all[live] = np.maximum(lam + a[:, None] * dl, tiny)
        s_all[live] = np.maximum(s + a[:, None] * ds, tiny)
        nu_all[live] = nu + a * dnu
        live = live[(mu >= tol) | (np.abs(r_p) >= tol)]
        if not live.size:
            break
    return lam_all > s_all
