"""Dask clusters: connect to a scheduler, or start a LocalCluster here. They serve lipfit's
distributed stages (`sweep`, `predict --scheduler`, L_data with `sample --scheduler`)."""

from __future__ import annotations

import os

from lipfit.errors import LipfitError

#: Dask settings for the LocalCluster that lipfit starts (a ``--scheduler``'s cluster keeps its
#: own).  Its workers run long single-threaded fits on the machine's every core, beside the
#: scheduler, so the cluster's own housekeeping is kept off those cores: no statistical profiler
#: (a thread in each worker that samples the running task's stack every 10 ms, shown only on the
#: dashboard, which is off), and the event-loop watchdog ticks once a second instead of every
#: 20 ms.  ``benchmarks/bench_sweep.py`` measures the difference.
LOCAL_CLUSTER_CONFIG: dict[str, object] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
}


def connect(scheduler: str | None, workers: int | None):
    """A Dask client: to ``scheduler``, or to a new LocalCluster of ``workers`` processes."""
    try:
        import dask
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise LipfitError("this needs Dask: pip install 'lipfit-certified[dask]'") from None
    import logging

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise LipfitError(f"cannot reach the Dask scheduler at '{scheduler}' ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else 'no answer'})") from None
    n = workers or os.cpu_count() or 1
    # no dashboard; the scheduler's small HTTP server (health, metrics) on a free port, so two
    # clusters on one machine do not both reach for 8787
    # (the workers take the configuration in force when their nannies start)
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.ERROR)
    return Client(cluster), cluster
