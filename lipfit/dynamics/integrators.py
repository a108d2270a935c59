"""Batched ODE integration of dx/dt = F(x) for many initial conditions at once.

* ``rk4`` — classical fixed-step Runge-Kutta; deterministic and independent of the batch (each
  trajectory's arithmetic is the same whatever else is in the batch); outputs between steps from
  the cubic Hermite interpolant of the step.
* ``dopri5`` — Dormand-Prince 5(4) with per-trajectory step-size control (each trajectory keeps
  its own step and is advanced only where every component's error estimate is within
  ``atol + rtol * |x|``), the method's own 4th-order dense output onto the common output grid,
  and a minimum step below which a trajectory is stopped and flagged.

Trajectories whose state becomes non-finite or exceeds ``blowup`` in norm are stopped and
flagged; their later outputs are NaN.  ``stop`` (a predicate on states) can stop trajectories,
e.g. at the boundary of the domain.
"""

from __future__ import annotations

import math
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
# Shampine's 4th-order dense output (L. F. Shampine, "Some practical Runge-Kutta formulas", Math.
# Comp. 46, 1986): x(t0 + s h) = x0 + h * sum_i k_i * sum_j _P[i, j] * s**(j + 1).  Row sums are _B5.
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@dataclass
class Solution:
    t: np.ndarray            # (T,)
    x: np.ndarray            # (T, B, n); NaN after a trajectory stopped
    stopped_at: np.ndarray   # (B,) time a trajectory was stopped (inf if never)
    reason: np.ndarray       # (B,) "" | "blow-up" | "stop" | "min step"
    n_evals: int
    steps: int = 0           # steps taken (summed over trajectories; rk4: steps of the batch)
    rejected: int = 0        # dopri5 steps rejected by the error control


def _bad(x: np.ndarray, blowup: float) -> np.ndarray:
    """Rows that are not finite or whose norm exceeds ``blowup``.  When every entry is finite
    and sqrt(n) times the largest magnitude (an upper bound on every row's norm, with a margin
    for the norm's rounding) is within ``blowup``, no row is: one reduction instead of three."""
    peak = float(np.abs(x).max(initial=0.0))  # nan or inf: the full test below
    if peak * math.sqrt(x.shape[1]) * (1 + 1e-12) <= blowup:
        return np.zeros(x.shape[0], dtype=bool)
    finite = np.all(np.isfinite(x), axis=1)
    with np.errstate(over="ignore"):  # a square past the float range is inf: > blowup, as it should be
        return ~finite | (np.linalg.norm(np.where(finite[:, None], x, 0.0), axis=1) > blowup)


def _hermite(x0: np.ndarray, f0: np.ndarray, x1: np.ndarray, f1: np.ndarray, h: float, theta: float) -> np.ndarray:
    """The cubic Hermite interpolant of a step of length h at x(t0 + theta h): 4th order, as RK4."""
    t2, t3 = theta * theta, theta * theta * theta
    return ((2 * t3 - 3 * t2 + 1) * x0 + (t3 - 2 * t2 + theta) * h * f0 + (3 * t2 - 2 * t3) * x1
            + (t3 - t2) * h * f1)


def _rk4_outputs(t_out: np.ndarray, dt: float) -> tuple[dict[int, list[int]], dict[int, list[tuple[int, float]]]]:
    """Which output falls on which step (within rounding), and which inside which step (with its
    fraction of the step)."""
    s = np.asarray(t_out, dtype=np.float64) / dt
    near = np.rint(s)
    on_grid = np.abs(s - near) <= 1e-9 * np.maximum(1.0, np.abs(s))
    at: dict[int, list[int]] = {}
    inside: dict[int, list[tuple[int, float]]] = {}
    for k in range(s.size):
        if on_grid[k]:
            at.setdefault(int(near[k]), []).append(k)
        else:
            n = int(np.floor(s[k]))
            inside.setdefault(n, []).append((k, float(s[k] - n)))
    return at, inside


def rk4(f: Field, x0: np.ndarray, t_final: float, dt: float, t_out: np.ndarray,
        blowup: float = 1e6, stop: Callable[[np.ndarray], np.ndarray] | None = None) -> Solution:
    """Fixed-step RK4 with outputs at t_out: an output on the step grid (within rounding) is the
    step's state; one between two steps is the cubic Hermite interpolant of the step (the states
    and fields at both ends; 4th order like the method), which costs one more field evaluation
    for that step, reused as the next step's first stage."""
    n_steps = int(round(t_final / dt))
    x = np.array(x0, dtype=np.float64)
    b = x.shape[0]
    out = np.full((t_out.size, b, x.shape[1]), np.nan)
    alive = np.ones(b, dtype=bool)
    stopped = np.full(b, np.inf)
    reason = np.array([""] * b, dtype=object)
    at, inside = _rk4_outputs(t_out, dt)
    f_next = np.zeros_like(x)      # F at the current state, where already evaluated
    have_next = np.zeros(b, dtype=bool)
    evals = 0
    for step in range(n_steps + 1):
        for k in at.get(step, ()):
            out[k, alive] = x[alive]
        if step == n_steps or not alive.any():
            break
        every = alive.all()  # the common case: the states without a gather and a scatter (the same numbers)
        xa = x if every else x[alive]
        if have_next[alive].all():
            k1 = f_next[alive]  # a copy: f_next is written below while k1 is still needed
        else:
            k1 = f(xa)
            evals += xa.shape[0]
        have_next[:] = False
        k2 = f(xa + 0.5 * dt * k1)
        k3 = f(xa + 0.5 * dt * k2)
        k4 = f(xa + dt * k3)
        evals += 3 * xa.shape[0]
        if every:
            x = xa + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        else:
            x[alive] = xa + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t_now = (step + 1) * dt
        idx = np.flatnonzero(alive)
        bad = _bad(x if every else x[idx], blowup)
        if bad.any():
            stopped[idx[bad]], reason[idx[bad]], alive[idx[bad]] = t_now, "blow-up", False
        if step in inside:  # outputs inside this step, for the trajectories that finished it
            ok = ~bad
            f1 = f(x[idx[ok]])
            evals += int(ok.sum())
            f_next[idx[ok]], have_next[idx[ok]] = f1, True
            for k, theta in inside[step]:
                out[k, idx[ok]] = _hermite(xa[ok], k1[ok], x[idx[ok]], f1, dt, theta)
        if stop is not None:
            idx = np.flatnonzero(alive)
            s = stop(x[idx])
            if s.any():
                for k in at.get(step + 1, ()):  # the stopping state is still output
                    out[k, idx[s]] = x[idx[s]]
                stopped[idx[s]], reason[idx[s]], alive[idx[s]] = t_now, "stop", False
    return Solution(t_out, out, stopped, reason, evals, step)


def _initial_step(f: Field, x: np.ndarray, fx: np.ndarray, atol: float, rtol: float, t_final: float) -> np.ndarray:
    """A first step per trajectory from the field's scale (Hairer, Norsett & Wanner, Solving ODEs I,
    sec. II.4): one Euler probe, then a step whose local error is about the tolerance."""
    scale = atol + rtol * np.abs(x)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d0, d1 = np.max(np.abs(x) / scale, axis=1), np.max(np.abs(fx) / scale, axis=1)
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
        h0 = np.minimum(np.nan_to_num(h0, nan=1e-6, posinf=t_final), t_final)
        f1 = f(x + h0[:, None] * fx)
        d2 = np.max(np.abs(f1 - fx) / scale, axis=1) / h0
        big = np.maximum(d1, d2)
        h1 = np.where(big <= 1e-15, np.maximum(1e-6, h0 * 1e-3), (0.01 / big) ** 0.2)
    h = np.minimum(100 * h0, np.nan_to_num(h1, nan=1e-6, posinf=t_final))
    return np.clip(h, 1e-12, t_final)


def _dense(x0: np.ndarray, k: list[np.ndarray], h: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The 4th-order continuous extension of the Dormand-Prince step at fractions ``theta`` of it."""
    powers = theta[:, None] ** np.arange(1, 5)[None, :]              # (m, 4)
    weights = powers @ _P.T                                            # (m, 7)
    return x0 + h[:, None] * sum(weights[:, i, None] * k[i] for i in range(7) if _P[i].any())


def dopri5(f: Field, x0: np.ndarray, t_final: float, t_out: np.ndarray, rtol: float = 1e-6,
           atol: float = 1e-8, h0: float | None = None, h_min: float = 1e-10, blowup: float = 1e6,
           stop: Callable[[np.ndarray], np.ndarray] | None = None, max_steps: int = 1_000_000) -> Solution:
    """Adaptive Dormand-Prince 5(4), each trajectory with its own step.

    A step is accepted when every component's local error estimate is within
    ``atol + rtol * max(|x_old|, |x_new|)`` (a max norm, so no component may exceed the tolerance
    that an RMS norm would average away); the 5th-order solution is propagated and output times
    inside a step are filled from the method's own 4th-order dense output.  ``h0`` is the first
    step (default: chosen per trajectory from the field's scale).  The local control does not
    bound the global error: :func:`lipfit.dynamics.simulate.simulate` estimates that by a second solve."""
    x = np.array(x0, dtype=np.float64)
    b, n = x.shape
    t = np.zeros(b)
    out = np.full((t_out.size, b, n), np.nan)
    out[t_out == 0] = x
    next_out = np.searchsorted(t_out, 0.0, side="right") * np.ones(b, dtype=int)
    alive = np.ones(b, dtype=bool)
    stopped = np.full(b, np.inf)
    reason = np.array([""] * b, dtype=object)
    fx = f(x)
    evals = b
    if h0 is None:
        h = _initial_step(f, x, fx, atol, rtol, t_final)
        evals += b
    else:
        h = np.full(b, float(h0))
    accepted = rejected = 0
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
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            e = np.max(np.abs(err) / scale, axis=1)
        e = np.where(np.isfinite(e), e, np.inf)
        ok = e <= 1.0
        accepted += int(ok.sum())
        rejected += int((~ok).sum())
        with np.errstate(divide="ignore"):
            factor = np.clip(0.9 * np.where(e > 0, e, 1e-10) ** -0.2, 0.2, 10.0)
        factor = np.where(ok, factor, np.minimum(factor, 1.0))
        acc = idx[ok]
        if acc.size:
            t0, hh = t[acc], hs[ok, 0]
            t1 = t0 + hh
            ka = [kk[ok] for kk in k]
            end = np.searchsorted(t_out, t1 + 1e-12 * np.maximum(1.0, np.abs(t1)), side="right")
            while True:  # output times in (t0, t1], from the dense output
                need = np.flatnonzero(next_out[acc] < end)
                if need.size == 0:
                    break
                tr = acc[need]
                kout = next_out[tr]
                theta = np.clip((t_out[kout] - t0[need]) / hh[need], 0.0, 1.0)
                out[kout, tr] = _dense(xs[ok][need], [kk[need] for kk in ka], hh[need], theta)
                next_out[tr] += 1
            x[acc], t[acc], fx[acc] = x5[ok], t1, ka[6]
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
    return Solution(t_out, out, stopped, reason, evals, accepted, rejected)
