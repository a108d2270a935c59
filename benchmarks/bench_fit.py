"""Fits of the paper's example (27 grid + 500 uniform points, seed 0) with default settings, and
the quality figures of the paper's Tables I and III: wall time, optimiser steps, train MSE and
Max, test MSE on 10,000 uniform points, certificate / L_data, and the CPU.  Run it alone (it
uses both cores).

Usage: python bench_fit.py [ROW ...] [--options JSON] [--seeds 0,1,2] [--time-limit S] [--label L]
                           [--traces FILE]
  ROW is METHOD[:LAYER][:RHO], for example p1, p1:orthogonal, p2:sandwich:0.05, p3::0, mse;
  "table1" = p1, p2 and p3 (rho 0.1, 0.05, 0) on Sandwich; "table3" = P1, and P2/P3 at
  rho 0.1, on Orthogonal and Spectral.  Default: p1.  --seeds repeats each row over training
  seeds; --time-limit stops each fit after S seconds (a time-limited model, measured as it
  stands).  One JSON object a fit, then a Markdown table of all of them.  Each record carries
  the fit's trace, (seconds since the start, train Max, phase) at every point the trainer
  recorded; --traces appends the records to FILE (JSON lines, read by plot_levers.py).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from _common import cpu_description, paper_data, set_threads

GROUPS = {
    "table1": ["p1", "p2::0.1", "p2::0.05", "p2::0", "p3::0.1", "p3::0.05", "p3::0"],
    "table3": [f"{m}:{layer}{'' if m == 'p1' else ':0.1'}" for layer in ("orthogonal", "spectral")
               for m in ("p1", "p2", "p3")],
}


def parse_row(row: str) -> tuple[str, str | None, float | None]:
    method, layer, rho = (row.split(":") + ["", ""])[:3]
    return method, (layer or ("sandwich" if method != "mse" else None)), (float(rho) if rho else None)


PHASES = {"warm_": "warm", "": "main", "polish_": "polish"}


def trace(history: dict, start: float) -> list[tuple[float, float, str]]:
    """(seconds since ``start``, train Max, phase) at every point of a fit's history, in time
    order: the warm start, the main phase (the AL's outer iterations or P3's Adam steps) and the
    polish each record their time and worst residual."""
    points = [(float(t) - start, float(m), phase) for prefix, phase in PHASES.items()
              for t, m in zip(history.get(prefix + "time", ()), history.get(prefix + "max_residual", ()))]
    return sorted(points)


def run(method: str, layer: str | None, rho: float | None, seed: int, extra: dict, ds, test) -> dict:
    from lipfit.fitting.backend import load_predictor
    from lipfit.fitting.stage import fit

    opts = {"seed": seed, **extra}
    if layer is not None:
        opts["layer"] = layer
    if rho is not None:
        opts["rho"] = rho
    t = time.perf_counter()
    rec = fit(ds, method, options=opts)
    wall = time.perf_counter() - t
    pred = load_predictor(rec)
    tr = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    te = np.linalg.norm(pred.predict(test.x) - test.y, axis=1)
    cert = pred.certified_lipschitz
    trainer = rec.config.get("trainer", {})
    return {
        "method": method, "layer": layer, "rho": rho, "seed": seed, "options": extra,
        "status": rec.status, "wall_s": round(wall, 1), "steps": trainer.get("step"),
        "phase_steps": trainer.get("phase_steps"), "L_data": ds.lipschitz_data,
        "train_mse": float((tr**2).mean()), "train_max": float(tr.max()),
        "test_mse": float((te**2).mean()), "test_max": float(te.max()),
        "certified": cert, "certified_over_L_data": None if cert is None else cert / ds.lipschitz_data,
        "cpu": cpu_description(), "trace": trace(rec.history, t),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rows", nargs="*", default=["p1"])
    ap.add_argument("--options", default="{}", help="extra fit options as JSON")
    ap.add_argument("--seeds", default="0", help="comma-separated training seeds")
    ap.add_argument("--time-limit", type=float, help="stop each fit after this many seconds")
    ap.add_argument("--label", default="", help="a name for this run's lever, stored in each record")
    ap.add_argument("--traces", help="append each record (with its trace) to this JSON-lines file")
    args = ap.parse_args()
    set_threads()
    rows = [r for name in args.rows for r in GROUPS.get(name, [name])]
    extra = json.loads(args.options)
    if args.time_limit is not None:
        extra["time_limit"] = args.time_limit
    seeds = [int(s) for s in args.seeds.split(",")]
    ds, test = paper_data(), paper_data(10_000, None, seed=1)
    results = []
    for row in rows:
        for seed in seeds:
            res = {"label": args.label, **run(*parse_row(row), seed, extra, ds, test)}
            results.append(res)
            print(json.dumps({k: v for k, v in res.items() if k != "trace"}), flush=True)
            if args.traces:
                with open(args.traces, "a") as f:
                    f.write(json.dumps(res) + "\n")
    print(f"\nCPU: {cpu_description()}\n")
    print("| row | seed | status | time (s) | steps | train MSE | train Max | test MSE | cert / L_data |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in results:
        ratio = "-" if r["certified_over_L_data"] is None else f"{r['certified_over_L_data']:.4f}"
        name = ":".join(str(v) for v in (r["method"], r["layer"], r["rho"]) if v is not None)
        print(f"| {name} | {r['seed']} | {r['status']} | {r['wall_s']} | {r['steps']} | {r['train_mse']:.2e} | "
              f"{r['train_max']:.2e} | {r['test_mse']:.2e} | {ratio} |")


if __name__ == "__main__":
    main()
