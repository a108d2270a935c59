"""1,000,000 points in 3-D: sample, store, exact L_data, and the --time-limit bracket.

Runs `lipfit sample` as a real subprocess and reports wall time and peak memory (max RSS).
"""

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py

from lipfit.data.lipdata import lipschitz_data

LIPFIT = [sys.executable, "-m", "lipfit"]


def run(args: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    r = subprocess.run(LIPFIT + args, capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, r.stderr.strip().splitlines()[-1]


with tempfile.TemporaryDirectory() as tmp:
    out = Path(tmp) / "big.h5"
    wall, msg = run(["sample", "--generator", "paper", "--n", "1000000", "--seed", "0", "-o", str(out)])
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20
    with h5py.File(out) as f:
        chunks, comp = f["x"].chunks, f["x"].compression
        x, y = f["x"][:], f["y"][:]
    raw = (x.nbytes + y.nbytes) / 2**20
    print(f"sample --n 1,000,000 (paper field, 3-D) with exact L_data: {wall:.1f} s, peak RSS {rss:.2f} GiB")
    print(f"  {msg}")
    print(f"  file {os.path.getsize(out) / 2**20:.1f} MiB for {raw:.1f} MiB of x and y "
          f"(chunks {chunks}, {comp})")
    for limit in (20, 40, 60):
        t0 = time.perf_counter()
        r = lipschitz_data(x, y, time_limit=limit)
        kind = "exact" if r.exact else "certified bracket"
        print(f"  --time-limit {limit:>3} s: L_data in [{r.lower:.6f}, {r.upper:.6f}] ({kind}), "
              f"{time.perf_counter() - t0:.1f} s")
    wall, msg = run(["sample", "--generator", "paper", "--n", "1000000", "--seed", "0",
                     "--time-limit", "30", "-o", str(out)])
    print(f"sample ... --time-limit 30: {wall:.1f} s; {msg}")
