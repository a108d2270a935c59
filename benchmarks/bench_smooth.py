"""The ``smooth`` method (C^{1,1} interpolation) against first-order models and peers, with the CPU.

1. The paper's example (27 grid + 500 uniform, seed 0; its field is quadratic): smooth with the
   default quadratic trend and with ``trend: none`` (the pure minimal-curvature extension), the
   midpoint extension: fit seconds, test MSE at 2,000 uniform points, the certified gradient
   constant, prediction speed, and median bars (first order; with M = (1 + sqrt 5)/2) at 10,000
   points with their violations against the true field.
2. Friedman #1 (scikit-learn's generator, 10 inputs, uniform noise +-0.5, N = 400, 2,000 test
   points): smooth with eps = 0.5 (the cone-program jet: about 18 minutes), the midpoint extension
   (eps = 0.5; and in the cross-validated weighted l2 metric), and a Gaussian process (ARD RBF +
   white noise, its hyperparameters by marginal likelihood): MSE to the noisy test targets and
   to the clean truth (the target compares the latter), fit seconds.
3. scikit-learn's diabetes data (10 inputs, 442 rows; 5-fold cross-validated MSE): smooth,
   midpoint, RidgeCV.
4. A smooth 3-D truth at N = 1,000 (both jets) and N = 10,000 (the local-fit jet, what
   ``jet`` auto takes there): fit seconds, certified Lip(grad F), the data's lower bound on the
   truth's, test MSE at 2,000 uniform points and predictions a second.
5. A learned metric: a 4-input truth that ignores two inputs, N = 300, smooth in plain l2 and
   with ``--input-weights auto``: fit seconds, test MSE, the certified constant, the weights.

    python benchmarks/bench_smooth.py [paper large metric friedman diabetes]

(the parts named, default all; the 10-input parts solve cone programs of minutes each: Friedman
about 18 minutes, diabetes five folds of the same size)
"""

from __future__ import annotations

import sys
import time

import numpy as np
from _common import cpu_description, paper_data, set_threads, target

from lipfit.data.dataset import from_arrays
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit
from lipfit.predict.stage import evaluate_points, prepare_predictions
from lipfit.systems.registry import evaluate, registered_systems

M_PAPER = (1 + 5 ** 0.5) / 2


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def paper() -> None:
    ds = paper_data()
    rng = np.random.default_rng(1)
    test = ds.box.lo + rng.random((2000, 3)) * ds.box.widths
    q = ds.box.lo + rng.random((10_000, 3)) * ds.box.widths
    truth_t = evaluate(registered_systems()["paper"], test)
    truth_q = evaluate(registered_systems()["paper"], q)
    print("| paper's example (N = 527) | fit (s) | test MSE | Lip(grad) certified | predictions/s | median bar 1st -> "
          "with 2nd order | violations |")
    print("|---|---|---|---|---|---|---|")
    for label, method, options in (("smooth (quadratic trend)", "smooth", {}),
                                   ("smooth (trend none)", "smooth", {"trend": "none"}),
                                   ("midpoint", "midpoint", {})):
        rec, t_fit = _timed(lambda: fit(ds, method, None, options))
        pred = load_predictor(rec)
        yt, t_pred = _timed(lambda: pred.predict(test))
        mse = float(np.mean(np.sum((yt - truth_t) ** 2, axis=1)))
        first = evaluate_points(prepare_predictions(rec, True, pred=pred), q)
        both = evaluate_points(prepare_predictions(rec, True, pred=pred, hessian_bound=M_PAPER), q)
        err = np.linalg.norm(both.y - truth_q, axis=1)
        grad = pred.certified_gradient_lipschitz
        print(f"| {label} | {t_fit:.1f} | {mse:.3g} | {'–' if grad is None else f'{grad:.6g}'} | "
              f"{test.shape[0] / t_pred:,.0f} | {np.median(first.bound):.3g} -> {np.median(both.bound):.3g} | "
              f"{int((err > both.bound).sum())} of {q.shape[0]} |", flush=True)
        if label == "smooth (quadratic trend)":
            ctx, t_prep = _timed(lambda: prepare_predictions(rec, True, pred=pred, hessian_bound=M_PAPER))
            _, t_bars = _timed(lambda: evaluate_points(ctx, q))
            print(f"predictions with first- and second-order bars at {q.shape[0]:,} points: {t_bars:.2f} s "
                  f"({q.shape[0] / t_bars:,.0f}/s; the bars' set-up, once: {t_prep:.2f} s)")
            target("smooth on the paper's example: test MSE", mse, 1e-4)
            target("... fit seconds (N = 527)", t_fit, 10.0, " s")
            target("... predictions with bars a second", q.shape[0] / t_bars, 5000, "/s", higher_is_better=True)
            target("... median bar, first order over second order", float(np.median(first.bound) / np.median(both.bound)),
                   5.0, "x", higher_is_better=True)
            target("... bars violated at 10,000 points", int((err > both.bound).sum()), 0)


def friedman() -> None:
    from sklearn.datasets import make_friedman1
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    x, clean = make_friedman1(n_samples=2400, n_features=10, noise=0.0, random_state=0)
    noise = np.random.default_rng(0).uniform(-0.5, 0.5, clean.shape)
    y = clean + noise
    xt, yt, ct = x[400:], y[400:], clean[400:]
    x, y = x[:400], y[:400]
    print("\n| Friedman #1 (N = 400, noise +-0.5) | fit (s) | test MSE (noisy targets) | MSE to the clean truth |")
    print("|---|---|---|---|")
    ds = from_arrays(x, y, {"bounds": {f"x{j + 1}": [0, 1] for j in range(10)}}, 0.5)
    mse = {}
    for label, method, options in (("smooth eps = 0.5 (cone-program jet)", "smooth", {"eps": 0.5, "jet": "program"}),
                                   ("midpoint eps = 0.5", "midpoint", {"eps": 0.5}),
                                   ("midpoint, weighted l2 auto", "midpoint", {"metric": "l2", "input_weights": "auto"})):
        rec, t_fit = _timed(lambda: fit(ds, method, None, options))
        p = load_predictor(rec).predict(xt)[:, 0]
        mse[label] = float(np.mean((p - ct) ** 2))
        print(f"| {label} | {t_fit:.1f} | {np.mean((p - yt) ** 2):.3f} | {mse[label]:.3f} |", flush=True)
    kernel = ConstantKernel() * RBF(np.ones(10)) + WhiteKernel(0.1)
    gp, t_fit = _timed(lambda: GaussianProcessRegressor(kernel, normalize_y=True, random_state=0).fit(x, y))
    p = gp.predict(xt)
    gp_mse = float(np.mean((p - ct) ** 2))
    print(f"| Gaussian process (ARD RBF + white) | {t_fit:.1f} | {np.mean((p - yt) ** 2):.3f} | {gp_mse:.4f} |", flush=True)
    target("Friedman #1: smooth's MSE to the clean truth over the GP's", mse["smooth eps = 0.5 (cone-program jet)"] / gp_mse,
           3.0, "x")


def diabetes() -> None:
    from sklearn.datasets import load_diabetes
    from sklearn.linear_model import RidgeCV
    from sklearn.model_selection import KFold

    x, y = load_diabetes(return_X_y=True)
    folds = list(KFold(5, shuffle=True, random_state=0).split(x))
    print("\n| diabetes (442 rows, 5-fold CV) | CV MSE |")
    print("|---|---|")

    def cv(predict_fold) -> float:
        return float(np.mean([np.mean((predict_fold(tr, te) - y[te]) ** 2) for tr, te in folds]))

    def lipfit_fold(method, options):
        def run(tr, te):
            ds = from_arrays(x[tr], y[tr])
            return load_predictor(fit(ds, method, None, options)).predict(x[te])[:, 0]
        return run

    scores = {}
    for label, method in (("smooth", "smooth"), ("midpoint", "midpoint")):
        scores[method] = cv(lipfit_fold(method, {}))
        print(f"| {label} | {scores[method]:.0f} |", flush=True)
    ridge = cv(lambda tr, te: RidgeCV(np.logspace(-4, 2, 30)).fit(x[tr], y[tr]).predict(x[te]))
    print(f"| RidgeCV | {ridge:.0f} |")
    target("diabetes: smooth CV MSE over RidgeCV's", scores["smooth"] / ridge, 1.0, "x")


def smooth_truth(z: np.ndarray) -> np.ndarray:
    """A smooth 3-D field: Lip(grad) at most 1 + 0.3 (the trig terms' Hessian is diagonal with
    entries at most 1 in modulus; the x3^2 / 2 and 0.3 x1 x2 terms add a constant Hessian)."""
    return np.sin(z[:, 0]) + np.cos(z[:, 1]) + 0.5 * z[:, 2] ** 2 + 0.3 * z[:, 0] * z[:, 1]


def large() -> None:
    rng = np.random.default_rng(0)
    box = {"bounds": {f"x{j + 1}": [-2, 2] for j in range(3)}}
    test = rng.uniform(-2, 2, (2000, 3))
    print("\n| smooth 3-D truth | jet | fit (s) | Lip(grad F) certified | data's lower bound | test MSE | predictions/s |")
    print("|---|---|---|---|---|---|---|")
    for n, jet in ((1000, "local"), (1000, "program"), (10_000, "local")):
        x = np.random.default_rng(n).uniform(-2, 2, (n, 3))
        ds = from_arrays(x, smooth_truth(x)[:, None], box)
        rec, t_fit = _timed(lambda: fit(ds, "smooth", None, {"jet": jet}))
        pred = load_predictor(rec)
        yt, t_pred = _timed(lambda: pred.predict(test))
        mse = float(np.mean((yt[:, 0] - smooth_truth(test)) ** 2))
        print(f"| N = {n:,} | {jet} | {t_fit:.1f} | {pred.certified_gradient_lipschitz:.4g} | "
              f"{rec.config['gradient_lipschitz_lower_bound']:.4g} | {mse:.3g} | {test.shape[0] / t_pred:,.0f} |", flush=True)


def metric() -> None:
    """A learned metric: 4 inputs, the truth varies fast in x1, slowly in x2, not in x3 and x4."""
    rng = np.random.default_rng(0)

    def truth(z: np.ndarray) -> np.ndarray:
        return np.sin(3 * z[:, 0]) * np.cos(z[:, 1]) + 0.5 * z[:, 1] ** 2

    x, xt = rng.uniform(-1, 1, (300, 4)), rng.uniform(-1, 1, (2000, 4))
    ds = from_arrays(x, truth(x)[:, None])
    print("\n| 4 inputs, two irrelevant, N = 300 | fit (s) | test MSE | Lip(grad F) certified (its metric) | weights |")
    print("|---|---|---|---|---|")
    for label, options in (("smooth, plain l2", {}), ("smooth, weighted l2 auto", {"metric": "l2", "input_weights": "auto"})):
        rec, t_fit = _timed(lambda: fit(ds, "smooth", None, options))
        p = load_predictor(rec).predict(xt)[:, 0]
        w = rec.config["metric"]["weights"]
        print(f"| {label} | {t_fit:.1f} | {np.mean((p - truth(xt)) ** 2):.3g} | {rec.config['gradient_lipschitz']:.3g} | "
              f"{'1' if w is None else ', '.join(f'{v:.3g}' for v in w)} |", flush=True)


#: the parts, by name, in the order they run
PARTS = {"paper": paper, "large": large, "metric": metric, "friedman": friedman, "diabetes": diabetes}


def main() -> None:
    names = sys.argv[1:] or list(PARTS)
    unknown = [n for n in names if n not in PARTS]
    if unknown:
        sys.exit(f"unknown part(s) {', '.join(unknown)}; valid: {', '.join(PARTS)}")
    set_threads()
    print(f"CPU: {cpu_description()}\n")
    for name in names:
        PARTS[name]()


if __name__ == "__main__":
    main()
