"""Fitting: the backend base classes and discovery, the fit stage, --eps/--lipschitz auto, model records and files.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
