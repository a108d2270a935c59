"""Noisy real data: lipfit's cross-validated fits beside scikit-learn baselines, in one process.

Data: scikit-learn's diabetes set (442 points, 10 inputs standardised on the training part,
75/25 split with random_state 0) and examples/own-data's noisy pendulum measurements (300 points,
noise bound 0.02 from its domain file, the same split).  lipfit: the exact midpoint interpolant
(eps = 0), then midpoint, McShane and Whitney with ``--eps auto``, midpoint with
``--lipschitz auto`` and with ``--input-weights auto`` (weighted l2 and l1; 5-fold CV, seed 0),
and a P3 LipNet with ``--eps auto``, in the plain and in a learned metric (its eps scored by the
midpoint extension; ``--steps`` as given, default 3000).  Baselines (scikit-learn extra):
ridge with a CV-chosen penalty, 10-nearest-neighbours, a Gaussian process (anisotropic RBF plus
white noise, hyperparameters by marginal likelihood).  Prints test MSE and fit time per row.

    python benchmarks/bench_noisy.py [--steps N] [--no-lipnet]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
from _common import set_threads

from lipfit.data.dataset import make_dataset
from lipfit.domain import Box
from lipfit.fitting.stage import fit

HERE = Path(__file__).resolve().parent


def diabetes():
    from sklearn.datasets import load_diabetes
    from sklearn.model_selection import train_test_split
    from sklearn.preprocessing import StandardScaler

    x, y = load_diabetes(return_X_y=True)
    xtr, xte, ytr, yte = train_test_split(x, y, test_size=0.25, random_state=0)
    sc = StandardScaler().fit(xtr)
    return "diabetes", sc.transform(xtr), sc.transform(xte), ytr, yte, None


def pendulum():
    from sklearn.model_selection import train_test_split

    with open(HERE.parent / "examples" / "own-data" / "measurements.csv") as fh:
        rows = list(csv.DictReader(fh))
    x = np.array([[float(r["theta"]), float(r["omega"])] for r in rows])
    y = np.array([float(r["accel"]) for r in rows])
    xtr, xte, ytr, yte = train_test_split(x, y, test_size=0.25, random_state=0)
    return "own-data pendulum", xtr, xte, ytr, yte, 0.02


def lipfit_rows(xtr, xte, ytr, yte, noise, steps, lipnet):
    from lipfit.fitting.backend import load_predictor

    ds = make_dataset(xtr, ytr[:, None], Box.bounding(xtr), noise_bound=noise)
    runs = [("midpoint, eps = 0 (interpolant)", "midpoint", {}),
            ("midpoint, --eps auto", "midpoint", {"eps": "auto", "seed": 0}),
            ("McShane, --eps auto", "mcshane", {"eps": "auto", "seed": 0}),
            ("Whitney, --eps auto", "whitney", {"eps": "auto", "seed": 0}),
            ("midpoint, --lipschitz auto", "midpoint", {"lipschitz": "auto", "seed": 0}),
            ("midpoint, --input-weights auto", "midpoint", {"input_weights": "auto", "seed": 0}),
            ("midpoint, --metric l1 --input-weights auto", "midpoint",
             {"metric": "l1", "input_weights": "auto", "seed": 0})]
    if lipnet:
        runs.append((f"LipNet P3 rho 0.1, --eps auto, {steps} steps", "p3",
                     {"eps": "auto", "rho": 0.1, "steps": steps, "seed": 0}))
        runs.append((f"LipNet P3 rho 0.1, --eps auto --input-weights auto, {steps} steps", "p3",
                     {"eps": "auto", "rho": 0.1, "steps": steps, "seed": 0, "input_weights": "auto"}))
    for label, method, opts in runs:
        t0 = time.perf_counter()
        rec = fit(ds, method, options=opts)
        dt = time.perf_counter() - t0
        mse = float(((load_predictor(rec).predict(xte)[:, 0] - yte) ** 2).mean())
        auto = rec.config.get("auto")
        note = (f"{auto['parameter']} = {auto['chosen']:.4g} (CV MSE {auto['cv_mse']:.4g})" if auto else "")
        weights = rec.config.get("input_weights_auto")
        if weights:
            w = np.asarray(weights["chosen"])
            note += (" " if note else "") + (f"weights (CV MSE {weights['cv_mse']:.4g}) relative: "
                                             + ", ".join(f"{v:.2g}" for v in w / w.max()))
        yield label, mse, dt, note


def baseline_rows(xtr, xte, ytr, yte):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.linear_model import RidgeCV
    from sklearn.neighbors import KNeighborsRegressor

    kernel = ConstantKernel() * RBF(length_scale=np.ones(xtr.shape[1])) + WhiteKernel()
    models = [("ridge (RidgeCV)", RidgeCV(alphas=np.logspace(-3, 3, 13))),
              ("10-nearest-neighbours", KNeighborsRegressor(10)),
              ("Gaussian process (RBF + white)", GaussianProcessRegressor(kernel, normalize_y=True, random_state=0))]
    for label, m in models:
        t0 = time.perf_counter()
        m.fit(xtr, ytr)
        dt = time.perf_counter() - t0
        yield label, float(((m.predict(xte) - yte) ** 2).mean()), dt, ""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--no-lipnet", action="store_true")
    args = ap.parse_args()
    set_threads()
    table = []
    for name, xtr, xte, ytr, yte, noise in (diabetes(), pendulum()):
        print(f"\n{name}: {len(ytr)} train / {len(yte)} test points, {xtr.shape[1]} inputs; "
              f"test variance {yte.var():.4g}", flush=True)
        for label, mse, dt, note in [*lipfit_rows(xtr, xte, ytr, yte, noise, args.steps, not args.no_lipnet),
                                     *baseline_rows(xtr, xte, ytr, yte)]:
            print(f"  {label}: test MSE {mse:.4g}, fit {dt:.2f} s {note}", flush=True)
            table.append((name, label, mse, dt, note))
    print("\n| data | model | test MSE | fit s | chosen |")
    print("|---|---|---|---|---|")
    for name, label, mse, dt, note in table:
        print(f"| {name} | {label} | {mse:.4g} | {dt:.2f} | {note} |")


if __name__ == "__main__":
    main()
