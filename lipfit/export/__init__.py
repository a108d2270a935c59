"""Export: a model's graph as a torch archive or an ONNX file, certificate included."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.export names
