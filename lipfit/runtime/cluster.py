"""Dask clusters: connect to a scheduler, or start a LocalCluster here. They serve lipfit's
distributed stages (`sweep`, `predict --scheduler`, L_data with `sample --scheduler`)."""

from __future__ import annotations

import os

from lipfit.errors import LipfitError


def connect(scheduler: str | None, workers: int | None):
    """A Dask client: to ``scheduler``, or to a new LocalCluster of ``workers`` processes."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise LipfitError("this needs Dask: pip install 'lipfit[dask]'") from None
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
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.ERROR)
    return Client(cluster), cluster
