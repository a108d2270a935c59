"""Floating-point margins that make a float64 computation a proof.

Everything here follows the standard model of IEEE double arithmetic with rounding to nearest,
fl(a op b) = (a op b)(1 + d) with |d| <= u = 2^-53, and the constants gamma_k = k u / (1 - k u)
of Higham, *Accuracy and Stability of Numerical Algorithms* (2nd ed., 2002), sections 3.1-3.5:

* an inner product of length k computed in any order has absolute error at most
  gamma_k |a|^T |b|, so fl(A B) = A B + E with |E| <= gamma_k |A| |B| entrywise;
* a Cholesky factorisation that runs to completion in floating point is the exact factorisation
  of A + E with |E| <= gamma_{n+1} |R^T| |R| (Demmel 1989; Higham, Theorem 10.3), whatever the
  blocking or summation order.  By Cauchy-Schwarz and |R^T||R|_jj = a_jj + e_jj,
  ||E||_2 <= gamma_{n+1} / (1 - gamma_{n+1}) * trace(A)  (Rump, BIT 46, 2006, section 2).

:func:`positive_definite` therefore factors A - c I with c above that backward error (plus the
caller's own bound on how far the stored A may be from the matrix meant), so a successful
factorisation proves the *exact* matrix positive definite.  :func:`spectral_norm_upper` proves
||W||_2 <= s by such a factorisation of s^2 I - W^T W, so no SVD accuracy is taken on trust.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: unit round-off of IEEE double precision (rounding to nearest)
UNIT_ROUNDOFF = 2.0**-53


def gamma(k: int) -> float:
    """gamma_k = k u / (1 - k u): the relative error bound of k successive float64 operations."""
    ku = k * UNIT_ROUNDOFF
    if ku >= 0.5:
        raise ValueError(f"gamma_{k} is not defined usefully in float64 (k u = {ku:g})")
    return ku / (1.0 - ku)


def inflate(value: float, operations: int) -> float:
    """``value`` (>= 0, the float64 result of at most ``operations`` rounded operations on exact
    non-negative terms) raised to an upper bound of the exact result."""
    return float(inflate_array(value, operations))


#: the smallest subnormal double: covers the absolute error of a product that underflows
_TINY = float(np.nextafter(0.0, 1.0))


def inflate_array(values: Any, operations: int) -> np.ndarray:
    """:func:`inflate` elementwise, for arrays of such results: fl(v c) + 2^-1074 with
    c = fl(1 + gamma_{k+3}), at least v (1 + gamma_k) >= the exact result.

    Why it holds (k = ``operations``): the exact T satisfies T <= v (1 + gamma_k); fl(c) and the
    product each lose at most a factor (1 - u), and (1 + gamma_{k+3})(1 - u)^2 >= 1 + gamma_k for
    every k up to 10^7 (the counts :func:`_counted` admits; it needs k^2 u <= 1).  Where the product underflows its absolute error is at most
    2^-1075, which the added smallest subnormal covers (for a normal product the addition rounds
    back to it).  Two elementwise passes: ~8x cheaper than a ``nextafter``; tested against exact
    rational arithmetic."""
    return np.asarray(values, dtype=np.float64) * (1.0 + gamma(_counted(operations) + 3)) + _TINY


def deflate_array(values: Any, operations: int) -> np.ndarray:
    """Non-negative results of at most ``operations`` roundings lowered to lower bounds of the
    exact ones: fl(v c) - 2^-1074 with c = fl(1 - gamma_{k+3}) <= v (1 - gamma_k) (the argument
    of :func:`inflate_array` with the signs turned)."""
    return np.asarray(values, dtype=np.float64) * (1.0 - gamma(_counted(operations) + 3)) - _TINY


def _counted(operations: int) -> int:
    """The margins above need k^2 u <= 1 (k up to ~9e7); no caller comes near it."""
    if not 0 <= operations <= 10**7:
        raise ValueError(f"an operation count of {operations} is outside the margins' range [0, 1e7]")
    return operations


def product_error(a: np.ndarray, b: np.ndarray) -> float:
    """An upper bound on ||fl(a @ b) - a @ b||_2 (from |E| <= gamma_k |a||b|, ||.||_2 <= ||.||_F),
    with k times the smallest normal number per entry added for underflow."""
    k = a.shape[-1]
    underflow = k * np.finfo(np.float64).tiny * math.sqrt(a.shape[0] * b.shape[-1])
    return inflate(gamma(k) * float(np.linalg.norm(np.abs(a) @ np.abs(b))) + underflow, k + 6)


def positive_definite(m: np.ndarray, uncertainty: float = 0.0) -> bool:
    """True only when every symmetric matrix within spectral distance ``uncertainty`` of the
    symmetrised ``m`` is positive definite, proven by one float64 Cholesky factorisation.

    ``m`` is first scaled to unit diagonal (D m D with D = diag(m_ii^-1/2), computed in float64:
    any nonsingular D preserves definiteness, and the two rounded products per entry are charged
    to the margin).  Then A - c I is factored, with c covering the factorisation's backward error
    (gamma_{n+1}/(1 - gamma_{n+1}) trace), the scaling's rounding, the subtraction, and the
    caller's ``uncertainty`` scaled by max D^2."""
    m = np.asarray(m, dtype=np.float64)
    n = m.shape[0]
    if n == 0:
        return True
    if not np.all(np.isfinite(m)):
        return False
    # the meant matrix is symmetric, so it is as close to the symmetric part of m as to m;
    # forming (m + m^T) / 2 rounds once per entry (charged below with the scaling, relatively)
    a = (m + m.T) / 2
    d = np.diag(a)
    if np.any(d <= 0):
        return False
    s = 1.0 / np.sqrt(d)
    scaled = a * s[:, None] * s[None, :]
    g = gamma(n + 1)
    # backward error of the factorisation; the diagonal of `scaled` is 1 to rounding
    c = g / (1 - g) * float(np.trace(np.abs(scaled))) * (1 + 4 * UNIT_ROUNDOFF)
    c += gamma(4) * float(np.linalg.norm(scaled))          # symmetrising, the two scaling products
    smax = float(s.max())
    c += inflate(uncertainty * smax * smax, 4)  # (may overflow to inf: the proof then fails)
    if not np.isfinite(c):
        return False
    c = inflate(c, 4) + 4 * UNIT_ROUNDOFF                   # A - c I is itself rounded
    try:
        r = np.linalg.cholesky(scaled - c * np.eye(n))
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.isfinite(r)))


def eigenvalue_upper(m: np.ndarray, uncertainty: float = 0.0) -> float:
    """A proven upper bound on the largest eigenvalue of every symmetric matrix within spectral
    distance ``uncertainty`` of ``m``: LAPACK's estimate, raised until lam I - m passes
    :func:`positive_definite` (the margin grows with the dimension, about n^2 u relative)."""
    m = np.asarray(m, dtype=np.float64)
    n = m.shape[0]
    if n == 0:
        return 0.0
    top = float(np.linalg.eigvalsh((m + m.T) / 2)[-1])
    scale = max(abs(top), float(np.abs(m).max()), uncertainty)
    if scale == 0.0:
        return 0.0
    step = gamma(n * n + 8) * scale + uncertainty
    for _ in range(60):
        lam = top + step
        if positive_definite(lam * np.eye(n) - m, uncertainty + gamma(3) * abs(lam)):
            return float(np.nextafter(lam, np.inf))
        step *= 4
    # Gershgorin: every eigenvalue is at most max_i sum_j |m_ij|, plus the uncertainty
    return inflate(float(np.abs(m).sum(axis=1).max()) + uncertainty, n + 2)


def spectral_norm_upper(w: np.ndarray) -> float:
    """A proven upper bound on ||w||_2: the square root of :func:`eigenvalue_upper` of the Gram
    matrix w^T w (on the smaller side), with the Gram product's rounding charged as uncertainty."""
    w = np.asarray(w, dtype=np.float64)
    if w.size == 0 or not np.any(w):
        return 0.0
    if w.shape[0] < w.shape[1]:
        w = w.T
    lam = eigenvalue_upper(w.T @ w, product_error(w.T, w))
    return inflate(float(np.sqrt(lam)), 1)
