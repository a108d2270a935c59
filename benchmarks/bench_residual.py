"""Exact interpolation by residual extension (`fit --residual-extension`) on the paper's example:
for each model, the time to add the extension of its residuals, and the Table I figures of the
model and of the extended model side by side (train MSE and Max, test MSE and Max on 10,000
uniform points, certificate / L_data and its two parts), with the CPU.

Usage: python bench_residual.py [MODEL.h5 ...]
  Without model files it fits a short P1 (Sandwich, 300 steps, seed 0) of the paper's data first
  (so `make bench` stays short); give model files of the paper's data (27 grid + 500 uniform,
  seed 0) to measure those, e.g. a default P1 fit.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from _common import cpu_description, paper_data, set_threads


def figures(model, ds, test) -> dict:
    tr = np.linalg.norm(model.predict(ds.x) - ds.y, axis=1)
    te = np.linalg.norm(model.predict(test.x) - test.y, axis=1)
    return {"train_mse": float((tr**2).mean()), "train_max": float(tr.max()), "test_mse": float((te**2).mean()),
            "test_max": float(te.max()), "cert_over_L_data": model.certified_lipschitz / ds.lipschitz_data}


def main() -> None:
    import lipfit

    set_threads()
    test = paper_data(10_000, None, seed=1)
    if sys.argv[1:]:
        models = [(path, lipfit.load(path)) for path in sys.argv[1:]]
    else:
        t = time.perf_counter()
        net = lipfit.fit(paper_data(), method="p1", layer="sandwich", steps=300, seed=0)
        print(f"short P1 fit (300 steps): {time.perf_counter() - t:.1f} s", flush=True)
        models = [("p1 (300 steps)", net)]
    print(f"CPU: {cpu_description()}\n")
    print("| model | extension time (s) | train MSE | train Max | test MSE | test Max | cert / L_data (parts) |")
    print("|---|---|---|---|---|---|---|")
    for name, model in models:
        ds = model.dataset
        t = time.perf_counter()
        extended = model.with_residual_extension()
        seconds = time.perf_counter() - t
        parts = [p["certified_upper"] / ds.lipschitz_data for p in extended.certify(effort="quick")["lipschitz"]["parts"]]
        for label, m, took, split in ((name, model, "–", ""), (f"{name} + residual extension", extended,
                                                                 f"{seconds:.2f}", f" ({parts[0]:.4f} + {parts[1]:.4f})")):
            f = figures(m, ds, test)
            print(f"| {label} | {took} | {f['train_mse']:.2e} | {f['train_max']:.2e} | {f['test_mse']:.3e} | "
                  f"{f['test_max']:.3f} | {f['cert_over_L_data']:.4f}{split} |", flush=True)


if __name__ == "__main__":
    main()
