"""Files: the HDF5 helpers every format shares, atomic writes and provenance.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
