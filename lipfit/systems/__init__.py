"""Systems: the generator type, the built-in systems and the registry. The registry holds the
built-ins, the `lipfit.systems` entry points, and user code named on the command line.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
