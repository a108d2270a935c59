"""Input metrics: accuracy and certified bars on inputs of unequal relevance, and exact L_data's
cost in l1 and l-inf beside l2.

1. A synthetic field with known per-input sensitivities: g(x) = sum_j a_j sin(x_j) on
   [-1, 1]^10 with a = (3, 2, 1, 0.5, 0.25, 0, 0, 0, 0, 0) (five inputs do nothing), noise
   uniform within 0.05 (the dataset's noise bound), 2,000 training and 2,000 test points.  The
   midpoint extension fitted within the noise (``--eps data``) in: the isotropic Euclidean norm,
   ``--input-weights std``, ``auto`` (l2 and l1) and the true relevance (weighted l1, w = a, with
   1e-3 for the irrelevant inputs).  Certified bars at the test points: isotropic with the
   Euclidean constant of g, ||a||_2; weighted l1 with the per-input ``--lg a`` converted exactly.
   Prints test MSE, the bars' median and how many test points fall outside their bar.
2. Exact L_data of N = 100,000 points in 3-D (a smooth field plus noise) in l2, l1 and l-inf:
   seconds and the ratio to l2, one process.

    python benchmarks/bench_metrics.py [--n-ldata 100000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import set_threads

from lipfit.data.dataset import make_dataset
from lipfit.data.lipdata import lipschitz_data
from lipfit.domain import Box
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit
from lipfit.metric import Metric
from lipfit.predict.stage import predict_with_bound

A = np.array([3.0, 2.0, 1.0, 0.5, 0.25, 0, 0, 0, 0, 0])
NOISE = 0.05


def truth(x: np.ndarray) -> np.ndarray:
    return (np.sin(x) * A).sum(axis=1, keepdims=True)


def synthetic(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, A.size))
    return x, truth(x) + rng.uniform(-NOISE, NOISE, (n, 1)), truth(x)


def relevance_section() -> None:
    xtr, ytr, _ = synthetic(2000, 0)
    xte, _, gte = synthetic(2000, 1)
    box = Box.from_arrays([-1.0] * A.size, [1.0] * A.size)
    ds = make_dataset(xtr, ytr, box, noise_bound=NOISE)
    true_w = ",".join(f"{v:g}" for v in np.where(A > 0, A, 1e-3))
    runs = [("isotropic l2", {}, float(np.linalg.norm(A)) * (1 + 1e-12)),
            ("l2, --input-weights std", {"input_weights": "std"}, None),
            ("l2, --input-weights auto", {"input_weights": "auto", "seed": 0}, None),
            ("l1, --input-weights auto", {"metric": "l1", "input_weights": "auto", "seed": 0}, tuple(A)),
            ("l1, true relevance w = a", {"metric": "l1", "input_weights": true_w}, tuple(A))]
    print(f"\nsynthetic: 10 inputs (5 irrelevant), noise within {NOISE}, 2000 train / 2000 test points")
    print("| metric | test MSE | fit s | bars: median | outside bar | chosen weights |")
    print("|---|---|---|---|---|---|")
    for label, opts, lg in runs:
        t0 = time.perf_counter()
        rec = fit(ds, "midpoint", options={"eps": "data", **opts})
        dt = time.perf_counter() - t0
        pred = load_predictor(rec).predict(xte)
        mse = float(((pred - gte) ** 2).mean())
        bars, outside = "-", "-"
        if lg is not None:
            res = predict_with_bound(rec, xte, True, lg)
            assert bool(res.certified_rows.all())
            bars = f"{float(np.median(res.bound)):.3g}"
            outside = str(int((np.abs(res.y - gte)[:, 0] > res.bound).sum()))
        w = rec.dataset.metric.weights
        chosen = "-" if w is None or "auto" not in str(opts.get("input_weights")) else \
            ", ".join(f"{v:.2g}" for v in np.asarray(w) / max(w))
        print(f"| {label} | {mse:.4g} | {dt:.2f} | {bars} | {outside} | {chosen} |", flush=True)


def ldata_section(n: int) -> None:
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, (n, 3))
    y = np.c_[np.sin(3 * x[:, 0]) * x[:, 1], np.cos(2 * x[:, 2])] + 0.01 * rng.standard_normal((n, 2))
    print(f"\nexact L_data, N = {n:,} in 3-D, 2 outputs")
    print("| metric | L_data | seconds | / l2 |")
    print("|---|---|---|---|")
    base = None
    for name in ("l2", "l1", "linf"):
        t0 = time.perf_counter()
        v = lipschitz_data(x, y, metric=Metric(name)).value
        dt = time.perf_counter() - t0
        base = base or dt
        print(f"| {name} | {v:.6g} | {dt:.2f} | {dt / base:.2f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-ldata", type=int, default=100_000)
    args = ap.parse_args()
    set_threads()
    relevance_section()
    ldata_section(args.n_ldata)


if __name__ == "__main__":
    main()
