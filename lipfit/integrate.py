"""Batched ODE integration of dx/dt = F(x) for many initial conditions at once.

* ``rk4`` — classical fixed-step Runge-Kutta; deterministic and independent of the batch (each
  trajectory's arithmetic is the same whatever else is in the batch).
* ``dopri5`` — Dormand-Prince 5(4) with per-trajectory step-size control (each trajectory keeps
  its own step and is advanced only where its error estimate passes), dense output by Hermite
  interpolation onto the common output grid, and a minimum step below which a trajectory is
  stopped and flagged.

Trajectories whose state becomes non-finite or exceeds ``blowup`` in norm are stopped and
flagged; their later outputs are NaN.  ``stop`` (a predicate on states) can stop trajectories,
e.g. at the boundary of the domain.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Field = Callable[[np.ndarray], np.ndarray]

# Dormand-Prince coefficients
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
_B5 = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_B4 = np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])


@dataclass
class Solution:
    t: np.ndarray            # (T,)
    x: np.ndarray            # (T, B, n); NaN after a trajectory stopped
    stopped_at: np.ndarray   # (B,) time a trajectory was stopped (inf if never)
    reason: np.ndarray       # (B,) "" | "blow-up" | "stop" | "min step"
    n_evals: int


def _bad(x: np.ndarray, blowup: float) -> np.ndarray:
    return ~np.all(np.isfinite(x), axis=1) | (np.linalg.norm(np.nan_to_num(x, nan=np.inf), axis=1) > blowup)


def rk4(f: Field, x0: np.ndarray, t_final: float, dt: float, t_out: np.ndarray,
        blowup: float = 1e6, stop: Callable[[np.ndarray], np.ndarray] | None = None) -> Solution:
    """Fixed-step RK4; outputs at t_out (which must be multiples of dt up to rounding)."""
    n_steps = int(round(t_final / dt))
    x = np.array(x0, dtype=np.float64)
    b = x.shape[0]
    out = np.full((t_out.size, b, x.shape[1]), np.nan)
    alive = np.ones(b, dtype=bool)
    stopped = np.full(b, np.inf)
    reason = np.array([""] * b, dtype=object)
    out_steps = np.rint(t_out / dt).astype(int)
    k_out = 0
    evals = 0
    for step in range(n_steps + 1):
        while k_out < out_steps.size and out_steps[k_out] == step:
            out[k_out, alive] = x[alive]
            k_out += 1
        if step == n_steps or not alive.any():
            break
        xa = x[alive]
        k1 = f(xa)
        k2 = f(xa + 0.5 * dt * k1)
        k3 = f(xa + 0.5 * dt * k2)
        k4 = f(xa + dt * k3)
        evals += 4 * xa.shape[0]
        x[alive] = xa + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t_now = (step + 1) * dt
        idx = np.flatnonzero(alive)
        bad = _bad(x[idx], blowup)
        if bad.any():
            stopped[idx[bad]], reason[idx[bad]], alive[idx[bad]] = t_now, "blow-up", False
        if stop is not None:
            idx = np.flatnonzero(alive)
            s = stop(x[idx])
            if s.any():
                out_k = out_steps == step + 1
                if out_k.any():
                    out[np.flatnonzero(out_k)[0], idx[s]] = x[idx[s]]
                stopped[idx[s]], reason[idx[s]], alive[idx[s]] = t_now, "stop", False
    return Solution(t_out, out, stopped, reason, evals)


def dopri5(f: Field, x0: np.ndarray, t_final: float, t_out: np.ndarray, rtol: float = 1e-6,
           atol: float = 1e-8, h0: float = 1e-2, h_min: float = 1e-10, blowup: float = 1e6,
           stop: Callable[[np.ndarray], np.ndarray] | None = None, max_steps: int = 1_000_000) -> Solution:
    """Adaptive Dormand-Prince with a step size per trajectory."""
    x = np.array(x0, dtype=np.float64)
    b, n = x.shape
    t = np.zeros(b)
    h = np.full(b, h0)
    out = np.full((t_out.size, b, n), np.nan)
    out[t_out == 0] = x
    next_out = np.searchsorted(t_out, 0.0, side="right") * np.ones(b, dtype=int)
    alive = np.ones(b, dtype=bool)
    stopped = np.full(b, np.inf)
    reason = np.array([""] * b, dtype=object)
    fx = f(x)
    evals = b
    for _ in range(max_steps):
        idx = np.flatnonzero(alive & (t < t_final))
        if idx.size == 0:
            break
        hs = np.minimum(h[idx], t_final - t[idx])[:, None]
        xs, k = x[idx], [fx[idx]]
        for s in range(1, 7):
            inc = sum(a * kk for a, kk in zip(_A[s], k))
            k.append(f(xs + hs * inc))
        evals += 6 * idx.size
        x5 = xs + hs * sum(bb * kk for bb, kk in zip(_B5, k))
        err = hs * sum((b5 - b4) * kk for b5, b4, kk in zip(_B5, _B4, k))
        scale = atol + rtol * np.maximum(np.abs(xs), np.abs(x5))
        with np.errstate(invalid="ignore", over="ignore"):
            e = np.sqrt(np.mean((err / scale) ** 2, axis=1))
        e = np.where(np.isfinite(e), e, np.inf)
        ok = e <= 1.0
        factor = np.clip(0.9 * np.where(e > 0, e, 1e-10) ** -0.2, 0.2, 5.0)
        # accepted steps: dense output (cubic Hermite) onto the grid, then advance
        acc = idx[ok]
        if acc.size:
            t0, t1 = t[acc], t[acc] + hs[ok, 0]
            f0, f1 = k[0][ok], k[6][ok]
            x0a, x1a = xs[ok], x5[ok]
            end = np.searchsorted(t_out, t1 + 1e-12, side="right")  # grid points in (t0, t1]
            while True:
                need = np.flatnonzero(next_out[acc] < end)
                if need.size == 0:
                    break
                tr = acc[need]
                k = next_out[tr]
                hh = (t1 - t0)[need]
                s_ = ((t_out[k] - t0[need]) / hh)[:, None]
                h00, h10 = 2 * s_**3 - 3 * s_**2 + 1, s_**3 - 2 * s_**2 + s_
                h01, h11 = -2 * s_**3 + 3 * s_**2, s_**3 - s_**2
                out[k, tr] = (h00 * x0a[need] + h10 * hh[:, None] * f0[need]
                              + h01 * x1a[need] + h11 * hh[:, None] * f1[need])
                next_out[tr] += 1
            x[acc], t[acc], fx[acc] = x1a, t1, f1
            bad = _bad(x[acc], blowup)
            if bad.any():
                stopped[acc[bad]], reason[acc[bad]], alive[acc[bad]] = t[acc[bad]], "blow-up", False
            if stop is not None:
                live = acc[alive[acc]]
                s = stop(x[live])
                stopped[live[s]], reason[live[s]], alive[live[s]] = t[live[s]], "stop", False
        h[idx] = hs[:, 0] * factor
        tiny = idx[h[idx] < h_min]
        stopped[tiny], reason[tiny], alive[tiny] = t[tiny], "min step", False
    # outputs after a stop stay NaN; the stopping state is recorded at the next grid time
    return Solution(t_out, out, stopped, reason, evals)


INTEGRATORS = {"rk4", "dopri5"}
