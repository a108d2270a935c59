"""Start-up time of `lipfit --help` (must not import torch or scipy)."""

import statistics
import subprocess
import sys
import time

times = []
for _ in range(7):
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lipfit", "--help"], capture_output=True, check=True)
    times.append(time.perf_counter() - t)
print(f"lipfit --help: median {statistics.median(times):.3f} s over 7 runs (min {min(times):.3f} s)")
