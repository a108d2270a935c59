"""Adaptive sampling against fixed designs: the certified sup error bound against N.

For each system (the paper's example on examples/box.yaml; the pendulum on its default domain)
and the midpoint extension (the exact fit `sample --adaptive` refits by default):

1. Sobol at N0 (2,000 for the paper, 500 for the pendulum), seed 0: its certified sup bound is the
   target E.
2. The least Sobol N reaching E, by bisection on N (the bound is not monotone in N, so the
   bisection finds a crossing, reported with its bracket).
3. `sample --adaptive --target E` (batch 64 for the paper, 16 for the pendulum, start 2^(n+1)
   Sobol points): the points it used, and its history.
4. Uniform points at Sobol's N and at the adaptive N (seed 0), for comparison.
5. The Theorem-3 plan (`bound --plan --target E` of the adaptive model: uniform points that give
   a sup error <= E with probability 0.95).

Prints each figure, a Markdown table, and writes the curves (N, certified bound) of every design
to ``--plot PREFIX`` (PNG, if matplotlib is installed).

    python benchmarks/bench_adaptive.py [--plot docs/adaptive]
"""

from __future__ import annotations

import sys
import time

import numpy as np
import _common
from _common import ROOT, set_threads

import lipfit
from lipfit.bounds.stage import certified_sup_bound

BOX = ROOT / "examples" / "box.yaml"
CASES = [("paper", str(BOX), 2000, 64), ("pendulum", None, 500, 16)]


def bound_at(generator: str, domain, n: int, scheme: str) -> float:
    ds = lipfit.sample(domain, generator=generator, n=n, scheme=scheme, seed=0)
    return certified_sup_bound(lipfit.fit(ds, method="midpoint").record)["sup_error_bound_best"]


def sobol_needs(generator: str, domain, target: float, hi: int) -> tuple[int, int]:
    """The least N in a bisection with bound(N) <= target, and the largest N tried above it."""
    lo = 16
    while hi - lo > max(8, hi // 50):
        mid = (lo + hi) // 2
        if bound_at(generator, domain, mid, "sobol") <= target:
            hi = mid
        else:
            lo = mid
    return hi, lo


def main() -> None:
    set_threads()
    rows, curves = [], {}
    for name, domain, n0, batch in CASES:
        t0 = time.perf_counter()
        target = bound_at(name, domain, n0, "sobol")
        need, below = sobol_needs(name, domain, target, n0)
        ada = lipfit.sample(domain, generator=name, adaptive=True, target=target, batch=batch, max_n=4 * n0, seed=0)
        hist = ada.design["adaptive"]["history"]
        rec = lipfit.fit(ada, method="midpoint").record
        plan = lipfit.Model(rec).bound(target=target)["plan"]["n"]
        uni_same = bound_at(name, domain, need, "uniform")
        uni_ada = bound_at(name, domain, ada.n_points, "uniform")
        sob_ada = bound_at(name, domain, ada.n_points, "sobol")
        ratio = ada.n_points / need
        print(f"{name}: target E = {target:.4g} (Sobol at N = {n0}); Sobol needs N = {need} (fails at {below}); "
              f"adaptive reached {hist[-1]['bound']:.4g} with N = {ada.n_points} ({ratio:.2f}x Sobol's, "
              f"{len(hist)} fits); at that N Sobol gives {sob_ada:.4g}, uniform {uni_ada:.4g}; uniform at N = {need}: "
              f"{uni_same:.4g}; Theorem-3 plan: N = {plan}; {time.perf_counter() - t0:.0f} s", flush=True)
        rows.append((name, target, need, ada.n_points, ratio, plan, sob_ada, uni_ada))
        grid = sorted({int(v) for v in np.geomspace(32, max(need, ada.n_points) * 1.2, 7)})
        curves[name] = {"adaptive": [(h["n"], h["bound"]) for h in hist],
                        "sobol": [(k, bound_at(name, domain, k, "sobol")) for k in grid],
                        "uniform": [(k, bound_at(name, domain, k, "uniform")) for k in grid],
                        "target": target, "plan": plan}
    print("\n| system | target E (Sobol N0) | Sobol N for E | adaptive N | adaptive / Sobol | Theorem-3 plan N | "
          "Sobol at adaptive N | uniform at adaptive N |")
    print("|---|---|---|---|---|---|---|---|")
    for name, target, need, n_ada, ratio, plan, sob, uni in rows:
        print(f"| {name} | {target:.4g} | {need} | {n_ada} | {ratio:.2f} | {plan:,} | {sob:.4g} | {uni:.4g} |")
    for name, _, _, _, ratio, _, _, _ in rows:
        _common.target(f"sample --adaptive: points for Sobol's certified bound, over Sobol's ({name})", ratio, 0.5, "x")
    if "--plot" in sys.argv:
        plot(curves, sys.argv[sys.argv.index("--plot") + 1])


def plot(curves: dict, prefix: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 3.6))
    for ax, (name, c) in zip(np.atleast_1d(axes), curves.items()):
        for label, style in (("adaptive", "o-"), ("sobol", "s--"), ("uniform", "^:")):
            n, b = zip(*c[label])
            ax.plot(n, b, style, label=label, markersize=3)
        ax.axhline(c["target"], color="grey", lw=0.8, label="target E")
        ax.set(xscale="log", yscale="log", xlabel="N (points)", ylabel="certified sup error bound")
        ax.set_title(f"{name}, midpoint extension\n(Theorem-3 plan for E: N = {c['plan']:,})", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{prefix}.png", dpi=120)
    print(f"wrote {prefix}.png")


if __name__ == "__main__":
    main()
