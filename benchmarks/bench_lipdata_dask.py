"""Exact L_data as tile-pair tasks on a LocalCluster of 2 workers against the serial search, in one
run: 10^6 points in 3-D (values must be equal), then 10^7 points on the cluster (time-limited:
exact, or a certified bracket), with peak memory of this process.

    python benchmarks/bench_lipdata_dask.py [N_LARGE] [TIME_LIMIT]
"""

from __future__ import annotations

import os
import resource
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _common import cpu_description  # noqa: E402

from lipfit.data.lipdata import lipschitz_data  # noqa: E402
from lipfit.data.lipdata_dask import lipschitz_data_distributed  # noqa: E402
from lipfit.runtime.cluster import connect  # noqa: E402


def data(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    from lipfit.systems.library import paper_field as paper

    rng = np.random.default_rng(seed)
    x = rng.uniform([-2, -10, -2], [2, 10, 2], (n, 3))
    return x, paper(x)


def main() -> None:
    n_large = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000_000
    limit = float(sys.argv[2]) if len(sys.argv) > 2 else 600.0
    print(f"machine: {cpu_description()}", flush=True)
    x, y = data(1_000_000)
    t0 = time.perf_counter()
    serial = lipschitz_data(x, y)
    t_serial = time.perf_counter() - t0
    print(f"10^6 serial: {serial.value!r} in {t_serial:.1f} s", flush=True)
    client, cluster = connect(None, 2)
    try:
        t0 = time.perf_counter()
        dist = lipschitz_data_distributed(x, y, client)
        t_dist = time.perf_counter() - t0
        print(f"10^6 on 2 workers: {dist.value!r} in {t_dist:.1f} s; equal: {dist.value == serial.value}; "
              f"speed-up {t_serial / t_dist:.2f}x", flush=True)
        del x, y
        x, y = data(n_large, 1)
        t0 = time.perf_counter()
        big = lipschitz_data_distributed(x, y, client, time_limit=limit)
        t_big = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        what = f"exact {big.value!r}" if big.exact else f"bracket [{big.lower!r}, {big.upper!r}]"
        print(f"{n_large:,} on 2 workers, time limit {limit:g} s: {what} in {t_big:.1f} s; "
              f"peak RSS of this process {rss:.2f} GiB", flush=True)
    finally:
        client.close()
        cluster.close()


if __name__ == "__main__":
    main()
