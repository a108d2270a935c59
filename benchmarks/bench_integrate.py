"""Accuracy of `simulate`'s integrators against a tight reference, side by side with scipy's RK45
(the same Dormand-Prince pair, one step size for the whole batch) and torchdiffeq's dopri5 when it
is installed (``pip install torchdiffeq``; not a lipfit dependency).

Field: a 6x128 tanh network R^3 -> R^3 with fixed random weights (N(0, 1/fan_in), seed 0), and the
same with every weight x5 (stiffer); 500 initial conditions uniform in the paper's box, 10 s,
rtol 1e-6, atol 1e-9, 1,001 output times.  Reference: scipy DOP853 at rtol 1e-12, atol 1e-14.
Prints, per solver: the largest error on the output grid, the largest error at t = 10, field
evaluations (points) and wall time.  Run it alone.

Usage: python bench_integrate.py [--n 500] [--t-final 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import set_threads
from scipy.integrate import solve_ivp

from lipfit.domain import Box
from lipfit.dynamics.integrators import dopri5, rk4

BOX = Box((-2.0, -10.0, -2.0), (2.0, 10.0, 2.0))


def tanh_field(gain: float, width: int = 128, depth: int = 6, seed: int = 0):
    rng = np.random.default_rng(seed)
    sizes = [3] + [width] * depth + [3]
    layers = [(gain * rng.normal(0, 1 / np.sqrt(a), (a, b)), gain * rng.normal(0, 0.1, b)) for a, b in zip(sizes, sizes[1:])]

    def f(x: np.ndarray) -> np.ndarray:
        h = x
        for i, (w, c) in enumerate(layers):
            h = h @ w + c
            if i < len(layers) - 1:
                h = np.tanh(h)
        return h

    return f, layers


def batch_rhs(f, n: int):
    count = [0]

    def rhs(_t, v):
        count[0] += v.size // n
        return f(v.reshape(-1, n)).ravel()

    return rhs, count


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--t-final", type=float, default=10.0)
    args = ap.parse_args()
    set_threads()
    rtol, atol = 1e-6, 1e-9
    x0 = BOX.lo + np.random.default_rng(1).random((args.n, 3)) * BOX.widths
    t_out = np.linspace(0, args.t_final, 1001)
    try:
        import torch
        import torchdiffeq
    except ImportError:
        torchdiffeq = None
    for gain in (1.0, 5.0):
        f, layers = tanh_field(gain)
        rhs, _ = batch_rhs(f, 3)
        t = time.perf_counter()
        ref = solve_ivp(rhs, (0, args.t_final), x0.ravel(), method="DOP853", t_eval=t_out, rtol=1e-12, atol=1e-14)
        ref_x = ref.y.T.reshape(t_out.size, args.n, 3)
        print(f"\nfield 6x128 tanh, weights x{gain:g}: reference DOP853 in {time.perf_counter() - t:.1f} s", flush=True)

        def report(name, x, evals, wall):
            err = np.linalg.norm(x - ref_x, axis=2)
            print(f"  {name:34s} grid max {np.nanmax(err):.2e}  t_end max {np.nanmax(err[-1]):.2e}  "
                  f"evals {evals:>10,}  {wall:6.1f} s", flush=True)

        t = time.perf_counter()
        sol = dopri5(f, x0, args.t_final, t_out, rtol, atol)
        report("lipfit dopri5 (per trajectory)", sol.x, sol.n_evals, time.perf_counter() - t)
        t = time.perf_counter()
        sol = rk4(f, x0, args.t_final, 0.01, t_out)
        report("lipfit rk4 dt=0.01", sol.x, sol.n_evals, time.perf_counter() - t)
        rhs, count = batch_rhs(f, 3)
        t = time.perf_counter()
        s = solve_ivp(rhs, (0, args.t_final), x0.ravel(), method="RK45", t_eval=t_out, rtol=rtol, atol=atol)
        report("scipy RK45 (one step for all)", s.y.T.reshape(t_out.size, args.n, 3), count[0], time.perf_counter() - t)
        if torchdiffeq is not None:
            tl = [(torch.tensor(w), torch.tensor(c)) for w, c in layers]
            calls = [0]

            def tf(_t, h):
                calls[0] += h.shape[0]
                for i, (w, c) in enumerate(tl):
                    h = h @ w + c
                    if i < len(tl) - 1:
                        h = torch.tanh(h)
                return h

            t = time.perf_counter()
            with torch.no_grad():
                y = torchdiffeq.odeint(tf, torch.tensor(x0), torch.tensor(t_out), rtol=rtol, atol=atol, method="dopri5")
            report("torchdiffeq dopri5 (one step)", y.numpy(), calls[0], time.perf_counter() - t)
        else:
            print("  torchdiffeq not installed: its row is left out")


if __name__ == "__main__":
    main()
