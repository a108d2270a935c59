"""Predictions with certified pointwise error bars, in memory or streamed in chunks."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.predict names
