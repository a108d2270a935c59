"""Run-time plumbing: Ctrl-C deferred to step boundaries, and Dask clusters."""
