"""Dynamics: integrators, the simulation of a learned and a true vector field, and trajectory files.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
