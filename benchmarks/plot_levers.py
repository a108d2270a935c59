"""Plot train Max against seconds, one curve per lever, from bench_fit.py's traces.

Usage: python plot_levers.py TRACES.jsonl [OUT.png]   (default docs/levers.png)

One panel a row (method and rho, in the order they first appear), one curve a lever (the
``--label`` of the bench_fit.py run, with its seed and test MSE); the paper's train Max and
the 180 s speed budget are drawn for reference.  Needs matplotlib (the ``plot`` extra).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from _common import ROOT

# the paper's Table I train Max (Sandwich LipNet)
PAPER_TRAIN_MAX = {("p1", None): 6.7e-5, ("p2", 0.1): 2.0e-4, ("p2", 0.05): 3.2e-4, ("p2", 0.0): 2.5e-3,
                   ("p3", 0.1): 5.0e-4, ("p3", 0.05): 6.8e-4, ("p3", 0.0): 1.4e-2}
SPEED_BUDGET_S = 180


def load(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def row_name(rec: dict) -> str:
    return rec["method"].upper() + ("" if rec["rho"] is None else f", rho = {rec['rho']:g}")


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = load(Path(sys.argv[1]))
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else ROOT / "docs" / "levers.png"
    rows = list(dict.fromkeys((r["method"], r["rho"]) for r in records))
    fig, axes = plt.subplots(1, len(rows), figsize=(6.5 * len(rows), 4.6), squeeze=False)
    for ax, row in zip(axes[0], rows):
        for rec in (r for r in records if (r["method"], r["rho"]) == row):
            t = [p[0] for p in rec["trace"]]
            m = [p[1] for p in rec["trace"]]
            label = f"{rec['label'] or 'default'} (seed {rec['seed']}; test MSE {rec['test_mse']:.2g})"
            ax.plot(t, m, label=label, lw=1.4)
        if row in PAPER_TRAIN_MAX:
            ax.axhline(PAPER_TRAIN_MAX[row], color="k", ls="--", lw=0.8, label="paper's train Max")
        ax.axvline(SPEED_BUDGET_S, color="grey", ls=":", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlabel("seconds (2-core CPU, 2 torch threads)")
        ax.set_ylabel("train Max  max_i ||f(x_i) - y_i||")
        ax.set_title(row_name(records[[(r["method"], r["rho"]) for r in records].index(row)]))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"LipNet trainer levers on the paper's data ({records[0]['cpu']})", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
