"""Derivatives from measured trajectories with a proven error: chords and their bounds eps_k.

For dx/dt = g(x) with g l_g-Lipschitz on a convex set holding the trajectories and the
measurements, states measured as x~_k with ||x~_k - x(t_k)|| <= delta, and the chord of a stencil
(k - a, k + b) (a, b >= 0, a + b >= 1)

    d_k = (x~_{k+b} - x~_{k-a}) / H,   H = t_{k+b} - t_{k-a},  h- = t_k - t_{k-a},  h+ = t_{k+b} - t_k,

Groenwall's inequality along the exact path gives ||x(s) - x(t_k)|| <= v (e^{l_g |s - t_k|} - 1) / l_g
with v = ||g(x(t_k))||, and with psi(h) = (e^{l_g h} - 1) / l_g - h,

    ||d_k - g(x~_k)|| <= v phi + 2 delta / H + l_g delta,   phi = (psi(h-) + psi(h+)) / H,

where v <= (||d_k|| + 2 delta / H) / (1 - phi) when phi < 1 (the derivation is in
docs/algorithms.md).  That is eps_k, the proven noise bound of the sample (x~_k, d_k): O(h) from
the dynamics and O(delta / h) from the sensor.  A wider stencil trades one for the other, so each
sample takes the stride s (a = b = s, cut at the ends of its trajectory) whose eps_k is least;
each candidate's bound holds, so their minimum does (the search stops after two strides in a
row that improve no sample).  Samples with phi >= 1 for every stride have
no bound and are dropped.

Time stamps with an error budget tau (every |t~_k - t_k| <= tau, ``time_error``): the chord is
taken over the stamped span H~ = t~_{k+b} - t~_{k-a}, whose true span H is within 2 tau of it, so
with d = Delta x / H = g(x(t_k)) + r (||r|| <= v phi, phi from the true offsets),

    ||d~ - g(x~_k)|| <= v (phi (1 + j) + j) + 2 delta / H~ + l_g delta,   j = 2 tau / H~,

where phi is evaluated at the offsets widened by 2 tau over the span shortened by 2 tau (psi
grows with h), and v <= (||d~|| + 2 delta / H~) H~ / ((H~ - 2 tau)(1 - phi)).  Spans H~ <= 2 tau
give no bound.  With tau = 0 (the default: stamps taken as exact) this is the bound above.

Every float64 step is charged: the time differences are widened outward, psi is evaluated by
its series (l_g h < 1/2, truncation bounded) or through expm1, the chord's own rounding
(||fl(d) - d|| <= gamma_6 ||fl(d)||) is added, and eps_k is rounded upwards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lipfit.errors import UsageError
from lipfit.exact.rigor import deflate_array, gamma, inflate_array

#: the most terms of psi's series used (below l_g h = 1/2, 16 bring the tail under 2^-60 of the
#: first term; see _terms_needed)
_SERIES_TERMS = 16


def psi_upper(h: np.ndarray, lg: float) -> np.ndarray:
    """An upper bound of psi(h) = (e^{l_g h} - 1) / l_g - h = sum_{j >= 2} l_g^{j-1} h^j / j!
    for h >= 0 (0 when l_g = 0; inf where it overflows)."""
    h = np.asarray(h, dtype=np.float64)
    if lg == 0:
        return np.zeros_like(h)
    z = inflate_array(lg * h, 1)  # psi grows with z: rounding z up keeps the bound
    small = z < 0.5
    if small.all():  # the usual case: no gather and scatter
        return _psi_series(h, z)
    out = np.empty_like(h)
    out[small] = _psi_series(h[small], z[small])
    big = ~small
    with np.errstate(over="ignore"):
        # expm1(z) - z >= z^2 / 2 here, so the subtraction amplifies expm1's error at most 8x
        out[big] = inflate_array((np.expm1(z[big]) - z[big]) / lg, 64)
    return out


def _psi_series(h: np.ndarray, z: np.ndarray) -> np.ndarray:
    """psi's upper bound for z = l_g h < 1/2: h sum_{j=1}^{J} z^j / (j+1)!, by Horner from the last
    term, with J so large that the rest of the series is at most 2^-60 of its first term z/2 for
    every z here (:func:`_terms_needed`).  The partial sum S_J then satisfies psi <= h S_J (1 + 2^-60)
    <= h S_J / (1 - u): the truncation is charged as one more rounding."""
    terms = _terms_needed(float(z.max(initial=0.0)))
    acc = np.zeros_like(z)
    for j in range(terms, 0, -1):
        acc += 1.0 / math.factorial(j + 1)
        acc *= z
    acc *= h
    return inflate_array(acc, 3 * terms + 4 + 1)


def _terms_needed(z_max: float) -> int:
    """The least J with z^{J+1} / ((J+2)! (1 - z)) <= 2^-60 z / 2 for every z <= ``z_max`` < 1/2 (the
    tail of psi's series past J terms against its first): 5-7 at short strides, 16 at most."""
    for terms in range(1, _SERIES_TERMS + 1):
        if 2 * z_max**terms / math.factorial(terms + 2) / (1 - z_max) <= 2.0**-60:
            return terms
    raise ValueError(f"psi's series is used for l_g h < 1/2 only, got {z_max}")


@dataclass(frozen=True)
class Chords:
    """Chord samples of a set of trajectories: state x~_k, chord d_k, proven bound eps_k, and
    where each came from (trajectory index, time, stencil (a, b), phi)."""

    x: np.ndarray
    d: np.ndarray
    eps: np.ndarray
    trajectory: np.ndarray
    time: np.ndarray
    stencil: np.ndarray
    phi: np.ndarray
    dropped_phi: int
    """Samples with phi >= 1 at every stride tried (no bound: dropped)."""


def stride_candidates(longest: int, stride: int | str) -> list[int]:
    """The strides tried: the given one, or for ``auto`` 1, 2, 3, ... growing by about 25 % a step
    up to the longest trajectory."""
    if stride != "auto":
        s = int(stride)
        if s < 1:
            raise UsageError(f"--stride must be 'auto' or an integer >= 1, got {stride}")
        return [s]
    out, s = [], 1.0
    while int(s) < longest:
        if not out or int(s) != out[-1]:
            out.append(int(s))
        s = max(s * 1.25, s + 1)
    return out or [1]


def chord_samples(times: list[np.ndarray], states: list[np.ndarray], delta: float, lg: float,
                  stride: int | str = "auto", time_error: float = 0.0) -> Chords:
    """Every measured state of every trajectory with its chord and proven bound (module docstring).
    ``times[j]`` (K_j,) strictly increasing, ``states[j]`` (K_j, n), K_j >= 2; ``time_error``:
    the budget tau of every time stamp's error (0: exact stamps)."""
    if not (delta >= 0 and np.isfinite(delta)):
        raise UsageError(f"--noise must be a finite number >= 0, got {delta}")
    if not (time_error >= 0 and np.isfinite(time_error)):
        raise UsageError(f"--time-error must be a finite number >= 0, got {time_error}")
    two_tau = float(inflate_array(2.0 * time_error, 0))
    if not (lg >= 0 and np.isfinite(lg)):
        raise UsageError(f"--lg must be a finite number >= 0, got {lg}")
    t = np.concatenate([np.asarray(a, dtype=np.float64) for a in times])
    x = np.concatenate([np.asarray(a, dtype=np.float64) for a in states])
    lengths = np.array([len(a) for a in times])
    traj = np.repeat(np.arange(lengths.size), lengths)
    first = np.repeat(np.cumsum(lengths) - lengths, lengths)
    last = first + np.repeat(lengths, lengths) - 1
    k = np.arange(t.size)
    n = x.shape[1]
    best_eps = np.full(t.size, np.inf)
    best = {"a": np.zeros(t.size, dtype=np.int64), "b": np.zeros(t.size, dtype=np.int64), "phi": np.full(t.size, np.inf)}
    two_delta = 2.0 * delta
    l_delta = float(inflate_array(lg * delta, 1))
    # a sample with a bound tries wider strides until two in a row have not improved it (wider
    # ones then only add dynamics' error), the others go on without it; all stop when two strides
    # in a row improved no sample
    act = np.arange(t.size)
    stale = np.zeros(t.size, dtype=np.int64)
    idle = 0
    for s in stride_candidates(int(lengths.max()), stride):
        if not act.size or idle == 2:
            break
        k = act
        a = np.minimum(s, k - first[act])
        b = np.minimum(s, last[act] - k)
        lo, hi = k - a, k + b
        span = t[hi] - t[lo]
        h_low = deflate_array(span, 1)                    # H~, rounded down
        true_low = deflate_array(h_low - two_tau, 1)      # the true span H >= H~ - 2 tau
        # a difference of exact stamps and a non-negative sum: two roundings, one inflation
        h_minus = np.where(a > 0, inflate_array((t[k] - t[lo]) + two_tau, 2), 0.0)
        h_plus = np.where(b > 0, inflate_array((t[hi] - t[k]) + two_tau, 2), 0.0)
        sensor = inflate_array(two_delta / h_low, 1)
        # rows by np.take, not x[hi]: 7x quicker for an (N, n) array (the same values)
        d = (np.take(x, hi, axis=0) - np.take(x, lo, axis=0)) / span[:, None]
        d_norm = inflate_array(np.sqrt(np.einsum("ij,ij->i", d, d)), n + 2)
        d_norm = d_norm + inflate_array(gamma(6) * d_norm, 2)   # ||d|| <= ||fl(d)|| + its rounding
        rounding = inflate_array(gamma(6) * d_norm, 2)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            usable = true_low > 0
            phi = np.where(usable, inflate_array((psi_upper(h_minus, lg) + psi_upper(h_plus, lg)) / true_low, 2),
                           np.inf)
            jitter = inflate_array(two_tau / h_low, 1)
            stretch = inflate_array(h_low / true_low, 1) if two_tau > 0 else 1.0
            v = inflate_array(stretch * (d_norm + sensor) / deflate_array(1.0 - phi, 1), 3)
            dyn = inflate_array(v * (inflate_array(phi * inflate_array(1.0 + jitter, 1), 1) + jitter), 2)
            eps = np.where(usable & (phi < 1), inflate_array(dyn + sensor + l_delta + rounding, 4), np.inf)
        better = eps < best_eps[act]
        idx = act[better]
        best_eps[idx] = eps[better]
        for key, val in (("a", a), ("b", b), ("phi", phi)):
            best[key][idx] = val[better]
        idle = 0 if better.any() else idle + 1
        stale[act] = np.where(better | ~np.isfinite(best_eps[act]), 0, stale[act] + 1)
        act = act[stale[act] < 2]
    ok = np.flatnonzero(np.isfinite(best_eps))
    # each kept sample's chord, recomputed from its best stencil by the loop's own expression
    # (the same bits as when it was found; cheaper than storing the rows stride by stride)
    lo, hi = ok - best["a"][ok], ok + best["b"][ok]
    d = (np.take(x, hi, axis=0) - np.take(x, lo, axis=0)) / (t[hi] - t[lo])[:, None]
    return Chords(np.take(x, ok, axis=0), d, best_eps[ok], traj[ok], t[ok],
                  np.stack([best["a"][ok], best["b"][ok]], axis=1), best["phi"][ok], int(t.size - ok.size))
