"""predict over large query files: time and peak memory (RSS) of `lipfit predict` processes,
streaming in chunks of 10^5 rows against one chunk holding every row.

    python benchmarks/bench_stream.py            # 10^7 points for a LipNet, 10^6 for the midpoint extension
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import cpu_description

ROOT = Path(__file__).resolve().parents[1]
LIPFIT = str(Path(sys.executable).with_name("lipfit"))


def run(args: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in GiB) of one lipfit process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([LIPFIT, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if status != 0:
        raise SystemExit(f"lipfit {' '.join(args)} failed: {err}")
    return wall, usage.ru_maxrss / 2**20  # KiB on Linux


def main() -> None:
    import lipfit

    print(f"machine: {cpu_description()}; OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        ds = lipfit.sample(str(ROOT / "examples" / "box.yaml"), grid=3, n=500, seed=0)
        models = {"p1 (width 32, depth 2)": lipfit.fit(ds, method="p1", width=32, depth=2, steps=50, seed=0),
                  "midpoint": lipfit.fit(ds, method="midpoint")}
        sizes = {"p1 (width 32, depth 2)": 10_000_000, "midpoint": 1_000_000}
        rng = np.random.default_rng(0)
        for label, model in models.items():
            n = sizes[label]
            path = Path(tmp) / "model.h5"
            model.save(str(path))
            pts = Path(tmp) / "points.npy"
            x = np.lib.format.open_memmap(pts, mode="w+", dtype=np.float64, shape=(n, 3))
            for s in range(0, n, 1_000_000):
                e = min(n, s + 1_000_000)
                x[s:e] = rng.uniform([-2, -10, -2], [2, 10, 2], (e - s, 3))
            x.flush()
            del x
            for chunk in (100_000, n):
                wall, rss = run(["predict", str(path), str(pts), "--chunk", str(chunk), "-o", str(Path(tmp) / "y.npy")])
                print(f"{label}: {n:,} points, chunk {chunk:,}: {wall:.1f} s, peak RSS {rss:.2f} GiB", flush=True)
            wall, rss = run(["predict", str(path), str(pts), "--with-bound", "--lg", "6", "-o", str(Path(tmp) / "y.h5")])
            print(f"{label}: {n:,} points with bars to .h5, chunk 100,000: {wall:.1f} s, peak RSS {rss:.2f} GiB",
                  flush=True)


if __name__ == "__main__":
    main()
