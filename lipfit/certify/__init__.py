"""Certification of one model: proven Lipschitz bounds, empirical lower bounds and fit metrics.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
