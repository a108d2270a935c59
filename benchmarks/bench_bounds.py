"""How much tighter the data-driven sup bound is than Corollary 1, on the built-in systems.

For each system: 500 uniform points (plus the 3x3x3 grid for the paper's system) on its default
domain, seed 0, an exact extension (Kirszbraun for vector fields, midpoint for scalar functions),
and optionally model files given on the command line (e.g. a LipNet from `make demo`).  Prints
Corollary 1, its tight global form, the certified maximum of b(x), the observed sup error
(dense points + local search) and the time of each bound, then a Markdown table.

    python benchmarks/bench_bounds.py [MODEL.h5 ...]
"""

from __future__ import annotations

import sys
import time

from _common import set_threads

from lipfit.bounds.stage import bound_model
from lipfit.data.sampling import plan_sample, sample
from lipfit.fitting.record import read_model
from lipfit.fitting.stage import fit
from lipfit.systems.registry import registered_systems


def row(label: str, rec) -> dict:
    t0 = time.perf_counter()
    b = bound_model(rec, check=True)
    dt = time.perf_counter() - t0
    data = b["sup_error_bound_data"]
    out = {"case": label, "n": rec.dataset.n_points, "corollary1": b["sup_error_bound"],
           "tight": b["sup_error_bound_tight"], "data": data["upper"], "data_lower": data["lower"],
           "cells": data["cells"], "observed": b["check"]["observed_sup_error"], "seconds": dt}
    print(f"{label}: Corollary 1 {out['corollary1']:.4g}, tight {out['tight']:.4g}, "
          f"data {out['data']:.4g} (b reaches {out['data_lower']:.4g}; {out['cells']} cells), "
          f"observed {out['observed']:.4g}; Cor.1 / data {out['corollary1'] / out['data']:.2f}x; "
          f"bound with check {dt:.1f} s", flush=True)
    return out


def main(argv: list[str]) -> None:
    set_threads()
    rows = []
    for name, system in registered_systems().items():
        if system.domain is None or system.known_lipschitz(system.domain) is None:
            continue  # l_g must be known exactly for a certified comparison
        grid = 3 if name == "paper" else None
        ds = sample(plan_sample(None, name, False, grid, 500, "uniform", None, 0))
        method = "kirszbraun" if ds.n_out > 1 else "midpoint"
        rows.append(row(f"{name} {method}", fit(ds, method)))
    for path in argv:
        rec, _ = read_model(path)
        rows.append(row(f"{path} ({rec.method})", rec))
    print("\n| case | N | Corollary 1 | tight | data (b) | observed | Cor.1 / data | s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['n']} | {r['corollary1']:.4g} | {r['tight']:.4g} | {r['data']:.4g} | "
              f"{r['observed']:.4g} | {r['corollary1'] / r['data']:.2f} | {r['seconds']:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
