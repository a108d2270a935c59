"""Data: the domain D, datasets (sampled, imported or from arrays) and their exact L_data.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
