"""Second-order bars (``--hessian-bound M``) on the paper's example, and their speed.

1. The paper's data (3x3x3 grid + 500 uniform, seed 0; N = 527), the midpoint extension and a
   LipNet P1 (short settings, as `make demo`; ``--no-lipnet`` skips it), M = (1 + sqrt 5)/2 (the
   norm of the paper field's constant second derivative), l_g the system's known constant:
   median pointwise bar, first order and with the second-order bar, at 100,000 uniform points
   of D, and the violations against the true field there.
2. Speed: the midpoint extension on 10,000 uniform points of the paper's box, predict with
   bars at 20,000 points, first order only and with the second-order bar (the one-off
   preparation, the leave-one-out lower bound on M, timed apart).

    python benchmarks/bench_second_order.py [--no-lipnet]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from _common import ROOT, paper_data, set_threads

from lipfit.fitting.stage import fit
from lipfit.predict.stage import evaluate_points, prepare_predictions
from lipfit.systems.registry import evaluate, registered_systems

M_PAPER = (1 + 5 ** 0.5) / 2

BOX = ROOT / "examples" / "box.yaml"


def bars(label: str, rec, q: np.ndarray, truth: np.ndarray) -> None:
    first = evaluate_points(prepare_predictions(rec, True), q)
    t0 = time.perf_counter()
    ctx = prepare_predictions(rec, True, hessian_bound=M_PAPER)
    both = evaluate_points(ctx, q)
    dt = time.perf_counter() - t0
    err = np.linalg.norm(both.y - truth, axis=1)
    med1, med2 = float(np.median(first.bound)), float(np.median(both.bound))
    print(f"{label}: l_g {first.l_g:.4g} ({first.l_g_source}), M {M_PAPER:.4f} (data imply M >= "
          f"{ctx.curvature.lower.value:.4f}); median bar {med1:.4g} -> {med2:.4g} ({med1 / med2:.2f}x narrower), "
          f"median error {float(np.median(err)):.3g}; violations: first order "
          f"{int((err > first.bound).sum())}, with second order {int((err > both.bound).sum())} of {q.shape[0]}; "
          f"certified {bool(both.certified)}; {dt:.1f} s", flush=True)


def speed() -> None:
    from lipfit.data.sampling import plan_sample, sample
    from lipfit.domain import load_domain

    spec = load_domain(str(BOX))
    ds = sample(plan_sample(spec, "paper", False, None, 10_000, "uniform", None, 1))
    rec = fit(ds, "midpoint")
    q = ds.box.lo + np.random.default_rng(2).random((20_000, 3)) * ds.box.widths
    ctx1 = prepare_predictions(rec, True)
    t0 = time.perf_counter()
    evaluate_points(ctx1, q)
    t1 = time.perf_counter() - t0
    t0 = time.perf_counter()
    ctx = prepare_predictions(rec, True, hessian_bound=M_PAPER)
    t_prep = time.perf_counter() - t0
    t0 = time.perf_counter()
    evaluate_points(ctx, q)
    t2 = time.perf_counter() - t0
    print(f"N = 10,000, 20,000 queries: first-order bars {q.shape[0] / t1:,.0f} points/s; with second-order bars "
          f"{q.shape[0] / t2:,.0f} points/s (triangulation and lower bound on M, once: {t_prep:.1f} s)", flush=True)


def main() -> None:
    set_threads()
    ds = paper_data()
    q = ds.box.lo + np.random.default_rng(7).random((100_000, 3)) * ds.box.widths
    truth = evaluate(registered_systems()["paper"], q)
    bars("midpoint extension, N = 527", fit(ds, "midpoint"), q, truth)
    if "--no-lipnet" not in sys.argv:
        t0 = time.perf_counter()
        rec = fit(ds, "p1", None, {"layer": "sandwich", "seed": 0, "warm_steps": 200, "outer": 1, "polish": 10})
        print(f"(P1 fitted in {time.perf_counter() - t0:.0f} s)", flush=True)
        bars("LipNet P1 (short fit), N = 527", rec, q, truth)
    speed()


if __name__ == "__main__":
    main()
