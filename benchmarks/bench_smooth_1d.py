"""A smooth 1-D truth: the `smooth` fit's certified first- and second-order bars beside a Gaussian
process's 2-sigma band (the README's figure).

g(x) = sin(2x) + 0.3x on D = [-2, 2]: |g'| <= 2.3 = l_g and |g''| <= 4 = M, both proven by hand
(|d/dx sin 2x| <= 2, |d^2/dx^2 sin 2x| <= 4).  Twelve noise-free uniform points (seed 0).  The
`smooth` fit's bars: first order with l_g (``predict(return_bound=True, lg=2.3)``) and with the
second-order bar where tighter (``hessian_bound=4``); scikit-learn's GaussianProcessRegressor
(RBF kernel with a fitted length scale, normalised outputs) for its mean and mean +- 2 sigma.
Prints each one's test MSE, median bar or band half-width and its violations (points where the
truth leaves it) over 2,001 grid points, and with ``--plot PATH`` writes the figure.

    python benchmarks/bench_smooth_1d.py [--plot docs/smooth_1d.png]
"""

from __future__ import annotations

import sys

import numpy as np
from _common import cpu_description

import lipfit

LG, M = 2.3, 4.0


def truth(x: np.ndarray) -> np.ndarray:
    return np.sin(2 * x) + 0.3 * x


def main() -> None:
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(-2, 2, 12))[:, None]
    ds = lipfit.from_arrays(x, truth(x), domain={"bounds": {"x": [-2.0, 2.0]}}, noise_bound=0.0)
    model = lipfit.fit(ds, "smooth")
    q = np.linspace(-2, 2, 2001)[:, None]
    g = truth(q)[:, 0]
    y, first, ok1 = model.predict(q, return_bound=True, lg=LG)
    _, second, ok2 = model.predict(q, return_bound=True, lg=LG, hessian_bound=M)
    f = y[:, 0]
    rows = {"smooth, first-order bar (l_g)": (f, first, ok1), "smooth, with the second-order bar (M)": (f, second, ok2)}
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    gp = GaussianProcessRegressor(ConstantKernel(1.0, (1e-2, 1e2)) * RBF(1.0, (1e-2, 1e2)), normalize_y=True,
                                  n_restarts_optimizer=5,
                                  random_state=0).fit(x, truth(x)[:, 0])
    mean, std = gp.predict(q, return_std=True)
    rows["Gaussian process, 2 sigma (not a bound)"] = (mean, 2 * std, np.zeros(q.shape[0], dtype=bool))
    print(f"g = sin(2x) + 0.3x on [-2, 2], 12 points; {cpu_description()}")
    print("| model and bar | test MSE | median half-width | grid points outside | certified |")
    print("|---|---|---|---|---|")
    for name, (centre, half, certified) in rows.items():
        outside = int((np.abs(g - centre) > half).sum())
        print(f"| {name} | {_mse(centre, g):.3g} | {float(np.median(half)):.3g} | {outside} | "
              f"{'all' if certified.all() else 'no'} |")
    if "--plot" in sys.argv:
        plot(x, q[:, 0], g, rows, sys.argv[sys.argv.index("--plot") + 1])


def _mse(f: np.ndarray, g: np.ndarray) -> float:
    return float(((f - g) ** 2).mean())


def plot(x: np.ndarray, q: np.ndarray, g: np.ndarray, rows: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (f, first, _), (_, second, _), (mean, band, _) = rows.values()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    left, right = axes
    left.fill_between(q, f - first, f + first, color="tab:blue", alpha=0.15, label="certified, first order (l_g)")
    left.fill_between(q, f - second, f + second, color="tab:blue", alpha=0.4, label="certified, second order (M)")
    left.plot(q, f, color="tab:blue", lw=1.2, label="lipfit smooth fit")
    left.set_title(f"lipfit fit --method smooth: certified bars\ntest MSE {_mse(f, g):.2g}, median bar "
                   f"{np.median(first):.2g} (first order), {np.median(second):.2g} (second order)", fontsize=9)
    right.fill_between(q, mean - band, mean + band, color="tab:orange", alpha=0.3, label="GP mean ± 2σ (not a bound)")
    right.plot(q, mean, color="tab:orange", lw=1.2, label="GP mean")
    right.set_title(f"Gaussian process (scikit-learn, RBF)\ntest MSE {_mse(mean, g):.2g}, median 2σ {np.median(band):.2g} "
                    "(no guarantee)", fontsize=9)
    for ax in axes:
        ax.plot(q, g, "k--", lw=0.9, label="truth sin(2x) + 0.3x")
        ax.plot(x[:, 0], truth(x)[:, 0], "ko", ms=4, label="data (12 points)")
        ax.set_xlabel("x")
        ax.legend(fontsize=7, loc="upper left")
    left.set_ylim(-2.2, 2.2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
