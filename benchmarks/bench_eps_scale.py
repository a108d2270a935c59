"""`fit --eps` at scale: wall time and peak memory of the fit within a tolerance, against N.

For N in 5,000 ... 100,000 points of the paper's field in 3-D (uniform, seed 0), runs
`lipfit fit --method midpoint --eps 0.01` as a real subprocess (sample first, untimed) and
reports its wall time and peak RSS; then `certify` of the model (which re-derives the
envelopes' constant from the stored targets, the same pair maximum).  The pair maxima are exact
at every N (branch and bound above 2,000 points, the all-pairs value bit for bit).

    python benchmarks/bench_eps_scale.py [N ...]
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common

LIPFIT = [sys.executable, "-m", "lipfit"]


def timed(args: list[str]) -> tuple[float, float]:
    """Wall seconds and the child's peak RSS (GiB) of one lipfit command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    subprocess.run(LIPFIT + args, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return wall, max(peak, before) / 2**20  # ru_maxrss of children: the largest so far


def main() -> None:
    sizes = [int(a) for a in sys.argv[1:]] or [5_000, 20_000, 100_000]
    print(f"fit --method midpoint --eps 0.01, paper field, 3-D; {_common.cpu_description()}")
    print("| N | fit (s) | fit peak RSS (GiB, largest so far) | certify (s) |")
    print("|---|---|---|---|")
    last = None
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            data, model = Path(tmp) / f"d{n}.h5", Path(tmp) / f"m{n}.h5"
            subprocess.run(LIPFIT + ["sample", "--generator", "paper", "--n", str(n), "--scheme", "uniform",
                                     "--seed", "0", "-o", str(data)], capture_output=True, check=True)
            fit_s, rss = timed(["fit", str(data), "--method", "midpoint", "--eps", "0.01", "-o", str(model)])
            cert_s, _ = timed(["certify", str(model), "--json"])
            print(f"| {n:,} | {fit_s:.1f} | {rss:.2f} | {cert_s:.1f} |", flush=True)
            last = (n, rss)
    if last is not None and last[0] >= 100_000:
        _common.target(f"fit --eps peak memory at N = {last[0]:,} in 3-D", last[1], 4.0, "GiB")


if __name__ == "__main__":
    main()
