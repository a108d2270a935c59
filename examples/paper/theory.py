"""The paper's theory on its example, measured: the sup error's rate in N and a sample plan checked.

Usage (called by full.sh; each record is kept once written, so a rerun continues):
    python theory.py rate RESULTS_DIR [--n 100,300,...] [--method midpoint] [--seed 100]
    python theory.py noise RESULTS_DIR [--n 100,1000,10000] [--noise 1.0]
    python theory.py plan RESULTS_DIR [--target 10] [--delta 0.05]
    python theory.py explain RESULTS_DIR
    python theory.py theorem1 RESULTS_DIR
    python theory.py figure RESULTS_DIR FIGS_DIR

``rate``: for each N, N i.i.d. uniform points of the paper's system on its box
(examples/box.yaml; data seed SEED + N), fitted by METHOD (default the exact midpoint extension,
every N; a LipNet method at the N given), then
  * certified: Corollary 1 with the covering radius's certified upper end, and its tight form
    sup_x min_i [(l_f + l_g) ||x - x_i|| + r_i] (``lipfit bound``'s, without the data-driven cell
    search, whose cost is cells x N);
  * Theorem 3: the bound that holds with probability 0.95 over the uniform draw;
  * observed: the largest error against the true field on 20,000 uniform points and a local search;
into RESULTS_DIR/theory_rate_METHOD_N.json.  Theorem 3's shape is (log N / N)^(1/n), n = 3.

``noise``: Theorem 2's other term: the rate's draws at the N given (same data seeds) with every
output moved by at most NOISE (uniform in the ball), fitted by the midpoint extension within NOISE
of each output (eps = eps-bar = NOISE); the certified and observed errors as for ``rate``
(RESULTS_DIR/theory_noise_NOISE_N.json).  The paper: more data alone gives limited gains when
the noise is not also reduced, and vice versa.

``explain``: why the exact Kirszbraun interpolant, at the least constant, generalises far worse
than LipNet-P1 at nearly the same constant: on the paper's draw 0 (data.h5's recipe) and its test
set, each model's test error by distance to the nearest training input, and the error of its
directional derivatives (the slope along random unit directions over a step of 1e-3, against the
true field's) — a Lipschitz-minimal interpolant is only as accurate as its slopes between the
data (RESULTS_DIR/theory_explain.json).

``theorem1``: Theorem 1 for Table I's Kirszbraun row: the exact Lipschitz-minimal interpolant of
draw 0 (constant L_data), whose sup error is at most (L_data + l_g) h (Corollary 1 with l_f =
L_data, the covering radius's certified upper end), beside the observed sup error
(RESULTS_DIR/theory_theorem1.json).

``plan``: Theorem 3 read backwards: the least N whose high-probability bound is at most TARGET for
any interpolant with constant at most l_g (an exact extension has L = L_data <= l_g, so
c = 2 l_g and no residual), then that many uniform points sampled, fitted by the midpoint
extension, and its certified and observed errors measured (RESULTS_DIR/theory_plan.json).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from page_rows import BOUNDED  # this folder's page modules: one reading of the records
from page_theory import proposition1_records, rate_records, rate_shape
from scipy.spatial import cKDTree

import lipfit
from lipfit.bounds.stage import certified_sup_bound, generator_constant, plan_samples, probable_covering_radius
from lipfit.certify.truth import check_bound
from lipfit.exact.rigor import gamma, inflate
from lipfit.fitting.backend import load_predictor
from lipfit.systems.registry import registered_systems
from lipfit.systems.system import evaluate

HERE = Path(__file__).resolve().parent
BOX = HERE.parent / "box.yaml"
SIZES = (100, 300, 1000, 3000, 10_000, 30_000, 100_000)
DELTA = 0.05


def _measure(n: int, method: str, seed: int, options: dict, noise: float | None = None) -> dict:
    t0 = time.perf_counter()
    ds = lipfit.sample(str(BOX), n=n, seed=seed, noise=noise)
    model = lipfit.fit(ds, method=method, **options)
    fit_s = time.perf_counter() - t0
    rec = model.record
    pred = load_predictor(rec)
    sup = certified_sup_bound(rec, pred=pred, data_bound=False)
    system = registered_systems()[ds.generator]
    seen = check_bound(pred, system, ds.box, seed)
    prob = probable_covering_radius(ds.box, n, DELTA)
    # as `lipfit bound`'s probability bound: the certified function's residuals (the float ones rounded
    # up, plus the evaluation error) and the evaluation error once more
    charge = sup["evaluation_error"] or 0.0
    residual = float(np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1).max()) * (1 + gamma(ds.n_out + 3)) + charge
    theorem3 = inflate((sup["l_f"] + sup["l_g"]) * prob.covering_radius + ds.noise_bound + residual + charge, 5)
    return {"n": n, "method": method, "data_seed": seed, "noise": ds.noise_bound, "options": options, "l_f": sup["l_f"],
            "l_g": sup["l_g"], "l_g_source": sup["l_g_source"], "lipschitz_data": ds.lipschitz_data,
            "covering_radius": sup["covering_radius"], "corollary_1": sup["sup_error_bound"],
            "tight": sup["sup_error_bound_tight"], "theorem_3": theorem3, "theorem_3_delta": DELTA,
            "theorem_3_covering_radius": prob.covering_radius, "certified": sup["certified"],
            "observed_sup_error": seen["observed_sup_error"], "fit_seconds": round(fit_s, 1),
            "seconds": round(time.perf_counter() - t0, 1), "lipfit_version": lipfit.__version__}


def _write(path: Path, out: dict) -> None:
    """A record written whole (through a temporary file), so an interrupted run leaves none half-written."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)


def _each_size(results: Path, kind: str, sizes: list[int], measure) -> None:
    """RESULTS/theory_KIND_N.json = MEASURE(N) for each N of SIZES not recorded yet."""
    results.mkdir(parents=True, exist_ok=True)
    for n in sizes:
        path = results / f"theory_{kind}_{n}.json"
        if path.exists():
            continue
        out = measure(n)
        _write(path, out)
        print(f"{kind.replace('_', ' ')}, N = {n}: certified {out['corollary_1']:.4g} (tight {out['tight']:.4g}), "
              f"observed {out['observed_sup_error']:.4g}, {out['seconds']} s", flush=True)


def rate(results: Path, sizes: list[int], method: str, seed: int, options: dict) -> None:
    _each_size(results, f"rate_{method}", sizes, lambda n: _measure(n, method, seed + n, options))


def noise(results: Path, sizes: list[int], delta: float, seed: int) -> None:
    """Theorem 2's noise term measured: the rate's draws (same seeds) with every output moved by at
    most DELTA, fitted by the midpoint extension within DELTA of each (so eps = eps-bar = DELTA)."""
    _each_size(results, f"noise_{delta:g}", sizes,
               lambda n: _measure(n, "midpoint", seed + n, {"eps": delta}, noise=delta))


def plan(results: Path, target: float, seed: int) -> None:
    path = results / "theory_plan.json"
    if path.exists():
        return
    box = lipfit.sample(str(BOX), n=2, seed=seed).box
    lg = generator_constant(None, "paper", box, 0.0).value
    planned = plan_samples(box, 2 * lg, target, DELTA)
    out = _measure(planned.n, "midpoint", seed, {})
    out.update(target=target, planned_n=planned.n, plan_covering_radius=planned.covering_radius,
               plan_constant=2 * lg)
    _write(path, out)
    print(f"plan: target {target:g} needs N = {planned.n}; certified (Theorem 3) {out['theorem_3']:.4g}, "
          f"observed {out['observed_sup_error']:.4g}", flush=True)


EXPLAINED = {"kirszbraun": {}, "midpoint": {}, "p1": {"layer": "sandwich", "seed": 0}}


def explain(results: Path, seed: int = 0) -> None:
    path = results / "theory_explain.json"
    if path.exists():
        return
    ds = lipfit.sample(str(BOX), grid=3, n=500, seed=0)  # the page's draw 0
    test = lipfit.sample(str(BOX), n=10_000, seed=1)
    system = registered_systems()[ds.generator]
    dist = cKDTree(ds.x).query(test.x)[0]
    edges = np.quantile(dist, [0, 0.25, 0.5, 0.75, 1.0])
    rng = np.random.default_rng(seed)
    probe = test.x[:2000]
    u = rng.normal(size=probe.shape)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    step = 1e-3
    g0, g1 = evaluate(system, probe), evaluate(system, probe + step * u)
    out: dict = {"distance_quartiles": edges.tolist(), "models": {}, "step": step}
    for method, opts in EXPLAINED.items():
        t0 = time.perf_counter()
        model = lipfit.fit(ds, method=method, **opts)
        pred = load_predictor(model.record)
        err = np.linalg.norm(pred.predict(test.x) - test.y, axis=1) ** 2
        bins = [float(err[(dist >= lo) & (dist <= hi)].mean()) for lo, hi in zip(edges[:-1], edges[1:])]
        slope = (pred.predict(probe + step * u) - pred.predict(probe)) / step
        true = (g1 - g0) / step
        out["models"][method] = {
            "test_mse": float(err.mean()), "mse_by_distance_quartile": bins,
            "certified": model.certified_lipschitz, "lipschitz_data": ds.lipschitz_data,
            "slope_error_rms": float(np.sqrt((np.linalg.norm(slope - true, axis=1) ** 2).mean())),
            "slope_rms": float(np.sqrt((np.linalg.norm(slope, axis=1) ** 2).mean())),
            "true_slope_rms": float(np.sqrt((np.linalg.norm(true, axis=1) ** 2).mean())),
            "seconds": round(time.perf_counter() - t0, 1)}
        print(f"explain {method}: test MSE {err.mean():.3g}, by distance quartile "
              + ", ".join(f"{b:.3g}" for b in bins)
              + f"; slope error {out['models'][method]['slope_error_rms']:.3g}", flush=True)
    _write(path, out)


def theorem1(results: Path, seed: int = 0) -> None:
    path = results / "theory_theorem1.json"
    if path.exists():
        return
    t0 = time.perf_counter()
    ds = lipfit.sample(str(BOX), grid=3, n=500, seed=0)  # the page's draw 0
    rec = lipfit.fit(ds, method="kirszbraun").record
    pred = load_predictor(rec)
    sup = certified_sup_bound(rec, pred=pred, data_bound=False)
    seen = check_bound(pred, registered_systems()[ds.generator], ds.box, seed)
    out = {"lipschitz_data": ds.lipschitz_data, "l_f": sup["l_f"], "l_g": sup["l_g"], "l_g_source": sup["l_g_source"],
           "covering_radius": sup["covering_radius"], "bound": sup["sup_error_bound"], "certified": sup["certified"],
           "evaluation_error": sup["evaluation_error"], "observed_sup_error": seen["observed_sup_error"],
           "seconds": round(time.perf_counter() - t0, 1)}
    _write(path, out)
    print(f"Theorem 1, Kirszbraun: (L_data + l_g) h = {out['bound']:.4g}, observed {out['observed_sup_error']:.4g}",
          flush=True)


def figure(results: Path, figs: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs.mkdir(parents=True, exist_ok=True)
    proposition1_figure(results, figs, plt)
    rows = rate_records(results)
    if not rows:
        return
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for method, rs in rows.items():
        n = [r["n"] for r in rs]
        ax.loglog(n, [r["corollary_1"] for r in rs], "o-", label=f"{method}: certified (Corollary 1)")
        ax.loglog(n, [r["theorem_3"] for r in rs], "s:", label=f"{method}: Theorem 3 (prob. 0.95)")
        ax.loglog(n, [r["observed_sup_error"] for r in rs], "^--", label=f"{method}: observed sup error")
    ref = rows.get("midpoint") or next(iter(rows.values()))
    n = np.array([r["n"] for r in ref], dtype=float)
    scale = ref[-1]["corollary_1"] / rate_shape(n[-1])
    ax.loglog(n, [scale * rate_shape(v) for v in n], "k-", lw=0.8, label="(log N / N)^(1/3), through the last point")
    _finish(plt, fig, ax, ("N (uniform samples)", "sup error on D", "the paper's example: sup error against N"),
            figs / "theory_rate.png", legend=7)


def _finish(plt, fig, ax, labels: tuple[str, str, str], path: Path, legend: int, where: str = "best") -> None:
    """Axis labels and title (LABELS), a legend of font size LEGEND at WHERE, then PATH written and FIG closed."""
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(labels[2])
    ax.legend(fontsize=legend, loc=where)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def proposition1_figure(results: Path, figs: Path, plt) -> None:
    """figs/proposition1.png: `bound`'s simulation-error curves beside the largest observed error
    over the simulated trajectories, for every model of the page's BOUNDED with both records."""
    got = proposition1_records(results, BOUNDED)
    if not got:
        return
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for k, s, sim in got:
        seen = sim["max_error"]
        line = ax.semilogy(seen["t"][1:], seen["max"][1:], "o-", label=f"{k}: observed (largest)")[0]
        for c, style in (("contraction", "--"), ("gronwall", ":")):
            if c in s["curves"]:
                tag = "certified" if s["curves"][c]["certified"] else "not certified"
                ax.semilogy(s["t"][1:], s["curves"][c]["values"][1:], style, color=line.get_color(),
                            label=f"{k}: {c} ({tag})")
        if s.get("empirical"):
            ax.semilogy(s["t"][1:], s["empirical"][1:], "-.", color=line.get_color(), alpha=0.6,
                        label=f"{k}: contraction, delta observed (estimate)")
    ax.set_ylim(top=1e4)
    _finish(plt, fig, ax, ("t (s)", "||x_f(t) - x_g(t)||", "Proposition 1: simulation error and its bound"),
            figs / "proposition1.png", legend=5, where="center right")  # between the bounds and the errors


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("command", choices=("rate", "noise", "plan", "explain", "theorem1", "figure"))
    ap.add_argument("results", type=Path)
    ap.add_argument("figs", type=Path, nargs="?")
    ap.add_argument("--n", default=",".join(map(str, SIZES)))
    ap.add_argument("--method", default="midpoint")
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--target", type=float, default=10.0)
    ap.add_argument("--steps", type=int, default=None, help="a LipNet's --steps (rate only)")
    ap.add_argument("--noise", type=float, default=1.0, help="the noise bound (noise only)")
    args = ap.parse_args()
    if args.command == "rate":
        opts = {} if args.steps is None else {"steps": args.steps}
        rate(args.results, [int(v) for v in args.n.split(",")], args.method, args.seed, opts)
    elif args.command == "noise":
        noise(args.results, [int(v) for v in args.n.split(",")], args.noise, args.seed)
    elif args.command == "plan":
        plan(args.results, args.target, args.seed)
    elif args.command == "explain":
        explain(args.results)
    elif args.command == "theorem1":
        theorem1(args.results)
    else:
        figure(args.results, args.figs or args.results.parent / "figs")


if __name__ == "__main__":
    main()
