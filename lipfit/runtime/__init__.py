"""Run-time plumbing: Ctrl-C deferred to step boundaries, and Dask clusters.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
