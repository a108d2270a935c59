"""Export: a model's graph as a torch archive or an ONNX file, certificate included.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
