"""Certified Lipschitz upper bounds for a plain MLP x -> W_{l+1} phi(... phi(W_1 x + b_1)) + b_{l+1},
phi slope-restricted in [0, 1].

* ``product``: prod_i ||W_i||_2 with exact spectral norms — always valid, loose.
* ``eclipse-fast``: a closed-form, layer-by-layer LipSDP certificate (after Xu & Sivaranjani,
  NeurIPS 2024, re-derived here): with X_0 = I, S_i = W_i X_{i-1}^-1 W_i^T, lam_i = 1/lmax(S_i),
  X_i = 2 lam_i I - lam_i^2 S_i, the bound is sqrt(lmax(W_{l+1} X_l^-1 W_{l+1}^T)); it is the
  LipSDP certificate with multipliers T_i = rho lam_i I.
* ``lipsdp-neuron`` (Fazlyab et al. 2019): P(rho, T) >= 0 for diagonal T_i >= 0 proves
  Lip <= sqrt(rho).  For fixed T, the least rho is lmax(W_1^T T_1 [H(T)^-1]_11 T_1 W_1), with
  H the hidden block, from one Cholesky factorisation; it is minimised over log T by gradient
  steps, starting from the ECLipsE point, keeping only iterates whose H factorises.

Every SDP-type bound is re-verified before it is returned: the full matrix P(rho (1 + 1e-6), T)
must be proven positive definite by :func:`lipfit.exact.rigor.positive_definite` (a float64 Cholesky
factorisation with the rounding of both the factorisation and the matrix's construction charged
to an explicit margin).  A bound that fails is dropped (None), never reported as certified.

The LipSDP-Neuron search stops on an iteration count and a relative tolerance, never on the
clock, so the same weights get the same certificate on any machine and under any load (a time
limit exists only as an explicit argument).
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from lipfit.plugin import UNIT_ROUNDOFF, positive_definite, product_error, spectral_norm_upper

Tensor = torch.Tensor


def product_bound(ws: list[Tensor]) -> float:
    out = 1.0
    for w in ws:  # each norm proven; each product rounded up
        out = out * spectral_norm_upper(w.detach().double().cpu().numpy()) * (1 + 2 * UNIT_ROUNDOFF)
    return out


def lipsdp_matrix(ws: list[Tensor], ts: list[Tensor], rho: float) -> Tensor:
    """The LipSDP-Neuron matrix P(rho, T) for hidden weights ws[:-1] and output ws[-1]."""
    sizes = [ws[0].shape[1]] + [w.shape[0] for w in ws[:-1]]
    offs = [0]
    for s in sizes:
        offs.append(offs[-1] + s)
    p = torch.zeros(offs[-1], offs[-1], dtype=torch.float64)
    p[: sizes[0], : sizes[0]] = rho * torch.eye(sizes[0], dtype=torch.float64)
    for i, (w, t) in enumerate(zip(ws[:-1], ts)):
        r, c = slice(offs[i + 1], offs[i + 2]), slice(offs[i], offs[i + 1])
        p[r, r] = torch.diag(2 * t)
        p[r, c] = -t[:, None] * w
        p[c, r] = p[r, c].T
    last = slice(offs[-2], offs[-1])
    p[last, last] -= ws[-1].T @ ws[-1]
    return p


def verify(ws: list[Tensor], ts: list[Tensor], rho: float) -> bool:
    """True only when P(rho, T) for the exact weights and multipliers is proven positive definite.

    The matrix is formed in float64: its blocks -T W_i round once per entry and the last block
    subtracts the Gram matrix W^T W, whose rounding :func:`lipfit.exact.rigor.product_error` bounds;
    both are passed to :func:`lipfit.exact.rigor.positive_definite` as uncertainty."""
    p = lipsdp_matrix(ws, ts, rho).cpu().numpy()
    last = ws[-1].detach().double().cpu().numpy()
    unc = product_error(last.T, last) + 2 * UNIT_ROUNDOFF * float(np.linalg.norm(p))
    return positive_definite(p, unc)


def _verified(ws, ts, rho: float) -> float | None:
    for factor in (1 + 1e-6, 1 + 1e-4, 1 + 1e-2):
        if verify(ws, ts, rho * factor):  # proves Lip <= sqrt(rho * factor); the root rounded up
            return math.sqrt(rho * factor) * (1 + 2 * UNIT_ROUNDOFF)
    return None


def eclipse_fast(ws: list[Tensor]) -> tuple[float | None, list[Tensor]]:
    """The sequential closed-form certificate and its multipliers (verified); (None, []) when a
    layer is (numerically) zero: the network is then constant and the product bound, 0, is exact."""
    ws = [w.double() for w in ws]
    x = torch.eye(ws[0].shape[1], dtype=torch.float64)
    lams = []
    for w in ws[:-1]:
        s = w @ torch.linalg.solve(x, w.T)
        s = (s + s.T) / 2
        top = float(torch.linalg.eigvalsh(s).max())
        if not top > 1e-150:  # 1 / top and its square would overflow
            return None, []
        lam = 1.0 / top
        lams.append(lam)
        x = 2 * lam * torch.eye(w.shape[0], dtype=torch.float64) - lam**2 * s
    out = ws[-1] @ torch.linalg.solve(x, ws[-1].T)
    rho = float(torch.linalg.eigvalsh((out + out.T) / 2).max())
    ts = [rho * lam * torch.ones(w.shape[0], dtype=torch.float64) for lam, w in zip(lams, ws[:-1])]
    return _verified(ws, ts, rho), ts


def _rho(ws: list[Tensor], log_t: list[Tensor]) -> tuple[float, Tensor] | None:
    """Least rho for multipliers exp(log_t) and a surrogate whose gradient in log_t is rho's, or
    None when the hidden block H is not definite.

    rho = lmax(R^T H^-1 R) with R = [T_1 W_1; 0] (the rows of the first hidden layer).  With v the
    top eigenvector and a = H^-1 R v (both at the current T), d rho = 2 (dR v).a - a^T dH a, which
    is the differential of 2 (R v).a - a^T H a with v and a held fixed: back-propagating through
    that linear surrogate instead of the Cholesky factorisation costs a few matrix products
    (at a repeated top eigenvalue it gives a subgradient)."""
    ts = [torch.exp(v) for v in log_t]
    hidden = lipsdp_matrix(ws, ts, 1.0)[ws[0].shape[1]:, ws[0].shape[1]:]
    chol, info = torch.linalg.cholesky_ex(hidden.detach())
    if int(info) != 0:
        return None
    n1 = ws[0].shape[0]
    rhs = torch.zeros(hidden.shape[0], ws[0].shape[1], dtype=torch.float64)
    rhs[:n1] = ts[0][:, None] * ws[0]
    g = torch.linalg.solve_triangular(chol, rhs.detach(), upper=False)
    _, s, vh = torch.linalg.svd(g, full_matrices=False)
    v = vh[0]
    a = torch.cholesky_solve((rhs.detach() @ v)[:, None], chol)[:, 0]
    return float(s[0]) ** 2, 2 * ((rhs @ v) @ a) - a @ (hidden @ a)


def lipsdp_neuron(ws: list[Tensor], start: list[Tensor], max_iter: int = 400, patience: int = 40,
                  rtol: float = 1e-5, time_limit: float | None = None) -> float | None:
    """First-order LipSDP-Neuron from multipliers ``start``; every accepted iterate is feasible.

    Stops after ``max_iter`` iterations, or when ``patience`` iterations in a row improved the
    best rho by less than ``rtol`` relative: deterministic for given weights.  ``time_limit``
    (seconds, off by default) makes the result depend on the machine's speed."""
    ws = [w.double() for w in ws]
    log_t = [torch.log(t * 1.05).clone().requires_grad_(True) for t in start]
    opt = torch.optim.Adam(log_t, lr=0.05)
    best_rho, best_t = None, [t.detach().clone() for t in log_t]
    t0 = time.perf_counter()
    stale = 0
    for _ in range(max_iter):
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
        if stale >= patience:
            break
        opt.zero_grad()
        step = _rho(ws, log_t)
        if step is None:  # left the feasible set: back to the best point, smaller steps
            with torch.no_grad():
                for v, b in zip(log_t, best_t):
                    v.copy_(b)
            for g in opt.param_groups:
                g["lr"] *= 0.5
            continue
        value, surrogate = step
        if best_rho is None or value < best_rho:
            stale = 0 if best_rho is None or value < best_rho * (1 - rtol) else stale + 1
            best_rho, best_t = value, [v.detach().clone() for v in log_t]
        else:
            stale += 1
        surrogate.backward()
        opt.step()
    if best_rho is None:
        return None
    return _verified(ws, [torch.exp(v) for v in best_t], best_rho)


def first_layer_norm(w: Tensor, p: str) -> float:
    """A proven bound on ||W||_{p -> 2} of the first layer, p = l1 or linf: the largest column
    norm for l1 (exact), (sum_i ||row_i||_1^2)^(1/2) for l-inf; every rounding charged."""
    a = np.abs(w.detach().double().cpu().numpy())
    k = a.shape[0] + a.shape[1]
    if p == "l1":
        value = float(np.sqrt((a * a).sum(axis=0)).max())
    else:
        value = float(np.sqrt((a.sum(axis=1) ** 2).sum()))
    return float(np.nextafter(value * (1 + (2 * k + 4) * UNIT_ROUNDOFF), np.inf))


def mlp_certificates(ws: list[Tensor], lipsdp: bool = True, metric=None) -> list[dict]:
    """All bounds, each named by method; SDP-type ones verified or omitted.  With a ``metric``
    the network's inputs are diag(w) x: the Euclidean bounds are multiplied by the metric's
    :meth:`~lipfit.metric.Metric.plain_to_l2`, and in l1 or l-inf the product takes the first
    layer's own p -> 2 operator norm as well."""
    factor = 1.0 if metric is None else metric.plain_to_l2(int(ws[0].shape[1]))
    out = [{"value": product_bound(ws), "method": "product of spectral norms"}]
    ecl, ts = eclipse_fast(ws)
    if ecl is not None:
        out.append({"value": ecl, "method": "ECLipsE-Fast (closed form, verified)"})
    if lipsdp and ts:
        sdp = lipsdp_neuron(ws, ts)
        if sdp is not None:
            out.append({"value": sdp, "method": "LipSDP-Neuron (first-order, Cholesky-verified)"})
    if factor != 1.0:
        for c in out:
            c["value"] = c["value"] * factor * (1 + 2 * UNIT_ROUNDOFF)
            c["method"] += f" x {factor:.6g} ({metric.label})"
    if metric is not None and not metric.hilbert:
        first = first_layer_norm(ws[0], metric.name)
        out.append({"value": first * product_bound(ws[1:]) * (1 + 2 * UNIT_ROUNDOFF),
                    "method": f"product of norms, first layer {metric.name} -> l2"})
    return out
