"""C^{1,1} interpolation of scalar data: jets chosen by a convex program, the minimal extension.

**Wells' condition.**  A 1-jet {(x_i, f_i, g_i)} (values and gradients at the data) extends to
some F with Lip(grad F) <= M if and only if, for every ordered pair (i, j),

    f_i - f_j >= <g_i + g_j, x_i - x_j> / 2 - (M/4) |x_i - x_j|^2 + |g_i - g_j|^2 / (4M)

(Wells 1973; the form of Taylor, Hendrickx and Glineur 2017, Thm 3.10).  Per pair, with
A = [2 (f_i - f_j) + <g_i + g_j, x_j - x_i>] / |x_i - x_j|^2 and B = |g_i - g_j| / |x_i - x_j|,
both orderings hold exactly when M >= |A| + sqrt(A^2 + B^2); the largest of these over all pairs,
Gamma, is the least Lip(grad F) of any extension (Le Gruyer 2009).

**Gradients from values.**  Given values y_i +- eps only, the least M for which some f_i within
eps of y_i and some g_i satisfy Wells(M) is one second-order cone program (|g_i - g_j|^2 / (4M) is
jointly convex in (g, M); everything else is linear).  It is solved with Clarabel over a growing
set of pairs: the nearest neighbours first, then, round by round, every pair whose Gamma_ij
exceeds the program's M, until none does.  The solver's answer is only a choice of jet: what is
certified is Gamma of the stored jet, computed over *all* pairs with every rounding charged
(:func:`wells_gamma`), so an inexact solve can cost a larger constant but never a wrong one.

**The extension** (Azagra, Le Gruyer and Mudarra 2018; evaluated in :mod:`.smooth_conv`): with M >= Gamma,

    F(x) = conv(h)(x) - (M/2)|x|^2,   h(x) = min_i [f_i + <g_i, x - x_i> + (M/2)|x - x_i|^2] + (M/2)|x|^2,

interpolates the jet (F(x_i) = f_i, grad F(x_i) = g_i) with Lip(grad F) <= M.  Each piece of h is
M|x - z_i|^2 + w_i with z_i = x_i / 2 - g_i / (2M), so conv(h)(x) = min over the simplex of
M|x - Z lam|^2 + w.lam, a small QP per query (:func:`.smooth_conv.conv_values`), and
grad F(x) = M x - 2M Z lam*.  Every value is bracketed by the QP's primal value and a dual value
(any dual point gives a lower bound), so the gap is known, not trusted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from lipfit.plugin import LipfitError, gamma

#: pairs of rows per block of the all-pairs Gamma (memory ~ block * N * d floats)
_BLOCK = 256


def pair_gammas(x: np.ndarray, f: np.ndarray, g: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Upper bounds of |A_ij| + sqrt(A_ij^2 + B_ij^2) for the pairs (i[k], j[k]) of distinct points,
    every float64 rounding charged: the numerator of A loses up to gamma_{d+5} of the sum of its
    terms' magnitudes, |x_i - x_j|^2 and |g_i - g_j| their relative roundings."""
    dx = x[j] - x[i]
    d = x.shape[1]
    r2 = np.einsum("kd,kd->k", dx, dx)
    sg = g[i] + g[j]
    num = 2 * (f[i] - f[j]) + np.einsum("kd,kd->k", sg, dx)
    mag = 2 * (np.abs(f[i]) + np.abs(f[j])) + np.einsum("kd,kd->k", np.abs(sg), np.abs(dx))
    err = gamma(d + 5) * mag
    low_r2 = r2 * (1 - gamma(d + 3))
    a = (np.abs(num) + err) / low_r2 * (1 + gamma(2))
    dg = g[i] - g[j]
    b = np.sqrt(np.einsum("kd,kd->k", dg, dg)) * (1 + gamma(d + 3)) / np.sqrt(low_r2) * (1 + gamma(3))
    return (a + np.sqrt(a * a + b * b)) * (1 + gamma(5))


def _pair_blocks(n: int):
    """Every pair i < j of n points, in blocks of :data:`_BLOCK` rows: (i, j) index arrays."""
    for s in range(0, n, _BLOCK):
        rows = np.arange(s, min(n, s + _BLOCK))
        ii, jj = np.meshgrid(rows, np.arange(n), indexing="ij")
        keep = jj > ii
        if keep.any():
            yield ii[keep], jj[keep]


def _block_gammas(x: np.ndarray, f: np.ndarray, g: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        v = pair_gammas(x, f, g, i, j)
    return np.where(np.isnan(v), np.inf, v)


def wells_gamma(x: np.ndarray, f: np.ndarray, g: np.ndarray) -> tuple[float, tuple[int, int]]:
    """Gamma of the jet over all pairs, rounded up (a certified upper bound of the least
    Lip(grad F) of its extensions, and a valid M for :func:`.smooth_conv.conv_values`), and the pair attaining
    it.  Coincident points with different values or gradients make it infinite."""
    best, pair = 0.0, (0, 0)
    for i, j in _pair_blocks(x.shape[0]):
        v = _block_gammas(x, f, g, i, j)
        k = int(np.argmax(v))
        if v[k] > best:
            best, pair = float(v[k]), (int(i[k]), int(j[k]))
    return best, pair


def violated_pairs(x: np.ndarray, f: np.ndarray, g: np.ndarray, m: float, limit: int) -> np.ndarray:
    """Up to ``limit`` pairs (i < j) whose Gamma_ij exceeds m, the worst first, as a (K, 2) array."""
    found: list[tuple[np.ndarray, np.ndarray]] = []
    for i, j in _pair_blocks(x.shape[0]):
        v = _block_gammas(x, f, g, i, j)
        bad = ~(v <= m)
        if bad.any():
            found.append((np.stack([i[bad], j[bad]], axis=1), v[bad]))
    if not found:
        return np.empty((0, 2), dtype=np.int64)
    pairs = np.vstack([p for p, _ in found])
    worst = np.concatenate([v for _, v in found])
    return pairs[np.argsort(-worst, kind="stable")[:limit]]


def neighbour_pairs(x: np.ndarray, k: int) -> np.ndarray:
    """The pairs (i < j) of each point with its k nearest neighbours."""
    n = x.shape[0]
    k = min(k, n - 1)
    _, near = cKDTree(x).query(x, k=k + 1)
    i = np.repeat(np.arange(n), k)
    j = np.asarray(near)[:, 1:].ravel()
    pairs = np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)
    return np.unique(pairs[pairs[:, 0] != pairs[:, 1]], axis=0)


@dataclass(frozen=True)
class Jet:
    """Values ``f`` (N,) and gradients ``g`` (N, d) at the data, and the solver's M."""

    f: np.ndarray
    g: np.ndarray
    solver_m: float
    rounds: int
    pairs: int


def local_gradients(x: np.ndarray, y: np.ndarray, k: int = 0) -> np.ndarray:
    """Least-squares gradients at the data: a quadratic fitted to each point's k nearest
    neighbours (exact for quadratic data), an affine one where too few neighbours exist."""
    n, d = x.shape
    quad = (d + 1) * (d + 2) // 2
    k = min(n - 1, k or 2 * quad)
    if k < d + 1:
        return np.zeros((n, d))
    _, near = cKDTree(x).query(x, k=k + 1)
    near = np.asarray(near).reshape(n, -1)
    dx = x[near] - x[:, None, :]  # (n, k+1, d), the point itself first
    dy = y[near] - y[:, None]
    iu = np.triu_indices(d)
    cols = [dx] + ([(dx[:, :, iu[0]] * dx[:, :, iu[1]])] if k >= quad else [])
    design = np.concatenate(cols, axis=2)
    scale = np.sqrt((dx ** 2).sum(axis=2)).max(axis=1)[:, None, None] + 1e-300
    out = np.empty((n, d))
    for r in range(n):  # small least-squares problems, one per point
        a = design[r] / np.concatenate([np.full(d, scale[r, 0, 0]), np.full(design.shape[2] - d, scale[r, 0, 0] ** 2)])
        coef = np.linalg.lstsq(a, dy[r], rcond=None)[0]
        out[r] = coef[:d] / scale[r, 0, 0]
    return out


def solve_jet(x: np.ndarray, y: np.ndarray, eps: np.ndarray, pairs: np.ndarray,
              tolerance: float = 1e-9, fixed_m: float | None = None,
              target: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """The least-M jet over the given pairs (both orderings of each): one SOCP, by Clarabel.
    Variables z: g (N d), then f (N) when some eps_i > 0 (else f = y), then M.  Each ordered pair
    (i, j) is the cone (M + t, g_i - g_j, M - t), t = f_i - f_j - <g_i + g_j, x_i - x_j>/2 +
    M |x_i - x_j|^2 / 4 (so |g_i - g_j|^2 <= 4 M t, Wells' condition)."""
    import clarabel
    from scipy import sparse

    n, d = x.shape
    free_f = bool(np.any(eps > 0))
    nv = n * d + (n if free_f else 0) + 1
    im = nv - 1
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    npairs = i.size
    dx = x[i] - x[j]
    r2 = np.einsum("kd,kd->k", dx, dx)
    base = np.arange(npairs) * (d + 2)
    rows, cols, vals = [], [], []

    def put(r, c, v):
        rows.append(np.broadcast_to(r, np.shape(v)).ravel())
        cols.append(np.broadcast_to(c, np.shape(v)).ravel())
        vals.append(np.asarray(v, dtype=np.float64).ravel())

    const = np.zeros(npairs) if free_f else (y[i] - y[j]).astype(np.float64)
    gi = i[:, None] * d + np.arange(d)[None, :]
    gj = j[:, None] * d + np.arange(d)[None, :]
    for sign, off in ((1.0, 0), (-1.0, d + 1)):  # rows M + t and M - t (s = b - A z)
        r = base + off
        put(r, im, -(1.0 + sign * r2 / 4))
        put(r[:, None], gi, sign * 0.5 * dx)
        put(r[:, None], gj, sign * 0.5 * dx)
        if free_f:
            put(r, n * d + i, np.full(npairs, -sign))
            put(r, n * d + j, np.full(npairs, sign))
    vr = base[:, None] + 1 + np.arange(d)[None, :]
    put(vr, gi, -np.ones((npairs, d)))
    put(vr, gj, np.ones((npairs, d)))
    b = np.zeros(npairs * (d + 2))
    b[base] = const
    b[base + d + 1] = -const
    cones = [clarabel.SecondOrderConeT(d + 2)] * npairs
    n_rows = npairs * (d + 2)
    if free_f:  # f_i - y_i <= eps_i and y_i - f_i <= eps_i
        r = n_rows + np.arange(2 * n)
        put(r[:n], n * d + np.arange(n), np.ones(n))
        put(r[n:], n * d + np.arange(n), -np.ones(n))
        b = np.concatenate([b, y + eps, eps - y])
        cones.append(clarabel.NonnegativeConeT(2 * n))
        n_rows += 2 * n
    q = np.zeros(nv)
    p_mat = sparse.csc_matrix((nv, nv))
    if fixed_m is None:
        q[im] = 1.0
    else:  # M <= fixed_m, and the gradients as close to the target as Wells(M) allows
        put(np.array([n_rows]), im, np.array([1.0]))
        b = np.concatenate([b, [fixed_m]])
        cones.append(clarabel.NonnegativeConeT(1))
        n_rows += 1
        weight = 1.0 / max(1.0, float(np.abs(target).max()))
        p_mat = sparse.csc_matrix(sparse.diags(np.concatenate([np.full(n * d, 2.0 * weight), np.zeros(nv - n * d)])))
        q[: n * d] = -2.0 * weight * target.ravel()
    a = sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_rows, nv))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tolerance
    sol = clarabel.DefaultSolver(p_mat, q, a, b, cones, settings).solve()
    z = np.asarray(sol.x, dtype=np.float64)
    if z.size != nv or not np.all(np.isfinite(z)):
        raise LipfitError(f"the smooth fit's cone program failed ({sol.status})")
    g = z[: n * d].reshape(n, d)
    # back inside the tolerance exactly: the solver's f may stray by its feasibility tolerance
    f = np.clip(z[n * d : n * d + n], y - eps, y + eps) if free_f else y.astype(np.float64).copy()
    return f, g, float(z[im])


def local_jet(x: np.ndarray, y: np.ndarray) -> Jet:
    """The jet of local quadratic fits, without a cone program: the values as measured and
    :func:`local_gradients` (exact for quadratic data).  Nothing is minimised, so its Gamma (the
    certified constant, computed over all pairs afterwards) can exceed the least any jet allows;
    it costs a small least-squares problem a point, where the cone program's factorised KKT
    system couples every gradient with its neighbours' (measured: 50 s a solve at N = 1,000 in
    3-D, and several solves a fit)."""
    return Jet(y.astype(np.float64).copy(), local_gradients(x, y), 0.0, 0, 0)


def fit_jet(x: np.ndarray, y: np.ndarray, eps: np.ndarray, slack: float = 0.05, neighbours: int = 0,
            rounds: int = 30) -> Jet:
    """A jet for values y_i +- eps_i at x_i: first the least M any jet allows (M*, constraint
    generation over pairs, module docstring), then, with M <= (1 + ``slack``) M*, the gradients
    nearest to local quadratic fits' (so they are accurate where the data determine them, not
    merely feasible), again by constraint generation.  Its Gamma is computed afterwards."""
    n, d = x.shape
    pairs = neighbour_pairs(x, neighbours or 3 * (d + 1))
    seen = {tuple(p) for p in pairs.tolist()}
    total = 0

    def generate(**kw):
        nonlocal pairs, total
        for k in range(1, rounds + 1):
            f, g, m = solve_jet(x, y, eps, pairs, **kw)
            total += 1
            cap = kw.get("fixed_m") or m
            new = [p for p in violated_pairs(x, f, g, cap * (1 + 1e-6) + 1e-12, max(2 * n, 200)).tolist()
                   if tuple(p) not in seen]
            if not new:
                return f, g, m
            seen.update(tuple(p) for p in new)
            pairs = np.vstack([pairs, np.asarray(new)])
        return f, g, m

    f, g, m_star = generate()
    if slack >= 0:
        cap = m_star * (1 + slack) + 1e-12
        target = local_gradients(x, y)
        # the local fits' own jet, where it already meets the cap (quadratic data: the exact one)
        if wells_gamma(x, y, target)[0] <= cap:
            return Jet(y.astype(np.float64).copy(), target, m_star, total, pairs.shape[0])
        f, g, _ = generate(fixed_m=cap, target=target)
    return Jet(f, g, m_star, total, pairs.shape[0])
